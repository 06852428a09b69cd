"""The px4_msgs messages of one vehicle at one instant, as dicts for flightlink/px4zenoh/cdr.py,
built from its telemetry Snapshot (sitl/vehicle/state_snapshot.py: already NED/FRD, the frames
PX4's uORB topics use; no frame conversion here) and its commander state. The numbers are the ones
its MAVLink ODOMETRY, ATTITUDE and LOCAL_POSITION_NED of the same instant carry.

Timestamps are PX4's: microseconds since boot (hrt_absolute_time), i.e. the simulation clock, so
in lockstep they follow the fleet's clock as PX4's do. Constants come from the shipped .msg texts."""
from __future__ import annotations

import math

from flightcore import frames
from flightlink.px4modes import Mode
from flightlink.px4zenoh import msgdef, nav_state
from sitl.vehicle import commander as cm
from sitl.vehicle.manual_control_loss import STICK_MODES
from sitl.vehicle.sensors import GPS_FIX, GPS_NO_FIX
from sitl.zenoh.setpoint_triplet import position_setpoint_triplet, triplet_key

INF, NAN = math.inf, math.nan
_ODOM = msgdef.load("VehicleOdometry").constants
_STATUS = msgdef.load("VehicleStatus").constants
SOURCE_PROTOCOL_MAVLINK = int(msgdef.load("TimesyncStatus").constants["SOURCE_PROTOCOL_MAVLINK"])
_MANUAL = msgdef.load("ManualControlSetpoint").constants
SOURCE_MAVLINK_0, SOURCE_MAVLINK_5 = int(_MANUAL["SOURCE_MAVLINK_0"]), int(_MANUAL["SOURCE_MAVLINK_5"])
# PX4 DeviceId (src/lib/drivers/device/Device.hpp): devtype << 16 | address << 8 | bus << 3 | bus type;
# SensorGpsSim's: DeviceBusType_SIMULATION (4), bus 0, address 0, DRV_GPS_DEVTYPE_SIM (0xAF, drv_sensor.h)
GPS_DEVICE_ID = 0xAF << 16 | 4

MAV_TYPE_QUADROTOR = 2
STICK_MODES_MASK = sum(1 << nav_state.IDS[m] for m in STICK_MODES if m in nav_state.IDS)   # mode_req_manual_control
IMU_DT_US = 10_000          # the samples are the 100 Hz frame's (integral over one frame)


def vehicle_odometry(s) -> dict:
    return {"timestamp": s.time_usec, "timestamp_sample": s.time_usec,
            "pose_frame": int(_ODOM["POSE_FRAME_NED"]), "position": s.pos_ned_m, "q": s.q_ned_frd,
            "velocity_frame": int(_ODOM["VELOCITY_FRAME_NED"]), "velocity": s.vel_ned_m_s,
            "angular_velocity": s.rates_frd_rad_s, "position_variance": (0.0, 0.0, 0.0),
            "orientation_variance": (0.0, 0.0, 0.0), "velocity_variance": (0.0, 0.0, 0.0),
            "reset_counter": 0, "quality": 0}


def vehicle_attitude(s) -> dict:
    return {"timestamp": s.time_usec, "timestamp_sample": s.time_usec, "q": s.q_ned_frd,
            "delta_q_reset": (0.0, 0.0, 0.0, 0.0), "quat_reset_counter": 0}


def vehicle_local_position(s) -> dict:
    vehicle = s.v
    x, y, z = s.pos_ned_m
    vx, vy, vz = s.vel_ned_m_s
    ax, ay, az = frames.enu_to_ned(vehicle.acc)
    lat, lon, alt = s.home
    return {"timestamp": s.time_usec, "timestamp_sample": s.time_usec,
            "xy_valid": True, "z_valid": True, "v_xy_valid": True, "v_z_valid": True,
            "x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz, "z_deriv": vz,
            "ax": ax, "ay": ay, "az": az, "heading": s.euler_ned_rad[2], "unaided_heading": NAN,
            "heading_good_for_control": True, "xy_global": True, "z_global": True,
            "ref_timestamp": 0, "ref_lat": lat, "ref_lon": lon, "ref_alt": alt,
            "dist_bottom_valid": True, "dist_bottom": max(0.0, s.rel_alt_m),
            "eph": 0.0, "epv": 0.0, "evh": 0.0, "evv": 0.0,
            "vxy_max": INF, "vz_max": INF, "hagl_min": INF, "hagl_max_z": INF, "hagl_max_xy": INF}


