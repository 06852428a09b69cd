"""Telemetry values of a vehicle at one instant, already in MAVLink's frames and units.

Pure: computed from the vehicle's physics and commander state through sitl/frames.py (the only
place frames are converted); the MAVLink adapter only packs these numbers.
"""
from __future__ import annotations

import math
import time
from typing import NamedTuple

from sitl import frames
from sitl.commander import landed_state
from sitl.px4modes import STATE_ACTIVE, STATE_CRITICAL, STATE_STANDBY, base_mode
from sitl.sensors import battery_remaining, battery_voltage, imu, pressure_pa


class Snapshot(NamedTuple):
    time_boot_ms: int
    time_usec: int
    time_unix_usec: int
    pos_ned_m: tuple
    vel_ned_m_s: tuple
    euler_ned_rad: tuple            # roll, pitch, yaw of FRD in NED
    q_ned_frd: tuple                # w, x, y, z
    rates_frd_rad_s: tuple
    vel_frd_m_s: tuple              # velocity in the body frame (ODOMETRY)
    specific_force_frd_m_s2: tuple
    mag_frd_gauss: tuple
    abs_pressure_hpa: float
    pressure_alt_m: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    rel_alt_m: float
    heading_deg: float
    armed: bool
    custom_mode: int
    base_mode: int
    system_status: int
    landed_state: int
    battery_v: float
    battery_a: float
    battery_remaining: float        # 0..1
    battery_consumed_mah: float
    q_target_ned_frd: tuple
    rates_target_frd_rad_s: tuple
    thrust_target: float            # normalized 0..1
    home: tuple                     # lat, lon, alt of home (the spawn point)
    home_ned_m: tuple               # home in the local frame


def take(vehicle) -> Snapshot:
    chi, ps, cfg = vehicle.chi, vehicle.plant_state, vehicle.config
    phi, theta, psi = chi[6], chi[8], chi[10]
    pos_enu, vel_enu = vehicle.pos, vehicle.vel
    q_ned = frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(phi, theta, psi))
    r = frames.rotation_matrix(phi, theta, psi)
    vel_flu = tuple(r[0][i] * vel_enu[0] + r[1][i] * vel_enu[1] + r[2][i] * vel_enu[2] for i in range(3))
    meas = imu(chi, ps.acc, vehicle.c.gravity)
    home = cfg.home
    lat, lon, alt = frames.enu_to_geodetic(pos_enu, home.lat_deg, home.lon_deg, home.alt_m)
    ref = vehicle.reference
    q_target = frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(*ref.angles))
    rates_target = frames.flu_to_frd(frames.body_rates_from_euler_rates(ref.angles[0], ref.angles[1], *ref.rates))
    state = vehicle.commander
    status = STATE_CRITICAL if state.failsafe else (STATE_ACTIVE if state.armed else STATE_STANDBY)
    euler = frames.euler_enu_to_ned(phi, theta, psi)
    t_us = int(vehicle.t * 1e6)
    return Snapshot(
        time_boot_ms=t_us // 1000, time_usec=t_us, time_unix_usec=int(time.time() * 1e6),
        pos_ned_m=frames.enu_to_ned(pos_enu), vel_ned_m_s=frames.enu_to_ned(vel_enu), euler_ned_rad=euler,
        q_ned_frd=q_ned, rates_frd_rad_s=frames.flu_to_frd(meas.rates_flu_rad_s),
        vel_frd_m_s=frames.flu_to_frd(vel_flu),
        specific_force_frd_m_s2=frames.flu_to_frd(meas.specific_force_flu_m_s2),
        mag_frd_gauss=frames.flu_to_frd(meas.mag_flu_gauss),
        abs_pressure_hpa=pressure_pa(alt) / 100.0, pressure_alt_m=alt,
        lat_deg=lat, lon_deg=lon, alt_amsl_m=alt, rel_alt_m=pos_enu[2],
        heading_deg=math.degrees(euler[2]) % 360.0,
        armed=state.armed, custom_mode=state.mode.custom_mode, base_mode=base_mode(state.mode, state.armed),
        system_status=status, landed_state=landed_state(state, vehicle.situation()),
        battery_v=battery_voltage(vehicle.battery, cfg.battery), battery_a=vehicle.battery.current_a,
        battery_remaining=battery_remaining(vehicle.battery, cfg.battery),
        battery_consumed_mah=vehicle.battery.consumed_mah,
        q_target_ned_frd=q_target, rates_target_frd_rad_s=rates_target,
        thrust_target=min(1.0, vehicle.thrust_cmd_n / cfg.thrust.max_thrust_n),
        home=frames.enu_to_geodetic(vehicle.home_enu, home.lat_deg, home.lon_deg, home.alt_m),
        home_ned_m=frames.enu_to_ned(vehicle.home_enu))
