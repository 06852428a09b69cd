"""Sensor models, pure: state in, state out. IMU every step, baro, magnetometer and GNSS at their rates.

    gyro  = omega_B + b_g + n_g            omega_B = T^-1 Theta' (3), FLU; n_g ~ N(0, (N_g / sqrt(dt))^2)
    accel = R^T (a + g e3) + b_a + n_a     the specific force, FLU (sitl/vehicle/sensors.py's imu)
    b(t + dt) = exp(-dt / tau) b(t) + sqrt(B^2 tau / 2 (1 - exp(-2 dt / tau))) w
                                           Gauss-Markov bias, gazebo_imu_plugin.cpp addNoise (Maybeck 4-114)
    baro  = z + n                          every 1 / baro_rate_hz
    mag   = R^T m_ENU + n                  every 1 / mag_rate_hz
    GNSS  = (p + bias + n, v + n)          sampled every 1 / gnss_rate_hz, delivered gnss_latency_s later

The noise is seeded: a SensorState holds the seed and the current block of standard normals
(drawn by numpy's PCG64 from (seed, block index)), so a state always gives the same next readings
and a run repeats. Every step consumes the same NOISE_PER_STEP numbers whatever is sampled.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from flightcore.dynamics.model import Coefficients
from flightcore.frames import body_rates_from_euler_rates, rotation_matrix, world_to_body
from flightcore.sensors.params import SensorParams

# Earth field at the PX4 SITL home (Zurich), ENU, gauss (the value sitl/vehicle/sensors.py reports).
MAG_FIELD_ENU_GAUSS = (0.0045, 0.2163, -0.4237)
NOISE_PER_STEP = 25          # gyro 3, accel 3, gyro bias 3, accel bias 3, baro 1, mag 3, gnss pos 3, vel 3, bias 3
NOISE_BLOCK_STEPS = 1024
_TIME_EPS_S = 1e-9


class GnssFix(NamedTuple):
    pos_enu_m: tuple
    vel_enu_m_s: tuple
    sample_t_s: float        # when the fix was taken (it arrives gnss_latency_s later)


class Readings(NamedTuple):
    """One step's measurements; baro, mag and gnss are None on a step without a new sample."""

    t_s: float
    gyro_flu_rad_s: tuple
    accel_flu_m_s2: tuple        # specific force, body FLU
    baro_alt_m: float | None
    mag_flu_gauss: tuple | None
    gnss: GnssFix | None


class SensorState(NamedTuple):
    seed: int
    step: int                    # steps taken, indexes the noise
    block: tuple                 # standard normals of the current block, NOISE_PER_STEP per step
    gyro_bias: tuple
    accel_bias: tuple
    gyro_bias_on: tuple          # turn-on biases, constant
    accel_bias_on: tuple
    gnss_bias: tuple             # slowly wandering GNSS position error (ENU)
    baro_next: int               # index of the next baro sample (at index / rate)
    mag_next: int
    gnss_next: int
    gnss_pending: tuple          # fixes taken, not delivered: (deliver_t_s, GnssFix)


def _noise_block(seed: int, index: int) -> tuple:
    rng = np.random.default_rng([seed, index])
    return tuple(rng.standard_normal(NOISE_BLOCK_STEPS * NOISE_PER_STEP).tolist())


