"""The message description flightlink/native/frame_reader.h reads frames by (its Kind), filled from
pymavlink's own tables, and the sender of a datagram udp_batch.h received; shared by the vehicle's
link reader (sitl/native/link_reader.py) and the agents' (fleet/live/agent/native/telemetry.py)."""
from __future__ import annotations

import ctypes
import functools
import socket
import struct

from flightlink.fastpack import wire_layout
from flightlink.native.build import bind

MAX_FIELDS = 16                      # frame_reader.h's
UDP_MAX_DATAGRAMS = 64               # udp_batch.h's: the datagrams one recvmmsg reads
UDP_BUFFER = {"udp_buffer": (ctypes.c_void_p, (ctypes.c_int,))}   # udp_batch.h's, in each kernel including it
TYPES = {"f": 0, "Q": 1, "B": 2, "I": 3}     # float32, uint64, uint8, uint32


class ReadKind(ctypes.Structure):   # frame_reader.h's ReadKind
    _c_struct_ = ("ReadKind", "flightlink/native/frame_reader.h")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("msgid", ctypes.c_int32), ("crc_extra", ctypes.c_int32), ("size", ctypes.c_int32),
                ("n_fields", ctypes.c_int32), ("offset", ctypes.c_int32 * MAX_FIELDS),
                ("type", ctypes.c_int32 * MAX_FIELDS)]


def fill_kind(kind: ReadKind, cls, fields) -> int:
    """kind for pymavlink message class cls, reading `fields` in that order (an array field gives
    all its elements); the number of values a frame gives."""
    layout, n = wire_layout(cls), 0
    kind.msgid, kind.crc_extra, kind.size = cls.id, cls.crc_extra, cls.unpacker.size
    for name in fields:
        at, code, count = layout[name]
        size = struct.calcsize(f"<{code}")
        for i in range(count or 1):
            kind.offset[n], kind.type[n] = at + i * size, TYPES[code]
            n += 1
    kind.n_fields = n
    return n


@functools.lru_cache(maxsize=4096)      # a few peers, each of them 100 times a second
def sender(ip: int, port: int) -> tuple[str, int]:
    """A datagram's sender as recvfrom gives it, from udp_batch.h's host-order address."""
    return socket.inet_ntoa(ip.to_bytes(4, "big")), port


@functools.lru_cache(maxsize=4096)      # a link's partner, asked at every hand-over and read
def address(host: str, port: int) -> tuple[int, int]:
    """sender's inverse: (host, port) as udp_batch.h's host-order address, or (0, -1), which no
    datagram comes from, for a host that is not a dotted IPv4 address."""
    try:
        return int.from_bytes(socket.inet_aton(host), "big"), int(port)
    except OSError:
        return 0, -1


def udp_buffers(lib, n: int = UDP_MAX_DATAGRAMS) -> list[int]:
    """The addresses of the first n datagram buffers udp_batch.h's recvmmsg fills in kernel lib."""
    buffer = bind(lib, "udp_buffer", UDP_BUFFER, checked=True)
    return [buffer(k) for k in range(n)]
