"""CDR (XCDR1, little-endian) for the px4_msgs types of msgdef.py, generated from their .msg texts
(msgdef.py): the 4-byte encapsulation header 00 01 00 00 (CDR_LE, options 0), then the fields in
declaration order, each primitive aligned to its own size counted from the end of the header, as
Fast-CDR (rmw_zenoh_cpp's serializer) writes them; fixed arrays are their elements back to back, no
length. No trailing padding is written (Fast-CDR's serialized size); up to 3 bytes of it are
accepted on reading, as CycloneDDS (PX4's zenoh module: dds_cdrstream) pads a sample to 4 bytes.

A message is a dict of field name -> value (a tuple for an array, a dict for a nested message).
`decode` never trusts the bytes: a wrong header, a wrong size or a bool that is not 0/1 is a
CdrError (readers count and drop it). NaN is a value, not an error: PX4 setpoints use it for
"not controlled"."""
from __future__ import annotations

import struct
from functools import cache

from flightlink.px4zenoh import msgdef

CDR_LE = b"\x00\x01\x00\x00"      # encapsulation kind CDR_LE (0x0001), options 0
HEADER = len(CDR_LE)


class CdrError(ValueError):
    """A payload (or a message to encode) that does not fit its type."""


def _code(type_name: str) -> str:
    return "B" if type_name == "bool" else msgdef.PRIMITIVES[type_name][0]   # bools checked by hand


def _layout(d: msgdef.MsgDef, offset: int) -> tuple[str, int, tuple]:
    """The struct format of `d`'s fields from byte `offset` (past the header), the offset after them,
    and their slots (name, length, type, the nested message's slots or None). A nested message is
    its fields in place: XCDR1 aligns each primitive, a struct adds nothing of its own."""
    fmt, slots = "", []
    for f in d.fields:
        if f.nested:
            sub_fmt, offset, sub = _layout(msgdef.load(f.type), offset)
            fmt += sub_fmt
            slots.append((f.name, None, f.type, sub))
            continue
        size = msgdef.PRIMITIVES[f.type][1]
        pad = -offset % size                # Fast-CDR: align to the primitive's size
        fmt += "x" * pad
        offset += pad
        n = f.length or 1
        fmt += f"{n}{_code(f.type)}"
        offset += n * size
        slots.append((f.name, f.length, f.type, None))
    return fmt, offset, tuple(slots)


def _zero(slots) -> dict:
    out = {}
    for name, length, type_name, sub in slots:
        if sub is not None:
            out[name] = _zero(sub)
            continue
        z = False if type_name == "bool" else (0.0 if type_name.startswith("float") else 0)
        out[name] = z if length is None else (z,) * length
    return out


class Codec:
    """encode/decode for one px4_msgs type; built once per type (codec(name))."""

    def __init__(self, d: msgdef.MsgDef):
        self.msgdef = d
        fmt, _, self._slots = _layout(d, 0)
        self._struct = struct.Struct("<" + fmt)
        self.size = HEADER + self._struct.size  # every message of these types has this size

    def zero(self) -> dict:
        """The message a ROS 2 default constructor makes: zeros, False (nested: a dict of its own)."""
        return _zero(self._slots)

    def encode(self, msg: dict) -> bytes:
        """`msg` (and a nested message's dict) may omit fields (they are zero); an unknown field or a
        bad value is a CdrError."""
        flat: list = []
        self._flatten(msg, self._slots, self.msgdef.name, flat)
        try:
            return CDR_LE + self._struct.pack(*flat)
        except struct.error as exc:
            raise CdrError(f"{self.msgdef.name}: {exc}") from None

    def _flatten(self, msg: dict, slots, where: str, flat: list) -> None:
        if not isinstance(msg, dict):
            raise CdrError(f"{where}: expected a message (dict), got {type(msg).__name__}")
        unknown = set(msg) - {s[0] for s in slots}
        if unknown:
            raise CdrError(f"{where}: unknown field(s) {sorted(unknown)}")
        zero = None
        for name, length, _type, sub in slots:
            if name in msg:
                v = msg[name]
            else:
                zero = zero or _zero(slots)
                v = zero[name]
            if sub is not None:
                self._flatten(v, sub, f"{where}.{name}", flat)
            elif length is None:
                flat.append(v)
            else:
                v = tuple(v)
                if len(v) != length:
                    raise CdrError(f"{where}.{name}: expected {length} values, got {len(v)}")
                flat.extend(v)

    def decode(self, payload: bytes) -> dict:
        n = len(payload)
        if not self.size <= n <= self.size + 3:
            raise CdrError(f"{self.msgdef.name}: {n} bytes, expected {self.size}")
        if payload[:2] != CDR_LE[:2]:
            raise CdrError(f"{self.msgdef.name}: encapsulation {payload[:2].hex()} is not CDR_LE (0001)")
        values = self._struct.unpack_from(payload, HEADER)
        out, _ = self._unflatten(values, 0, self._slots, self.msgdef.name)
        return out

    def _unflatten(self, values: tuple, i: int, slots, where: str) -> tuple[dict, int]:
        out = {}
        for name, length, type_name, sub in slots:
            if sub is not None:
                out[name], i = self._unflatten(values, i, sub, f"{where}.{name}")
                continue
            k = length or 1
            chunk = values[i:i + k]
            i += k
            if type_name == "bool":
                if any(b > 1 for b in chunk):
                    raise CdrError(f"{where}.{name}: bool byte not 0/1")
                chunk = tuple(b == 1 for b in chunk)
            out[name] = chunk[0] if length is None else chunk
        return out, i


@cache
def codec(name: str) -> Codec:
    return Codec(msgdef.load(name))
