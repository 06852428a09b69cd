"""The rest of PX4's dds_topics.yaml the vehicle has data for (sitl/zenoh/px4_messages.py,
setpoint_triplet.py): position_setpoint_triplet through a mission and the auto modes,
vehicle_gps_position against GPS_RAW_INT's numbers, estimator_status_flags of a healthy and of a
GNSS-less estimator, on a real Vehicle stepped in Python (no I/O)."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore import frames
from flightcore.mission import items as mi
from flightlink.px4modes import Mode
from flightlink.px4zenoh import cdr
from sitl.mav.telemetry import gps_raw_int
from sitl.vehicle import commander as cm
from sitl.vehicle import state_snapshot as snap
from sitl.vehicle.config import VehicleConfig, load_vehicle_config
from sitl.vehicle.vehicle import Vehicle
from sitl.zenoh import px4_messages as msgs
from sitl.zenoh import setpoint_triplet as st

POSITION, LOITER, TAKEOFF, LAND, IDLE = 0, 2, 3, 4, 5          # PositionSetpoint.msg SETPOINT_TYPE_*


def _run(v, seconds):
    for _ in range(int(round(seconds / 0.001))):
        v.step(0.001)


def _geo(e, n, up=0.0):
    h = VehicleConfig().home
    return frames.enu_to_geodetic((e, n, up), h.lat_deg, h.lon_deg, h.alt_m)


def _item(seq, cmd, e, n, up, *params):
    lat, lon, _ = _geo(e, n)
    p = list(params) + [0.0] * (4 - len(params))
    return mi.MissionItem(seq, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, *p, x=round(lat * 1e7), y=round(lon * 1e7),
                          z=up)


def test_a_vehicle_on_the_ground_has_the_navigators_reset_triplet():
    """GIVEN a new vehicle (no navigation mode flies) THEN every setpoint is invalid, IDLE, NaN lat/lon
    (navigator.h reset_position_setpoint), and the message encodes as PositionSetpointTriplet."""
    v = Vehicle(0, VehicleConfig())
    tri = msgs.position_setpoint_triplet(snap.take(v), st.TripletState())
    for name in ("previous", "current", "next"):
        sp = tri[name]
        assert sp["valid"] is False and sp["type"] == IDLE and math.isnan(sp["lat"]) and sp["cruising_speed"] == -1.0
    back = cdr.codec("PositionSetpointTriplet").decode(cdr.codec("PositionSetpointTriplet").encode(tri))
    assert back["current"]["valid"] is False and back["current"]["type"] == IDLE


def test_a_mission_walks_the_triplet_item_by_item():
    """GIVEN a mission TAKEOFF 5 m, WP (0, 20) with a 1.5 m acceptance radius, WP (20, 20), LAND at (20, 20)
    WHEN it is flown THEN current takes TAKEOFF, POSITION, POSITION, LAND in turn; while WP (0, 20) is
    current its lat/lon are the item's, alt home + 5 m AMSL, its radius the item's param2, next is
    WP (20, 20); while WP (20, 20) is current, previous is WP (0, 20) and the radius NAV_ACC_RAD."""
    cfg = VehicleConfig()
    cfg = replace(cfg, navigator=replace(cfg.navigator, acceptance_radius_m=1.0))
    v = Vehicle(0, cfg)
    items = (mi.MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_TAKEOFF, z=5.0),
             _item(1, mi.NAV_WAYPOINT, 0.0, 20.0, 5.0, 0.0, 1.5),
             _item(2, mi.NAV_WAYPOINT, 20.0, 20.0, 5.0),
             _item(3, mi.NAV_LAND, 20.0, 20.0, 0.0))
    v.mission = replace(v.mission, stored=(items, (), ()))
    assert v.arm(True) == cm.ACCEPTED and v.set_mode(Mode.MISSION) == cm.ACCEPTED
    state, kinds, seen = st.TripletState(), [], None
    wp1, wp2 = _geo(0.0, 20.0), _geo(20.0, 20.0)
    home_alt = cfg.home.alt_m
    for _ in range(600):
        _run(v, 0.1)
        tri = msgs.position_setpoint_triplet(snap.take(v), state)
        cur = tri["current"]
        said = (cur["type"], cur["lat"], cur["lon"])
        if cur["valid"] and said != seen:
            kinds.append(cur["type"])
            seen = said
        if cur["valid"] and abs(cur["lat"] - wp1[0]) < 2e-7 and abs(cur["lon"] - wp1[1]) < 2e-7:
            seen_wp1 = tri
        if cur["valid"] and abs(cur["lon"] - wp2[1]) < 2e-7 and cur["type"] == POSITION:
            seen_wp2 = tri
        if not v.commander.armed:
            break
    assert not v.commander.armed
    assert [k for i, k in enumerate(kinds) if i == 0 or kinds[i - 1] != k] == [TAKEOFF, POSITION, LAND]
    assert kinds.count(POSITION) == 2                  # two waypoints, one after the other
    c1 = seen_wp1["current"]
    assert c1["type"] == POSITION and c1["alt"] == pytest.approx(home_alt + 5.0, abs=1e-3)
    assert c1["acceptance_radius"] == 1.5 and c1["cruising_speed"] == -1.0
    assert seen_wp1["next"]["valid"] and abs(seen_wp1["next"]["lon"] - wp2[1]) < 2e-7
    c2 = seen_wp2["current"]
    assert c2["acceptance_radius"] == 1.0
    assert seen_wp2["previous"]["valid"] and abs(seen_wp2["previous"]["lon"] - wp1[1]) < 2e-7
    assert abs(seen_wp2["previous"]["lat"] - wp1[0]) < 2e-7 and wp1[1] != wp2[1]


def test_takeoff_hold_and_land_are_takeoff_loiter_and_land_setpoints():
    """GIVEN a takeoff to 5 m THEN current is TAKEOFF at 5 m above home; once holding, LOITER where it
    holds; WHEN it lands THEN LAND with the altitude left to the descent (NaN)."""
    v = Vehicle(0, VehicleConfig())
    assert v.arm(True) == cm.ACCEPTED and v.takeoff(5.0) == cm.ACCEPTED
    _run(v, 0.1)
    tri = msgs.position_setpoint_triplet(snap.take(v), st.TripletState())
    assert tri["current"]["type"] == TAKEOFF and tri["current"]["alt"] == pytest.approx(v.config.home.alt_m + 5.0)
    _run(v, 7.0)                            # the 6.25-s climb at MPC_TKO_SPEED
    assert v.commander.mode is Mode.HOLD
    tri = msgs.position_setpoint_triplet(snap.take(v), st.TripletState())
    lat, lon, _ = frames.enu_to_geodetic(v.pos, v.config.home.lat_deg, v.config.home.lon_deg, v.config.home.alt_m)
    assert tri["current"]["type"] == LOITER and abs(tri["current"]["lat"] - lat) < 1e-6
    assert v.land() == cm.ACCEPTED
    _run(v, 0.1)
    tri = msgs.position_setpoint_triplet(snap.take(v), st.TripletState())
    assert tri["current"]["type"] == LAND and math.isnan(tri["current"]["alt"])


def test_gps_position_carries_gps_raw_ints_fix_and_sensor_gps_sims_quality():
    """GIVEN an ideal vehicle hovering THEN vehicle_gps_position is GPS_RAW_INT's fix (1e-7 deg, mm) with
    SensorGpsSim's 3D-fix quality and device id (SIMULATION bus, DRV_GPS_DEVTYPE_SIM)."""
    v = Vehicle(0, VehicleConfig())
    assert v.arm(True) == cm.ACCEPTED and v.takeoff(3.0) == cm.ACCEPTED
    _run(v, 1.0)
    s = snap.take(v)
    g = msgs.vehicle_gps_position(s)
    m = gps_raw_int(mavlink.MAVLink(None), s)
    assert abs(g["latitude_deg"] * 1e7 - m.lat) <= 1 and abs(g["altitude_msl_m"] * 1000 - m.alt) <= 1
    assert g["fix_type"] == m.fix_type == 3 and (m.eph, m.epv) == (70, 110) and g["eph"] == 0.9
    assert g["vel_d_m_s"] == pytest.approx(-v.vel[2]) and g["vel_ned_valid"]
    assert g["device_id"] == 0xAF0004 == 11468804
    assert cdr.codec("SensorGps").decode(cdr.codec("SensorGps").encode(g))["satellites_used"] == m.satellites_visible


