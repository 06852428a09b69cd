"""Attitude control (36)-(44) and the reference-derivative estimator."""
import math

import numpy as np
import pytest

from flightcore.control.attitude import AttitudeReference, attitude_control, attitude_lyapunov
from flightcore.control.refderiv import EstimatorState, add_sample, estimate
from flightcore.dynamics.model import Coefficients, hover_thrust
from flightcore.dynamics.rk4 import rk4_step
from flightcore.vehicle_params import AttitudeGains, ModelParams

C = Coefficients.from_params(ModelParams())
GAINS = AttitudeGains()
ZERO = (0.0, 0.0, 0.0)


def fly_attitude(chi, ref_of_t, seconds, omega_r=0.0, gains=GAINS, dt=1e-3):
    out = []
    for k in range(int(seconds / dt)):
        ref = ref_of_t(k * dt)
        u = (hover_thrust(C),) + attitude_control(chi, ref, omega_r, gains, C)
        out.append((chi, ref))
        chi = rk4_step(chi, dt, u, omega_r, ZERO, C)
    return out


def test_lyapunov_45_decreases_with_gyroscopic_coupling():
    # GIVEN an initial attitude error and rates, Omega_r = 300 rad/s, a constant reference
    chi = (0, 0, 0, 0, 5, 0, 0.4, 1.0, -0.3, -2.0, 1.0, 0.5)
    ref = AttitudeReference((0.1, 0.2, -0.5))
    run = fly_attitude(chi, lambda t: ref, 3.0, omega_r=300.0)
    v = np.array([attitude_lyapunov(c, r, GAINS) for c, r in run])
    # THEN each of V_phi, V_theta, V_psi is non-increasing (46) and the errors vanish
    assert np.all(np.diff(v, axis=0) <= 1e-12)
    assert v[-1].max() < 1e-6 * v[0].max()


def test_feedforward_tracks_a_moving_reference_exactly():
    # phi_d(t) = 0.6 sin(1.9 t): with phi_d', phi_d'' fed forward the error dies out; without, it lags.
    def ref(t, ff=True):
        return AttitudeReference((0.6 * math.sin(1.9 * t), 0.0, 0.0),
                                 (0.6 * 1.9 * math.cos(1.9 * t), 0.0, 0.0),
                                 (-0.6 * 1.9 ** 2 * math.sin(1.9 * t), 0.0, 0.0))
    start = (0.0,) * 4 + (5.0,) + (0.0,) * 7
    with_ff = fly_attitude(start, ref, 6.0)
    fine = fly_attitude(start, ref, 6.0, dt=5e-4)
    no_ff = fly_attitude(start, ref, 6.0, gains=AttitudeGains(feedforward=False))
    err_ff = max(abs(c[6] - r.angles[0]) for c, r in with_ff[-1000:])
    err_fine = max(abs(c[6] - r.angles[0]) for c, r in fine[-2000:])
    err_no = max(abs(c[6] - r.angles[0]) for c, r in no_ff[-1000:])
    # what is left is the 1 kHz zero-order hold: it halves with the step (converges as dt -> 0)
    assert err_ff < 1e-4
    assert err_fine == pytest.approx(err_ff / 2, rel=0.05)
    assert err_no > 0.1


def test_yaw_error_is_wrapped_across_pi():
    # GIVEN yaw +179 deg and a reference of -179 deg THEN the controller turns the short way (+2 deg)
    chi = (0, 0, 0, 0, 5, 0, 0, 0, 0, 0, math.radians(179), 0)
    u4 = attitude_control(chi, AttitudeReference((0.0, 0.0, math.radians(-179))), 0.0, GAINS, C)[2]
    assert u4 > 0
    e = math.radians(-2.0)      # wrapped e_psi1 = 179 - (-179) - 360 = -2 deg
    assert u4 == pytest.approx(C.izz * (-5.0 * (5.0 * e) - e), rel=1e-9)


def test_estimator_recovers_rate_and_accel_from_jittered_angle_stream():
    # GIVEN angles of a 1.9 rad/s sinusoid arriving at ~100 Hz with +-2 ms jitter, no rates
    rng = np.random.default_rng(5)
    st, t, worst_rate, worst_acc = EstimatorState(), 0.0, 0.0, 0.0
    for k in range(300):
        t += 0.01 + rng.uniform(-0.002, 0.002)
        st = add_sample(st, t, (0.6 * math.sin(1.9 * t), 0.3 * math.cos(1.9 * t), 0.0))
        if k > 5:
            ref = estimate(st, t + 0.004)
            tt = t + 0.004
            worst_rate = max(worst_rate, abs(ref.rates[0] - 0.6 * 1.9 * math.cos(1.9 * tt)))
            worst_acc = max(worst_acc, abs(ref.accels[1] + 0.3 * 1.9 ** 2 * math.cos(1.9 * tt)))
    # THEN the rate is within 1 % and the acceleration within 5 % of their amplitudes
    assert worst_rate < 0.01 * 0.6 * 1.9
    assert worst_acc < 0.05 * 0.3 * 1.9 ** 2


