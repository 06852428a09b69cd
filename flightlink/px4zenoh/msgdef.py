"""A px4_msgs `.msg` text as a list of fields (ROS 2 .msg syntax: `type name`, `type[N] name`,
constants `type NAME = value`, `#` comments). Only what px4_msgs uses on the interface is accepted:
primitive types, fixed-size arrays of them, and other px4_msgs messages named without a package (ROS 2:
the same package's; PositionSetpointTriplet's PositionSetpoint); a string, a sequence, an array of
messages or another package's type is a MsgDefError naming the file and line."""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from importlib import resources

PACKAGE = "px4_msgs"

# ROS 2 primitive -> (struct code, size in bytes); rosidl's names (float32/float64, bool, byte, char).
PRIMITIVES = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1),
    "int8": ("b", 1), "uint8": ("B", 1), "int16": ("h", 2), "uint16": ("H", 2),
    "int32": ("i", 4), "uint32": ("I", 4), "int64": ("q", 8), "uint64": ("Q", 8),
    "float32": ("f", 4), "float64": ("d", 8),
}

_FIELD = re.compile(r"^([A-Za-z][A-Za-z0-9_/]*)(\[(\d*)\])?\s+([a-z][a-z0-9_]*)\s*(=.*)?$")
_MESSAGE = re.compile(r"^[A-Z][A-Za-z0-9]*$")      # a message of this package, named without it
_CONSTANT = re.compile(r"^([a-z][a-z0-9]*)\s+([A-Z][A-Z0-9_]*)\s*=\s*(\S+)")


class MsgDefError(ValueError):
    """A .msg text this module cannot represent."""


@dataclass(frozen=True)
class Field:
    name: str
    type: str            # a key of PRIMITIVES, or a px4_msgs message's name (nested)
    length: int | None   # N for a fixed array type[N], None for a scalar

    @property
    def nested(self) -> bool:
        return self.type not in PRIMITIVES


@dataclass(frozen=True)
class MsgDef:
    name: str            # e.g. VehicleOdometry
    fields: tuple[Field, ...]
    constants: dict

    @property
    def full_name(self) -> str:        # rosidl's name, as in the type description
        return f"{PACKAGE}/msg/{self.name}"

    @property
    def dds_type(self) -> str:          # the type as rmw_zenoh writes it in keys
        return f"{PACKAGE}::msg::dds_::{self.name}_"

    @property
    def nested(self) -> tuple[str, ...]:
        """Every px4_msgs message this one holds, at any depth, sorted (rosidl's referenced types)."""
        seen: set = set()
        todo = [f.type for f in self.fields if f.nested]
        while todo:
            name = todo.pop()
            if name not in seen:
                seen.add(name)
                todo.extend(f.type for f in load(name).fields if f.nested)
        return tuple(sorted(seen))

    @property
    def version(self) -> int:           # PX4's MESSAGE_VERSION constant (0 when absent)
        return int(self.constants.get("MESSAGE_VERSION", 0))


def parse(name: str, text: str, source: str = "") -> MsgDef:
    fields, constants = [], {}
    where = source or f"{name}.msg"
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        c = _CONSTANT.match(line)
        if c:
            constants[c[2]] = c[3]
            continue
        m = _FIELD.match(line)
        if not m:
            raise MsgDefError(f"{where}:{lineno}: cannot read {line!r}")
        base, is_array, n, fname, default = m[1], m[2], m[3], m[4], m[5]
        if base not in PRIMITIVES and not _MESSAGE.match(base):
            raise MsgDefError(f"{where}:{lineno}: type {base!r} is not a primitive nor a px4_msgs message "
                              "(unsupported)")
        if base not in PRIMITIVES and is_array:
            raise MsgDefError(f"{where}:{lineno}: {fname}: arrays of messages are unsupported")
        if is_array and not n:
            raise MsgDefError(f"{where}:{lineno}: {fname}: sequences are unsupported")
        if default:
            raise MsgDefError(f"{where}:{lineno}: {fname}: default values are unsupported")
        fields.append(Field(fname, base, int(n) if is_array else None))
    if not fields:
        raise MsgDefError(f"{where}: no fields")
    return MsgDef(name, tuple(fields), constants)


def msg_text(name: str) -> str:
    """The shipped .msg text of px4_msgs/msg/<name> (flightlink/px4zenoh/msg/)."""
    try:
        return resources.files(__package__).joinpath("msg", f"{name}.msg").read_text()
    except FileNotFoundError:
        raise MsgDefError(f"px4_msgs/msg/{name}: not shipped (flightlink/px4zenoh/msg/)") from None


@cache
def load(name: str) -> MsgDef:
    return parse(name, msg_text(name), f"flightlink/px4zenoh/msg/{name}.msg")
