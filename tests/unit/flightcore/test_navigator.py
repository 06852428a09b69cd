"""The AUTO.MISSION navigator (flightcore/mission/navigator.py), stepped by hand: positions given,
the items' order, hold times, jumps, speed changes, land and RTL hand-over checked."""
import math

import pytest

from flightcore import frames
from flightcore.mission import items as mi
from flightcore.mission import navigator as mn
from flightcore.mission.params import NavigatorParams

HOME = mn.Home(47.397742, 8.545594, 488.0, (0.0, 0.0, 0.0))
P = NavigatorParams(acceptance_radius_m=2.0)


def wp(seq, cmd, e, n, up, *params, frame=mi.FRAME_GLOBAL_RELATIVE_ALT_INT):
    lat, lon, _ = frames.enu_to_geodetic((e, n, 0.0), HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    p = list(params) + [0.0] * (4 - len(params))
    return mi.MissionItem(seq, frame, cmd, *p, x=round(lat * 1e7), y=round(lon * 1e7), z=up)


def mission(*items):
    return mn.start(mn.Mission(tuple(items), HOME, 0.0), (0.0, 0.0, 0.0))


def test_item_positions_in_both_altitude_frames():
    """GIVEN a point 30 m east, 40 m north WHEN relative altitude 10 m, or AMSL 498 m THEN ENU (30, 40, 10)
    both ways (to the 1e-7 deg rounding: 1 cm)."""
    rel = wp(0, mi.NAV_WAYPOINT, 30.0, 40.0, 10.0)
    amsl = wp(0, mi.NAV_WAYPOINT, 30.0, 40.0, 498.0, frame=mi.FRAME_GLOBAL_INT)
    for item in (rel, amsl):
        assert mn.item_position(item, HOME, (0.0, 0.0, 0.0)) == pytest.approx((30.0, 40.0, 10.0), abs=0.01)


def test_takeoff_waypoint_hold_speed_and_jump_order():
    """GIVEN TAKEOFF 5, WP A (hold 2 s), DO_CHANGE_SPEED 3, WP B, DO_JUMP to A once, LAND
    THEN the NAV items come A B A B LAND, A's hold keeps it 2 s, the speed is 3 m/s from B on, the jump
    is taken once and the second B goes on to LAND (over B at its altitude, then down)."""
    m = mission(mi.MissionItem(0, 6, mi.NAV_TAKEOFF, z=5.0),
                wp(1, mi.NAV_WAYPOINT, 0.0, 20.0, 5.0, 2.0),
                mi.MissionItem(2, 2, mi.DO_CHANGE_SPEED, 1.0, 3.0),
                wp(3, mi.NAV_WAYPOINT, 20.0, 20.0, 5.0),
                mi.MissionItem(4, 2, mi.DO_JUMP, 1.0, 1.0),
                mi.MissionItem(5, 6, mi.NAV_LAND))
    assert m.nav.current == 0 and m.nav.target == pytest.approx((0.0, 0.0, 5.0))
    assert mn.advance(m, 1.0, (0.0, 0.0, 3.0), P) is m                     # still climbing
    m = mn.advance(m, 2.0, (0.0, 0.0, 4.5), P)                               # within NAV_MC_ALT_RAD 0.8
    assert m.nav.current == 1 and m.nav.reached == 0
    a = (0.0, 20.0, 5.0)
    m = mn.advance(m, 10.0, a, P)
    assert m.nav.current == 1 and m.nav.reached_at_s == 10.0                # holding
    m = mn.advance(m, 11.9, a, P)
    assert m.nav.current == 1
    m = mn.advance(m, 12.0, a, P)
    assert m.nav.current == 3 and m.nav.speed == 3.0
    assert mn.goal(m, a, 0.0).cruise == 3.0
    seen = []
    b = (20.0, 20.0, 5.0)
    for t, pos in ((20.0, b), (30.0, a), (32.0, a), (40.0, b)):
        m = mn.advance(m, t, pos, P)
        seen.append(m.nav.current)
    assert seen == [1, 1, 3, 5] and m.nav.jumps == ((4, 1),)
    assert m.nav.phase == "fly" and m.nav.target == pytest.approx(b, abs=0.01)   # over the land point first
    m = mn.advance(m, 41.0, b, P)
    g = mn.goal(m, b, 0.0)
    assert m.nav.phase == "land" and g.landing and g.vel[2] == -0.7 and math.isnan(g.target[2])


def test_loiter_time_yaw_rtl_and_end_of_mission():
    """WP with yaw 90 deg (NED: east) -> ENU heading 0; LOITER_TIME 3 s; RETURN_TO_LAUNCH hands over;
    a mission without RTL/LAND holds its last point when done."""
    m = mission(wp(0, mi.NAV_WAYPOINT, 10.0, 0.0, 5.0, 0.0, 0.0, 0.0, 90.0),
                wp(1, mi.NAV_LOITER_TIME, 10.0, 10.0, 5.0, 3.0))
    assert mn.goal(m, (0.0, 0.0, 5.0), 1.0).yaw == pytest.approx(0.0)
    m = mn.advance(m, 1.0, (10.0, 0.0, 5.0), P)
    assert m.nav.current == 1
    m = mn.advance(m, 2.0, (10.0, 10.0, 5.0), P)
    assert mn.advance(m, 4.9, (10.0, 10.0, 5.0), P).nav.current == 1
    done = mn.advance(m, 5.0, (10.0, 10.0, 5.0), P)
    assert done.nav.phase == "done" and mn.goal(done, (10.0, 10.0, 5.0), 0.0).target == m.nav.target
    r = mission(mi.MissionItem(0, 2, mi.NAV_RETURN_TO_LAUNCH))
    assert r.nav.phase == "rtl"


def test_endless_jump_loop_without_nav_items_ends():
    m = mission(mi.MissionItem(0, 2, mi.DO_JUMP, 0.0, -1.0))
    assert m.nav.phase == "done"


def test_a_mission_resumes_at_its_current_item():
    """GIVEN TAKEOFF, WP A, DO_CHANGE_SPEED 3, WP B, LAND, its current item B (seq 3: a pause, a
    MISSION_SET_CURRENT, or a leader handed over mid-mission)
    WHEN AUTO.MISSION starts (PX4 mission_base.cpp on_activation: _mission.current_seq)
    THEN it flies B first; started on a DO item it takes it and flies the NAV item after it."""
    items = (mi.MissionItem(0, 6, mi.NAV_TAKEOFF, z=5.0), wp(1, mi.NAV_WAYPOINT, 0.0, 20.0, 5.0),
             mi.MissionItem(2, 2, mi.DO_CHANGE_SPEED, 1.0, 3.0), wp(3, mi.NAV_WAYPOINT, 20.0, 20.0, 5.0),
             mi.MissionItem(4, 6, mi.NAV_LAND))
    m = mn.start(mn.Mission(items, HOME, 0.0), (0.0, 20.0, 5.0), from_seq=3)
    assert m.nav.current == 3 and m.nav.target == pytest.approx((20.0, 20.0, 5.0), abs=0.01) and m.nav.speed is None
    m = mn.start(mn.Mission(items, HOME, 0.0), (0.0, 20.0, 5.0), from_seq=2)
    assert m.nav.current == 3 and m.nav.speed == 3.0
    assert mn.start(mn.Mission(items, HOME, 0.0), (0.0, 0.0, 0.0), from_seq=99).nav.current == 0


def test_do_items_after_a_waypoint_are_reached_in_turn_as_px4_reports_them():
    """GIVEN MAVSDK's upload of mission.py (each fly-through waypoint followed by its DO_CHANGE_SPEED,
    then RETURN_TO_LAUNCH for set_return_to_launch_after_mission): WP 0, SPEED 1, WP 2, SPEED 3, WP 4,
    SPEED 5, RTL 6
    WHEN the vehicle reaches each waypoint
    THEN the waypoint's seq is reached in that cycle, and in the next the DO_CHANGE_SPEED after it is
    reached too (PX4 mission_base.cpp set_mission_item_reached on the DO item), the navigator on the
    next waypoint; after WP 4 the reached seq is 5, the one MAVSDK's is_mission_finished waits for,
    and RTL is handed over."""
    def speed(seq):
        return mi.MissionItem(seq, 2, mi.DO_CHANGE_SPEED, 1.0, 10.0, -1.0)
    pts = [(0.0, 30.0, 25.0), (-40.0, 30.0, 25.0), (-40.0, 10.0, 25.0)]
    m = mission(wp(0, mi.NAV_WAYPOINT, *pts[0], 0.0, 3.0), speed(1), wp(2, mi.NAV_WAYPOINT, *pts[1], 0.0, 3.0),
                speed(3), wp(4, mi.NAV_WAYPOINT, *pts[2], 0.0, 3.0), speed(5),
                mi.MissionItem(6, 2, mi.NAV_RETURN_TO_LAUNCH))
    seen = []
    t = 0.0
    for k, p in enumerate(pts):
        t += 10.0
        m = mn.advance(m, t, p, P)
        seen.append((m.nav.current, m.nav.reached))
        m = mn.advance(m, t + 0.004, p, P)
        seen.append((m.nav.current, m.nav.reached))
    assert seen == [(0, 0), (2, 1), (2, 2), (4, 3), (4, 4), (6, 5)]
    assert m.nav.phase == "rtl" and m.nav.speed == 10.0
