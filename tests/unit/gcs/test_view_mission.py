"""The view's mission mapping (gcs/view/mission_scene.py): items + home -> waypoints, path, current
item and fence outlines in the scene's ENU frame, against coordinates worked out here by hand
(the flat-earth small-offset formulas: north = R dlat, east = R cos(lat0) dlon)."""
import math

import pytest

from flightcore import frames
from flightcore.mission import items as mi
from flightcore.mission.items import MissionItem
from flightcore.mission.navigator import Home, item_position
from gcs.view.mission_scene import (
    MissionScene,
    current_index,
    home_from_position,
    mission_scene,
    summary,
    waypoints_of,
)

LAT0, LON0, ALT0 = 47.397742, 8.545594, 488.0          # sitl's default home (PX4's)
R = frames.EARTH_RADIUS_M
HOME = Home(LAT0, LON0, ALT0, (0.0, 0.0, 0.0))
DEGE7_M = 0.012            # 1e-7 deg is 1.1 cm of latitude: the wire's resolution


def latlon(east_m, north_m):
    """degE7 of a point east/north of home, by hand."""
    lat = LAT0 + math.degrees(north_m / R)
    lon = LON0 + math.degrees(east_m / (R * math.cos(math.radians(LAT0))))
    return round(lat * 1e7), round(lon * 1e7)


def wp(seq, east, north, up, command=mi.NAV_WAYPOINT, frame=mi.FRAME_GLOBAL_RELATIVE_ALT_INT):
    x, y = latlon(east, north)
    return MissionItem(seq, frame, command, x=x, y=y, z=up)


def do(seq, command=mi.DO_CHANGE_SPEED):
    return MissionItem(seq, mi.FRAME_MISSION, command, param1=1.0, param2=5.0)


def fence_vertex(seq, lat, lon, n=4, command=mi.NAV_FENCE_POLYGON_VERTEX_INCLUSION):
    return MissionItem(seq, mi.FRAME_GLOBAL_INT, command, param1=float(n), x=round(lat * 1e7), y=round(lon * 1e7),
                       mission_type=mi.FENCE)


def close(a, b, tol=DEGE7_M):
    return all(abs(p - q) <= tol for p, q in zip(a, b, strict=True))


def test_a_waypoint_30_m_east_40_m_north_10_m_up_is_enu_30_40_10_from_home():
    (w,) = waypoints_of([wp(0, 30.0, 40.0, 10.0)], HOME)
    assert w.seq == 0 and close(w.enu_m, (30.0, 40.0, 10.0)), w


def test_an_amsl_altitude_is_above_home_and_a_home_off_the_origin_moves_the_point_as_the_navigator_does():
    """GIVEN an AMSL waypoint 498 m (home 488 m) THEN it is 10 m up; GIVEN a vehicle whose home is
    (5, -3, 0) in its local frame THEN the point is where flightcore's navigator flies it."""
    (w,) = waypoints_of([wp(0, 30.0, 40.0, 498.0, frame=mi.FRAME_GLOBAL_INT)], HOME)
    assert close(w.enu_m, (30.0, 40.0, 10.0))
    off = Home(LAT0, LON0, ALT0, (5.0, -3.0, 0.0))
    item = wp(0, 30.0, 40.0, 10.0)
    (w,) = waypoints_of([item], off)
    assert w.enu_m == pytest.approx(item_position(item, off, off.enu), abs=1e-9)
    assert w.enu_m[2] == pytest.approx(10.0)


def test_a_waypoint_is_the_point_it_names_for_a_home_away_from_the_origin():
    """GIVEN a vehicle whose home is 12 m east, 7 m south, 1.5 m up of the local frame's origin
    (HOME_POSITION: home's lat/lon/alt, and that position in NED, as sitl sends it) and a waypoint
    at the geodetic point of (30, 40) in that frame (GLOBAL_POSITION_INT's reckoning), 10 m above home
    THEN the waypoint is drawn at (30, 40, 11.5): the point named, not shifted by home's offset
    (as the vehicle's navigator flies it, sitl/vehicle/nav_modes.py)."""
    home_enu = (12.0, -7.0, 1.5)
    h = home_from_position(*frames.enu_to_geodetic(home_enu, LAT0, LON0, ALT0), frames.enu_to_ned(home_enu))
    assert h.enu == pytest.approx(home_enu)
    lat, lon, _ = frames.enu_to_geodetic((30.0, 40.0, 0.0), LAT0, LON0, ALT0)
    item = MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_WAYPOINT, x=round(lat * 1e7), y=round(lon * 1e7),
                       z=10.0)
    assert item_position(item, h, (0.0, 0.0, 0.0)) == pytest.approx((30.0, 40.0, 11.5), abs=0.02)


def test_takeoff_here_and_rtl_take_the_point_before_and_do_items_have_none():
    """GIVEN takeoff at lat/lon 0 (where the vehicle is: home), a DO item, a waypoint, RTL THEN the
    takeoff is over home at its altitude, the DO item has no point, RTL is over home at the altitude
    it left from; the path joins them in seq order."""
    items = [MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0), do(1), wp(2, 20.0, 0.0, 8.0),
             MissionItem(3, mi.FRAME_MISSION, mi.NAV_RETURN_TO_LAUNCH)]
    ws = waypoints_of(items, HOME)
    assert [w.seq for w in ws] == [0, 2, 3]
    assert close(ws[0].enu_m, (0.0, 0.0, 5.0)) and close(ws[1].enu_m, (20.0, 0.0, 8.0))
    assert close(ws[2].enu_m, (0.0, 0.0, 8.0))
    assert MissionScene(ws).path == tuple(w.enu_m for w in ws)