def _draw(state: SensorState) -> tuple[tuple, tuple]:
    """This step's NOISE_PER_STEP normals and the block to keep (a new one at a block boundary)."""
    block = state.block
    offset = (state.step % NOISE_BLOCK_STEPS) * NOISE_PER_STEP
    if offset == 0 and state.step > 0:
        block = _noise_block(state.seed, state.step // NOISE_BLOCK_STEPS)
    return block[offset:offset + NOISE_PER_STEP], block


def sensors_init(params: SensorParams) -> SensorState:
    """Fresh sensors: biases zero but the turn-on ones, drawn from the seed (block -1)."""
    on = np.random.default_rng([params.seed, 2 ** 32 - 1]).standard_normal(6).tolist()
    zero = (0.0, 0.0, 0.0)
    return SensorState(params.seed, 0, _noise_block(params.seed, 0), zero, zero,
                       tuple(params.gyro_turn_on_bias_rad_s * w for w in on[:3]),
                       tuple(params.accel_turn_on_bias_m_s2 * w for w in on[3:]),
                       zero, 0, 0, 0, ())


def gauss_markov_step(bias: tuple, noise: tuple, dt: float, random_walk: float, tau: float) -> tuple:
    """Exact discretisation of db = -b / tau dt + B dW (gazebo_imu_plugin.cpp addNoise)."""
    if random_walk == 0.0:
        return bias
    keep = math.exp(-dt / tau)
    sigma = math.sqrt(random_walk * random_walk * tau / 2.0 * (1.0 - math.exp(-2.0 * dt / tau)))
    return tuple(keep * b + sigma * w for b, w in zip(bias, noise))


def _due(t_s: float, index: int, rate_hz: float) -> bool:
    return t_s + _TIME_EPS_S >= index / rate_hz


def sensors_step(state: SensorState, chi, acc_enu, t_s: float, dt_s: float, params: SensorParams,
                 c: Coefficients) -> tuple[SensorState, Readings]:
    """Measure the true state chi of (7) and world acceleration acc_enu at time t_s (s)."""
    w, block = _draw(state)
    phi, theta, psi = chi[6], chi[8], chi[10]
    r = rotation_matrix(phi, theta, psi)
    # IMU: biases move first, then the sample (gazebo_imu_plugin.cpp order).
    gyro_bias = gauss_markov_step(state.gyro_bias, w[6:9], dt_s, params.gyro_bias_random_walk_rad_s2_sqrt_hz,
                                  params.gyro_bias_correlation_time_s)
    accel_bias = gauss_markov_step(state.accel_bias, w[9:12], dt_s, params.accel_bias_random_walk_m_s3_sqrt_hz,
                                   params.accel_bias_correlation_time_s)
    sigma_g = params.gyro_noise_density_rad_s_sqrt_hz / math.sqrt(dt_s)
    sigma_a = params.accel_noise_density_m_s2_sqrt_hz / math.sqrt(dt_s)
    rates = body_rates_from_euler_rates(phi, theta, chi[7], chi[9], chi[11])       # T^-1 Theta' (3)
    force = world_to_body(r, (acc_enu[0], acc_enu[1], acc_enu[2] + c.gravity))   # R^T (a + g e3)
    gyro = tuple(x + b + b0 + sigma_g * n for x, b, b0, n in zip(rates, gyro_bias, state.gyro_bias_on, w[0:3]))
    accel = tuple(x + b + b0 + sigma_a * n for x, b, b0, n in zip(force, accel_bias, state.accel_bias_on, w[3:6]))
    baro = mag = None
    baro_next, mag_next, gnss_next = state.baro_next, state.mag_next, state.gnss_next
    if _due(t_s, baro_next, params.baro_rate_hz):
        baro, baro_next = chi[4] + params.baro_noise_m * w[12], baro_next + 1
    if _due(t_s, mag_next, params.mag_rate_hz):
        field = world_to_body(r, MAG_FIELD_ENU_GAUSS)
        mag, mag_next = tuple(f + params.mag_noise_gauss * n for f, n in zip(field, w[13:16])), mag_next + 1
    gnss_bias, pending = state.gnss_bias, state.gnss_pending
    if _due(t_s, gnss_next, params.gnss_rate_hz):
        period = 1.0 / params.gnss_rate_hz
        sigmas = (params.gnss_pos_bias_m, params.gnss_pos_bias_m, params.gnss_alt_bias_m)
        keep = math.exp(-period / params.gnss_bias_correlation_time_s)
        step_std = math.sqrt(1.0 - keep * keep)                   # stationary std sigma: b' = k b + s sqrt(1-k^2) w
        gnss_bias = tuple(keep * b + s * step_std * n for b, s, n in zip(gnss_bias, sigmas, w[22:25]))
        pn = (params.gnss_pos_noise_m, params.gnss_pos_noise_m, params.gnss_alt_noise_m)
        vn = (params.gnss_vel_noise_m_s, params.gnss_vel_noise_m_s, params.gnss_vvel_noise_m_s)
        pos = tuple(x + b + s * n for x, b, s, n in zip((chi[0], chi[2], chi[4]), gnss_bias, pn, w[16:19]))
        vel = tuple(x + s * n for x, s, n in zip((chi[1], chi[3], chi[5]), vn, w[19:22]))
        pending = pending + ((t_s + params.gnss_latency_s, GnssFix(pos, vel, t_s)),)
        gnss_next += 1
    gnss = None
    if pending and pending[0][0] <= t_s + _TIME_EPS_S:           # the oldest due fix; one per step
        gnss, pending = pending[0][1], pending[1:]
    new = SensorState(state.seed, state.step + 1, block, gyro_bias, accel_bias, state.gyro_bias_on,
                      state.accel_bias_on, gnss_bias, baro_next, mag_next, gnss_next, pending)
    return new, Readings(t_s, gyro, accel, baro, mag, gnss)
