"""Sensor models of the vehicle, from the physics state: IMU, magnetometer, barometer, battery.

Ideal (noise-free) measurements, so telemetry is exactly consistent with the physics state; the
frame conversions to FRD/NED happen in flightcore/frames.py at the MAVLink boundary.
"""
from __future__ import annotations

from typing import NamedTuple

from flightcore.frames import body_rates_from_euler_rates, rotation_matrix
from sitl.onboard_params import BatteryParams

# Earth field at the PX4 SITL home (Zurich), ENU, gauss: 0.216 N, 0.0 E(ish), -0.423 down.
MAG_FIELD_ENU_GAUSS = (0.0045, 0.2163, -0.4237)
SEA_LEVEL_PA = 101325.0


class Imu(NamedTuple):
    specific_force_flu_m_s2: tuple     # accelerometer: R^T (a + g e3), FLU
    rates_flu_rad_s: tuple             # gyro: T^-1 Theta' of (3), FLU
    mag_flu_gauss: tuple


def imu(chi, acc_enu, gravity: float, r=None) -> Imu:
    """r: rotation_matrix(phi, theta, psi) of chi, if the caller has it already (telemetry does)."""
    phi, theta, psi = chi[6], chi[8], chi[10]
    if r is None:
        r = rotation_matrix(phi, theta, psi)
    f = (acc_enu[0], acc_enu[1], acc_enu[2] + gravity)
    body = tuple(r[0][i] * f[0] + r[1][i] * f[1] + r[2][i] * f[2] for i in range(3))
    m = MAG_FIELD_ENU_GAUSS
    mag = tuple(r[0][i] * m[0] + r[1][i] * m[1] + r[2][i] * m[2] for i in range(3))
    rates = body_rates_from_euler_rates(phi, theta, chi[7], chi[9], chi[11])
    return Imu(body, rates, mag)


def pressure_pa(altitude_amsl_m: float) -> float:
    """ISA troposphere."""
    return SEA_LEVEL_PA * (1.0 - 2.25577e-5 * altitude_amsl_m) ** 5.25588


class BatteryState(NamedTuple):
    consumed_mah: float = 0.0
    current_a: float = 0.0


def battery_step(state: BatteryState, thrust_n: float, hover_thrust_n: float, armed: bool, dt: float,
                 p: BatteryParams) -> BatteryState:
    """Current ~ (thrust / hover)^1.5 x hover current (momentum theory); integrates the charge."""
    if armed and thrust_n > 0.0:
        current = p.idle_current_a + p.hover_current_a * (thrust_n / hover_thrust_n) ** 1.5
    else:
        current = p.idle_current_a
    return BatteryState(state.consumed_mah + current * dt / 3.6, current)


def battery_remaining(state: BatteryState, p: BatteryParams) -> float:
    """Fraction 0..1 of the capacity left."""
    return max(0.0, 1.0 - state.consumed_mah / p.capacity_mah)


def battery_voltage(state: BatteryState, p: BatteryParams) -> float:
    """Pack voltage: linear in the charge left, less the internal-resistance drop."""
    cell = p.cell_empty_v + (p.cell_full_v - p.cell_empty_v) * battery_remaining(state, p)
    return max(0.0, p.cells * cell - p.internal_resistance_ohm * state.current_a)

