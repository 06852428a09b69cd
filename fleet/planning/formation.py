"""Where the vehicles of a live fleet go: slots, spawn points, altitude, separation. Pure.

* Slots: follower i (uav1, uav2, ...) takes the scenario's offset d_i; with more drones than
  offsets the rest fill a square grid of `spacing` around the leader (nearest cells first, at the
  leader's altitude), skipping cells closer than `spacing` to a slot already taken.
* Altitude: the paper's scenarios start at z = 0 with followers below the leader (d_z > 0), so a
  live flight lifts the whole formation until its lowest slot is at `min_altitude_m`.
* Spawn: every vehicle starts on the ground under its slot at the trajectory's start (the leader
  under the start point); when two slots share x, y the later one moves 1 m east until free.
* Frames: slots are in the formation's frame ([formation] frame); presets, separation checks and
  slot assignment work there unchanged (Rz(psi) keeps distances), spawns take them in ENU (enu_offsets).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from flightcore.flat import Flat
from flightcore.frames import heading_offset
from flightcore.paramspec import param
from flightlink.requests import DEFAULT_SPACING_M, PRESETS

MIN_ALTITUDE_M = 2.0
GROUND_MARGIN_M = 0.5      # followers land once the leader is this close to taking one to the ground
GRID_SPACING_M = DEFAULT_SPACING_M


def follower_offsets(offsets, n_followers: int, spacing: float = GRID_SPACING_M) -> list[tuple]:
    out = [tuple(d) for d in offsets[:n_followers]]
    rings = 1
    while len(out) < n_followers:
        cells = sorted(((i * spacing, j * spacing, 0.0) for i in range(-rings, rings + 1)
                        for j in range(-rings, rings + 1) if (i, j) != (0, 0)),
                       key=lambda c: (math.hypot(c[0], c[1]), math.atan2(c[1], c[0])))
        for cell in cells:
            if len(out) >= n_followers:
                break
            if all(math.dist(cell, d) >= spacing - 1e-9 for d in out) and math.hypot(cell[0], cell[1]) >= spacing:
                out.append(cell)
        rings += 1
    return out


def enu_offsets(offsets, frame: str, yaw_rad: float) -> list[tuple]:
    """The slots in ENU with the leader at yaw_rad: in the heading frame Rz(yaw) d_h (flightcore/frames.py
    heading_offset; the formation-frame equation), in the world frame the offsets as they are."""
    if frame == "world":
        return [tuple(d) for d in offsets]
    return [heading_offset(Flat(tuple(d)), (yaw_rad,)).pos for d in offsets]


def lift(start, offsets, min_altitude_m: float = MIN_ALTITUDE_M) -> tuple:
    """(0, 0, dz) to add to the trajectory so every slot p_l - d_i is at least min_altitude_m high."""
    lowest = start[2] - max([0.0] + [d[2] for d in offsets])
    return (0.0, 0.0, max(0.0, min_altitude_m - lowest))


def spawn_points(start, offsets) -> list[tuple]:
    """Ground positions (z = 0): the leader under the start, each follower under its slot."""
    pts = [(start[0], start[1], 0.0)]
    for d in offsets:
        p = [start[0] - d[0], start[1] - d[1], 0.0]
        while any(math.hypot(p[0] - q[0], p[1] - q[1]) < 0.5 for q in pts):
            p[0] += 1.0
        pts.append(tuple(p))
    return pts


def slot_altitudes(start, offsets, lift_vec) -> list[float]:
    z0 = start[2] + lift_vec[2]
    return [z0] + [z0 - d[2] for d in offsets]


# -- changing the formation in flight (gcs offset set / gcs formation preset) ----------------------



@dataclass(frozen=True)
class FormationLimits:
    """What an operator may command ([formation] keys of a scenario)."""

    min_separation_m: float = param(0.5, "m", 0.1, 50.0, "no two slots, nor their straight paths, closer than this")
    max_offset_m: float = param(20.0, "m", 0.5, 1000.0, "largest |d_i| a follower may be given")


def preset_offsets(name: str, n: int, spacing: float) -> list[tuple]:
    """Offsets d_i (leader minus follower) of n followers in a named shape around the leader, at the
    leader's altitude: line (abreast), wedge (a V behind), triangle (filled rows behind), square
    (rings of a square grid), circle (evenly on a circle, chord >= spacing)."""
    s = spacing
    rel = []                      # follower position relative to the leader, p_f - p_l
    if name == "line":
        rel = [(0.0, s * (k // 2 + 1) * (1 if k % 2 == 0 else -1)) for k in range(n)]
    elif name == "wedge":
        rel = [(-s * (k // 2 + 1), s * (k // 2 + 1) * (1 if k % 2 == 0 else -1)) for k in range(n)]
    elif name == "triangle":
        row = 1
        while len(rel) < n:
            for j in range(row + 1):
                rel.append((-s * row, s * (j - row / 2.0)))
            row += 1
    elif name == "square":
        rel = [(c[0], c[1]) for c in follower_offsets([], n, s)]
    elif name == "circle":
        r = s if n < 2 else max(s, s / (2.0 * math.sin(math.pi / n)))
        rel = [(r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n)) for k in range(n)]
    else:
        raise ValueError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    return [(round(-x, 9) + 0.0, round(-y, 9) + 0.0, 0.0) for x, y in rel[:n]]


@functools.cache
def assignment_solver():
    """scipy's linear_sum_assignment, imported once. The import takes 0.3 s with the GIL held and
    maps 41 MB: the manager calls this at start, so its first preset neither stalls the agents
    nor shows up as memory growth; the gcs CLI (which imports this module for PRESETS) never pays."""
    from scipy.optimize import linear_sum_assignment
    return linear_sum_assignment


def assign_slots(current: dict, slots: list) -> dict:
    """Followers to slots with the least total travel (an optimal assignment), which also keeps
    their straight paths from crossing."""
    vids = list(current)
    cost = [[math.dist(current[v], s) for s in slots] for v in vids]
    rows, cols = assignment_solver()(cost)
    return {vids[r]: tuple(slots[c]) for r, c in zip(rows, cols)}


def _segment_distance(p0, p1, q0, q1) -> float:
    """Shortest distance between the segments p0-p1 and q0-q1 (3-D): conservative, whatever the
    two vehicles' timing along them."""
    u = [b - a for a, b in zip(p0, p1)]
    v = [b - a for a, b in zip(q0, q1)]
    w = [a - b for a, b in zip(p0, q0)]
    dot = lambda x, y: x[0] * y[0] + x[1] * y[1] + x[2] * y[2]
    a, b, c, d, e = dot(u, u), dot(u, v), dot(v, v), dot(u, w), dot(v, w)
    den = a * c - b * b
    candidates = []
    if den > 1e-12:                       # interior closest points of the two lines, clamped
        sc = min(max((b * e - c * d) / den, 0.0), 1.0)
        tc = min(max((a * e - b * d) / den, 0.0), 1.0) if c > 1e-12 else 0.0
        candidates.append((sc, tc))
    for t in (0.0, 1.0):                  # ends of one segment against the other
        sc = min(max(-(d - b * t) / a, 0.0), 1.0) if a > 1e-12 else 0.0
        candidates.append((sc, t))
    for sc in (0.0, 1.0):
        tc = min(max((e + b * sc) / c, 0.0), 1.0) if c > 1e-12 else 0.0
        candidates.append((sc, tc))
    return min(math.dist([p + sc * x for p, x in zip(p0, u)], [q + tc * y for q, y in zip(q0, v)])
               for sc, tc in candidates)


