"""The agent's 100 Hz telemetry datagrams read in C (fleet/live/agent/native/frames_kernel.c):
flightlink/fastframe.py's checks without a Python object per frame, and only the fields the agent
flies on. FastFrames cost 8.9 us for a tick's ODOMETRY + HIGHRES_IMU (11.6 % of the manager's
profile at N = 60); this reads the same datagram in 5.4 us, 1.6 of them in C.

`TelemetryReader(kinds).read(data)` -> [(name, sysid, compid, start, end, values)] or None; None
for anything that is not wholly good unsigned frames of those kinds (the caller then takes
FastFrames' or pymavlink's path, which drops and counts what is bad), and None everywhere when
no C compiler is there (`available` says which). `own_state` is estimate.from_telemetry's
arithmetic in C (7.7 -> 3.0 us an ODOMETRY, its OwnEstimate included).

`NativeClock` is telemetry_clock.py's TelemetryClock in C (the same floats), and `poll` a whole
VehicleLink.poll for the datagrams that are a tick's telemetry: the estimates of every waiting
datagram in one call, the rest left to the caller in order. `SetpointSender` frames and sends an
unsigned SET_ATTITUDE_TARGET in one call (fastpack.py's bytes).
"""
from __future__ import annotations

import ctypes
import math
import struct
from pathlib import Path

from fleet.live.agent.estimate import OwnEstimate
from fleet.live.agent.telemetry_clock import CLOCK_JUMP_S, CLOCK_WINDOW_S, IMU_EXTRAPOLATION_S, TelemetryClock
from flightlink.native import build as native_build
from flightlink.native.build import KernelUnavailable
from flightlink.native.frame_kind import UDP_BUFFER, ReadKind, address, fill_kind, sender, udp_buffers
from flightlink.native.frame_kind import UDP_MAX_DATAGRAMS as MAX_DATAGRAMS

SOURCE = Path(__file__).resolve().parent / "frames_kernel.c"
_P, _I, _D = native_build.PTR, ctypes.c_int, ctypes.c_double
SIGNATURES = {                   # frames_kernel.c's (and follower_cycle.h's) functions: (restype, argtypes)
    "read_frames": (_I, (_P, _I, _P, _I, _P, _I, _I)),
    "agent_receive": (_I, (_P, _P, _P)),
    "agent_poll": (_I, (_P, _P, _P, _P, _D, _P)),
    "own_state": (None, (_P, _P)),
    "clock_imu": (None, (_P, _P)),
    "clock_odometry": (None, (_P, _P, _D, _P)),
    "send_attitude_target": (_I, (_P, _P)),
    "follower_telemetry": (_I, (_P, _P, _P, _P, _D, _P, _P)),           # fleet/live/agent/native/follower.py's
    "follower_commands": (_I, (_P, _P, _P, _I, _D, _P)),
    **UDP_BUFFER,
}
MAX_FRAMES = 8
_OWN_IN, _OWN_OUT = struct.Struct("=17d"), struct.Struct("=18d")
CLOCK_RING = 2048                    # frames_kernel.c's
ESTIMATE_SIZE = 21                   # an estimate's doubles: stamp, sim, chi[12], acc[3], rates[3], rx
_ESTIMATE = struct.Struct(f"={ESTIMATE_SIZE}d")
_IMU_ROW, _ODOMETRY_ROW = struct.Struct("=4d"), struct.Struct("=14d")
_SETPOINT = struct.Struct("=11d")     # send_attitude_target's v
SENT, REFUSED, SEND_FAILED = 0, -1, -2     # SetpointSender.send: what became of a setpoint


class _AgentRead(ctypes.Structure):     # frames_kernel.c's
    _c_struct_ = ("AgentRead", "fleet/live/agent/native/frames_kernel.c")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("fd", ctypes.c_int32), ("max_datagrams", ctypes.c_int32), ("n_kinds", ctypes.c_int32),
                ("max_frames", ctypes.c_int32), ("stride", ctypes.c_int32), ("error", ctypes.c_int32),
                ("frames", ctypes.c_int32 * MAX_DATAGRAMS), ("len", ctypes.c_int32 * MAX_DATAGRAMS),
                ("ip", ctypes.c_uint32 * MAX_DATAGRAMS), ("port", ctypes.c_int32 * MAX_DATAGRAMS)]