def sensor_combined(s) -> dict:
    return {"timestamp": s.time_usec, "gyro_rad": s.gyro_frd_rad_s, "gyro_integral_dt": IMU_DT_US,
            "accelerometer_m_s2": s.specific_force_frd_m_s2, "accelerometer_integral_dt": IMU_DT_US}


def status_key(vehicle) -> tuple:
    """What a VehicleStatus (and VehicleControlMode, FailsafeFlags) says that PX4 publishes at once
    when it changes (Commander.cpp)."""
    c = vehicle.commander
    return c.armed, c.mode, c.failsafe, vehicle.offboard_is_position, vehicle.stick_watch.lost


def land_key(vehicle) -> tuple:
    return (vehicle.plant_state.landed,)


def _fusing(vehicle) -> tuple:
    """(GNSS fused, GNSS fault, in air, at rest): what EKF2's control status says of this vehicle's
    estimator (sitl/vehicle/onboard_estimator.py; an ideal vehicle's is a healthy EKF2 fusing all)."""
    ob = vehicle.onboard
    gnss = ob is None or (ob.fallback is None and ob.gnss_failure != "off")   # fused until a fault, if fixes come
    landed = vehicle.plant_state.landed
    return gnss, ob is not None and ob.fallback is not None, not landed, landed and not vehicle.commander.armed


CHANGE_KEYS = {"vehicle_status": status_key, "vehicle_control_mode": status_key, "failsafe_flags": status_key,
               "vehicle_land_detected": land_key, "estimator_status_flags": _fusing,
               "position_setpoint_triplet": triplet_key}


def vehicle_status(s) -> dict:
    vehicle = s.v
    c = vehicle.commander
    nav = nav_state.IDS[c.mode]
    intended = vehicle.stick_watch.user_mode if c.failsafe == "manual_control" else None   # the mode it replaced
    armed_us = int(round(c.armed_at_s * 1e6)) if c.armed and c.armed_at_s is not None else 0
    return {"timestamp": s.time_usec, "armed_time": armed_us, "takeoff_time": armed_us if c.took_off else 0,
            "arming_state": nav_state.ARMED if c.armed else nav_state.DISARMED,
            "nav_state_timestamp": s.time_usec, "nav_state_user_intention": nav if intended is None else nav_state.IDS[intended], "nav_state": nav,
            "valid_nav_states_mask": nav_state.MASK, "can_set_nav_states_mask": nav_state.MASK,
            "vehicle_type": int(_STATUS["VEHICLE_TYPE_ROTARY_WING"]), "failsafe": c.failsafe is not None,
            "system_type": MAV_TYPE_QUADROTOR, "system_id": vehicle.sysid, "component_id": 1,
            "safety_off": True, "power_input_valid": True, "pre_flight_checks_pass": s.estimator_healthy}


def vehicle_global_position(s) -> dict:
    alt = s.alt_amsl_m
    return {"timestamp": s.time_usec, "timestamp_sample": s.time_usec, "lat": s.lat_deg, "lon": s.lon_deg,
            "alt": alt, "alt_ellipsoid": alt, "lat_lon_valid": True, "alt_valid": True,
            "terrain_alt": s.home[2], "terrain_alt_valid": True}


def vehicle_land_detected(s) -> dict:
    state = s.landed_state
    landed = state == cm.LANDED_ON_GROUND
    return {"timestamp": s.time_usec, "ground_contact": landed, "maybe_landed": landed, "landed": landed,
            "in_descend": state == cm.LANDED_LANDING, "has_low_throttle": landed, "at_rest": landed,
            "close_to_ground_or_skipped_check": landed}