def check_moves(moves: dict, others: dict, limits: FormationLimits) -> str | None:
    """None if every move is allowed, else the reason (one line).

    `moves`: vid -> (current d, new d); `others`: vid -> d of the vehicles that stay (the leader is
    d = 0). Slots and their straight paths keep the minimum separation from each other (wherever
    along them, so whatever the timing) and from the slots of the vehicles that stay."""
    sep = limits.min_separation_m
    for vid, (_, new) in moves.items():
        if not all(math.isfinite(v) for v in new):
            return f"{vid}: offset must be finite"
        if math.hypot(*new) > limits.max_offset_m:
            return f"{vid}: offset {math.hypot(*new):.2f} m is beyond the {limits.max_offset_m:g} m maximum"
    items = list(moves.items())
    for vid, (cur, new) in items:
        for other, d in others.items():
            dist = _segment_distance(cur, new, d, d)
            if dist < sep:
                where = "slot" if math.dist(new, d) < sep else "path"
                return f"{vid}: its {where} comes within {dist:.2f} m of {other} (minimum separation {sep:g} m)"
    for i, (a, (ca, na)) in enumerate(items):
        for b, (cb, nb) in items[i + 1:]:
            dist = _segment_distance(ca, na, cb, nb)
            if dist < sep:
                return f"{a} and {b} come within {dist:.2f} m of each other (minimum separation {sep:g} m)"
    return None


def too_low(leader_z: float, offsets) -> bool:
    """The leader so low that a slot below it (p_f = p_l - d, d_z > 0) nears the ground: the
    followers land (`fleet up --leader external`), a `fleet sim --mission` run ends."""
    lowest = max((d[2] for d in offsets), default=0.0)
    return leader_z - lowest < GROUND_MARGIN_M
