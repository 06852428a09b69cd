"""Where the vehicles of a live fleet go: slots, spawn points, altitude, separation. Pure.

* Slots: follower i (uav1, uav2, ...) takes the scenario's offset d_i; with more drones than
  offsets the rest fill a square grid of `spacing` around the leader (nearest cells first, at the
  leader's altitude), skipping cells closer than `spacing` to a slot already taken.
* Altitude: the paper's scenarios start at z = 0 with followers below the leader (d_z > 0), so a
  live flight lifts the whole formation until its lowest slot is at `min_altitude_m`.
* Spawn: every vehicle starts on the ground under its slot at the trajectory's start (the leader
  under the start point); when two slots share x, y the later one moves 1 m east until free.
"""
from __future__ import annotations

import math

MIN_ALTITUDE_M = 2.0
GRID_SPACING_M = 1.5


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