def vehicle_control_mode(s) -> dict:
    """PX4's control-mode flags of the mode flown (commander ModeUtil/control_mode.cpp)."""
    vehicle = s.v
    c = vehicle.commander
    offboard = c.mode is Mode.OFFBOARD
    auto = c.mode in (Mode.TAKEOFF, Mode.HOLD, Mode.MISSION, Mode.RTL, Mode.LAND)
    position = auto or c.mode in (Mode.POSCTL, Mode.ORBIT) or (offboard and vehicle.offboard_is_position)
    altitude = position or c.mode is Mode.ALTCTL
    return {"timestamp": s.time_usec, "flag_armed": c.armed, "flag_multicopter_position_control_enabled": position,
            "flag_control_manual_enabled": c.mode in (Mode.MANUAL, Mode.ALTCTL, Mode.POSCTL),
            "flag_control_auto_enabled": auto,
            "flag_control_offboard_enabled": offboard, "flag_control_position_enabled": position,
            "flag_control_velocity_enabled": position, "flag_control_altitude_enabled": altitude,
            "flag_control_climb_rate_enabled": altitude, "flag_control_acceleration_enabled": position,
            "flag_control_attitude_enabled": True, "flag_control_rates_enabled": True,
            "flag_control_allocation_enabled": True}


def failsafe_flags(s) -> dict:
    vehicle = s.v
    c = vehicle.commander
    no_estimate = not s.estimator_healthy
    return {"timestamp": s.time_usec, "mode_req_offboard_signal": 1 << nav_state.IDS[Mode.OFFBOARD],
            "local_position_invalid": no_estimate, "local_velocity_invalid": no_estimate,
            "global_position_invalid": no_estimate, "local_altitude_invalid": no_estimate,
            "offboard_control_signal_lost": c.failsafe == "offboard",
            "mode_req_manual_control": STICK_MODES_MASK, "manual_control_signal_lost": vehicle.stick_watch.lost}


def battery_status(s) -> dict:
    p = s.v.config.battery
    v = s.battery_v
    cells = tuple(v / p.cells if i < p.cells else 0.0 for i in range(14))
    return {"timestamp": s.time_usec, "connected": True, "voltage_v": v, "current_a": s.battery_a,
            "current_average_a": s.battery_a, "discharged_mah": s.battery_consumed_mah,
            "remaining": s.battery_remaining, "scale": 1.0, "time_remaining_s": NAN, "temperature": NAN,
            "cell_count": p.cells, "capacity": int(p.capacity_mah), "voltage_cell_v": cells,
            "nominal_voltage": p.cells * 3.7, "internal_resistance_estimate": p.internal_resistance_ohm}


def home_position(s) -> dict:
    lat, lon, alt = s.home
    x, y, z = s.home_ned_m
    return {"timestamp": s.time_usec, "lat": lat, "lon": lon, "alt": alt, "x": x, "y": y, "z": z,
            "yaw": NAN, "roll": NAN, "pitch": NAN, "valid_alt": True, "valid_hpos": True, "valid_lpos": True,
            "update_count": 1}


def vehicle_command_ack(time_usec: int, command: int, result: int, source_system: int, source_component: int) -> dict:
    """The ack of one vehicle_command (result: MAV_RESULT, which VEHICLE_CMD_RESULT_* mirrors), to its sender."""
    return {"timestamp": time_usec, "command": command, "result": result, "target_system": source_system,
            "target_component": source_component, "from_external": False}


def timesync_status(time_usec: int, sample) -> dict:
    """One TIMESYNC answer (flightlink/timesync.py TimesyncSample), from the MAVLink synchroniser."""
    return {"timestamp": time_usec, "source_protocol": SOURCE_PROTOCOL_MAVLINK,
            "remote_timestamp": sample.remote_timestamp_us, "observed_offset": sample.observed_offset_us,
            "estimated_offset": sample.estimated_offset_us, "round_trip_time": sample.round_trip_time_us}


