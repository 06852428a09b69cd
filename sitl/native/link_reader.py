"""A vehicle's links read in C (sitl/native/link_reader.c): one recvmmsg() for every datagram
waiting, and the offboard stream's SET_ATTITUDE_TARGET datagrams from the partner taken straight
into the fast path's fit, with what the Python path does after each (the link's counters and its
partner's time, the endpoint's last setpoint instant, Vehicle.took_setpoints). Everything else
goes through UdpLink.datagram and the endpoint's handlers, in the order it came. Without a C
compiler, UdpLink.poll serves (the same results: tests/integration/test_fast_link.py).
"""
from __future__ import annotations

import ctypes
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from flightlink.native import build as native_build
from flightlink.native.frame_kind import UDP_BUFFER, ReadKind, address, fill_kind, sender, udp_buffers
from flightlink.native.frame_kind import UDP_MAX_DATAGRAMS as MAX_DATAGRAMS
from sitl.mav.link import MAX_DATAGRAMS_PER_POLL

SOURCE = Path(__file__).resolve().parent / "link_reader.c"
SIGNATURES = {"link_read": (ctypes.c_int, (native_build.PTR,) * 3), **UDP_BUFFER}   # link_reader.c's
# the fields link_reader.c reads, in its order (F_TIME_BOOT_MS ...)
FIELDS = ("time_boot_ms", "q", "body_roll_rate", "body_pitch_rate", "body_yaw_rate", "thrust", "type_mask",
          "target_system", "target_component")


class LinkRead(ctypes.Structure):    # link_read.h's LinkRead
    _c_struct_ = ("LinkRead", "sitl/native/link_read.h")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("fd", ctypes.c_int32), ("sysid", ctypes.c_int32), ("max_datagrams", ctypes.c_int32),
                ("take", ctypes.c_int32), ("partner_ip", ctypes.c_uint32), ("partner_port", ctypes.c_int32),
                ("t_now", ctypes.c_double), ("datagrams", ctypes.c_int32), ("taken_datagrams", ctypes.c_int32),
                ("taken_frames", ctypes.c_int32), ("rest_from", ctypes.c_int32), ("rest_skip", ctypes.c_int32),
                ("error", ctypes.c_int32), ("last_ms", ctypes.c_double),
                ("len", ctypes.c_int32 * MAX_DATAGRAMS), ("ip", ctypes.c_uint32 * MAX_DATAGRAMS),
                ("port", ctypes.c_int32 * MAX_DATAGRAMS)]


def setpoint_kind() -> ReadKind:
    kind = ReadKind()
    fill_kind(kind, mavlink.MAVLink_set_attitude_target_message, FIELDS)
    return kind


class LinkReader:
    """The C reader (one per process: link_reader.c reads into one set of buffers)."""

    def __init__(self):
        lib = native_build.load(SOURCE)
        self._read = native_build.bind(lib, "link_read", SIGNATURES)
        self._kind = setpoint_kind()
        self.c = LinkRead()
        self.c.max_datagrams = min(MAX_DATAGRAMS_PER_POLL, MAX_DATAGRAMS)
        self._c_ref, self._kind_ref = (ctypes.c_void_p(ctypes.addressof(x)) for x in (self.c, self._kind))
        self._buffers = udp_buffers(lib, MAX_DATAGRAMS)

    def read(self, endpoint, link) -> list:
        """What arrived on `link` of `endpoint`: the (message, addr) pairs for the handlers, after
        the setpoints C took have had their effects."""
        vehicle = endpoint.vehicle
        c = self.c
        c.fd, c.sysid, c.t_now = link.fileno(), vehicle.sysid, vehicle.t
        tick = vehicle.kernel_fit() if (link.peer_seen and not link.signed and endpoint.deferred is None) else None
        c.take = tick is not None
        if tick is not None:
            c.partner_ip, c.partner_port = address(*link.remote)
        if self._read(self._c_ref, self._kind_ref, tick.fit_ref if tick is not None else None) < 0:
            return []                     # e.g. ICMP port unreachable: UdpLink.poll stops there too
        if c.taken_frames:
            link.heard_partner(c.taken_datagrams, c.taken_frames)
            endpoint.setpoint_read(int(c.last_ms), link)
            vehicle.took_setpoints(c.taken_frames, tick)
        return rest_messages(c, self._buffers, link)


def rest_messages(c: LinkRead, buffers: list, link) -> list:
    """The datagrams of a read that C left for Python (rest_from on, in its library's `buffers`),
    through UdpLink.datagram: their (message, addr) pairs for the handlers, in order."""
    out: list = []
    for i in range(c.rest_from, c.datagrams):
        skip = c.rest_skip if i == c.rest_from else 0
        data = ctypes.string_at(buffers[i] + skip, c.len[i] - skip)
        link.datagram(data, sender(c.ip[i], c.port[i]), out)
    return out


def make_reader() -> LinkReader | None:
    """The C reader, or None where it cannot be built (UdpLink.poll then reads)."""
    try:
        return LinkReader()
    except (native_build.KernelUnavailable, OSError):
        return None


_reader: list = []                  # built on first use: [LinkReader or None]


def read(endpoint, link) -> list:
    """What arrived on the link, as UdpLink.poll gives it (C where it can)."""
    if endpoint.vehicle.engine == "python":      # the reference: nothing compiled
        return link.poll()
    if not _reader:
        _reader.append(make_reader())
    reader = _reader[0]
    return link.poll() if reader is None else reader.read(endpoint, link)
