"""The onboard estimator (flightcore/estimation): hand-worked updates, convergence, delayed fixes, faults."""
import dataclasses
import math

import numpy as np
import pytest

from flightcore.dynamics.model import Coefficients
from flightcore.estimation import EstimatorParams, estimator_init, estimator_step, matched_to
from flightcore.sensors import Readings, SensorParams, load_sensor_params, sensors_init, sensors_step
from flightcore.sensors.models import GnssFix
from flightcore.vehicle_params import ModelParams

pytestmark = pytest.mark.unit
C = Coefficients.from_params(ModelParams())
G = C.gravity
VEL = (1.0, 0.5, 0.2)
YAW = 0.3


def line(t):
    """A hand-built flight: level, yaw 0.3 rad, straight at constant velocity VEL (no acceleration)."""
    return (VEL[0] * t, VEL[0], 1.0 + VEL[1] * t, VEL[1], 5.0 + VEL[2] * t, VEL[2], 0.0, 0.0, 0.0, 0.0, YAW, 0.0)


def fly(sensor_params, est_params, seconds, chi0=None, dt=0.001):
    """Sensors on the truth `line`, estimator from chi0; returns (errors (K, 12), last estimate)."""
    ss = sensors_init(sensor_params)
    es = estimator_init(chi0 or line(0.0), est_params)
    errors = []
    for k in range(int(round(seconds / dt))):
        t = k * dt
        ss, readings = sensors_step(ss, line(t), (0.0, 0.0, 0.0), t, dt, sensor_params, C)
        es, est = estimator_step(es, readings, dt if k else 0.0, est_params)
        errors.append(np.array(est.chi) - np.array(line(t)))
    return np.array(errors), est


def at_rest(t, gnss=None, baro=None):
    return Readings(t, (0.0, 0.0, 0.0), (0.0, 0.0, G), baro, None, gnss)


