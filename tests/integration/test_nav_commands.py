"""The navigation commands over real UDP MAVLink (pymavlink), as PX4 takes them: DO_REPOSITION as
COMMAND_INT (degE7), POSITION_TARGET_LOCAL_NED of the setpoint flown, DO_CHANGE_SPEED, MISSION_START
without a mission, ALTCTL from MANUAL_CONTROL and the sticks' loss, NAV_RETURN_TO_LAUNCH. Waits in vehicle time (the
telemetry's stamps); wall-clock numbers are timeouts only."""
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore.mission.items import INT32_MAX
from mavclient import NAN
from sitl_helpers import HOLD_MODE

HOME_LAT, HOME_LON, HOME_ALT = 47.397742, 8.545594, 488.0
RTL_MODE = (4 << 16) | (5 << 24)
ALTCTL = 2


def _command_int(c, command, *params, x=0, y=0, z=NAN, frame=mavlink.MAV_FRAME_GLOBAL_INT):
    p = list(params) + [NAN] * (4 - len(params))
    c.send(c.mav.command_int_encode(c.target, 1, frame, command, 0, 0, *p, x, y, z))
    return c.wait("COMMAND_ACK", 10, lambda m: m.command == command).result


def _param_set(c, name: str, value: float):
    c.send(c.mav.param_set_encode(c.target, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
    assert c.wait("PARAM_VALUE", 10, lambda m: m.param_id == name).param_value == pytest.approx(value)


def _hovering_at_5_m(vehicle):
    """A vehicle's client once it hovers 5 m up, RTL_RETURN_ALT 7 m and RTL_DESCEND_ALT 3 m."""
    _, _, c = vehicle()
    _param_set(c, "RTL_RETURN_ALT", 7.0)
    _param_set(c, "RTL_DESCEND_ALT", 3.0)
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED
    assert c.takeoff(HOME_ALT + 5.0) == mavlink.MAV_RESULT_ACCEPTED
    c.wait_text("Takeoff complete", 60)
    return c


def test_reposition_position_target_speed_altctl_and_rtl(vehicle):
    """GIVEN a vehicle hovering at 5 m
    WHEN DO_REPOSITION (COMMAND_INT, degE7) to 12 m east THEN ACCEPTED, AUTO.LOITER, it gets there, and
         POSITION_TARGET_LOCAL_NED (NED, position/velocity/acceleration all given) ends on the point;
    DO_CHANGE_SPEED ground 2 m/s ACCEPTED, climb speed UNSUPPORTED; MISSION_START with no mission
    TEMPORARILY_REJECTED with PX4's reason; ALTCTL refused without sticks, with full forward stick
    moves it east; the sticks stopped, the stick-loss failsafe holds; and NAV_RETURN_TO_LAUNCH then
    (RTL_RETURN_ALT 7 m) takes over, brings it home and disarms it there."""
    c = _hovering_at_5_m(vehicle)

    lat = HOME_LAT
    lon = HOME_LON + math.degrees(12.0 / (6371000.0 * math.cos(math.radians(HOME_LAT))))
    assert _command_int(c, mavlink.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, NAN, x=round(lat * 1e7),
                        y=round(lon * 1e7), z=HOME_ALT + 5.0) == mavlink.MAV_RESULT_ACCEPTED
    assert c.wait("HEARTBEAT", 10, lambda m: m.custom_mode == HOLD_MODE)
    c.wait("LOCAL_POSITION_NED", 60, lambda m: abs(m.y - 12.0) < 0.3 and abs(m.x) < 0.3 and abs(m.z + 5.0) < 0.3)
    # the trajectory's last metres close at j d / 2a (computeMaxSpeedFromDistance): about 2/3 of d per second
    tgt = c.wait("POSITION_TARGET_LOCAL_NED", 30, lambda m: abs(m.y - 12.0) < 0.05)
    assert tgt.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED and tgt.type_mask == 0
    assert (tgt.x, tgt.y, tgt.z) == pytest.approx((0.0, 12.0, -5.0), abs=0.05)
    assert all(math.isfinite(v) for v in (tgt.vx, tgt.vy, tgt.vz, tgt.afx, tgt.afy, tgt.afz))

    assert c.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0, -1) == mavlink.MAV_RESULT_ACCEPTED
    assert c.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 2, 1.0, -1) == mavlink.MAV_RESULT_UNSUPPORTED
    assert c.command(mavlink.MAV_CMD_MISSION_START, 0, 0) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    c.wait_text("Mission rejected: no mission", 10)

    # a stick mode cannot run without sticks (PX4 modeCheck.cpp "No manual control input")
    assert c.set_mode(ALTCTL) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    c.wait_text("Switching to Altitude is currently not available", 10)
    c.send(c.mav.manual_control_encode(c.target, 0, 0, 500, 0, 0))
    assert c.set_mode(ALTCTL) == mavlink.MAV_RESULT_ACCEPTED
    x0 = c.wait("LOCAL_POSITION_NED").y
    for _ in range(40):       # 2 s of full forward stick (MANUAL_CONTROL at 20 Hz); heading east
        c.send(c.mav.manual_control_encode(c.target, 1000, 0, 500, 0, 0))
        c.pump(0.05)
    c.send(c.mav.manual_control_encode(c.target, 0, 0, 500, 0, 0))
    assert c.wait("LOCAL_POSITION_NED").y - x0 > 1.0

    # the sticks stop: PX4's stick-loss failsafe (NAV_RCL_ACT 2, COM_RC_LOSS_T 0.5 s, COM_FAIL_ACT_T 5 s)
    # holds first, a failsafe in force (system status CRITICAL)
    c.wait_text("Manual control lost: Return in 5 seconds", 10)
    hb = c.wait("HEARTBEAT", 10, lambda m: m.custom_mode == HOLD_MODE)
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL
    # a mode change meanwhile is the user's takeover: the RTL asked for, no failsafe after it
    assert c.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    assert c.wait("HEARTBEAT", 10, lambda m: m.custom_mode == RTL_MODE and m.system_status == mavlink.MAV_STATE_ACTIVE)
    c.wait("HEARTBEAT", 180, lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert "Manual control lost: switching to Return" not in c.texts, c.texts
    lp = c.wait("LOCAL_POSITION_NED")
    assert math.hypot(lp.x, lp.y) < 0.5 and lp.z > -0.1


def _home_after_request(c):
    """HOME_POSITION asked for (REQUEST_MESSAGE) after the last command's ACK: the home then."""
    assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == 0
    return c.next_after_ack("HOME_POSITION")[0]


def test_set_home_moves_where_rtl_returns_and_lands(vehicle):
    """GIVEN a vehicle hovering 5 m over its spawn point
    WHEN DO_SET_HOME with param1 1 (the current position) THEN ACCEPTED and HOME_POSITION is the
         hover point, 5 m up (PX4 Commander.cpp: the current position, altitude included);
    WHEN DO_SET_HOME as COMMAND_INT without a latitude (INT32_MAX) THEN DENIED and home unchanged;
    WHEN DO_SET_HOME (COMMAND_INT) at a point 6 m north, on the ground THEN ACCEPTED, HOME_POSITION there
         (local x 6 m north, lat/lon degE7 the ones sent), and NAV_RETURN_TO_LAUNCH lands it there
         and disarms it, not at the spawn point 6 m away."""
    c = _hovering_at_5_m(vehicle)
    assert (h := _home_after_request(c)) and abs(h.z) < 0.05, h

    assert c.command(mavlink.MAV_CMD_DO_SET_HOME, 1.0) == mavlink.MAV_RESULT_ACCEPTED
    h = _home_after_request(c)
    lp = c.wait("LOCAL_POSITION_NED")
    assert (h.x, h.y, h.z) == pytest.approx((lp.x, lp.y, lp.z), abs=0.1) and h.z < -4.5, (h, lp)

    assert _command_int(c, mavlink.MAV_CMD_DO_SET_HOME, 0.0, x=INT32_MAX, y=round(HOME_LON * 1e7),
                        z=HOME_ALT) == mavlink.MAV_RESULT_DENIED
    assert _home_after_request(c).z == pytest.approx(h.z, abs=1e-3)

    lat = HOME_LAT + math.degrees(6.0 / 6371000.0)
    # COMMAND_INT: COMMAND_LONG's float32 param5 holds a latitude to ~0.4 m only (PX4's alike)
    assert _command_int(c, mavlink.MAV_CMD_DO_SET_HOME, 0.0, x=round(lat * 1e7), y=round(HOME_LON * 1e7),
                        z=HOME_ALT) == mavlink.MAV_RESULT_ACCEPTED
    h = _home_after_request(c)
    assert (h.x, h.y, h.z) == pytest.approx((6.0, 0.0, 0.0), abs=0.05), h
    assert abs(h.latitude - round(lat * 1e7)) <= 2 and abs(h.longitude - round(HOME_LON * 1e7)) <= 2, h
    assert c.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", 180, lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    lp = c.wait("LOCAL_POSITION_NED")
    assert math.hypot(lp.x - 6.0, lp.y) < 0.5 and lp.z > -0.1, lp


def test_roi_location_and_roi_none_are_taken_over_the_wire(vehicle):
    """GIVEN a vehicle on the ground WHEN DO_SET_ROI_LOCATION as COMMAND_INT at a point 20 m north
    THEN ACCEPTED (PX4 navigator_main.cpp takes it in any state); without a latitude (INT32_MAX)
    DENIED; DO_SET_ROI_NONE as COMMAND_LONG ACCEPTED (what each does to a mission's heading:
    tests/unit/sitl/test_nav_modes.py)."""
    _, _, c = vehicle()
    lat = HOME_LAT + math.degrees(20.0 / 6371000.0)
    assert _command_int(c, mavlink.MAV_CMD_DO_SET_ROI_LOCATION, x=round(lat * 1e7), y=round(HOME_LON * 1e7),
                        z=HOME_ALT) == mavlink.MAV_RESULT_ACCEPTED
    assert _command_int(c, mavlink.MAV_CMD_DO_SET_ROI_LOCATION, x=INT32_MAX, y=round(HOME_LON * 1e7),
                        z=HOME_ALT) == mavlink.MAV_RESULT_DENIED
    assert c.command(mavlink.MAV_CMD_DO_SET_ROI_NONE) == mavlink.MAV_RESULT_ACCEPTED