def vehicle_gps_position(s) -> dict:
    """The receiver's last fix (GPS_RAW_INT's), as PX4's SensorGpsSim publishes it."""
    lat, lon, alt, vn, ve = s.gps_fix
    vd = s.gps_vel_down_m_s
    good = s.gps_fix_valid            # a garbage fix is NaN throughout, its vertical velocity too
    r = GPS_FIX if good else GPS_NO_FIX
    if not good:
        lat = lon = alt = vn = ve = vd = 0.0
    return {"timestamp": s.time_usec, "timestamp_sample": s.gps_sample_usec, "device_id": GPS_DEVICE_ID,
            "latitude_deg": lat, "longitude_deg": lon, "altitude_msl_m": alt, "altitude_ellipsoid_m": alt,
            "s_variance_m_s": r.s_variance_m_s, "c_variance_rad": r.c_variance_rad, "fix_type": r.fix_type,
            "eph": r.eph_m, "epv": r.epv_m, "hdop": r.hdop, "vdop": r.vdop,
            "vel_m_s": math.hypot(vn, ve), "vel_n_m_s": vn, "vel_e_m_s": ve, "vel_d_m_s": vd,
            "cog_rad": math.atan2(ve, vn), "vel_ned_valid": good, "satellites_used": r.satellites_used,
            "heading": NAN, "heading_offset": NAN}


def estimator_status_flags(s) -> dict:
    """EKF2's control status bits for what the estimator fuses: tilt and yaw aligned, GNSS position and
    velocity (until a GNSS fault: the GNSS-less fallback), baro height, GNSS height with EKF2_HGT_REF 1,
    the magnetometer's heading; in air / at rest from the land detector."""
    vehicle = s.v
    gnss, fault, in_air, at_rest = _fusing(vehicle)
    return {"timestamp": s.time_usec, "timestamp_sample": s.time_usec, "cs_tilt_align": True, "cs_yaw_align": True,
            "cs_gnss_pos": gnss, "cs_gnss_vel": gnss, "cs_gps_hgt": gnss and vehicle.config.ekf.height_ref == 1,
            "cs_baro_hgt": True, "cs_mag_hdg": True, "cs_in_air": in_air, "cs_vehicle_at_rest": at_rest,
            "cs_gnss_fault": fault, "cs_inertial_dead_reckoning": fault}


def is_mavlink_source(source: int) -> bool:
    """ManualControlSelector isMavlink: SOURCE_MAVLINK_0..5."""
    return SOURCE_MAVLINK_0 <= source <= SOURCE_MAVLINK_5


def manual_control_setpoint(time_usec: int, sticks, source: int, valid: bool) -> dict:
    """The stick input taken (flightcore/mission/tasks.py Sticks: MANUAL_CONTROL's x forward, y right,
    z throttle 0..1, r yaw) as PX4's manual_control_setpoint: roll = y, pitch = x, yaw = r,
    throttle = 2 z - 1 (mavlink_receiver.cpp handle_message_manual_control)."""
    return {"timestamp": time_usec, "timestamp_sample": int(round(sticks.t * 1e6)), "valid": valid,
            "data_source": source, "roll": sticks.y, "pitch": sticks.x, "yaw": sticks.r,
            "throttle": 2.0 * sticks.z - 1.0, "flaps": NAN, "aux1": NAN, "aux2": NAN, "aux3": NAN, "aux4": NAN,
            "aux5": NAN, "aux6": NAN}


BUILDERS = {"vehicle_odometry": vehicle_odometry, "vehicle_attitude": vehicle_attitude,
            "vehicle_local_position": vehicle_local_position, "sensor_combined": sensor_combined,
            "vehicle_status": vehicle_status, "vehicle_global_position": vehicle_global_position,
            "vehicle_land_detected": vehicle_land_detected, "vehicle_control_mode": vehicle_control_mode,
            "failsafe_flags": failsafe_flags, "battery_status": battery_status, "home_position": home_position,
            "vehicle_gps_position": vehicle_gps_position, "estimator_status_flags": estimator_status_flags,
            "position_setpoint_triplet": position_setpoint_triplet}
