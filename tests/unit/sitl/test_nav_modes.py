"""The PX4 navigation modes flown in-process by a Vehicle (sim time, no sockets): AUTO.LOITER brakes,
DO_REPOSITION, DO_ORBIT, AUTO.RTL, POSCTL/ALTCTL sticks, DO_CHANGE_SPEED."""
import math
from dataclasses import replace

import pytest

from flightcore.planning import velocity_smoothing as vs
from flightlink.px4modes import Mode, decode_custom_mode
from sitl.vehicle import commander as cm
from sitl.vehicle.config import VehicleConfig
from sitl.vehicle.setpoints import PositionSetpoint
from sitl.vehicle.vehicle import Vehicle

NAN = math.nan


def _run(v, seconds):
    for _ in range(int(round(seconds / 0.001))):
        v.step(0.001)


@pytest.fixture
def airborne():
    cfg = VehicleConfig()
    cfg = replace(cfg, navigator=replace(cfg.navigator, rtl_return_alt_m=8.0, rtl_descend_alt_m=4.0))
    v = Vehicle(0, cfg)
    assert v.arm(True) == cm.ACCEPTED and v.takeoff(5.0) == cm.ACCEPTED
    _run(v, 6.0)
    assert v.pos[2] == pytest.approx(5.0, abs=0.1)
    return v


def test_new_modes_have_px4_custom_mode_values():
    assert Mode.MISSION.custom_mode == (4 << 16) | (4 << 24) and Mode.RTL.custom_mode == (4 << 16) | (5 << 24)
    assert Mode.ALTCTL.custom_mode == 2 << 16 and Mode.ORBIT.custom_mode == (3 << 16) | (1 << 24)
    assert decode_custom_mode(Mode.ORBIT.custom_mode) is Mode.ORBIT
    assert decode_custom_mode(3 << 16) is Mode.POSCTL


def test_loiter_after_a_5_m_s_dash_brakes_without_stepping_back(airborne):
    """GIVEN a 5 m/s offboard velocity dash east WHEN AUTO.LOITER is selected THEN the vehicle holds
    where the jerk-limited stop (MPC_JERK_AUTO 4, MPC_ACC_HOR 3) from its own velocity and acceleration
    ends: at steady 5 m/s, T1 = T3 = 0.75 s, T2 = 0.9167 s, d = 5 T / 2 = 6.04 m (PX4's closed form
    computeBrakingDistanceFromVelocity gives 7.17 m); it comes to rest within 0.3 m of it and never goes
    more than 0.25 m past the point it settles on (today's Hold stepped back 0.64-0.70 m)."""
    v = airborne
    sp = PositionSetpoint(None, (5.0, 0.0, 0.0), None, None, None)
    v.handle_position_setpoint(sp)
    assert v.set_mode(Mode.OFFBOARD) == cm.ACCEPTED
    for _ in range(150):
        v.handle_position_setpoint(sp)
        _run(v, 0.02)
    assert v.vel[0] == pytest.approx(5.0, abs=0.1)
    x0, speed, acc = v.pos[0], v.vel[0], v.acc[0]
    assert v.set_mode(Mode.HOLD) == cm.ACCEPTED
    stop = v.commander.task.target[0]
    p = vs.plan(vs.reset(acc, speed, 0.0), 0.0, vs.Limits(4.0, 3.0, math.inf))
    assert stop - x0 == pytest.approx(vs.advance(p, p.total_time, 4.0).state.x, rel=1e-9)
    assert stop - x0 == pytest.approx(5.0 * (0.75 + 2.75 / 3.0 + 0.75) / 2.0, abs=0.15)
    xs = []
    for _ in range(1000):
        _run(v, 0.01)
        xs.append(v.pos[0])
    assert abs(xs[-1] - stop) < 0.3 and abs(v.vel[0]) < 0.05
    assert max(xs) - xs[-1] < 0.25
    assert v.nav_setpoint is not None and v.nav_setpoint.pos[0] == pytest.approx(stop, abs=0.05)


