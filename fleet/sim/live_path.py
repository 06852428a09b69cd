"""`fleet sim --mission`'s followers fly as `fleet up --leader external`'s agents fly them.

A live follower does not see its leader every physics step, nor fly its law there: it reads the
leader's telemetry at the agents' rate (AGENT_RATE_HZ), the leader's agent deriving jerk and snap
from those samples (flightcore/estimation/leader_derivatives.py, differenced over the telemetry
period); it flies its law for the instant one link delay after each sample (lockstep's
DEFAULT_LINK_DELAY_MS), on that sample brought forward along its derivatives (flat_now); the
heading a heading-frame formation turns with is tracked at those instants, on the leader's sampled
yaw brought along its rate (fleet/live/agent/leader_samples.py FormationHeading); and the vehicle
flies the setpoint stream through its reference fit, the law's angle rates given
(flightcore/control/refderiv.py). And the operator starts the mission from a hover the fleet has
held a while (HOLD_S), so the leader's derivative estimate, each follower's fit and the heading
filter are in their steady state when it starts; a mission started at t = 0 from fresh states
cost the first turn 3-6 mm the live flight does not have.

Measured on the four-corner heading `.plan` (examples/mission_feedforward.py): this path reads the
live lockstep flight's error to a few per cent in both frames; the physics-rate analytic path
(`simulate` without it) reads 2-4x live's in the heading frame (docs/tutorials/fly-the-leader.md).
"""
from __future__ import annotations

from typing import NamedTuple

from fleet.planning.scenario import AGENT_RATE_HZ
from flightcore import heading_track as ht
from flightcore.flat import Flat, flat_now
from flightlink.lockstep import DEFAULT_LINK_DELAY_MS

HOLD_S = 1.0          # the hover before the mission starts (the live fleet forms up and hovers first)


class LivePath(NamedTuple):
    telemetry_steps: int      # physics steps per telemetry sample (and per setpoint)
    delay_steps: int          # a setpoint is for this many steps after its sample (the link delay)
    hold_s: float             # the leader hovers this long before the mission starts


def live_path(dt_s: float, rate_hz: float = AGENT_RATE_HZ, delay_ms: float = DEFAULT_LINK_DELAY_MS,
              hold_s: float = HOLD_S) -> LivePath:
    """The live path of a scenario with physics step dt_s: fleet up's rate and link delay."""
    steps = max(1, round(1.0 / (rate_hz * dt_s)))
    return LivePath(steps, min(steps - 1, max(0, round(delay_ms * 1e-3 / dt_s))), hold_s)


class LeaderView:
    """The leader as the followers' agents see it: its last telemetry sample (a Flat with the jerk
    and snap derived at the samples) and when it was taken."""

    def __init__(self):
        self.t_s: float | None = None
        self.flat: Flat | None = None

    def take(self, t_s: float, flat: Flat) -> None:
        self.t_s, self.flat = t_s, flat

    def at(self, t_s: float) -> Flat:
        """The sample brought forward to t_s."""
        return flat_now(self.flat, t_s - self.t_s)


class SampledHeading:
    """The formation heading of a live heading-frame follower: the leader's yaw sample (psi, psi'),
    brought along its rate, tracked from the state of the last law instant (`commit`)."""

    def __init__(self, w: float):
        self.w = w
        self.sample: tuple | None = None      # (t, psi, psi') of the newest leader sample
        self.track: ht.HeadingTrack | None = None

    def take(self, t_s: float, psi: float, rate: float) -> None:
        self.sample = (t_s, psi, rate)
        if self.track is None:
            self.track = ht.start(psi, rate, t_s)

    def at(self, t_s: float) -> tuple[ht.HeadingTrack, tuple]:
        """(track, heading) at t_s: what a follower computing at t_s would fly with."""
        ts, psi, rate = self.sample
        return ht.follow(self.track, psi + rate * (t_s - ts), rate, t_s, self.w)

    def commit(self, track: ht.HeadingTrack) -> None:
        """A follower flew its law with `track`: the filter goes on from there."""
        self.track = track