def test_a_garbage_fix_is_no_fix():
    """GIVEN px4-sih sensors WHEN the GNSS is made to give garbage (failure injection) THEN the next fix
    reads fix_type 0, PX4's no-fix accuracies, velocity invalid."""
    v = Vehicle(0, load_vehicle_config(None, "px4-sih"))
    v.onboard.inject_gnss("garbage")
    _run(v, 0.5)
    g = msgs.vehicle_gps_position(snap.take(v))
    assert g["fix_type"] == 0 and g["eph"] == 100.0 and not g["vel_ned_valid"] and g["latitude_deg"] == 0.0


def test_estimator_flags_say_what_is_fused():
    """GIVEN a healthy estimator with EKF2_HGT_REF 1 THEN GNSS position, velocity and height and the baro
    are fused, on the ground at rest; WHEN the GNSS-less fallback runs (after a GNSS fault) THEN GNSS
    fusion is off, the fault and dead reckoning are set; WITH EKF2_HGT_REF 0 no GNSS height."""
    v = Vehicle(0, load_vehicle_config(None, "px4-sih"))
    f = msgs.estimator_status_flags(snap.take(v))
    assert f["cs_gnss_pos"] and f["cs_gnss_vel"] and f["cs_gps_hgt"] and f["cs_baro_hgt"] and f["cs_tilt_align"]
    assert f["cs_vehicle_at_rest"] and not f["cs_in_air"] and not f["cs_gnss_fault"]
    v.onboard.fallback = object()           # the state a GNSS fault leaves (onboard_estimator.Onboard._fuse)
    f = msgs.estimator_status_flags(snap.take(v))
    assert not f["cs_gnss_pos"] and not f["cs_gps_hgt"] and f["cs_gnss_fault"] and f["cs_inertial_dead_reckoning"]
    w = Vehicle(0, replace(VehicleConfig(), ekf=replace(VehicleConfig().ekf, height_ref=0)))
    assert not msgs.estimator_status_flags(snap.take(w))["cs_gps_hgt"]


