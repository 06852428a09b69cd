"""The agent's 100 Hz telemetry datagrams read in C (fleet/live/agent/native/frames_kernel.c):
flightlink/fastframe.py's checks without a Python object per frame, and only the fields the agent
flies on. FastFrames cost 8.9 us for a tick's ODOMETRY + HIGHRES_IMU (11.6 % of the manager's
profile at N = 60); this reads the same datagram in 5.4 us, 1.6 of them in C.

`TelemetryReader(kinds).read(data)` -> [(name, sysid, compid, start, end, values)] or None; None
for anything that is not wholly good unsigned frames of those kinds (the caller then takes
FastFrames' or pymavlink's path, which drops and counts what is bad), and None everywhere when
no C compiler is there (`available` says which). `own_state` is estimate.from_telemetry's
arithmetic in C (7.7 -> 3.0 us an ODOMETRY, its OwnEstimate included).
"""
from __future__ import annotations

import ctypes
import struct
from pathlib import Path

from sitl import native_build
from sitl.frame_kind import UDP_MAX_DATAGRAMS as MAX_DATAGRAMS
from sitl.frame_kind import FrameKind, fill_kind, sender
from sitl.native_build import KernelUnavailable

SOURCE = Path(__file__).resolve().parent / "native" / "frames_kernel.c"
MAX_FRAMES = 8
_OWN_IN, _OWN_OUT = struct.Struct("=17d"), struct.Struct("=18d")


class _AgentRead(ctypes.Structure):     # frames_kernel.c's
    _fields_ = [("fd", ctypes.c_int32), ("max_datagrams", ctypes.c_int32), ("n_kinds", ctypes.c_int32),
                ("max_frames", ctypes.c_int32), ("stride", ctypes.c_int32), ("error", ctypes.c_int32),
                ("frames", ctypes.c_int32 * MAX_DATAGRAMS), ("len", ctypes.c_int32 * MAX_DATAGRAMS),
                ("ip", ctypes.c_uint32 * MAX_DATAGRAMS), ("port", ctypes.c_int32 * MAX_DATAGRAMS)]


class TelemetryReader:
    def __init__(self, kinds):
        """kinds: [(pymavlink message class, [field names; an array field gives all its elements])]."""
        self.names, self.available = [], True
        try:
            lib = native_build.load(SOURCE)
        except (KernelUnavailable, OSError):
            self.available = False
            return
        fn = lib.read_frames
        fn.restype = ctypes.c_int       # no argtypes: bytes, ints and pointers only (argtypes cost 1.4 us a call)
        table = (FrameKind * len(kinds))()
        widest = 0
        for k, (cls, fields) in zip(table, kinds):
            widest = max(widest, fill_kind(k, cls, fields))
            self.names.append(cls.msgname)
        self.stride = 5 + widest
        self._out = (ctypes.c_double * (self.stride * MAX_FRAMES))()
        self._rows = [struct.Struct(f"={n * self.stride}d") for n in range(MAX_FRAMES + 1)]
        self._fn, self._table, self._n = fn, table, len(kinds)
        self._out_ref, self._table_ref = (ctypes.c_void_p(ctypes.addressof(x)) for x in (self._out, table))
        self._receive, buffer = lib.agent_receive, lib.udp_buffer
        self._receive.restype = ctypes.c_int
        buffer.restype, buffer.argtypes = ctypes.c_void_p, [ctypes.c_int]
        self._buffers = [buffer(i) for i in range(MAX_DATAGRAMS)]
        self._recv = _AgentRead(0, MAX_DATAGRAMS, len(kinds), MAX_FRAMES, self.stride)
        self._recv_rows = (ctypes.c_double * (self.stride * MAX_FRAMES * MAX_DATAGRAMS))()
        self._recv_ref, self._recv_rows_ref = (ctypes.c_void_p(ctypes.addressof(x))
                                               for x in (self._recv, self._recv_rows))
        self._own = lib.own_state
        self._own.restype = None
        self._own_in, self._own_out = (ctypes.c_double * 17)(), (ctypes.c_double * 18)()

    def receive(self, fd: int) -> list | None:
        """Every datagram waiting on socket fd (at most MAX_DATAGRAMS, one recvmmsg): [(its bytes,
        its sender (host, port), its frames as `read` gives them or None)], [] when none waited
        or on a socket error (the Python readers stop there too), None without the C reader."""
        if not self.available:
            return None
        c = self._recv
        c.fd = fd
        n = self._receive(self._recv_ref, self._table_ref, self._recv_rows_ref)
        out, stride, at = [], self.stride, 0
        for i in range(max(n, 0)):
            data = ctypes.string_at(self._buffers[i], c.len[i])
            addr = sender(c.ip[i], c.port[i])
            k = c.frames[i]
            if k < 0:
                out.append((data, addr, None))
                continue
            out.append((data, addr, self._frames(self._rows[k].unpack_from(self._recv_rows, at * 8), k)))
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
