"""A point moving in 3-D with its derivatives up to the fourth (snap): what laws and trajectories share.

The STT law needs the leader's (or reference's) position, velocity and acceleration (29); its
attitude feed-forward also needs jerk and snap. Offsets d(t) carry the same five vectors (12), (27).
"""
from __future__ import annotations

from typing import NamedTuple

ZERO = (0.0, 0.0, 0.0)


class Flat(NamedTuple):
    pos: tuple = ZERO     # m, ENU
    vel: tuple = ZERO     # m/s
    acc: tuple = ZERO     # m/s^2
    jerk: tuple = ZERO    # m/s^3
    snap: tuple = ZERO    # m/s^4


REST = Flat()


def at_rest(pos) -> Flat:
    """A point held still at `pos`."""
    return Flat(tuple(float(v) for v in pos))


def shifted(flat: Flat, offset) -> Flat:
    """The same motion displaced by a constant vector."""
    return flat._replace(pos=tuple(p + o for p, o in zip(flat.pos, offset)))


def flat_now(flat: Flat, tau: float) -> Flat:
    """A Flat advanced tau seconds along its own Taylor series (snap held): a sample brought to an
    instant after it (a follower's, from the leader's telemetry)."""
    t2, t3, t4 = tau * tau / 2.0, tau ** 3 / 6.0, tau ** 4 / 24.0
    p, v, a, j, s = flat
    return Flat(tuple(p[i] + v[i] * tau + a[i] * t2 + j[i] * t3 + s[i] * t4 for i in range(3)),
                tuple(v[i] + a[i] * tau + j[i] * t2 + s[i] * t3 for i in range(3)),
                tuple(a[i] + j[i] * tau + s[i] * t2 for i in range(3)),
                tuple(j[i] + s[i] * tau for i in range(3)), s)
