"""The navigation commands (COMMAND_LONG / COMMAND_INT) into the vehicle's modes, as PX4's
commander and navigator take them (commander/Commander.cpp handle_command, navigator_main.cpp):

    DO_REPOSITION (192)        AUTO.LOITER at lat/lon/alt (AMSL), param1 ground speed, param4 yaw
    DO_ORBIT (34)              radius (sign: direction), velocity, yaw behaviour, centre lat/lon/alt
    NAV_RETURN_TO_LAUNCH (20)  AUTO.RTL
    DO_CHANGE_SPEED (178)      param1 speed type, param2 speed (-1 unchanged, -2 default)
    MISSION_START (300)        AUTO.MISSION
    DO_SET_MISSION_CURRENT (224)  the mission's current item (param1), DO_JUMP counters reset (param2)
    DO_SET_HOME (179)          home at the current position (param1 1) or at param5-7 lat/lon/alt AMSL
    DO_SET_ROI_LOCATION (195)  the region of interest at param5-7 lat/lon/alt; DO_SET_ROI_NONE (197) none

Latitude and longitude arrive in degrees: COMMAND_INT's x, y (degE7) divided as PX4's
mavlink_receiver does (INT32_MAX: not given, NaN). Also MANUAL_CONTROL (the stick modes) and the
POSITION_TARGET_LOCAL_NED a navigation mode flies.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from flightcore import frames
from flightlink.px4_streams import NAV_TARGET_HZ
from flightlink.px4modes import Mode
from sitl.mav import telemetry
from sitl.mav.sentinels import INT16_MAX
from sitl.vehicle import commander as cm

NAV_COMMANDS = (mavlink.MAV_CMD_DO_REPOSITION, mavlink.MAV_CMD_DO_ORBIT, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_MISSION_START, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
                mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_CMD_DO_SET_ROI_LOCATION, mavlink.MAV_CMD_DO_SET_ROI_NONE)


def _target_enu(v, lat: float, lon: float, alt_amsl: float) -> tuple:
    """The command's point in the vehicle's ENU frame; NaN where a coordinate is not given."""
    h = v.config.home
    # the local frame's geodetic origin is SIM_HOME: GLOBAL_POSITION_INT is enu_to_geodetic(pos) about
    # it (state_snapshot.py), so a point converts about it as it is, not shifted by the spawn point
    # (home_enu); PX4 projects about its local frame's reference the same way (map_projection_project)
    if math.isfinite(lat) and math.isfinite(lon):
        e, n, _ = frames.geodetic_to_enu(lat, lon, 0.0, h.lat_deg, h.lon_deg, 0.0)
    else:
        e = n = math.nan
    up = alt_amsl - h.alt_m if math.isfinite(alt_amsl) else math.nan
    return (e, n, up)


def nav_command(v, command: int, p: tuple) -> int:
    if command == mavlink.MAV_CMD_DO_REPOSITION:
        speed = p[0] if math.isfinite(p[0]) and p[0] > 0.0 else None
        yaw = math.pi / 2 - p[3] if math.isfinite(p[3]) else math.nan       # NED yaw -> ENU
        return v.reposition(_target_enu(v, p[4], p[5], p[6]), yaw, speed)
    if command == mavlink.MAV_CMD_DO_ORBIT:
        yaw_behaviour = int(p[2]) if math.isfinite(p[2]) and 0 <= p[2] <= 4 else 0
        return v.orbit(_target_enu(v, p[4], p[5], p[6]), p[0], p[1], yaw_behaviour)
    if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return v.set_mode(Mode.RTL)
    if command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return cm.DENIED
        return v.change_speed(int(p[0]), p[1])
    if command == mavlink.MAV_CMD_MISSION_START:
        return v.set_mode(Mode.MISSION)
    if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
        # PX4 navigator_main.cpp: param1 the item (-1: keep it), param2 a MAV_BOOL (reset the DO_JUMP
        # counters); anything else DENIED
        if not (math.isfinite(p[0]) and p[0] >= -1 and p[1] in (0.0, 1.0)):
            return cm.DENIED
        return v.set_mission_current(int(p[0]), p[1] == 1.0)
    if command == mavlink.MAV_CMD_DO_SET_HOME:
        # PX4 Commander.cpp: param1 > 0.5 the current position (HomePosition::setHomePosition), else
        # param5-7, each finite or DENIED (setManually); RTL returns there, HOME_POSITION says it
        if p[0] > 0.5:
            return v.set_home(v.pos)
        target = _target_enu(v, p[4], p[5], p[6])
        return v.set_home(target) if all(map(math.isfinite, target)) else cm.DENIED
    if command == mavlink.MAV_CMD_DO_SET_ROI_LOCATION:
        # PX4 navigator_main.cpp: _vroi = ROI_LOCATION at param5-7, ACCEPTED; a point without a
        # latitude or longitude gives no heading here, so DENIED
        target = _target_enu(v, p[4], p[5], p[6])
        return v.set_roi(target) if math.isfinite(target[0]) else cm.DENIED
    if command == mavlink.MAV_CMD_DO_SET_ROI_NONE:
        return v.set_roi(None)
    return cm.UNSUPPORTED


def manual_control(ep, msg) -> None:
    """MANUAL_CONTROL: x, y, r in -1000..1000, z (throttle) 0..1000, as PX4's mavlink_receiver."""
    if msg.target != ep.vehicle.sysid:
        ep.counters["other_system"] += 1
        return
    # MAVLink: INT16_MAX marks an axis not given (centred here); anything else beyond +-1000 is
    # malformed, dropped and counted (a stick input it was not would arm the stick-loss failsafe)
    raw = (msg.x, msg.y, msg.z, msg.r)
    if any(abs(v) > 1000 and v != INT16_MAX for v in raw):
        ep.counters["ignored"] += 1
        return
    x, y, z, r = (c if v == INT16_MAX else v / 1000.0 for v, c in zip(raw, (0.0, 0.0, 0.5, 0.0)))
    ep.vehicle.manual_control(x, y, max(0.0, z), r)


def nav_target_due(ep) -> float:
    """When the next POSITION_TARGET_LOCAL_NED is due (inf: no navigation mode flies)."""
    if ep.vehicle.nav_setpoint is None:
        return math.inf
    return min(ep.nav_target_next.values())


def send_nav_target(ep, now: float, links) -> None:
    """POSITION_TARGET_LOCAL_NED at its link mode's rate while a navigation mode flies a setpoint."""
    sp = ep.vehicle.nav_setpoint
    if sp is None:
        return
    for link in links:
        hz = NAV_TARGET_HZ.get(ep.modes[link][1], 0.0)
        if hz <= 0.0 or now < ep.nav_target_next[link]:
            continue
        ep.nav_target_next[link] = now + 1.0 / hz
        link.send(telemetry.position_target_local_ned(link.mav, round(now * 1000.0), sp, ep.vehicle.nav_yaw_sp))
