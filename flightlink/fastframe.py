"""Unpacking the few MAVLink 2 messages a link receives at 100 Hz per vehicle without pymavlink's
byte-at-a-time parser, which costs 8-12 us a frame in Python: the agents of a 30-vehicle fleet
read 6,000 frames a second.

`FastFrames(classes).decode(datagram)` takes a datagram of unsigned MAVLink 2 frames of those
messages (a vehicle sends a tick's telemetry in one), checks each frame's length and CRC (with
the message's CRC_EXTRA, with pymavlink's CRC function) and unpacks its payload, zero-extended as
MAVLink 2 truncates trailing zeros, with the message's own struct format from pymavlink. If any
frame is anything else (signed, another message, a bad CRC or length, trailing bytes) it returns
None and the caller parses the whole datagram with pymavlink, which drops and counts what is bad,
as before.

The result has the fields of the pymavlink message (arrays as tuples) and its get_type(),
get_srcSystem(), get_srcComponent() and get_msgbuf().
"""
from __future__ import annotations

from collections import namedtuple

from flightlink import signing
from flightlink.fastpack import crc16

STX_V2 = 0xFD
HEADER_LEN = 10        # STX, len, incompat, compat, seq, sysid, compid, msgid (3)
CRC_LEN = 2


def _message_type(cls):
    """A namedtuple of the message's fields (declaration order) plus where the frame came from."""
    base = namedtuple(f"Fast{cls.msgname.title().replace('_', '')}",
                      list(cls.fieldnames) + ["src_system", "src_component", "msgbuf"])
    name = cls.msgname

    def get_type(self):
        return name

    def get_srcSystem(self):          # noqa: N802 (pymavlink's names)
        return self.src_system

    def get_srcComponent(self):       # noqa: N802
        return self.src_component

    def get_msgbuf(self):
        return self.msgbuf

    return type(base.__name__, (base,), {"__slots__": (), "get_type": get_type, "get_srcSystem": get_srcSystem,
                                          "get_srcComponent": get_srcComponent, "get_msgbuf": get_msgbuf})


def _builder(cls):
    """build(values, sysid, compid, msgbuf) -> the message, from the unpacked wire-ordered values:
    generated from the class's field lists (as fastpack.py generates its packers), so a frame costs
    one call, not a loop over its fields (ODOMETRY has 21-float arrays)."""
    where, pos = {}, 0
    for name, n in zip(cls.ordered_fieldnames, cls.array_lengths):
        where[name] = f"v[{pos}:{pos + n}]" if n else f"v[{pos}]"     # a tuple's slice is a tuple
        pos += n or 1
    src = f"def build(v, sysid, compid, buf):\n    return make({', '.join(where[f] for f in cls.fieldnames)}, " \
          f"sysid, compid, buf)\n"
    scope = {"make": _message_type(cls)}
    exec(compile(src, f"<fastframe {cls.msgname}>", "exec"), scope)      # noqa: S102 (from pymavlink's tables)
    return scope["build"]


class FastFrames:
    def __init__(self, classes):
        self.types = {cls.id: (bytes((cls.crc_extra,)), cls.unpacker, _builder(cls)) for cls in classes}

    def parse(self, mav, data: bytes, signed: bool) -> list:
        """A datagram as signing.parse gives it, [(message, verdict)]: through decode when the link
        is unsigned and every frame is a fast one, else through pymavlink (whose exceptions pass)."""
        fast = None if signed else self.decode(data)
        return [(m, None) for m in fast] if fast is not None else signing.parse(mav, data)

    def decode(self, data: bytes):
        """The messages of `data` (a tuple), or None unless it is wholly good fast frames."""
        out, at, n = [], 0, len(data)
        while at < n:
            m = self._frame(data, at)
            if m is None:
                return None
            out.append(m)
            at += HEADER_LEN + data[at + 1] + CRC_LEN
        return tuple(out) if out else None

    def _frame(self, data: bytes, at: int):
        if len(data) - at < HEADER_LEN + CRC_LEN or data[at] != STX_V2 or data[at + 2] != 0:  # incompat 0: unsigned
            return None
        plen = data[at + 1]
        end = at + HEADER_LEN + plen
        if end + CRC_LEN > len(data):
            return None
        kind = self.types.get(data[at + 7] | data[at + 8] << 8 | data[at + 9] << 16)
        if kind is None:
            return None
        crc_extra, unpacker, build = kind
        if plen > unpacker.size or crc16(data[at + 1:end] + crc_extra) != data[end] | data[end + 1] << 8:
            return None
        if plen < unpacker.size:
            values = unpacker.unpack(data[at + HEADER_LEN:end] + bytes(unpacker.size - plen))
        else:
            values = unpacker.unpack_from(data, at + HEADER_LEN)
        return build(values, data[at + 5], data[at + 6], data[at:end + CRC_LEN])
