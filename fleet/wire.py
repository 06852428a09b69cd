"""Every message that crosses Zenoh, defined once: units and frames in the field names, a schema
version, JSON on the wire. Decoding validates everything; a bad payload raises WireError, which
readers count and drop (a process never dies of a bad payload).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

SCHEMA = 1


class WireError(ValueError):
    """A payload that does not match its schema."""


def _vec(d: dict, key: str, n: int = 3) -> tuple:
    v = d.get(key)
    if not isinstance(v, list) or len(v) != n:
        raise WireError(f"{key}: expected {n} numbers")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise WireError(f"{key}: non-finite or non-numeric value")
        out.append(float(x))
    return tuple(out)


def _num(d: dict, key: str, lo: float = -math.inf, hi: float = math.inf, default=None) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise WireError(f"{key}: expected a finite number")
    if not lo <= v <= hi:
        raise WireError(f"{key}: {v} outside [{lo}, {hi}]")
    return float(v)


def _load(payload: bytes) -> dict:
    try:
        d = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as exc:
        raise WireError(f"not JSON: {exc}") from None
    if not isinstance(d, dict):
        raise WireError("not a JSON object")
    if d.get("schema") != SCHEMA:
        raise WireError(f"schema {d.get('schema')!r} is not {SCHEMA}")
    return d


def encode(msg) -> bytes:
    d = {"schema": SCHEMA}
    d.update({k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(msg).items()})
    return json.dumps(d, separators=(",", ":")).encode()


# -- fleet/<vid>/sim/wind : gcs -> sitl --------------------------------------------------------

@dataclass(frozen=True)
class WindCommand:
    """kind: "pulse" (force_n for duration_s), "wind" (velocity_m_s + gusts), or "clear"."""

    kind: str
    force_n: tuple | None = None               # world ENU, N
    duration_s: float | None = None
    velocity_m_s: tuple | None = None          # world ENU, m/s
    gust_amplitude_m_s: float = 0.0
    gust_period_s: float = 1.0
    MAX_FORCE_N: ClassVar[float] = 200.0
    MAX_WIND_M_S: ClassVar[float] = 50.0

    @classmethod
    def decode(cls, payload: bytes) -> "WindCommand":
        d = _load(payload)
        kind = d.get("kind")
        if kind == "pulse":
            f = _vec(d, "force_n")
            if math.sqrt(sum(x * x for x in f)) > cls.MAX_FORCE_N:
                raise WireError(f"force_n: more than {cls.MAX_FORCE_N} N")
            return cls("pulse", force_n=f, duration_s=_num(d, "duration_s", 1e-3, 60.0))
        if kind == "wind":
            w = _vec(d, "velocity_m_s")
            if math.sqrt(sum(x * x for x in w)) > cls.MAX_WIND_M_S:
                raise WireError(f"velocity_m_s: more than {cls.MAX_WIND_M_S} m/s")
            return cls("wind", velocity_m_s=w,
                       gust_amplitude_m_s=_num(d, "gust_amplitude_m_s", 0.0, cls.MAX_WIND_M_S, default=0.0),
                       gust_period_s=_num(d, "gust_period_s", 0.05, 3600.0, default=1.0))
        if kind == "clear":
            return cls("clear")
        raise WireError(f"kind: {kind!r} is not pulse, wind or clear")


# -- fleet/<vid>/sim/status : sitl -> anyone (1 Hz) -----------------------------------------------

@dataclass(frozen=True)
class SimStatus:
    vehicle: str
    sim_time_s: float
    rtf: float                      # simulated seconds per wall second, last ~2 s
    wind_m_s: tuple | None
    pulse_active: bool
    counters: dict

    @classmethod
    def decode(cls, payload: bytes) -> "SimStatus":
        d = _load(payload)
        try:
            wind = None if d.get("wind_m_s") is None else _vec(d, "wind_m_s")
            counters = d.get("counters", {})
            if not isinstance(counters, dict):
                raise WireError("counters: expected an object")
            return cls(str(d["vehicle"]), _num(d, "sim_time_s"), _num(d, "rtf", 0.0), wind,
                       bool(d.get("pulse_active", False)), counters)
        except KeyError as exc:
            raise WireError(f"missing {exc}") from None


def field_names(cls) -> list[str]:
    return [f.name for f in fields(cls)]


def as_dict(msg) -> dict[str, Any]:
    return json.loads(encode(msg))
