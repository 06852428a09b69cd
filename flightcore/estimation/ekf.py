"""An error-state EKF in the way of PX4 EKF2: IMU-driven prediction, GNSS/baro/heading corrections.

Nominal state: position p and velocity v (ENU), attitude R (body FLU -> ENU), gyro bias b_g and
accelerometer bias b_a. Error state (15): dx = (dp, dv, dtheta, db_g, db_a), the attitude error in
the world frame, R_true = Exp(dtheta) R (Sola, "Quaternion kinematics for the error-state Kalman
filter", 2017, sec. 7 with global angular errors). Prediction with omega = gyro - b_g, f = accel - b_a:

    p += v dt + a dt^2 / 2,  v += a dt,  a = R f - g e3,  R <- R Exp(omega dt)
    d(dv)/dt = -[R f]x dtheta - R db_a,   d(dtheta)/dt = -R db_g         (Sola (7.19), global errors)

Corrections are sequential scalar updates with an innovation gate (y^2 / S <= gate^2, EKF2's test):
GNSS horizontal position and 3-D velocity (and its height with EKF2_HGT_REF 1), fused against the
estimate at the fix's sample time (a delayed fix, as EKF2's fusion horizon), baro height, and the
magnetic heading (tilt-compensated).
Health: a sensor failing its gate for fault_timeout_s, a non-finite reading or a non-finite result
latches `healthy = False` with the reason; the estimate then stays the last good one, never NaN.
"""
from __future__ import annotations

import bisect
import math
from typing import NamedTuple

import numpy as np

from flightcore.estimation.params import EstimatorParams
from flightcore.frames import euler_rates_from_body_rates
from flightcore.sensors.models import MAG_FIELD_ENU_GAUSS, Readings

N_ERR = 15
P_, V_, TH, BG, BA = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
SENSORS = ("gnss position", "gnss velocity", "baro", "heading", "gnss height")
HGT_REF_BARO, HGT_REF_GNSS = 0, 1       # EKF2_HGT_REF


class Estimate(NamedTuple):
    chi: tuple          # (x, vx, y, vy, z, vz, phi, phi', theta, theta', psi, psi'), as (7)
    acc_enu: tuple      # (X'', Y'', Z''), m/s^2
    healthy: bool
    fault: str | None


class EstimatorState(NamedTuple):
    t_s: float
    pos: np.ndarray                 # (3,) ENU, m
    vel: np.ndarray                 # (3,) ENU, m/s
    rot: np.ndarray                 # (3, 3) body FLU -> world ENU
    gyro_bias: np.ndarray           # (3,) rad/s
    accel_bias: np.ndarray          # (3,) m/s^2
    cov: np.ndarray                 # (15, 15) of the error state
    history: tuple                  # ((t_s, pos, vel), ...) over the last history_s, for delayed fixes
    rates_lpf: tuple                # reported body rates (FLU), low-passed
    force_lpf: tuple                # reported specific force (FLU), low-passed
    rejected_since: tuple           # per SENSORS: time of the first of the current run of gate failures
    estimate: Estimate              # the last good estimate (returned while unhealthy)


def skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def exp_so3(w) -> np.ndarray:
    """Rodrigues' formula: the rotation matrix of rotation vector w (rad)."""
    angle = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    k = skew(w)
    if angle < 1e-8:
        return np.eye(3) + k + 0.5 * (k @ k)
    return np.eye(3) + (math.sin(angle) / angle) * k + ((1.0 - math.cos(angle)) / (angle * angle)) * (k @ k)


def rotation_from_euler(phi, theta, psi) -> np.ndarray:
    """R of (2), ZYX (flightcore/frames.py rotation_matrix)."""
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf],
                     [sp * ct, cp * cf + sp * st * sf, -cp * sf + sp * st * cf],
                     [-st, sf * ct, cf * ct]])


def _report(state: EstimatorState, psi_prev: float, p: EstimatorParams) -> Estimate:
    r = state.rot
    theta = -math.asin(max(-1.0, min(1.0, r[2, 0])))
    phi = math.atan2(r[2, 1], r[2, 2])
    psi = math.atan2(r[1, 0], r[0, 0])
    psi = psi_prev + math.remainder(psi - psi_prev, 2.0 * math.pi)      # continuous, like chi's psi
    phi_rate, theta_rate, psi_rate = euler_rates_from_body_rates(phi, theta, *state.rates_lpf)
    f = np.array(state.force_lpf) - state.accel_bias
    acc = r @ f
    pos, vel = state.pos, state.vel
    chi = (float(pos[0]), float(vel[0]), float(pos[1]), float(vel[1]), float(pos[2]), float(vel[2]),
           phi, phi_rate, theta, theta_rate, psi, psi_rate)
    return Estimate(chi, (float(acc[0]), float(acc[1]), float(acc[2]) - p.gravity_m_s2), True, None)


