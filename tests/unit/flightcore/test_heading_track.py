"""The formation's heading (flightcore/heading_track.py): the leader's yaw tracked by a critically
damped fourth-order filter, against hand-worked cases."""
import math

import numpy as np
import pytest

from flightcore import heading_track as ht

W = ht.BANDWIDTH_RAD_S


def _fly(yaw_rate, t_end: float, dt: float = 0.01, psi0: float = 0.3):
    """Track a leader whose yaw rate is yaw_rate(t) (its yaw integrated exactly per step): rows of
    (t, psi_leader, heading(...))."""
    psi, track, rows = psi0, ht.start(psi0, yaw_rate(0.0), 0.0), []
    for k in range(1, int(round(t_end / dt)) + 1):
        t0, t = (k - 1) * dt, k * dt
        psi += 0.5 * (yaw_rate(t0) + yaw_rate(t)) * dt
        wrapped = math.remainder(psi, 2 * math.pi)
        track = ht.advance(track, wrapped, yaw_rate(t), t, W)
        rows.append((t, psi, ht.heading(track, wrapped, yaw_rate(t), W)))
    return rows


def test_a_steady_turn_is_tracked_with_no_lag():
    """GIVEN a leader turning at a constant 36 deg/s, tracked from its yaw and rate WHEN 5 s pass
    THEN psi_f = psi and psi_f' = psi' (the filter is type 2), psi_f'' .. psi_f'''' stay 0."""
    w = math.radians(36.0)
    t, psi, h = _fly(lambda t: w, 5.0)[-1]
    assert math.remainder(h[0] - psi, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert h[1] == pytest.approx(w, abs=1e-9)
    assert max(abs(x) for x in h[2:]) < 1e-7


def test_a_stepped_turn_rate_gives_a_smooth_heading_that_meets_the_leaders():
    """GIVEN PX4's 90-degree turn: the yaw rate stepped to 45 deg/s for 2 s, then stepped to 0
    WHEN tracked
    THEN psi_f' has no step (its change per 10 ms step stays below 0.1 rad/s where psi' jumps
    0.785 rad/s), psi_f'' is bounded by w psi'max (4.7 rad/s^2 here), it lags the leader's yaw by
    less than 20 deg in the turn and overshoots its end by as much (no lag in a steady turn and a
    bounded acceleration: it cannot stop before the leader has), and meets the leader's yaw within
    1e-4 rad 5 s after the turn."""
    rate = math.radians(45.0)
    rows = _fly(lambda t: rate if 0.5 <= t < 2.5 else 0.0, 7.5)
    h = np.array([r[2] for r in rows])
    lead = np.array([r[1] for r in rows])
    assert np.abs(np.diff(h[:, 1])).max() < 0.1
    assert np.abs(h[:, 2]).max() <= W * rate
    lag = np.abs(h[:, 0] - lead)
    assert lag.max() < math.radians(20.0)
    assert math.radians(5.0) < h[:, 0].max() - lead[-1] < math.radians(20.0)
    assert lag[-1] < 1e-4 and abs(h[-1, 1]) < 1e-3


def test_each_derivative_is_the_rate_of_the_one_below():
    """GIVEN a turn tracked in 1 ms steps WHEN psi_f .. psi_f''' are differenced (central, 1 ms)
    THEN each matches the next one within 1e-4 of its largest: the offsets' d', d'', d''' (built from them
    by heading_offset) are the rates of d, d', d''."""
    rows = _fly(lambda t: math.radians(45.0) * min(1.0, t), 2.0, dt=0.001)
    h = np.array([r[2] for r in rows])
    for n in range(3):
        fd = (h[2:, n] - h[:-2, n]) / 0.002
        assert fd == pytest.approx(h[1:-1, n + 1], abs=1e-4 * max(1.0, np.abs(fd).max())), n


def test_the_heading_goes_the_short_way_across_pi():
    """GIVEN a leader at 179 deg turning to -179 deg (2 deg the short way, across the wrap)
    WHEN tracked THEN psi_f moves 2 deg anticlockwise, never the 358 deg round."""
    track = ht.start(math.radians(179.0), 0.0, 0.0)
    for k in range(1, 501):
        track = ht.advance(track, math.radians(-179.0), 0.0, k * 0.01, W)
    assert track.psi[0] == pytest.approx(math.radians(181.0), abs=1e-6)


def test_time_going_back_changes_nothing():
    """GIVEN a track at t = 1 s WHEN advanced to 0.5 s THEN it is returned as it was."""
    track = ht.advance(ht.start(0.0, 0.0, 0.0), 1.0, 0.0, 1.0, W)
    assert ht.advance(track, 2.0, 0.0, 0.5, W) is track
