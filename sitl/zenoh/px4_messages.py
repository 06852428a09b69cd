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

INF, NAN = math.inf, math.nan
_ODOM = msgdef.load("VehicleOdometry").constants
_STATUS = msgdef.load("VehicleStatus").constants
SOURCE_PROTOCOL_MAVLINK = int(msgdef.load("TimesyncStatus").constants["SOURCE_PROTOCOL_MAVLINK"])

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


CHANGE_KEYS = {"vehicle_status": status_key, "vehicle_control_mode": status_key, "failsafe_flags": status_key,
               "vehicle_land_detected": land_key}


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


BUILDERS = {"vehicle_odometry": vehicle_odometry, "vehicle_attitude": vehicle_attitude,
            "vehicle_local_position": vehicle_local_position, "sensor_combined": sensor_combined,
            "vehicle_status": vehicle_status, "vehicle_global_position": vehicle_global_position,
            "vehicle_land_detected": vehicle_land_detected, "vehicle_control_mode": vehicle_control_mode,
            "failsafe_flags": failsafe_flags, "battery_status": battery_status, "home_position": home_position}