def test_the_current_item_is_its_waypoint_or_a_do_items_next_one():
    """The example plan's shape: 0 takeoff, 1 speed, 2-4 waypoints, 5 DO_JUMP, 6 RTL."""
    items = [wp(0, 0, 0, 10, mi.NAV_TAKEOFF), do(1), wp(2, 0, 50, 10), wp(3, 50, 50, 10), wp(4, 50, 0, 10),
             do(5, mi.DO_JUMP), MissionItem(6, mi.FRAME_MISSION, mi.NAV_RETURN_TO_LAUNCH)]
    ws = waypoints_of(items, HOME)
    assert [w.seq for w in ws] == [0, 2, 3, 4, 6]
    assert [current_index(ws, s) for s in (0, 1, 2, 3, 5, 6, 7, None, -1)] == [0, 1, 1, 2, 4, 4, None, None, None]


def test_a_fence_polygons_vertices_and_a_circle_outlined_on_homes_ground():
    """The example plan's fence: an inclusion square 47.3970..47.3990 N, 8.5445..8.5475 E, and an
    exclusion circle of 10 m at 47.3980 N 8.5470 E."""
    verts = [(47.3970, 8.5445), (47.3990, 8.5445), (47.3990, 8.5475), (47.3970, 8.5475)]
    circle = MissionItem(4, mi.FRAME_GLOBAL_INT, mi.NAV_FENCE_CIRCLE_EXCLUSION, param1=10.0,
                         x=473980000, y=85470000, mission_type=mi.FENCE)
    home = Home(LAT0, LON0, ALT0, (0.0, 0.0, 0.0))
    ms = mission_scene([], [fence_vertex(k, *v) for k, v in enumerate(verts)] + [circle], home, None)
    poly, circ = ms.fence
    assert (poly.kind, poly.inclusion, circ.kind, circ.inclusion) == ("polygon", True, "circle", False)
    k = R * math.cos(math.radians(LAT0))
    by_hand = [(k * math.radians(lon - LON0), R * math.radians(lat - LAT0), 0.0) for lat, lon in verts]
    assert by_hand[0] == pytest.approx((-82.4, -82.5, 0.0), abs=0.1)          # 0.001094 deg W, 0.000742 deg S
    assert len(poly.points) == 5 and poly.points[-1] == poly.points[0]        # a closed ring
    assert all(close(p, q, 0.05) for p, q in zip(poly.points, by_hand))
    centre = (k * math.radians(8.5470 - LON0), R * math.radians(47.3980 - LAT0))
    assert all(math.hypot(p[0] - centre[0], p[1] - centre[1]) == pytest.approx(10.0, abs=0.05) and p[2] == 0.0
               for p in circ.points)
    assert ms.waypoints == () and ms.current is None and not ms.empty


def test_no_mission_and_no_fence_is_an_empty_scene_and_the_panel_line_says_what_is_shown():
    empty = mission_scene([], [], HOME, None)
    assert empty.empty
    assert summary("uav0", empty, "") == "uav0 mission: none stored"
    assert summary("uav0", None, "no answer to HOME_POSITION (3 timeouts)") == \
        "uav0 mission: no answer to HOME_POSITION (3 timeouts)"
    items = [wp(0, 0, 0, 10, mi.NAV_TAKEOFF), do(1), wp(2, 0, 50, 10)]
    ms = mission_scene(items, [fence_vertex(k, 47.397 + k * 1e-4, 8.5445 + (k % 2) * 1e-4, n=3) for k in range(3)],
                       HOME, 2)
    assert summary("uav0", ms, "1 timeouts") == \
        "uav0 mission: 2 waypoints, current 2 of 2 (item 2); fence: 1 polygons, 0 circles (1 timeouts)"


def test_labels_join_the_items_at_one_point_and_mark_the_current_one():
    """RTL over the takeoff point shares its label; the current item says so."""
    from gcs.view.mission_draw import labels
    items = [MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=10.0), wp(1, 0.0, 50.0, 10.0),
             MissionItem(2, mi.FRAME_MISSION, mi.NAV_RETURN_TO_LAUNCH)]
    ms = mission_scene(items, [], HOME, 1)
    assert list(labels(ms).values()) == ["0, 2", "1 (current)"]


def test_the_mission_shown_is_the_named_vehicles_else_the_leaders():
    from gcs.view.mission_draw import shown_vehicle
    from gcs.view.model import FleetFrame, VehicleFrame

    def frame(*roles, lost=False):
        return FleetFrame({f"uav{k}": VehicleFrame(f"uav{k}", r, "-", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), lost=lost)
                           for k, r in enumerate(roles)}, [], "", 0.5)
    assert shown_vehicle(None, frame("follower", "leader")) == "uav1"
    assert shown_vehicle("uav7", frame("follower", "leader")) == "uav7"
    assert shown_vehicle(None, frame("follower")) is None
    assert shown_vehicle(None, frame("leader", lost=True)) == "uav0"      # drawn on, "no answer" said
