"""Sensor models of the vehicle, from the physics state: barometer and battery (the ideal IMU and
magnetometer are flightcore/sensors/ideal.py's).

Ideal (noise-free) measurements, so telemetry is exactly consistent with the physics state; the
frame conversions to FRD/NED happen in flightcore/frames.py at the MAVLink boundary.
"""
from __future__ import annotations

from typing import NamedTuple

from sitl.vehicle.params import BatteryParams

SEA_LEVEL_PA = 101325.0


class GpsReceiver(NamedTuple):
    """What the simulated receiver says of a fix beside its position and velocity (PX4
    src/modules/simulation/sensor_gps_sim/SensorGpsSim.cpp: a 3D fix; its "no fix" values after a
    garbage one). GPS_RAW_INT carries hdop/vdop x 100 (PX4's GPS_RAW_INT stream)."""
    fix_type: int = 3
    eph_m: float = 0.9
    epv_m: float = 1.78
    hdop: float = 0.7
    vdop: float = 1.1
    s_variance_m_s: float = 0.5
    c_variance_rad: float = 0.1
    satellites_used: int = 16


GPS_FIX = GpsReceiver()
GPS_NO_FIX = GpsReceiver(0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 0)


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