def test_estimator_handles_yaw_wrap_gaps_and_reversed_time():
    st = EstimatorState()
    # yaw crossing +pi at +1 rad/s: samples at 3.12, 3.13, ... wrap to -3.15...
    for k in range(6):
        t = 0.01 * k
        st = add_sample(st, t, (0.0, 0.0, math.remainder(3.10 + 1.0 * t, 2 * math.pi)))
    assert estimate(st, 0.05).rates[2] == pytest.approx(1.0, abs=1e-6)
    # a 1 s gap restarts the window: no stale derivative
    st = add_sample(st, 1.05, (0.2, 0.0, 0.0))
    assert len(st.samples) == 1 and estimate(st, 1.05).rates == (0.0, 0.0, 0.0)
    # a sample from the past restarts too
    st = add_sample(st, 1.0, (0.1, 0.0, 0.0))
    assert len(st.samples) == 1 and estimate(st, 1.0).angles[0] == 0.1


def test_estimator_clamps_spikes():
    # a 0.03 rad kink (below a step): the cubic's acceleration would be ~700 rad/s^2
    st = EstimatorState()
    for k, v in enumerate((0.0, 0.0, 0.0, 0.03)):
        st = add_sample(st, 0.01 * k, (v, 0.0, 0.0))
    ref = estimate(st, 0.03)
    assert len(st.samples) == 4
    assert abs(ref.rates[0]) <= 20.0 and ref.accels[0] == 400.0


def test_estimator_treats_an_angle_step_as_a_step():
    # GIVEN a level hover stream at 50 Hz
    st = EstimatorState()
    for k in range(5):
        st = add_sample(st, 0.02 * k, (0.0, 0.0, 1.0))
    # WHEN the sender steps to 10 deg of roll (and yaw crosses nothing)
    st = add_sample(st, 0.10, (math.radians(10), 0.0, 1.0))
    # THEN the reference is the step itself: no invented rate or acceleration, no overshoot ahead
    ref = estimate(st, 0.14)
    assert len(st.samples) == 1
    assert ref.rates == (0.0, 0.0, 0.0) and ref.accels == (0.0, 0.0, 0.0)
    assert ref.angles[0] == pytest.approx(math.radians(10))
    # AND a steady stream after it builds its window again
    for k in range(1, 5):
        st = add_sample(st, 0.10 + 0.02 * k, (math.radians(10), 0.0, 1.0))
    assert len(st.samples) == 5 and estimate(st, 0.19).rates[0] == pytest.approx(0.0, abs=1e-9)


def test_estimator_keeps_a_fast_smooth_stream_in_one_window():
    # GIVEN the fast circle's attitude: 36 deg of tilt turning at 1.9 rad/s, 100 Hz
    st = EstimatorState()
    for k in range(200):
        t = 0.01 * k
        st = add_sample(st, t, (0.63 * math.sin(1.9 * t), 0.63 * math.cos(1.9 * t), 0.0))
        # THEN no sample is taken for a step once the window is full
        assert len(st.samples) == min(k + 1, 5)


def test_estimator_weights_give_a_cubics_exact_derivatives_at_irregular_times():
    """GIVEN a cubic sampled at irregular, whole-ms times WHEN fitted THEN the rate and acceleration
    at the newest sample are exact, and the same spacing later reuses the solved weights."""
    from flightcore.control import refderiv

    def cubic(t):                             # slow enough not to read as a step (STEP_RAD)
        return 0.2 + 0.5 * t - 0.15 * t * t + 0.01 * t ** 3

    def fit_at(t0):
        st = EstimatorState()
        for gap in (0.0, 0.009, 0.011, 0.010, 0.012):
            t0 = round(t0 + gap, 3)
            st = add_sample(st, t0, (cubic(t0), 0.0, 0.0))
        return t0, st.fitted

    t, ref = fit_at(3.0)
    assert ref.rates[0] == pytest.approx(0.5 - 0.3 * t + 0.03 * t * t, abs=1e-8)
    assert ref.accels[0] == pytest.approx(-0.3 + 0.06 * t, abs=1e-6)
    hits = refderiv._weights.cache_info().hits
    t, ref = fit_at(7.0)                      # the same gaps an hour of flight later: no new solve
    assert refderiv._weights.cache_info().hits > hits
    assert ref.accels[0] == pytest.approx(-0.3 + 0.06 * t, abs=1e-5)


def test_estimator_weight_cache_is_bounded_in_memory():
    """GIVEN the setpoint fit's weight cache WHEN five times WEIGHT_CACHE distinct stamp patterns
    arrive (a loaded host's jittered gaps: almost none repeat) THEN it holds WEIGHT_CACHE of them in
    under 1.5 MB, and the last 2 x WEIGHT_CACHE add nothing: a process flying for hours off its fast
    path keeps a flat footprint (the 10-minute soak's 5 % of ~60 MB is 3 MB)."""
    import random
    import tracemalloc

    from flightcore.control import refderiv
    rng = random.Random(7)

    def fill(n):
        for _ in range(n):
            taus, t = [0], 0
            for _ in range(4):
                t -= rng.randint(1, 60) * 1_000_000
                taus.append(t)
            refderiv._weights(tuple(reversed(taus)), 2)
    refderiv._weights.cache_clear()
    tracemalloc.start()
    try:
        fill(3 * refderiv.WEIGHT_CACHE)              # full, and its table grown to the churn
        churned = tracemalloc.get_traced_memory()[0]
        fill(2 * refderiv.WEIGHT_CACHE)
        later = tracemalloc.get_traced_memory()[0]
        info = refderiv._weights.cache_info()
    finally:
        tracemalloc.stop()
        refderiv._weights.cache_clear()
    assert info.currsize == info.maxsize == refderiv.WEIGHT_CACHE and info.misses >= 5 * refderiv.WEIGHT_CACHE - 50
    assert churned < 1.5e6 and later <= churned * 1.01 + 10_000, (churned, later)
