"""The jerk and snap an external leader's agent derives from its telemetry
(flightcore/estimation/leader_derivatives.py), against hand-worked cases and the derivatives of a
rigid body's acceleration a = R f_B - g e3 along a smooth attitude and thrust history."""
import math

import numpy as np
import pytest

from flightcore import frames
from flightcore.estimation import leader_derivatives as ld

G = 9.81


def test_a_level_vehicle_rolling_at_p_has_jerk_minus_p_f_along_y():
    """GIVEN a level vehicle, thrust f (specific force f e3), rolling at p rad/s (FLU)
    WHEN its first sample is taken
    THEN jerk = R (w x f e3) = (0, -p f, 0): the thrust vector turns towards -y."""
    f, p = 12.0, 0.5
    _, jerk, _ = ld.step(None, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, f - G), (p, 0.0, 0.0), G)
    assert jerk == pytest.approx((0.0, -p * f, 0.0), abs=1e-12)


def test_yawing_in_hover_has_no_jerk_and_a_thrust_ramp_is_vertical_jerk():
    """GIVEN a hovering vehicle yawing at 1 rad/s, then its thrust ramping at 2 m/s^3
    THEN yawing turns no thrust (jerk 0) and the ramp is jerk (0, 0, 2) once two samples are in."""
    _, jerk, snap = ld.step(None, 0.0, (0.0, 0.0, 0.3), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), G)
    assert jerk == pytest.approx((0.0, 0.0, 0.0), abs=1e-12) and snap == pytest.approx((0, 0, 0), abs=1e-12)
    s, _, _ = ld.step(None, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), G)
    _, jerk, _ = ld.step(s, 0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 0.02), (0.0, 0.0, 0.0), G)
    assert jerk == pytest.approx((0.0, 0.0, 2.0), abs=1e-9)


def _history(t):
    """A smooth attitude and thrust: Euler angles, their rates, specific force along body z."""
    ang = (0.3 * math.sin(t), 0.2 * math.sin(1.3 * t), 0.5 * t)
    rates = (0.3 * math.cos(t), 0.26 * math.cos(1.3 * t), 0.5)
    f = G + math.sin(2.0 * t)
    r = np.array(frames.rotation_matrix(*ang))
    acc = r @ np.array([0.0, 0.0, f]) - np.array([0.0, 0.0, G])
    return ang, frames.body_rates_from_euler_rates(ang[0], ang[1], *rates), acc


def test_jerk_and_snap_follow_the_derivatives_of_the_measured_acceleration():
    """GIVEN telemetry at 100 Hz of a body whose attitude and thrust change smoothly
    WHEN every sample is stepped through
    THEN the jerk matches the acceleration's derivative to the differencing's half-sample lag of
    f_B' alone (<= 2 % of |jerk|), and the low-passed snap its second derivative within the
    filter's lag (SNAP_TAU_S + a sample, on a 2 rad/s history: <= 15 % of its peak)."""
    dt, state, h = 0.01, None, 1e-4
    errs_j, errs_s, peak_j, peak_s = [], [], 0.0, 0.0
    for k in range(400):
        t = k * dt
        ang, w, acc = _history(t)
        state, jerk, snap = ld.step(state, t, ang, tuple(acc), w, G)
        if k < 20:
            continue
        a_m, a_p = _history(t - h)[2], _history(t + h)[2]
        true_j = (a_p - a_m) / (2 * h)
        true_s = (a_p - 2 * acc + a_m) / (h * h)
        errs_j.append(np.linalg.norm(np.array(jerk) - true_j))
        errs_s.append(np.linalg.norm(np.array(snap) - true_s))
        peak_j, peak_s = max(peak_j, np.linalg.norm(true_j)), max(peak_s, np.linalg.norm(true_s))
    assert max(errs_j) <= 0.02 * peak_j
    assert max(errs_s) <= 0.15 * peak_s


def test_a_gap_in_telemetry_is_not_differenced_across():
    """GIVEN two samples 0.5 s apart with different thrust
    THEN no difference is taken across the gap: the jerk is the rotation term alone (zero here)."""
    s, _, _ = ld.step(None, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), G)
    _, jerk, snap = ld.step(s, 0.5, (0.0, 0.0, 0.0), (0.0, 0.0, 3.0), (0.0, 0.0, 0.0), G)
    assert jerk == pytest.approx((0.0, 0.0, 0.0), abs=1e-12) and snap == pytest.approx((0, 0, 0), abs=1e-12)


def test_the_first_difference_of_a_thrust_ramp_is_no_snap_spike():
    """GIVEN a thrust ramp of 2 m/s^3 from the first sample on
    THEN the snap stays ~0 (the first f_B' is not differenced against the start's zero)."""
    s = None
    for k in range(5):
        s, _, snap = ld.step(s, 0.01 * k, (0.0, 0.0, 0.0), (0.0, 0.0, 0.02 * k), (0.0, 0.0, 0.0), G)
        assert snap == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)


def test_from_a_noisy_accelerometer_only_the_rotation_terms_are_kept():
    """GIVEN the smooth history with px4-sih-like accelerometer noise (1.4 m/s^2 a sample)
    WHEN stepped with differenced=False
    THEN jerk = R (w x f_B) exactly (no differenced term), and its error against the true jerk stays
    within the dropped f_B' term plus the noise times |w| (a few m/s^3), where differencing the
    same samples is off by more than 100 m/s^3."""
    rng = np.random.default_rng(1)
    dt, quiet, noisy_state, worst_kept, worst_differenced = 0.01, None, None, 0.0, 0.0
    for k in range(300):
        t = k * dt
        ang, w, acc = _history(t)
        noisy = tuple(acc + rng.normal(0.0, 1.4, 3))
        noisy_state, jerk, _ = ld.step(noisy_state, t, ang, noisy, w, G, differenced=False)
        quiet, jerk_d, _ = ld.step(quiet, t, ang, noisy, w, G)
        if k < 20:
            continue
        r = np.array(frames.rotation_matrix(*ang))
        f_b = r.T @ (np.array(noisy) + np.array([0.0, 0.0, G]))
        assert np.allclose(jerk, r @ np.cross(w, f_b), atol=1e-9)
        true_j = (_history(t + 1e-4)[2] - _history(t - 1e-4)[2]) / 2e-4
        worst_kept = max(worst_kept, float(np.linalg.norm(np.array(jerk) - true_j)))
        worst_differenced = max(worst_differenced, float(np.linalg.norm(np.array(jerk_d) - true_j)))
    assert worst_kept < 5.0 and worst_differenced > 100.0, (worst_kept, worst_differenced)