def test_reposition_flies_to_the_point_at_the_speed_asked(airborne):
    v = airborne
    assert v.reposition((15.0, -10.0, 8.0), NAN, 3.0) == cm.ACCEPTED
    assert v.commander.mode is Mode.HOLD
    top = 0.0
    for _ in range(250):
        _run(v, 0.1)
        top = max(top, math.hypot(v.vel[0], v.vel[1]))
    assert math.dist(v.pos, (15.0, -10.0, 8.0)) < 0.3
    assert top <= 3.0 * 1.05


def test_change_speed_sets_the_cruise_of_auto_modes(airborne):
    v = airborne
    assert v.change_speed(1, 2.0) == cm.ACCEPTED and v.cruise_override == 2.0
    v.reposition((30.0, 0.0, 5.0), NAN, None)
    top = 0.0
    for _ in range(100):
        _run(v, 0.1)
        top = max(top, abs(v.vel[0]))
    assert top == pytest.approx(2.0, abs=0.15)
    assert v.change_speed(1, -2.0) == cm.ACCEPTED and v.cruise_override is None


def test_orbit_circles_at_the_radius_and_speed(airborne):
    """GIVEN DO_ORBIT about the vehicle's own position, r = 5 m, 2 m/s WHEN flown 30 s THEN after the
    approach the distance to the centre stays within 0.6 m of 5 m, the speed near 2 m/s, and it goes
    clockwise (the MAVLink sign convention for v > 0)."""
    v = airborne
    assert v.orbit((NAN, NAN, NAN), 5.0, 2.0, 0) == cm.ACCEPTED and v.commander.mode is Mode.ORBIT
    c = v.commander.task.center
    _run(v, 10.0)
    dists, angles = [], []
    for _ in range(200):
        _run(v, 0.1)
        dists.append(math.hypot(v.pos[0] - c[0], v.pos[1] - c[1]))
        angles.append(math.atan2(v.pos[1] - c[1], v.pos[0] - c[0]))
    assert min(dists) > 4.4 and max(dists) < 5.6
    assert math.hypot(v.vel[0], v.vel[1]) == pytest.approx(2.0, abs=0.3)
    turned = sum(math.remainder(b - a, 2 * math.pi) for a, b in zip(angles, angles[1:]))
    assert turned == pytest.approx(-20.0 * 2.0 / 5.0, rel=0.15)     # clockwise: the angle decreases


def test_rtl_climbs_returns_and_lands_at_home(airborne):
    """GIVEN the vehicle 20 m from home at 5 m WHEN AUTO.RTL (RTL_RETURN_ALT 8, RTL_DESCEND_ALT 4) THEN it
    climbs to 8 m before leaving, returns, lands within 0.5 m of home and disarms."""
    v = airborne
    v.reposition((20.0, 0.0, 5.0), NAN, None)
    _run(v, 12.0)
    assert v.set_mode(Mode.RTL) == cm.ACCEPTED
    phases, top = [], 0.0
    for _ in range(600):
        _run(v, 0.1)
        if v.commander.mode is Mode.RTL:
            phases.append(v.commander.task.phase)
            if v.commander.task.phase == "climb":
                assert v.pos[0] > 19.0                 # straight up first
        top = max(top, v.pos[2])
        if not v.commander.armed:
            break
    seen = [ph for ph in dict.fromkeys(phases) if ph != "loiter"]      # RTL_LAND_DELAY 0: loiter lasts a period
    assert seen == ["climb", "return", "descend", "land"]
    assert top > 7.2 and not v.commander.armed
    assert math.hypot(v.pos[0] - v.home_enu[0], v.pos[1] - v.home_enu[1]) < 0.5 and v.plant_state.landed


