"""Minimum-jerk transitions (quintic s = 10 tau^3 - 15 tau^4 + 6 tau^5): smooth moves of a point.

Used for waypoint trajectories and for time-varying formation offsets d(t), whose derivatives feed
the law (12), (27). Velocity and acceleration are zero at both ends.
"""
from __future__ import annotations

from dataclasses import dataclass

from fleet.flat import Flat


def profile(tau: float, duration: float):
    """s(tau) and its time derivatives up to the 4th, tau = (t - t0) / duration clipped to [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    t2, t3 = tau * tau, tau * tau * tau
    d = duration
    return (10 * t3 - 15 * t3 * tau + 6 * t3 * t2,
            (30 * t2 - 60 * t3 + 30 * t2 * t2) / d,
            (60 * tau - 180 * t2 + 120 * t3) / d ** 2,
            (60 - 360 * tau + 360 * t2) / d ** 3,
            (-360 + 720 * tau) / d ** 4)


@dataclass(frozen=True)
class MinJerk:
    """From `a` (at t0) to `b` (at t0 + duration), holding each end outside that interval."""

    a: tuple
    b: tuple
    t0: float
    duration: float

    def sample(self, t: float) -> Flat:
        s = profile((t - self.t0) / self.duration, self.duration) if self.duration > 0 else \
            ((1.0 if t >= self.t0 else 0.0), 0.0, 0.0, 0.0, 0.0)
        delta = tuple(bb - aa for aa, bb in zip(self.a, self.b))
        return Flat(tuple(aa + s[0] * dd for aa, dd in zip(self.a, delta)),
                    *(tuple(k * dd for dd in delta) for k in s[1:]))


def min_jerk_duration(distance_m: float, max_speed_m_s: float, min_s: float = 1.0) -> float:
    """A duration whose peak speed (1.875 distance / T) stays below max_speed."""
    return max(min_s, 1.875 * distance_m / max_speed_m_s)