def estimator_init(chi0, params: EstimatorParams) -> EstimatorState:
    """Aligned at chi0 (the vehicle's state at power-on), with the declared initial uncertainties."""
    pos = np.array([chi0[0], chi0[2], chi0[4]], dtype=float)
    vel = np.array([chi0[1], chi0[3], chi0[5]], dtype=float)
    rot = rotation_from_euler(chi0[6], chi0[8], chi0[10])
    sd = ([params.init_pos_sd_m] * 3 + [params.init_vel_sd_m_s] * 3 + [params.init_att_sd_rad] * 2 + [params.init_yaw_sd_rad]
          + [params.init_gyro_bias_sd_rad_s] * 3 + [params.init_accel_bias_sd_m_s2] * 3)
    cov = np.diag(np.square(sd))
    zero = np.zeros(3)
    chi0 = tuple(float(v) for v in chi0)
    estimate = Estimate(chi0, (0.0, 0.0, 0.0), True, None)
    force = tuple((rot.T @ np.array([0.0, 0.0, params.gravity_m_s2])).tolist())   # at rest: R^T g e3
    return EstimatorState(0.0, pos, vel, rot, zero, zero, cov, ((0.0, pos, vel),), (0.0, 0.0, 0.0),
                          force, (None,) * len(SENSORS), estimate)


def _finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def _reading_fault(r: Readings) -> str | None:
    if not (_finite(r.gyro_flu_rad_s) and _finite(r.accel_flu_m_s2)):
        return "non-finite IMU reading"
    if r.baro_alt_m is not None and not math.isfinite(r.baro_alt_m):
        return "non-finite baro reading"
    if r.mag_flu_gauss is not None and not _finite(r.mag_flu_gauss):
        return "non-finite magnetometer reading"
    if r.gnss is not None and not (_finite(r.gnss.pos_enu_m) and _finite(r.gnss.vel_enu_m_s)):
        return "non-finite GNSS reading"
    return None


def _faulted(state: EstimatorState, reason: str) -> tuple[EstimatorState, Estimate]:
    out = state.estimate._replace(healthy=False, fault=reason)
    return state._replace(estimate=out), out


def _predict(s: EstimatorState, gyro, force, dt: float, p: EstimatorParams):
    omega = np.array(gyro) - s.gyro_bias
    f = np.array(force) - s.accel_bias
    rf = s.rot @ f
    acc = rf - np.array([0.0, 0.0, p.gravity_m_s2])
    pos = s.pos + s.vel * dt + 0.5 * dt * dt * acc
    vel = s.vel + acc * dt
    rot = s.rot @ exp_so3(omega * dt)
    a = np.zeros((N_ERR, N_ERR))
    a[P_, V_] = np.eye(3)
    a[V_, TH] = -skew(rf)
    a[V_, BA] = -s.rot
    a[TH, BG] = -s.rot
    f_mat = np.eye(N_ERR) + a * dt
    q = np.repeat([0.0, p.accel_noise_m_s2_sqrt_hz ** 2, p.gyro_noise_rad_s_sqrt_hz ** 2,
                   p.gyro_bias_noise_rad_s2_sqrt_hz ** 2, p.accel_bias_noise_m_s3_sqrt_hz ** 2], 3) * dt
    cov = f_mat @ s.cov @ f_mat.T + np.diag(q)
    return pos, vel, rot, cov


def _fuse(cov, dx, rows, innovations, variances, gate_sd):
    """Sequential scalar updates of one sensor; None if any axis fails the gate (the sensor is rejected)."""
    for h, y, r in zip(rows, innovations, variances):
        if (y - h @ dx) ** 2 > gate_sd * gate_sd * (h @ cov @ h + r):
            return None
    for h, y, r in zip(rows, innovations, variances):
        ph = cov @ h
        s = h @ ph + r
        k = ph / s
        dx = dx + k * (y - h @ dx)
        cov = cov - np.outer(k, ph)
    return cov, dx


def _unit(i: int) -> np.ndarray:
    h = np.zeros(N_ERR)
    h[i] = 1.0
    return h


def _at(history: tuple, t_s: float):
    """The estimate (pos, vel) recorded at or just before t_s (the oldest one kept if earlier)."""
    i = bisect.bisect_right(history, t_s, key=lambda e: e[0]) - 1
    _, pos, vel = history[max(i, 0)]
    return pos, vel