class _AgentClock(ctypes.Structure):    # frames_kernel.c's
    _c_struct_ = ("AgentClock", "fleet/live/agent/native/frames_kernel.c")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("sysid", ctypes.c_int32), ("sim_clock", ctypes.c_int32), ("odometry_kind", ctypes.c_int32),
                ("imu_kind", ctypes.c_int32), ("gravity", ctypes.c_double), ("window_s", ctypes.c_double),
                ("jump_s", ctypes.c_double), ("extrapolation_s", ctypes.c_double), ("has_prev", ctypes.c_int32),
                ("has_last", ctypes.c_int32),
                ("prev_t", ctypes.c_double), ("prev_f", ctypes.c_double * 3), ("last_t", ctypes.c_double),
                ("last_f", ctypes.c_double * 3), ("head", ctypes.c_int32), ("count", ctypes.c_int32),
                ("clock_offset", ctypes.c_double), ("handled", ctypes.c_int32), ("estimates", ctypes.c_int32),
                ("rx", ctypes.c_int32), ("accepted", ctypes.c_int32), ("peer_ip", ctypes.c_uint32),
                ("peer_port", ctypes.c_int32), ("arrival", ctypes.c_double * CLOCK_RING),
                ("offset", ctypes.c_double * CLOCK_RING)]


class NativeClock:
    """telemetry_clock.py's TelemetryClock for one link, kept in C (frames_kernel.c AgentClock):
    the same interface and the same floats; estimates come as OwnEstimate."""

    def __init__(self, reader: "TelemetryReader", sysid: int, gravity: float):
        self.reader, self.gravity = reader, gravity
        self.c = _AgentClock(sysid=sysid, odometry_kind=reader.names.index("ODOMETRY"),
                             imu_kind=reader.names.index("HIGHRES_IMU"), gravity=gravity, window_s=CLOCK_WINDOW_S,
                             jump_s=CLOCK_JUMP_S,
                             extrapolation_s=IMU_EXTRAPOLATION_S, clock_offset=math.nan)
        self.ref = ctypes.c_void_p(ctypes.addressof(self.c))
        self._row = (ctypes.c_double * 14)()
        self._est = (ctypes.c_double * ESTIMATE_SIZE)()

    @property
    def sim_clock(self) -> bool:
        return bool(self.c.sim_clock)

    @sim_clock.setter
    def sim_clock(self, on: bool) -> None:
        self.c.sim_clock = int(bool(on))

    @property
    def imu_prev(self) -> tuple | None:
        return (self.c.prev_t, tuple(self.c.prev_f)) if self.c.has_prev else None

    @property
    def imu_last(self) -> tuple | None:
        return (self.c.last_t, tuple(self.c.last_f)) if self.c.has_last else None

    @property
    def clock_offset_s(self) -> float | None:
        return None if math.isnan(self.c.clock_offset) else self.c.clock_offset

    def reset(self) -> None:
        self.c.count = self.c.has_prev = self.c.has_last = 0
        self.c.clock_offset = math.nan

    def imu(self, time_usec, specific_force_frd) -> None:
        _IMU_ROW.pack_into(self._row, 0, time_usec, *specific_force_frd)
        self.reader._clock_imu(self.ref, self._row)

    def odometry(self, time_usec, pos_ned, q_ned_frd, vel_frd, rates_frd, now: float) -> OwnEstimate:
        _ODOMETRY_ROW.pack_into(self._row, 0, time_usec, *pos_ned, *q_ned_frd, *vel_frd, *rates_frd)
        self.reader._clock_odometry(self.ref, self._row, ctypes.c_double(now), self._est)
        return estimate(_ESTIMATE.unpack_from(self._est))


class _SetpointLink(ctypes.Structure):   # frames_kernel.c's
    _c_struct_ = ("SetpointLink", "fleet/live/agent/native/frames_kernel.c")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [(name, ctypes.c_int32) for name in ("fd", "sysid", "compid", "target_system", "target_component",
                                                     "msgid", "crc_extra", "peer_port")] + \
               [("peer_ip", ctypes.c_uint32)]


