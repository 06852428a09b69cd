"""MAVLink encoders of the telemetry streams: pack the numbers of a Snapshot (sitl/vehicle/state_snapshot.py),
which are already in NED/FRD and MAVLink units. No frame conversion happens here."""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from flightcore import frames
from sitl.mav.sentinels import UINT16_MAX
from sitl.vehicle.sensors import GPS_FIX

NAN = float("nan")
# SYS_STATUS sensor bits present / enabled / healthy
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL |
           mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE |
           mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL |
           mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION |
           mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL |
           mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mavlink.MAV_SYS_STATUS_AHRS |
           mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
AHRS_BIT = mavlink.MAV_SYS_STATUS_AHRS          # cleared in the health after an estimator fault (PX4)
IMU_FIELDS = 0b1_1111_1111_1111      # acc, gyro, mag, abs/diff pressure, pressure alt, temperature


def _deg7(v: float) -> int:
    return int(round(v * 1e7))


def heartbeat(mav, s):
    return mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, s.base_mode, s.custom_mode,
                                s.system_status, 3)


def attitude(mav, s):
    return mav.attitude_encode(s.time_boot_ms, *s.euler_ned_rad, *s.rates_frd_rad_s)


def attitude_quaternion(mav, s):
    return mav.attitude_quaternion_encode(s.time_boot_ms, *s.q_ned_frd, *s.rates_frd_rad_s, [0.0, 0.0, 0.0, 0.0])


def local_position_ned(mav, s):
    return mav.local_position_ned_encode(s.time_boot_ms, *s.pos_ned_m, *s.vel_ned_m_s)


def global_position_int(mav, s):
    vn, ve, vd = s.vel_ned_m_s
    return mav.global_position_int_encode(s.time_boot_ms, _deg7(s.lat_deg), _deg7(s.lon_deg),
                                          int(round(s.alt_amsl_m * 1000)), int(round(s.rel_alt_m * 1000)),
                                          int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)),
                                          int(round(s.heading_deg * 100)) % 36000)


def highres_imu(mav, s):
    return mav.highres_imu_encode(s.time_usec, *s.specific_force_frd_m_s2, *s.gyro_frd_rad_s, *s.mag_frd_gauss,
                                  s.abs_pressure_hpa, 0.0, s.pressure_alt_m, 25.0, IMU_FIELDS, 0)


def odometry(mav, s):
    cov = [NAN] + [0.0] * 20
    return mav.odometry_encode(s.time_usec, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
                               *s.pos_ned_m, list(s.q_ned_frd), *s.vel_frd_m_s, *s.rates_frd_rad_s, cov, cov,
                               0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)


def sys_status(mav, s):
    health = SENSORS if s.estimator_healthy else SENSORS & ~AHRS_BIT
    return mav.sys_status_encode(SENSORS, SENSORS, health, 0, int(s.battery_v * 1000), int(s.battery_a * 100),
                                 int(round(s.battery_remaining * 100)), 0, 0, 0, 0, 0, 0)


def extended_sys_state(mav, s):
    return mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, s.landed_state)


def home_position(mav, s):
    lat, lon, alt = s.home
    return mav.home_position_encode(_deg7(lat), _deg7(lon), int(round(alt * 1000)), *s.home_ned_m,
                                    [1.0, 0.0, 0.0, 0.0], NAN, NAN, NAN, s.time_usec)


def attitude_target(mav, s):
    return mav.attitude_target_encode(s.time_boot_ms, 0, list(s.q_target_ned_frd), *s.rates_target_frd_rad_s,
                                      s.thrust_target)


def battery_status(mav, s):
    cells = [UINT16_MAX] * 10
    cells[0] = min(UINT16_MAX - 1, int(s.battery_v * 1000))
    return mav.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 2500,
                                     cells, int(s.battery_a * 100), int(s.battery_consumed_mah), -1,
                                     int(round(s.battery_remaining * 100)), 0, mavlink.MAV_BATTERY_CHARGE_STATE_OK,
                                     [0, 0, 0, 0], 0, 0)


def system_time(mav, s):
    return mav.system_time_encode(s.time_unix_usec, s.time_boot_ms)


def timesync_request(mav, s):
    """PX4's TIMESYNC stream: a request (tc1 = 0) stamped with the boot time in ns (streams/TIMESYNC.hpp)."""
    return mav.timesync_encode(0, s.time_usec * 1000)


def vfr_hud(mav, s):
    vn, ve, vd = s.vel_ned_m_s
    return mav.vfr_hud_encode(0.0, math.hypot(vn, ve), int(s.heading_deg) % 360, int(round(s.thrust_target * 100)),
                              s.alt_amsl_m, -vd)


def gps_raw_int(mav, s):
    lat, lon, alt, vn, ve = s.gps_fix
    if not s.gps_fix_valid:      # a garbage fix (failure injection)
        return mav.gps_raw_int_encode(s.time_usec, mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, UINT16_MAX, UINT16_MAX,
                                      UINT16_MAX, UINT16_MAX, 0)
    r = GPS_FIX
    return mav.gps_raw_int_encode(s.time_usec, mavlink.GPS_FIX_TYPE_3D_FIX, _deg7(lat), _deg7(lon),
                                  int(round(alt * 1000)), round(r.hdop * 100), round(r.vdop * 100),
                                  int(math.hypot(vn, ve) * 100), int(math.degrees(math.atan2(ve, vn)) * 100) % 36000,
                                  r.satellites_used)


def position_target_local_ned(mav, time_boot_ms: int, sp, yaw_enu: float, yaw_rate_enu: float = 0.0):
    """The setpoint the position controller tracks (ENU -> NED); a NaN component (not controlled) is
    sent NaN with its IGNORE bit set, as PX4's POSITION_TARGET_LOCAL_NED stream does."""
    pos, vel, acc = (frames.enu_to_ned(v) for v in sp)
    mask = 0
    for base, vec in ((0, pos), (3, vel), (6, acc)):
        for i, c in enumerate(vec):
            if not math.isfinite(c):
                mask |= 1 << (base + i)
    return mav.position_target_local_ned_encode(time_boot_ms, mavlink.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, *acc,
                                                math.pi / 2 - yaw_enu, -yaw_rate_enu)


def autopilot_version(mav, sysid: int):
    caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            # PX4 mavlink_main.cpp send_autopilot_capabilities: the mission protocol, both encodings, all types
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
    version = (1 << 24) | (15 << 16) | (0 << 8) | 255     # reported as PX4 v1.15.0 (official)
    return mav.autopilot_version_encode(caps, version, version, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x3185, 0x5740,
                                        0x5354540000000000 | sysid, [0] * 18)


ENCODERS = {
    "HEARTBEAT": heartbeat, "ATTITUDE": attitude, "ATTITUDE_QUATERNION": attitude_quaternion,
    "LOCAL_POSITION_NED": local_position_ned, "GLOBAL_POSITION_INT": global_position_int,
    "HIGHRES_IMU": highres_imu, "ODOMETRY": odometry, "SYS_STATUS": sys_status,
    "EXTENDED_SYS_STATE": extended_sys_state, "HOME_POSITION": home_position, "ATTITUDE_TARGET": attitude_target,
    "BATTERY_STATUS": battery_status, "SYSTEM_TIME": system_time, "VFR_HUD": vfr_hud, "GPS_RAW_INT": gps_raw_int,
    "TIMESYNC": timesync_request,
}
MESSAGE_IDS = {name: getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in ENCODERS}
NAMES_BY_ID = {v: k for k, v in MESSAGE_IDS.items()}