def test_manual_control_setpoint_maps_mavlink_axes_as_px4s_receiver():
    """GIVEN MANUAL_CONTROL x 0.5 (forward), y -0.25 (left), z 0.75, r 0.1 THEN pitch 0.5, roll -0.25,
    throttle 0.5 (2 z - 1), yaw 0.1, from MAVLink instance 0."""
    v = Vehicle(0, VehicleConfig())
    _run(v, 0.01)
    v.manual_control(0.5, -0.25, 0.75, 0.1)
    m = msgs.manual_control_setpoint(snap.time_usec(v), v.sticks, msgs.SOURCE_MAVLINK_0, True)
    assert (m["pitch"], m["roll"], m["throttle"], m["yaw"]) == (0.5, -0.25, 0.5, 0.1)
    assert m["data_source"] == 2 and m["timestamp_sample"] == 10_000


def test_rtl_climbs_from_where_it_began_then_heads_home():
    """GIVEN a vehicle hovering at 5 m, 6 m east of home WHEN AUTO.RTL (RTL_RETURN_ALT 8 m) THEN while it
    climbs current is POSITION at the point RTL began, 8 m above home, the same on every frame (the
    triplet does not change as the vehicle moves, so it is not republished); then over home (this
    close, RTL descends towards it at once: no return leg)."""
    cfg = VehicleConfig()
    cfg = replace(cfg, navigator=replace(cfg.navigator, rtl_return_alt_m=8.0, rtl_descend_alt_m=4.0))
    v = Vehicle(0, cfg)
    assert v.arm(True) == cm.ACCEPTED and v.takeoff(5.0) == cm.ACCEPTED
    _run(v, 7.0)
    v.reposition((6.0, 0.0, 5.0), math.nan, None)
    _run(v, 6.0)
    began = (v.pos[0], v.pos[1])
    assert v.set_mode(Mode.RTL) == cm.ACCEPTED
    state, keys, climbs, returns = st.TripletState(), set(), [], []
    for _ in range(400):
        _run(v, 0.05)
        phase = v.commander.task.phase if v.commander.mode is Mode.RTL else None
        tri = msgs.position_setpoint_triplet(snap.take(v), state)
        if phase == "climb":
            keys.add(st.triplet_key(v))
            climbs.append(tri["current"])
        elif phase is not None:
            returns.append(tri["current"])
    assert climbs and returns and len(keys) == 1
    lat, lon, alt = frames.enu_to_geodetic((began[0], began[1], 8.0), cfg.home.lat_deg, cfg.home.lon_deg,
                                           cfg.home.alt_m)
    assert all(c["type"] == POSITION and abs(c["lat"] - lat) < 1e-6 and abs(c["lon"] - lon) < 1e-6 for c in climbs)
    assert climbs[-1]["alt"] == pytest.approx(alt, abs=1e-3)
    assert climbs[0] == {**climbs[-1], "timestamp": climbs[0]["timestamp"]}
    hlat, hlon, _ = frames.enu_to_geodetic((0.0, 0.0, 0.0), cfg.home.lat_deg, cfg.home.lon_deg, cfg.home.alt_m)
    assert abs(returns[0]["lat"] - hlat) < 1e-6 and abs(returns[0]["lon"] - hlon) < 1e-6