def _measurements(s: EstimatorState, pos, vel, rot, history, r: Readings, p: EstimatorParams):
    """(sensor index, H rows, innovations, variances, gate) of every measurement this step."""
    out = []
    if r.gnss is not None:
        hp, hv = _at(history, r.gnss.sample_t_s)
        out.append((0, [_unit(0), _unit(1)], [r.gnss.pos_enu_m[i] - hp[i] for i in range(2)],
                    [p.gnss_pos_noise_m ** 2] * 2, p.gnss_pos_gate_sd))
        out.append((1, [_unit(3), _unit(4), _unit(5)], [r.gnss.vel_enu_m_s[i] - hv[i] for i in range(3)],
                    [p.gnss_vel_noise_m_s ** 2] * 3, p.gnss_vel_gate_sd))
        if p.height_ref == HGT_REF_GNSS:
            out.append((4, [_unit(2)], [r.gnss.pos_enu_m[2] - hp[2]], [p.gnss_alt_noise_m ** 2], p.gnss_pos_gate_sd))
    if r.baro_alt_m is not None:
        out.append((2, [_unit(2)], [r.baro_alt_m - pos[2]], [p.baro_noise_m ** 2], p.baro_gate_sd))
    if r.mag_flu_gauss is not None:
        # The heading of the field seen through the estimated attitude: R m_B = Exp(-dtheta) m
        # = m + [m]x dtheta, so d yaw / d dtheta = J [m]x with J = d yaw(v) / dv = (-m_y, m_x, 0) / |m_h|^2:
        # a tilt about north moves the 63-deg dipping field's heading too (2x as much as yaw here).
        field = np.array(MAG_FIELD_ENU_GAUSS)
        seen = rot @ np.array(r.mag_flu_gauss)
        jac = np.array([-field[1], field[0], 0.0]) / (field[0] ** 2 + field[1] ** 2)
        h = np.zeros(N_ERR)
        h[TH] = jac @ skew(field)
        y = math.remainder(math.atan2(seen[1], seen[0]) - math.atan2(field[1], field[0]), 2.0 * math.pi)
        out.append((3, [h], [y], [p.heading_noise_rad ** 2], p.heading_gate_sd))
    return out


def estimator_step(state: EstimatorState, readings: Readings, dt_s: float,
                   params: EstimatorParams) -> tuple[EstimatorState, Estimate]:
    """Predict with the IMU over dt_s, correct with the other sensors' new samples; never NaN."""
    if not state.estimate.healthy:
        return state, state.estimate
    why = _reading_fault(readings)
    if why is not None:
        return _faulted(state, why)
    t = readings.t_s
    pos, vel, rot, cov = _predict(state, readings.gyro_flu_rad_s, readings.accel_flu_m_s2, dt_s, params)
    history = state.history
    rejected = list(state.rejected_since)
    dx = np.zeros(N_ERR)
    for index, rows, ys, rs, gate in _measurements(state, pos, vel, rot, history, readings, params):
        fused = _fuse(cov, dx, rows, ys, rs, gate)
        if fused is None:
            rejected[index] = t if rejected[index] is None else rejected[index]
            if t - rejected[index] >= params.fault_timeout_s:
                return _faulted(state, f"{SENSORS[index]} innovation test failed for "
                                       f"{t - rejected[index]:.2f} s")
            continue
        cov, dx = fused
        rejected[index] = None
    gyro_bias, accel_bias = state.gyro_bias, state.accel_bias
    if dx.any():                                                   # inject the error, reset it to zero
        pos, vel = pos + dx[P_], vel + dx[V_]
        rot = exp_so3(dx[TH]) @ rot
        gyro_bias, accel_bias = gyro_bias + dx[BG], accel_bias + dx[BA]
        history = tuple((te, hp + dx[P_], hv + dx[V_]) for te, hp, hv in history)
        cov = 0.5 * (cov + cov.T)
    history = tuple(e for e in history if e[0] >= t - params.history_s) + ((t, pos, vel),)
    rates = tuple(g - b for g, b in zip(readings.gyro_flu_rad_s, gyro_bias.tolist()))
    new = state._replace(t_s=t, pos=pos, vel=vel, rot=rot, gyro_bias=gyro_bias, accel_bias=accel_bias, cov=cov,
                         history=history, rejected_since=tuple(rejected),
                         rates_lpf=_low_pass(state.rates_lpf, rates, params.rate_cutoff_hz, dt_s),
                         force_lpf=_low_pass(state.force_lpf, readings.accel_flu_m_s2, params.accel_cutoff_hz, dt_s))
    if not (np.isfinite(cov).all() and np.isfinite(rot).all() and np.isfinite(pos).all() and np.isfinite(vel).all()):
        return _faulted(state, "estimate diverged (non-finite state or covariance)")
    estimate = _report(new, state.estimate.chi[10], params)
    if not (_finite(estimate.chi) and _finite(estimate.acc_enu)):
        return _faulted(state, "estimate diverged (non-finite output)")
    new = new._replace(estimate=estimate)
    return new, estimate


def _low_pass(previous, sample, cutoff_hz: float, dt: float) -> tuple:
    """First-order low-pass, exact for a held sample: y += (1 - exp(-2 pi fc dt)) (x - y)."""
    if cutoff_hz == 0.0:
        return tuple(sample)
    alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)
    return tuple(y + alpha * (x - y) for y, x in zip(previous, sample))