@pytest.mark.parametrize("mode", [Mode.POSCTL, Mode.ALTCTL])
def test_full_forward_stick_moves_the_vehicle(airborne, mode):
    """GIVEN POSCTL or ALTCTL WHEN MANUAL_CONTROL holds x = +1 (forward; heading east) for 3 s THEN the
    vehicle moves east by metres at constant height; centred, POSCTL brakes to a stop."""
    v = airborne
    v.manual_control(0.0, 0.0, 0.5, 0.0)
    assert v.set_mode(mode) == cm.ACCEPTED
    x0, z0 = v.pos[0], v.pos[2]
    for _ in range(30):
        v.manual_control(1.0, 0.0, 0.5, 0.0)
        _run(v, 0.1)
    assert v.pos[0] - x0 > 5.0 and abs(v.pos[1]) < 0.1 and v.pos[2] == pytest.approx(z0, abs=0.3)
    if mode is Mode.POSCTL:
        for _ in range(40):
            v.manual_control(0.0, 0.0, 0.5, 0.0)
            _run(v, 0.1)
        assert math.hypot(v.vel[0], v.vel[1]) < 0.1
        for _ in range(20):                     # throttle up: climb
            v.manual_control(0.0, 0.0, 1.0, 0.0)
            _run(v, 0.1)
        assert v.pos[2] - z0 > 2.0


def test_reposition_is_refused_on_the_ground():
    v = Vehicle(0, VehicleConfig())
    assert v.reposition((1.0, 1.0, 1.0), NAN, None) == cm.TEMPORARILY_REJECTED


def _item(seq, cmd, e, n, up, *params):
    from flightcore import frames
    from flightcore.mission import items as mi
    h = VehicleConfig().home
    lat, lon, _ = frames.enu_to_geodetic((e, n, 0.0), h.lat_deg, h.lon_deg, h.alt_m)
    p = list(params) + [0.0] * (4 - len(params))
    return mi.MissionItem(seq, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, *p, x=round(lat * 1e7), y=round(lon * 1e7),
                          z=up)


def test_mission_set_on_the_vehicle_is_flown_from_the_ground():
    """GIVEN a stored mission (vehicle.mission, as an upload leaves it) of TAKEOFF 5 m, WP (0, 20), DO_CHANGE_SPEED 3, WP (20, 20), LAND at
    (20, 20), armed on the ground WHEN AUTO.MISSION THEN it takes off, passes within 1 m of both
    waypoints, flies the second leg at no more than 3 m/s, lands within 0.5 m of (20, 20) and disarms."""
    from flightcore.mission import items as mi
    cfg = VehicleConfig()
    cfg = replace(cfg, navigator=replace(cfg.navigator, acceptance_radius_m=1.0))
    v = Vehicle(0, cfg)
    assert v.set_mode(Mode.MISSION) == cm.TEMPORARILY_REJECTED           # no mission yet
    items = (mi.MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0),
             _item(1, mi.NAV_WAYPOINT, 0.0, 20.0, 5.0),
             mi.MissionItem(2, mi.FRAME_MISSION, mi.DO_CHANGE_SPEED, 1.0, 3.0),
             _item(3, mi.NAV_WAYPOINT, 20.0, 20.0, 5.0),
             _item(4, mi.NAV_LAND, 20.0, 20.0, 0.0))
    v.mission = replace(v.mission, stored=(items, (), ()))
    assert v.arm(True) == cm.ACCEPTED and v.set_mode(Mode.MISSION) == cm.ACCEPTED
    near = {1: math.inf, 3: math.inf}
    second_leg_top = 0.0
    for _ in range(900):
        _run(v, 0.1)
        if v.commander.mode is Mode.MISSION:
            nav = v.commander.task.nav
            if nav.current == 3 and v.pos[0] > 2.0:
                second_leg_top = max(second_leg_top, math.hypot(v.vel[0], v.vel[1]))
        near[1] = min(near[1], math.dist(v.pos, (0.0, 20.0, 5.0)))
        near[3] = min(near[3], math.dist(v.pos, (20.0, 20.0, 5.0)))
        if not v.commander.armed:
            break
    assert near[1] < 1.0 and near[3] < 1.0
    assert 2.5 < second_leg_top <= 3.0 * 1.1
    assert not v.commander.armed and v.plant_state.landed
    assert math.hypot(v.pos[0] - 20.0, v.pos[1] - 20.0) < 0.5
    # its progress on the store, which MISSION_CURRENT / MISSION_ITEM_REACHED carry
    assert v.mission.current_seq == 4 and v.mission.reached_seq in (3, 4), v.mission