class SetpointSender:
    """A link's SET_ATTITUDE_TARGETs framed and sent in C (frames_kernel.c send_attitude_target):
    fastpack.py's unsigned frame of the same arguments, to the link's peer."""

    def __init__(self, fn, fd: int, cls, sysid: int, compid: int, target_system: int, target_component: int):
        self.c = _SetpointLink(fd, sysid, compid, target_system, target_component, cls.id, cls.crc_extra)
        self.ref = ctypes.c_void_p(ctypes.addressof(self.c))
        self._fn, self._v, self._peer = fn, (ctypes.c_double * 11)(), None

    def send(self, peer: tuple, time_boot_ms: int, seq: int, type_mask: int, q, rates, thrust: float) -> int:
        """SENT, REFUSED (a value struct.pack refuses, or a peer that is not IPv4: nothing was sent)
        or SEND_FAILED (sendto's OSError)."""
        if peer != self._peer:
            ip, port = address(*peer)
            if port < 0:
                return REFUSED
            self.c.peer_ip, self.c.peer_port, self._peer = ip, port, peer
        _SETPOINT.pack_into(self._v, 0, time_boot_ms, seq, type_mask, *q, *rates, thrust)
        n = self._fn(self.ref, self._v)
        return SENT if n > 0 else n


def estimate(e: tuple) -> OwnEstimate:
    """An OwnEstimate from its ESTIMATE_SIZE doubles."""
    return OwnEstimate(e[0], e[1], e[2:14], e[14:17], e[17:20], e[20])


