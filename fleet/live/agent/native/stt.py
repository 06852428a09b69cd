"""The STT law (flightcore/laws/stt.py stt_law) in C for the live agents
(fleet/live/agent/native/stt_kernel.c): the same Command bit for bit (tests/unit/fleet/live/test_stt_native.py)
at about a third of the CPU, for every setpoint of every agent (6,000 a second at N = 60).

`native_stt(gains, c)` is the kernel, or None without a C compiler (the agent then flies the Python
law): `.law()` is a Law of the registry's shape (flightcore/laws/registry.py), and `.follow` a
follower's whole command (AgentCore.command: both states brought to the present, the law, the
setpoint's frames) in one call.
"""
from __future__ import annotations

import ctypes
import struct
from pathlib import Path
from typing import NamedTuple

from flightcore.control.attitude import AttitudeReference
from flightcore.dynamics.model import Coefficients
from flightcore.gains import BacksteppingGains
from flightcore.laws.registry import Law
from flightcore.laws.stt import Command
from flightlink.native import build as native_build
from flightlink.native.build import KernelUnavailable

SOURCE = Path(__file__).resolve().parent / "stt_kernel.c"
SIGNATURES = {name: (None, (native_build.PTR,) * 3) for name in ("stt_command", "follower_command")}  # stt_kernel.c's
_IN = struct.Struct("=48d")
_OUT = struct.Struct("=25d")
_FOLLOW_IN = struct.Struct("=53d")
_FOLLOW_OUT = struct.Struct("=35d")


class FollowerCommand(NamedTuple):
    """A follower's command from follower_command: the law's Command, the reference it flew
    (leader now - offset, ENU) and the setpoint's attitude in PX4's frames (setpoint.attitude_target)."""
    command: Command
    reference_pos: tuple
    q_ned_frd: tuple
    body_rates_frd: tuple


class NativeStt:
    """stt_law(leader, offset, own, yaw_ref, gains, c) for fixed gains and coefficients."""

    def __init__(self, gains: BacksteppingGains, c: Coefficients):
        self._fn = native_build.bind(native_build.load(SOURCE), "stt_command", SIGNATURES)     # pointers only
        self.params = (ctypes.c_double * 8)(gains.k1, gains.k2, gains.k3, gains.k4, gains.min_collective_m_s2,
                                             gains.max_tilt_deg, c.gravity, c.inv_mass)
        self._follow = native_build.bind(native_build.load(SOURCE), "follower_command", SIGNATURES)
        self._in = (ctypes.c_double * (_FOLLOW_IN.size // 8))()      # room for either call's
        self._out = (ctypes.c_double * (_FOLLOW_OUT.size // 8))()

    def __call__(self, leader, offset, own, yaw_ref) -> Command:
        _IN.pack_into(self._in, 0, *leader.pos, *leader.vel, *leader.acc, *leader.jerk, *leader.snap,
                      *offset.pos, *offset.vel, *offset.acc, *offset.jerk, *offset.snap, *own.chi, *own.acc, *yaw_ref)
        self._fn(self._in, self.params, self._out)
        o = _OUT.unpack_from(self._out)
        return Command(o[0], AttitudeReference(o[1:4], o[4:7], o[7:10]), o[10:13], o[13:16], o[16:19], o[19:22],
                       o[22:25])


    def follow(self, chi, acc, jerk, tau: float, leader, lt: float, offset, yaw_ref) -> FollowerCommand:
        """AgentCore.command's follower step: own_now(tau, jerk) and flat_now(leader, lt) (estimate.py),
        the law with offset, and attitude_target's frames, bit for bit. leader: its pos, vel, acc,
        jerk and snap (a Flat, or a VehicleState's five vectors)."""
        lp, lv, la, lj, ls = leader
        _FOLLOW_IN.pack_into(self._in, 0, *chi, *acc, *jerk, tau, *lp, *lv, *la, *lj, *ls, lt, *offset.pos,
                             *offset.vel, *offset.acc, *offset.jerk, *offset.snap, *yaw_ref)
        self._follow(self._in, self.params, self._out)
        o = _FOLLOW_OUT.unpack_from(self._out)
        cmd = Command(o[0], AttitudeReference(o[1:4], o[4:7], o[7:10]), o[10:13], o[13:16], o[16:19], o[19:22],
                      o[22:25])
        return FollowerCommand(cmd, o[25:28], o[28:32], o[32:35])


    def law(self) -> Law:
        """This kernel as the registry's "stt" Law (flightcore/laws/registry.py): no state."""
        return Law("stt", lambda: None, lambda s, leader, offset, own, yaw, dt: (None, self(leader, offset, own, yaw)))


def native_stt(gains: BacksteppingGains, c: Coefficients) -> NativeStt | None:
    """The kernel, or None when it cannot be built here (the agent then flies the Python law)."""
    try:
        return NativeStt(gains, c)
    except (KernelUnavailable, OSError):
        return None