def test_one_gnss_fix_moves_the_estimate_by_the_kalman_gain():
    """GIVEN position sd 0.5 m at init and GNSS noise 0.5 m; WHEN one fix 0.4 m east arrives;
    THEN the estimate moves 0.4 x 0.25 / (0.25 + 0.25) = 0.2 m east, nothing else."""
    p = EstimatorParams(gnss_pos_noise_m=0.5, init_pos_sd_m=0.5)
    es = estimator_init((0.0,) * 12, p)
    _, est = estimator_step(es, at_rest(0.0, GnssFix((0.4, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)), 0.0, p)
    assert est.healthy and est.chi[0] == pytest.approx(0.2, abs=1e-12)
    assert est.chi[2] == pytest.approx(0.0, abs=1e-12) and est.chi[1] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("height_ref, moved", [(1, 0.4 * 0.25 / (0.25 + 0.75 ** 2)), (0, 0.0)])
def test_gnss_height_is_fused_with_ekf2_hgt_ref_1(height_ref, moved):
    """GIVEN position sd 0.5 m at init and GNSS height noise 0.75 m (1.5 EKF2_GPS_P_NOISE) WHEN one fix
    0.4 m up arrives THEN with EKF2_HGT_REF 1 (GNSS, PX4's default) the height moves by the gain,
    0.4 x 0.25 / (0.25 + 0.5625) = 0.123 m; with 0 (baro) it does not move."""
    p = EstimatorParams(gnss_pos_noise_m=0.5, gnss_alt_noise_m=0.75, init_pos_sd_m=0.5, height_ref=height_ref)
    es = estimator_init((0.0,) * 12, p)
    _, est = estimator_step(es, at_rest(0.0, GnssFix((0.0, 0.0, 0.4), (0.0, 0.0, 0.0), 0.0)), 0.0, p)
    assert est.healthy and est.chi[4] == pytest.approx(moved, abs=1e-12)
    assert est.chi[0] == pytest.approx(0.0, abs=1e-12) and est.chi[5] == pytest.approx(0.0, abs=1e-12)


def test_at_rest_the_prediction_keeps_the_state():
    p = EstimatorParams()
    es = estimator_init((1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0), p)
    for k in range(1, 1001):
        es, est = estimator_step(es, Readings(k * 0.001, (0.0, 0.0, 0.0),
                                              tuple(es.rot.T @ np.array([0.0, 0.0, G])), None, None, None), 0.001, p)
    assert est.chi == pytest.approx((1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0), abs=1e-9)


def test_converges_from_a_wrong_start_on_a_hand_built_flight():
    """GIVEN noise-free sensors and an estimator started 0.8 m, 0.5 m/s and 0.1 rad of yaw off;
    WHEN it flies the straight line for 20 s (250 Hz); THEN position, velocity and yaw are back
    within 1 cm, 1 cm/s and 0.01 rad."""
    sensors = SensorParams()
    p = matched_to(sensors, G)
    wrong = list(line(0.0))
    wrong[0] += 0.8
    wrong[3] -= 0.5
    wrong[10] += 0.1
    errors, est = fly(sensors, p, 20.0, chi0=tuple(wrong), dt=0.004)
    assert est.healthy
    assert estimator_init(tuple(wrong), p).estimate.chi[10] - line(0.0)[10] == pytest.approx(0.1)
    final = np.abs(errors[-1])
    assert final[[0, 2, 4]].max() < 0.01 and final[[1, 3, 5]].max() < 0.01 and final[10] < 0.01


def test_noisy_px4_sih_sensors_give_a_bounded_error():
    """GIVEN px4-sih's sensors (0.2 m GNSS at 8 Hz, 0.11 s late), seed 5; WHEN 10 s of the line;
    THEN after 2 s the position error stays within 4 x the 0.2 m of one fix, its RMS below 0.2 m,
    and the attitude RMS below 0.05 rad: the filter averages the fixes and keeps the tilt."""
    sensors = load_sensor_params({"profile": "px4-sih", "seed": 5}, "s")
    errors, est = fly(sensors, matched_to(sensors, G), 10.0, dt=0.002)
    late = errors[1000:]
    assert est.healthy and np.isfinite(errors).all()
    pos = late[:, [0, 2, 4]]
    assert np.abs(pos).max() < 0.8 and np.sqrt((pos ** 2).mean()) < 0.2
    assert np.sqrt((late[:, [6, 8, 10]] ** 2).mean()) < 0.05


def test_a_late_fix_is_fused_against_the_estimate_at_its_sample_time():
    """GIVEN exact sensors but fixes 0.12 s late on a 1 m/s flight; THEN the estimate is not pulled
    back by the 0.12 m the vehicle flew since the fix was taken (error stays below 1 mm)."""
    sensors = SensorParams(gnss_latency_s=0.12, gnss_rate_hz=5.0)
    errors, est = fly(sensors, matched_to(sensors, G), 3.0)
    assert est.healthy and np.abs(errors[:, [0, 2, 4]]).max() < 1e-3


def test_an_impossible_fix_makes_the_estimate_unhealthy_never_nan():
    """GIVEN a healthy estimator; WHEN every fix says 1 km east; THEN each is rejected by the gate
    (the estimate does not move), and after fault_timeout_s the estimate is unhealthy with the
    reason, its chi the last good one, finite; it stays latched when good data return."""
    p = EstimatorParams(fault_timeout_s=0.5)
    es = estimator_init((0.0,) * 12, p)
    far = GnssFix((1000.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    healthy_steps, est = 0, None
    for k in range(1000):
        t = k * 0.001
        es, est = estimator_step(es, at_rest(t, far._replace(sample_t_s=t) if k % 100 == 0 else None), 0.001, p)
        if not est.healthy:
            break
        healthy_steps += 1
        assert abs(est.chi[0]) < 1e-6
    assert not est.healthy and est.fault.startswith("gnss position innovation test failed for 0.50 s")
    assert healthy_steps == 500 and all(math.isfinite(v) for v in est.chi)
    _, again = estimator_step(es, at_rest(1.0, GnssFix((0.0,) * 3, (0.0,) * 3, 1.0)), 0.001, p)
    assert not again.healthy and again.chi == est.chi


@pytest.mark.parametrize("readings, reason", [
    (at_rest(0.1, baro=float("nan")), "non-finite baro reading"),
    (Readings(0.1, (float("inf"), 0.0, 0.0), (0.0, 0.0, G), None, None, None), "non-finite IMU reading"),
    (at_rest(0.1, GnssFix((float("nan"), 0.0, 0.0), (0.0,) * 3, 0.1)), "non-finite GNSS reading"),
])
def test_a_non_finite_reading_is_a_fault_not_a_nan(readings, reason):
    p = EstimatorParams()
    es = estimator_init((0.0,) * 12, p)
    _, est = estimator_step(es, readings, 0.001, p)
    assert not est.healthy and est.fault == reason and all(math.isfinite(v) for v in est.chi + est.acc_enu)


def test_matched_params_take_the_sensors_noise():
    sih = load_sensor_params({"profile": "px4-sih"}, "s")
    p = matched_to(sih, 9.7)
    assert p.gravity_m_s2 == 9.7 and p.gnss_pos_noise_m == 0.2
    assert p.accel_noise_m_s2_sqrt_hz == sih.accel_noise_density_m_s2_sqrt_hz
    assert dataclasses.replace(p, gravity_m_s2=9.806) != EstimatorParams()
