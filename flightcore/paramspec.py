"""Declared tunables: each one once, with unit, range, default (like PX4's `*_params.yaml`).

A parameter group is a frozen dataclass whose fields are declared with `param(...)`. `load_group`
builds one from a TOML table and rejects, with a one-line `ConfigError` naming the file and key,
unknown keys, wrong types, non-finite numbers and out-of-range values.

    @dataclass(frozen=True)
    class Gains:
        k1: float = param(1.5, "1/s", 0.0, 100.0, "altitude gain k1 (12)", px4="STT_K1")
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any, Iterator, Mapping, TypeVar

from flightcore.errors import ConfigError

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Spec:
    """What a parameter is: unit, inclusive range, default, meaning, and its MAVLink name."""

    name: str
    unit: str
    lo: float
    hi: float
    default: float
    doc: str
    px4: str | None
    kind: type

    @property
    def integer(self) -> bool:
        """An int or bool default declares an integer parameter (PX4's INT32 on MAVLink), a float
        one a real (REAL32): the type is the default's, declared once with the parameter."""
        return self.kind in (int, bool)


def param(default: float | int | bool, unit: str, lo: float, hi: float, doc: str,
          px4: str | None = None) -> Any:
    """Declare a numeric tunable as a dataclass field (the range is inclusive)."""
    if not lo <= default <= hi:
        raise ValueError(f"default {default} outside [{lo}, {hi}] for {doc}")
    if px4 is not None and len(px4) > 16:
        raise ValueError(f"MAVLink parameter name {px4!r} is longer than 16 characters")
    kind = type(default)
    return dataclasses.field(default=default, metadata={
        "spec": dict(unit=unit, lo=lo, hi=hi, default=default, doc=doc, px4=px4, kind=kind)})


def declared_in(group: type, name: str) -> Any:
    """The field `name` of another group, declared there: one tunable that two tables carry
    (unit, range, default and MAVLink name stay in the one declaration)."""
    f = next(f for f in dataclasses.fields(group) if f.name == name)
    return dataclasses.field(default=f.default, metadata=f.metadata)


def specs(group: type | object) -> Iterator[Spec]:
    """The declared parameters of a group (class or instance), in declaration order."""
    for f in dataclasses.fields(group):
        meta = f.metadata.get("spec")
        if meta is not None:
            yield Spec(name=f.name, **meta)


def check_value(spec: Spec, value: Any, where: str) -> float | int | bool:
    """Validate one value against its spec; `where` names file and key for the message."""
    if spec.kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number ({spec.unit}), got {value!r}")
    if spec.kind is int and not float(value).is_integer():
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    if not spec.lo <= value <= spec.hi:
        raise ConfigError(f"{where}: {value!r} is outside [{spec.lo}, {spec.hi}] {spec.unit}")
    return spec.kind(value)


def load_group(cls: type[T], table: Mapping[str, Any] | None, where: str) -> T:
    """Build the frozen group `cls` from a TOML table; absent keys take their defaults."""
    table = {} if table is None else table
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table, got {table!r}")
    known = {s.name: s for s in specs(cls)}
    values = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"{where}.{key}: unknown key (known: {', '.join(sorted(known))})")
        values[key] = check_value(known[key], value, f"{where}.{key}")
    return cls(**values)


def replace_checked(group: T, where: str, **changes: Any) -> T:
    """`dataclasses.replace` with every changed value checked against its spec."""
    known = {s.name: s for s in specs(group)}
    for key, value in changes.items():
        if key not in known:
            raise ConfigError(f"{where}.{key}: unknown key")
        changes[key] = check_value(known[key], value, f"{where}.{key}")
    return dataclasses.replace(group, **changes)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a missing file or a syntax error is a one-line ConfigError."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None