class TelemetryReader:
    def __init__(self, kinds):
        """kinds: [(pymavlink message class, [field names; an array field gives all its elements])]."""
        self.names, self.available = [], True
        try:
            lib = native_build.load(SOURCE)
        except (KernelUnavailable, OSError):
            self.available = False
            return
        self.lib = lib                  # fast_follower.py's calls share this library's datagram buffers
        fn = native_build.bind(lib, "read_frames", SIGNATURES)     # bytes, ints and pointers
        table = (ReadKind * len(kinds))()
        widest = 0
        for k, (cls, fields) in zip(table, kinds):
            widest = max(widest, fill_kind(k, cls, fields))
            self.names.append(cls.msgname)
        self.stride = 5 + widest
        self._out = (ctypes.c_double * (self.stride * MAX_FRAMES))()
        self._rows = [struct.Struct(f"={n * self.stride}d") for n in range(MAX_FRAMES + 1)]
        self._fn, self._table, self._n = fn, table, len(kinds)
        self._out_ref, self._table_ref = (ctypes.c_void_p(ctypes.addressof(x)) for x in (self._out, table))
        self._receive = native_build.bind(lib, "agent_receive", SIGNATURES)
        self._buffers = udp_buffers(lib, MAX_DATAGRAMS)
        self._recv = _AgentRead(0, MAX_DATAGRAMS, len(kinds), MAX_FRAMES, self.stride)
        self._recv_rows = (ctypes.c_double * (self.stride * MAX_FRAMES * MAX_DATAGRAMS))()
        self._recv_ref, self._recv_rows_ref = (ctypes.c_void_p(ctypes.addressof(x))
                                               for x in (self._recv, self._recv_rows))
        self._own = native_build.bind(lib, "own_state", SIGNATURES)
        self._own_in, self._own_out = (ctypes.c_double * 17)(), (ctypes.c_double * 18)()
        self._poll, self._clock_imu, self._clock_odometry = (native_build.bind(lib, name, SIGNATURES) for name in (
            "agent_poll", "clock_imu", "clock_odometry"))
        self._est = (ctypes.c_double * (ESTIMATE_SIZE * MAX_FRAMES * MAX_DATAGRAMS))()
        self._ests = [struct.Struct(f"={n * ESTIMATE_SIZE}d") for n in range(MAX_FRAMES * MAX_DATAGRAMS + 1)]
        self._send_setpoint = native_build.bind(lib, "send_attitude_target", SIGNATURES)

    def setpoint_sender(self, fd: int, cls, sysid: int, compid: int, target_system: int,
                        target_component: int) -> "SetpointSender | None":
        """A SetpointSender for socket fd; cls: pymavlink's SET_ATTITUDE_TARGET class (its msgid and
        CRC_EXTRA, as the kinds above give theirs). None without the C reader or for ids outside a byte."""
        if not self.available or not all(0 <= x <= 255 for x in (sysid, compid, target_system, target_component)):
            return None
        return SetpointSender(self._send_setpoint, fd, cls, sysid, compid, target_system, target_component)

    def clock(self, sysid: int, gravity: float) -> "NativeClock | TelemetryClock":
        """A link's telemetry clock: in C where this reader is, else telemetry_clock.py's."""
        return NativeClock(self, sysid, gravity) if self.available else TelemetryClock(gravity)

    def poll(self, fd: int, clock: NativeClock, now: float):
        """Every datagram waiting on fd (one recvmmsg), the leading ones that are wholly telemetry
        frames handled in C by `clock` at wall time now: (the datagram count, their estimates
        [OwnEstimate], the frames accepted, the sender of the last accepted or None, and the
        datagrams left to the caller, in order, as `receive` gives them)."""
        c, k = self._recv, clock.c
        c.fd = fd
        n = self._poll(self._recv_ref, self._table_ref, self._recv_rows_ref, clock.ref, ctypes.c_double(now),
                       self._est)
        e = k.estimates
        if e:
            flat, size = self._ests[e].unpack_from(self._est), ESTIMATE_SIZE
            estimates = [estimate(flat[at:at + size]) for at in range(0, e * size, size)]
        else:
            estimates = []
        peer = sender(k.peer_ip, k.peer_port) if k.accepted else None
        rest = self._datagrams(k.handled, n) if k.handled < n else ()
        return n, estimates, k.rx, peer, rest

    def receive(self, fd: int) -> list | None:
        """Every datagram waiting on socket fd (at most MAX_DATAGRAMS, one recvmmsg): [(its bytes,
        its sender (host, port), its frames as `read` gives them or None)], [] when none waited
        or on a socket error (the Python readers stop there too), None without the C reader."""
        if not self.available:
            return None
        c = self._recv
        c.fd = fd
        n = self._receive(self._recv_ref, self._table_ref, self._recv_rows_ref)
        return self._datagrams(0, n)

    def _datagrams(self, first: int, n: int) -> list:
        """Datagrams first..n-1 of the last receive or poll, as `receive` gives them."""
        c, out, stride, at = self._recv, [], self.stride, 0
        for i in range(max(n, 0)):
            k = c.frames[i]
            if i >= first:
                data = ctypes.string_at(self._buffers[i], c.len[i])
                addr = sender(c.ip[i], c.port[i])
                out.append((data, addr, None if k < 0 else
                            self._frames(self._rows[k].unpack_from(self._recv_rows, at * 8), k)))
            if k > 0:
                at += k * stride
        return out

    def _frames(self, rows: tuple, n: int) -> list:
        """n rows of read_frames' output as (name, sysid, compid, start, end, values)."""
        names, stride = self.names, self.stride
        return [(names[int(rows[at])], int(rows[at + 1]), int(rows[at + 2]), int(rows[at + 3]), int(rows[at + 4]),
                 rows[at + 5:at + stride]) for at in range(0, n * stride, stride)]

    def own_state(self, pos_ned, q_ned_frd, vel_frd, rates_frd, specific_force_frd, gravity: float):
        """estimate.from_telemetry's (chi, acc, rates_flu), bit for bit, in C (own_state)."""
        _OWN_IN.pack_into(self._own_in, 0, *pos_ned, *q_ned_frd, *vel_frd, *rates_frd, *specific_force_frd, gravity)
        self._own(self._own_in, self._own_out)
        o = _OWN_OUT.unpack_from(self._own_out)
        return o[0:12], o[12:15], o[15:18]

    def read(self, data: bytes):
        if not self.available:
            return None
        n = self._fn(data, len(data), self._table_ref, self._n, self._out_ref, MAX_FRAMES, self.stride)
        if n < 0:
            return None
        return self._frames(self._rows[n].unpack_from(self._out), n)