def test_position_target_message_is_ned_with_ignore_bits_on_nan():
    """GIVEN the setpoint ENU pos (NaN, NaN, 3), vel (1, 2, 0.5), acc (0.1, 0.2, 0.3), heading 0 (east)
    THEN POSITION_TARGET_LOCAL_NED carries NED (x north = ENU y): z -3, v (2, 1, -0.5), a (0.2, 0.1, -0.3),
    yaw pi/2, and type_mask has the x and y position IGNORE bits (1 | 2) only."""
    from pymavlink.dialects.v20 import common as mavlink

    from flightcore.planning.position_smoothing import Setpoint
    from sitl.mav import telemetry
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    sp = Setpoint((NAN, NAN, 3.0), (1.0, 2.0, 0.5), (0.1, 0.2, 0.3))
    m = telemetry.position_target_local_ned(mav, 1234, sp, 0.0)
    assert m.type_mask == 0b11 and m.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED and m.time_boot_ms == 1234
    assert m.z == -3.0 and (m.vx, m.vy, m.vz) == pytest.approx((2.0, 1.0, -0.5))
    assert (m.afx, m.afy, m.afz) == pytest.approx((0.2, 0.1, -0.3)) and m.yaw == pytest.approx(math.pi / 2)


def test_an_roi_set_by_command_heads_the_mission_towards_it_until_cleared(airborne):
    """GIVEN a vehicle hovering at 5 m and a stored mission of one waypoint 40 m north that sets no
    yaw WHEN MAV_CMD_DO_SET_ROI_LOCATION names a point 30 m east, 20 m north (before AUTO.MISSION,
    as PX4's navigator keeps one ROI; one set before the upload is reset by it) THEN it is ACCEPTED
    and, on the leg, the heading follows the bearing to the point within 3 deg while that bearing
    turns through more than 25 deg; WHEN
    DO_SET_ROI_NONE comes halfway THEN the mission heads nowhere in particular: the heading holds
    while the bearing to the point goes on turning. A point without a latitude is DENIED."""
    from flightcore import frames
    from flightcore.mission import items as mi
    from sitl.mav.nav_commands import nav_command
    v = airborne
    h = v.config.home
    lat, lon, _ = frames.enu_to_geodetic((30.0, 20.0, 0.0), h.lat_deg, h.lon_deg, h.alt_m)
    assert nav_command(v, 195, (0.0, 0.0, 0.0, 0.0, NAN, lon, h.alt_m)) == cm.DENIED and v.roi_enu is None
    assert nav_command(v, 195, (0.0, 0.0, 0.0, 0.0, lat, lon, h.alt_m)) == cm.ACCEPTED
    assert v.roi_enu[:2] == pytest.approx((30.0, 20.0), abs=1e-6)
    leg = (_item(0, mi.NAV_WAYPOINT, 0.0, 40.0, 5.0, 0.0, 0.0, 0.0, NAN),)
    v.mission = replace(v.mission, stored=(leg, (), ()))      # an upload resets the ROI (Mission::update_mission)
    assert v._mission_task().nav.roi is None
    assert nav_command(v, 195, (0.0, 0.0, 0.0, 0.0, lat, lon, h.alt_m)) == cm.ACCEPTED
    assert v.set_mode(Mode.MISSION) == cm.ACCEPTED and v.commander.task.nav.roi == v.roi_enu

    def bearing():
        return math.degrees(math.atan2(20.0 - v.pos[1], 30.0 - v.pos[0]))
    tracked, held = [], []
    for _ in range(150):
        _run(v, 0.1)
        if v.pos[1] > 20.0 and v.roi_enu is not None:
            assert nav_command(v, 197, (0.0,) * 7) == cm.ACCEPTED and v.roi_enu is None
            assert v.commander.task.nav.roi is None
        elif 3.0 < v.pos[1] and v.roi_enu is not None:
            tracked.append((bearing(), math.degrees(v.chi[10])))
        elif v.pos[1] > 22.0 and v.pos[1] < 38.0:
            held.append((bearing(), math.degrees(v.chi[10])))
    assert max(abs(b - y) for b, y in tracked) < 3.0, tracked
    assert tracked[0][0] - tracked[-1][0] > 25.0, tracked
    assert max(y for _, y in held) - min(y for _, y in held) < 2.0, held
    assert held[0][0] - held[-1][0] > 20.0, held
