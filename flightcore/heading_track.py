"""The heading a heading-frame formation turns with: the leader's measured yaw, tracked by a smooth
filter so the slots' motion is one the followers can fly.

PX4 turns its yaw setpoint at a rate limited to MPC_YAWRAUTO_MAX and steps that rate (a mission's
corner, a DO_REPOSITION's new yaw); its attitude loop then gives the yaw an acceleration of several
hundred deg/s^2. Slots turned by that yaw move a 1.4 m slot with ~10 m/s^2 at the step and its
derivatives are impulses: no follower flies that (a 90-degree turn cost `live-circle`'s followers
0.55 m). The formation's heading psi_f tracks the leader's (psi, psi') instead through the
critically damped fourth-order filter

    psi_f'''' = w^4 (psi - psi_f) + 4 w^3 (psi' - psi_f') - 6 w^2 psi_f'' - 4 w psi_f'''

i.e. psi_f = (4 w^3 s + w^4) / (s + w)^4 psi: type 2, so a steady turn (a constant psi') is
tracked with no lag, and psi_f, psi_f', psi_f'', psi_f''' are continuous, psi_f'''' bounded: the
offsets d = Rz(psi_f) d_h (flightcore/frames.py heading_offset) are smooth up to the snap the law
feeds forward. Pure: state in, state out; integrated by RK4 in sub-steps of at most MAX_STEP_S on
the leader's yaw brought along its rate, so a live agent (samples at the telemetry rate) and `fleet
sim` (every physics step) fly the same heading for the same turn.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from flightcore.backend import wrap_pi
from flightcore.paramspec import param

MAX_STEP_S = 0.002


@dataclass(frozen=True)
class HeadingParams:
    """[formation] keys of a heading-frame formation (fleet/planning/scenario.py)."""

    # w trades the followers' error in a PX4 turn (the slots' acceleration grows with w) against the
    # heading's lag and overshoot there (they shrink as 1/w); docs/reference/fleet-sim.md has both.
    heading_bandwidth_rad_s: float = param(6.0, "rad/s", 1.0, 30.0,
                                           "w of the filter the formation's heading tracks the leader's yaw with")


BANDWIDTH_RAD_S = HeadingParams().heading_bandwidth_rad_s     # the default w


class HeadingTrack(NamedTuple):
    t: float                 # s, the instant the state is at
    psi: tuple               # (psi_f, psi_f', psi_f'', psi_f''') rad, rad/s, rad/s^2, rad/s^3 (ENU)


def start(psi: float, psi_rate: float, t: float) -> HeadingTrack:
    """Tracking from the leader's (psi, psi') at t, at rest in acceleration."""
    return HeadingTrack(t, (psi, psi_rate, 0.0, 0.0))


def _deriv(x, psi: float, rate: float, w: float) -> tuple:
    e = wrap_pi(psi - x[0])                     # the short way round: psi is wrapped, psi_f is not
    w2 = w * w
    snap = w2 * w2 * e + 4.0 * w2 * w * (rate - x[1]) - 6.0 * w2 * x[2] - 4.0 * w * x[3]
    return (x[1], x[2], x[3], snap)


def advance(track: HeadingTrack, psi: float, psi_rate: float, t: float, w: float) -> HeadingTrack:
    """The state at t >= track.t, the leader's yaw at t being psi (wrapped) turning at psi_rate: over
    the interval the input is that line, psi + psi_rate (tau - t), so a steady turn is tracked with
    no lag however far apart the samples are (a t before track.t changes nothing: the samples'
    instants only move forward)."""
    span = t - track.t
    if span <= 0.0:
        return track
    n = max(1, math.ceil(span / MAX_STEP_S - 1e-9))
    h, x = span / n, track.psi
    for i in range(n):
        back = span - i * h                       # t - tau at this sub-step's start
        p0, p1, p2 = psi - psi_rate * back, psi - psi_rate * (back - 0.5 * h), psi - psi_rate * (back - h)
        k1 = _deriv(x, p0, psi_rate, w)
        k2 = _deriv(tuple(a + 0.5 * h * b for a, b in zip(x, k1)), p1, psi_rate, w)
        k3 = _deriv(tuple(a + 0.5 * h * b for a, b in zip(x, k2)), p1, psi_rate, w)
        k4 = _deriv(tuple(a + h * b for a, b in zip(x, k3)), p2, psi_rate, w)
        x = tuple(a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4))
    return HeadingTrack(t, x)


def follow(track: HeadingTrack, psi: float, psi_rate: float, t: float, w: float) -> tuple[HeadingTrack, tuple]:
    """(state, heading) at t: `advance` to t, then `heading` there, the leader's yaw at t being psi."""
    track = advance(track, psi, psi_rate, t, w)
    return track, heading(track, psi, psi_rate, w)


def heading(track: HeadingTrack, psi: float, psi_rate: float, w: float) -> tuple:
    """(psi_f, psi_f', psi_f'', psi_f''', psi_f'''') at track.t, with the leader's (psi, psi') as
    its input there: what heading_offset turns the slots by."""
    x = track.psi
    return (*x, _deriv(x, psi, psi_rate, w)[3])
