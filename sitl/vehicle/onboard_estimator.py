"""What a vehicle knows about itself: its sensors (flightcore/sensors) -> its estimator (flightcore/estimation),
the way PX4's sensor drivers -> vehicle_imu -> EKF2 chain does. Pure of I/O.

Only with non-ideal sensors (`[sensors] profile` other than "ideal"); an ideal vehicle reports its
true state, bit for bit as before, and never builds this.

* Every physics step the sensors measure the true state (IMU every step; baro, magnetometer and
  GNSS at their rates, GNSS with its latency), seeded with `seed + instance`, so a run repeats.
* The IMU is integrated over EKF_PERIOD_S (PX4's vehicle_imu integrates to sensor_combined) and the
  estimator steps on each integrated sample with the baro / mag / GNSS samples that arrived meanwhile
  (PX4's EKF2 predicts at 100 Hz, EKF2_PREDICT_US; 250 Hz here, the rate of SIH's IMU). The
  integrated sample is what HIGHRES_IMU reports (PX4: sensor_combined).
* Between estimator steps the estimate is propagated to the present along its own velocity,
  acceleration and angle rates (PX4's output predictor), so the 1 kHz attitude loop and every
  telemetry stamp see the estimate at their own instant.
* A fault (Estimate.healthy False: a sensor failing its innovation gate for fault_timeout_s, a
  non-finite reading or result) latches: the estimate is the last good one, never NaN. Then, as EKF2
  stops fusing a failed GNSS and keeps attitude and height, a second filter starts from the last
  good estimate without GNSS (IMU, baro, heading): the vehicle's Descend failsafe flies on it. If
  that one fails too, `lost` is set (PX4 then terminates).
* Failure injection (MAV_CMD_INJECT_FAILURE, PX4's `failure gps ...`): GNSS off (no fixes), wrong
  (every fix GLITCH_M metres east: a glitch / spoofing), garbage (NaN fixes), ok (restored).
"""
from __future__ import annotations

import dataclasses
import math

from flightcore.estimation import Estimate, estimator_init, estimator_step, matched_to
from flightcore.frames import rotation_matrix
from flightcore.sensors import GnssFix, Readings, SensorParams, sensors_init, sensors_step
from flightcore.sensors.models import MAG_FIELD_ENU_GAUSS

EKF_PERIOD_S = 0.004          # IMU integration and estimator step (250 Hz)
GLITCH_M = 50.0               # FAILURE_TYPE_WRONG: every GNSS fix this far east of the truth
GNSS_FAILURES = ("ok", "off", "wrong", "garbage")
_EPS = 1e-9


def _body(chi, v) -> tuple:
    r = rotation_matrix(chi[6], chi[8], chi[10])
    return tuple(r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2] for i in range(3))


