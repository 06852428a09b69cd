"""The field checks every request of flightlink/requests.py is built with: each failure a
RequestError whose message names the field."""
from __future__ import annotations

import math
from dataclasses import fields

from flightlink.keys import instance_of
from flightlink.wire import finite_float, finite_vector


class RequestError(ValueError):
    """A request that does not match its definition: the message names the field."""


def number(value, name: str, lo: float, hi: float, lo_open: bool = True) -> float:
    f = finite_float(value)
    if f is None or not (lo < f if lo_open else lo <= f) or not f <= hi:
        raise RequestError(f"{name}: expected a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]")
    return f


def finite(value, name: str, limit: float = math.inf) -> float:
    f = finite_float(value)
    if f is None or abs(f) > limit:
        raise RequestError(f"{name}: expected a finite number" + (f" within +-{limit:g}" if limit < math.inf else ""))
    return f


def vector(value, name: str, limit: float) -> tuple:
    v = finite_vector(list(value) if isinstance(value, tuple) else value, 3, limit)
    if v is None:
        raise RequestError(f"{name}: expected three finite numbers within +-{limit:g}")
    return v


def vehicle(value, name: str) -> str:
    if not isinstance(value, str) or instance_of(value) is None:
        raise RequestError(f"{name}: expected a vehicle id (uav<I>)")
    return value


def request_wire(req) -> dict:
    """A request's wire object: its op and every field, tuples as lists."""
    out = {"op": req.OP}
    out.update({f.name: getattr(req, f.name) for f in fields(req)})
    return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}
