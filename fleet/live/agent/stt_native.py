"""The STT law (flightcore/laws/stt.py stt_law) in C for the live agents
(fleet/live/agent/native/stt_kernel.c): the same Command bit for bit (tests/unit/test_stt_native.py)
at about a third of the CPU, for every setpoint of every agent (6,000 a second at N = 60).

`native_stt_law(gains, c)` is a Law of the registry's shape (flightcore/laws/registry.py) that
calls the kernel, or None without a C compiler (the agent then flies the Python law).
"""
from __future__ import annotations

import ctypes
import struct
from pathlib import Path

from flightcore.control.attitude import AttitudeReference
from flightcore.dynamics.model import Coefficients
from flightcore.gains import BacksteppingGains
from flightcore.laws.registry import Law
from flightcore.laws.stt import Command
from sitl import native_build
from sitl.native_build import KernelUnavailable

SOURCE = Path(__file__).resolve().parent / "native" / "stt_kernel.c"
_IN = struct.Struct("=48d")
_OUT = struct.Struct("=25d")


class NativeStt:
    """stt_law(leader, offset, own, yaw_ref, gains, c) for fixed gains and coefficients."""

    def __init__(self, gains: BacksteppingGains, c: Coefficients):
        self._fn = native_build.load(SOURCE).stt_command
        self._fn.restype = None         # pointers only, no argtypes (their conversion cost 1.4 us a call)
        self._params = (ctypes.c_double * 8)(gains.k1, gains.k2, gains.k3, gains.k4, gains.min_collective_m_s2,
                                             gains.max_tilt_deg, c.gravity, c.inv_mass)
        self._in = (ctypes.c_double * _IN.size)()
        self._out = (ctypes.c_double * _OUT.size)()

    def __call__(self, leader, offset, own, yaw_ref) -> Command:
        _IN.pack_into(self._in, 0, *leader.pos, *leader.vel, *leader.acc, *leader.jerk, *leader.snap,
                      *offset.pos, *offset.vel, *offset.acc, *offset.jerk, *offset.snap, *own.chi, *own.acc, *yaw_ref)
        self._fn(self._in, self._params, self._out)
        o = _OUT.unpack_from(self._out)
        return Command(o[0], AttitudeReference(o[1:4], o[4:7], o[7:10]), o[10:13], o[13:16], o[16:19], o[19:22],
                       o[22:25])


def native_stt_law(gains: BacksteppingGains, c: Coefficients) -> Law | None:
    """The registry's "stt" Law on the kernel, or None when it cannot be built here."""
    try:
        law = NativeStt(gains, c)
    except (KernelUnavailable, OSError):
        return None
    return Law("stt", lambda: None, lambda s, leader, offset, own, yaw, dt: (None, law(leader, offset, own, yaw)))
