"""The leader's recent samples, and the one a follower flies on at its vehicle's instant.

A follower's law works at its own vehicle's instant (OwnEstimate.stamp_at). Normally that is a
little after the newest leader sample, which is brought forward along its derivatives. After a
freeze of the follower's own vehicle (a starved process, a host stall) the vehicle runs behind
the wall clock while it catches up, and the newest leader sample is from *ahead* of it, by as long
as the freeze. Bringing that sample back along its derivatives was only good for a short way, and
clamping it left the reference that far ahead: after a 300 ms freeze of a follower's sitl alone on
the circle, its error reached 59 mm, and after a longer one in CI 238 mm. The leader's own sample
from that instant is exact, so the recent samples are kept and the newest one at or before the
vehicle's instant is flown, brought forward by less than a telemetry period.

The heading a heading-frame formation turns with is the leader's yaw tracked by a smooth filter
(FormationHeading; flightcore/heading_track.py says why).
"""
from __future__ import annotations

from collections import deque

from flightcore import frames
from flightcore import heading_track as ht

# A newest sample further ahead of our vehicle than this is replaced by the kept one from its
# instant: a telemetry period (100 Hz) of the two vehicles' clocks' disagreement is not a freeze.
AHEAD_FROM_HISTORY_S = 0.01
HISTORY_S = 2.0                  # the samples kept: a follower's freeze this long is flown exactly


class LeaderSamples:
    """The leader's samples of the last HISTORY_S, oldest first (VehicleStates: stamp_unix_s)."""

    def __init__(self):
        self._kept: deque = deque()

    def clear(self) -> None:
        self._kept.clear()

    def add(self, state) -> None:
        kept = self._kept
        if kept and kept[-1].vehicle != state.vehicle:     # another leader: its predecessor's samples go
            kept.clear()
        kept.append(state)
        while state.stamp_unix_s - kept[0].stamp_unix_s > HISTORY_S:
            kept.popleft()

    def at(self, newest, t_vehicle: float, back_s: float, forward_s: float) -> tuple:
        """(sample, lt): the sample to fly at our vehicle's instant t_vehicle and how far to bring it
        (lt = t_vehicle - its stamp, clamped to [-back_s, forward_s]: core.py's limits). The
        newest sample unless it is more than AHEAD_FROM_HISTORY_S ahead of t_vehicle: then the newest
        kept one at or before t_vehicle (the oldest kept, if none is that old)."""
        lt = t_vehicle - newest.stamp_unix_s
        if lt < -AHEAD_FROM_HISTORY_S and self._kept:
            chosen = self._kept[0]
            for s in reversed(self._kept):
                if s.stamp_unix_s <= t_vehicle:
                    chosen = s
                    break
            if chosen.vehicle == newest.vehicle:
                newest, lt = chosen, t_vehicle - chosen.stamp_unix_s
        return newest, min(max(-back_s, lt), forward_s)


def leader_yaw(state, lt: float = 0.0) -> tuple:
    """(psi, psi') of the leader lt seconds past its sample: psi' is the Euler rate of its body rates
    (T of (3), flightcore/frames.py); psi'' is not measured and taken as 0, so psi moves along psi'."""
    phi, theta, psi = state.euler_enu_rad
    psi_rate = frames.euler_rates_from_body_rates(phi, theta, *state.rates_flu_rad_s)[2]
    return (psi + psi_rate * lt, psi_rate)


class FormationHeading:
    """A heading-frame follower's formation heading (psi_f and its first four derivatives), the
    leader's yaw tracked at our vehicle's instants (flightcore/heading_track.py), at the bandwidth
    the formation declares: a new one for each configuration, restarted when our vehicle's clock
    goes back (a restarted vehicle)."""

    def __init__(self, bandwidth_rad_s: float = ht.BANDWIDTH_RAD_S):
        self.w, self.track = bandwidth_rad_s, None

    def at(self, state, lt: float, t_vehicle: float) -> tuple:
        psi, rate = leader_yaw(state, lt)
        track = self.track
        if track is None or t_vehicle < track.t - 1.0:
            track = ht.start(psi, rate, t_vehicle)
        self.track, yaw = ht.follow(track, psi, rate, t_vehicle, self.w)
        return yaw