class Onboard:
    """The sensors and estimator of one vehicle, stepped after each physics step with the truth."""

    def __init__(self, params: SensorParams, instance: int, chi0, coefficients, height_ref: int):
        self.params = dataclasses.replace(params, seed=params.seed + instance)
        self.est_params = dataclasses.replace(matched_to(params, coefficients.gravity), height_ref=height_ref)
        self.c = coefficients
        self.sensors = sensors_init(self.params)
        self.ekf = estimator_init(chi0, self.est_params)
        self.fallback = None                          # the GNSS-less filter after a fault
        self.estimate = Estimate(tuple(float(v) for v in chi0), (0.0, 0.0, 0.0), True, None)
        self.t_estimate = 0.0                         # the instant of `estimate`
        self.fault: str | None = None                 # the main filter's (latched) fault
        self.lost: str | None = None                  # the fallback's fault: no estimate at all
        self.gnss_failure = "ok"
        # the last samples, for telemetry (HIGHRES_IMU, GPS_RAW_INT), in FLU / ENU
        self.imu = ((0.0, 0.0, 0.0), _body(chi0, (0.0, 0.0, coefficients.gravity)))
        self.mag_flu_gauss = _body(chi0, MAG_FIELD_ENU_GAUSS)
        self.baro_alt_m = float(chi0[4])
        self.last_fix: GnssFix | None = None
        self._window = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]      # gyro sum, accel sum, seconds
        self._baro = self._mag = self._gnss = None
        self._seen_t = None
        self._seen = None

    @property
    def healthy(self) -> bool:
        return self.fault is None

    # -- failure injection ----------------------------------------------------------------------

    def inject_gnss(self, failure: str) -> None:
        if failure not in GNSS_FAILURES:
            raise ValueError(f"GNSS failure must be one of {GNSS_FAILURES}, got {failure!r}")
        self.gnss_failure = failure

    def _failed(self, fix: GnssFix | None) -> GnssFix | None:
        if fix is None or self.gnss_failure == "ok":
            return fix
        if self.gnss_failure == "off":
            return None
        if self.gnss_failure == "wrong":
            p = fix.pos_enu_m
            return fix._replace(pos_enu_m=(p[0] + GLITCH_M, p[1], p[2]))
        nan = float("nan")
        return fix._replace(pos_enu_m=(nan, nan, nan), vel_enu_m_s=(nan, nan, nan))

    # -- the chain --------------------------------------------------------------------------------

    def step(self, chi, acc_enu, t_s: float, dt_s: float) -> None:
        """Measure the true state chi (and acceleration) at t_s, the end of a dt_s physics step."""
        self.sensors, r = sensors_step(self.sensors, chi, acc_enu, t_s, dt_s, self.params, self.c)
        w = self._window
        g, a = r.gyro_flu_rad_s, r.accel_flu_m_s2
        w[0] += g[0] * dt_s
        w[1] += g[1] * dt_s
        w[2] += g[2] * dt_s
        w[3] += a[0] * dt_s
        w[4] += a[1] * dt_s
        w[5] += a[2] * dt_s
        w[6] += dt_s
        if r.baro_alt_m is not None:
            self._baro = self.baro_alt_m = r.baro_alt_m
        if r.mag_flu_gauss is not None:
            self._mag = self.mag_flu_gauss = r.mag_flu_gauss
        fix = self._failed(r.gnss)
        if fix is not None:
            self._gnss = self.last_fix = fix
        if w[6] + _EPS < EKF_PERIOD_S:
            return
        span = w[6]
        gyro, accel = (w[0] / span, w[1] / span, w[2] / span), (w[3] / span, w[4] / span, w[5] / span)
        self.imu = (gyro, accel)
        readings = Readings(t_s, gyro, accel, self._baro, self._mag, self._gnss)
        self._window = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._baro = self._mag = self._gnss = None
        self._fuse(readings, span)
        self.t_estimate = t_s
        self._seen_t = None

    def _fuse(self, readings: Readings, span: float) -> None:
        if self.fallback is None:
            self.ekf, est = estimator_step(self.ekf, readings, span, self.est_params)
            if est.healthy:
                self.estimate = est
                return
            self.fault = est.fault or "estimate unhealthy"
            self.estimate = est
            # EKF2 stops fusing what failed and keeps attitude and height: a filter without GNSS
            self.fallback = estimator_init(est.chi, self.est_params)._replace(t_s=readings.t_s)
            return
        if self.lost is not None:
            return
        self.fallback, est = estimator_step(self.fallback, readings._replace(gnss=None), span, self.est_params)
        if not est.healthy:
            self.lost = est.fault or "estimate unhealthy"
        self.estimate = est._replace(healthy=False, fault=self.fault)

    def seen(self, t_s: float) -> tuple[tuple, tuple]:
        """(chi, acceleration) the vehicle believes at t_s: the estimate brought from its instant to t_s."""
        if self._seen_t == t_s:
            return self._seen
        e = self.estimate
        c, a = e.chi, e.acc_enu
        tau = t_s - self.t_estimate
        if tau <= 0.0 or self.lost is not None:
            out = (c, a)
        else:
            h = 0.5 * tau * tau
            out = ((c[0] + c[1] * tau + a[0] * h, c[1] + a[0] * tau, c[2] + c[3] * tau + a[1] * h, c[3] + a[1] * tau,
                    c[4] + c[5] * tau + a[2] * h, c[5] + a[2] * tau, c[6] + c[7] * tau, c[7], c[8] + c[9] * tau,
                    c[9], c[10] + c[11] * tau, c[11]), a)
        if not all(math.isfinite(v) for v in out[0]):      # never: the estimator returns its last good one
            out = (self.estimate.chi, (0.0, 0.0, 0.0))
        self._seen_t, self._seen = t_s, out
        return out
