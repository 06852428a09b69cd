"""The mission protocol of a real `sitl` over UDP MAVLink, as PX4's mavlink_mission.cpp answers it:
the error paths a client meets (a lost MISSION_ITEM_INT, an item out of sequence, a count of 0, a
count over the limit, a download during an upload), each with PX4's answer and nothing lost, and
full upload/download round trips of a mission, a geofence and rally points.

Every test flies its own vehicle on its own ports (the `vehicle` fixture). Re-requests are timed in
the vehicle's clock (250 ms, MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT); wall numbers are timeouts only.
"""
import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightlink import param_encoding
from sitl_helpers import HOLD_MODE, LAND_MODE

RTL_MODE = (4 << 16) | (5 << 24)          # PX4 AUTO.RTL (px4_custom_mode.h)

LAT0, LON0 = 473977420, 85455940
REL_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def waypoint(c, sysid, seq, z=10.0, mission_type=0, command=mavlink.MAV_CMD_NAV_WAYPOINT, p1=0.0):
    return c.mav.mission_item_int_encode(sysid, 1, seq, REL_INT, command, 0, 1, p1, 0.0, 0.0, 0.0,
                                         LAT0 + 1000 * seq, LON0 + 500 * seq, z, mission_type)


def upload(c, sysid, items, mission_type=0):
    """A client's upload: MISSION_COUNT, each asked-for item, the final MISSION_ACK (returned)."""
    mark = len(c.log)
    c.send(c.mav.mission_count_encode(sysid, 1, len(items), mission_type))
    while True:
        m = c.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), 10.0, since=mark)
        mark = c.found_index + 1
        if m.get_type() == "MISSION_ACK":
            return m
        c.send(items[m.seq])


def download(c, sysid, mission_type=0):
    mark = len(c.log)
    c.send(c.mav.mission_request_list_encode(sysid, 1, mission_type))
    n = c.wait("MISSION_COUNT", 10, lambda m: m.mission_type == mission_type, since=mark).count
    got = []
    for seq in range(n):
        mark = len(c.log)
        c.send(c.mav.mission_request_int_encode(sysid, 1, seq, mission_type))
        got.append(c.wait("MISSION_ITEM_INT", 10, lambda m: m.seq == seq, since=mark))
    c.send(c.mav.mission_ack_encode(sysid, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type))
    return got


def test_error_paths_each_get_px4s_answer_and_nothing_is_lost(vehicle):
    inst, _, c = vehicle()
    sid = inst + 1
    # GIVEN a stored 2-item mission
    assert upload(c, sid, [waypoint(c, sid, 0), waypoint(c, sid, 1)]).type == mavlink.MAV_MISSION_ACCEPTED
    # WHEN a 3-item upload loses item 1 (the client never answers the first request for it)
    mark = len(c.log)
    c.send(c.mav.mission_count_encode(sid, 1, 3, 0))
    r0 = c.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST"), 10, since=mark)
    assert r0.seq == 0
    c.send(waypoint(c, sid, 0, z=20.0))
    first = c.wait("MISSION_REQUEST_INT", 10, lambda m: m.seq == 1, since=mark)
    t_first = c.stamp_before(c.found_index)
    again = c.wait("MISSION_REQUEST_INT", 10, lambda m: m.seq == 1, since=c.found_index + 1)
    t_again = c.stamp_after(c.found_index)
    # THEN the vehicle asks for it again after PX4's 250 ms (vehicle time)
    assert first.seq == again.seq == 1
    assert 0.25 <= t_again - t_first <= 0.25 + 0.1, f"re-request {t_again - t_first:.3f} s after the first"
    # AND an item out of sequence (2 before 1) is ignored: item 1 is asked for again, no ACK
    mark = len(c.log)
    c.send(waypoint(c, sid, 2, z=40.0))
    assert c.wait("MISSION_REQUEST_INT", 10, lambda m: m.seq == 1, since=mark)
    assert not [m for _, m in c.log[mark:] if m.get_type() == "MISSION_ACK"]
    # AND a download asked for meanwhile is ignored (PX4: "Mission download request ignored, already active")
    mark = len(c.log)
    c.send(c.mav.mission_request_list_encode(sid, 1, 0))
    c.wait_text("Mission download request ignored, already active", 10)
    assert not [m for _, m in c.log[mark:] if m.get_type() == "MISSION_COUNT"]
    # AND the upload then completes with what was sent
    mark = len(c.log)
    c.send(waypoint(c, sid, 1, z=30.0))
    c.wait("MISSION_REQUEST_INT", 10, lambda m: m.seq == 2, since=mark)
    c.send(waypoint(c, sid, 2, z=40.0))
    assert c.wait("MISSION_ACK", 10, since=mark).type == mavlink.MAV_MISSION_ACCEPTED
    got = download(c, sid)
    assert [(m.seq, m.z, m.x) for m in got] == [(0, 20.0, LAT0), (1, 30.0, LAT0 + 1000), (2, 40.0, LAT0 + 2000)]
    # WHEN an upload is started during a download THEN MAV_MISSION_ERROR and the download goes on
    mark = len(c.log)
    c.send(c.mav.mission_request_list_encode(sid, 1, 0))
    assert c.wait("MISSION_COUNT", 10, since=mark).count == 3
    c.send(c.mav.mission_count_encode(sid, 1, 1, 0))
    assert c.wait("MISSION_ACK", 10, since=mark).type == mavlink.MAV_MISSION_ERROR
    c.send(c.mav.mission_request_int_encode(sid, 1, 0, 0))
    assert c.wait("MISSION_ITEM_INT", 10, since=mark).z == 20.0
    c.send(c.mav.mission_ack_encode(sid, 1, 0, 0))
    # WHEN a count over PX4 SITL's limit (10000 items) THEN MAV_MISSION_NO_SPACE, the mission kept
    mark = len(c.log)
    c.send(c.mav.mission_count_encode(sid, 1, 10001, 0))
    assert c.wait("MISSION_ACK", 10, since=mark).type == mavlink.MAV_MISSION_NO_SPACE
    assert len(download(c, sid)) == 3
    # WHEN an unsupported item THEN MAV_MISSION_UNSUPPORTED, the mission kept
    item = waypoint(c, sid, 0, command=mavlink.MAV_CMD_IMAGE_START_CAPTURE)
    assert upload(c, sid, [item]).type == mavlink.MAV_MISSION_UNSUPPORTED
    assert len(download(c, sid)) == 3
    # WHEN a count of 0 THEN ACCEPTED and the mission is cleared; MISSION_CURRENT says no mission
    mark = len(c.log)
    c.send(c.mav.mission_count_encode(sid, 1, 0, 0))
    assert c.wait("MISSION_ACK", 10, since=mark).type == mavlink.MAV_MISSION_ACCEPTED
    assert c.wait("MISSION_CURRENT", 10, lambda m: m.total == 65535, since=mark)
    assert download(c, sid) == []


def test_mission_fence_and_rally_round_trip_and_clear_all(vehicle):
    inst, _, c = vehicle()
    sid = inst + 1
    F, R = mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY
    mission = [c.mav.mission_item_int_encode(sid, 1, 0, REL_INT, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 1, 0, 0, 0, 0,
                                             LAT0, LON0, 5.0, 0),
               waypoint(c, sid, 1, z=10.0),
               c.mav.mission_item_int_encode(sid, 1, 2, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED,
                                             0, 1, 1.0, 5.0, -1.0, 0.0, 0, 0, 0.0, 0),
               waypoint(c, sid, 3, z=12.0),
               c.mav.mission_item_int_encode(sid, 1, 4, mavlink.MAV_FRAME_MISSION,
                                             mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 1, 0, 0, 0, 0, 0, 0, 0.0, 0)]
    fence = [c.mav.mission_item_int_encode(sid, 1, i, mavlink.MAV_FRAME_GLOBAL_INT,
                                           mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 0, 1, 4.0, 0, 0, 0,
                                           LAT0 + dx, LON0 + dy, 0.0, F)
             for i, (dx, dy) in enumerate([(-9000, -9000), (9000, -9000), (9000, 9000), (-9000, 9000)])]
    fence.append(c.mav.mission_item_int_encode(sid, 1, 4, mavlink.MAV_FRAME_GLOBAL_INT,
                                               mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 0, 1, 15.0, 0, 0, 0,
                                               LAT0 + 3000, LON0, 0.0, F))
    rally = [c.mav.mission_item_int_encode(sid, 1, i, REL_INT, mavlink.MAV_CMD_NAV_RALLY_POINT, 0, 1, 0, 0, 0, 0,
                                           LAT0 + 2000 * i, LON0 - 2000 * i, 15.0, R) for i in range(2)]
    for items, mt in ((mission, 0), (fence, F), (rally, R)):
        ack = upload(c, sid, items, mt)
        assert (ack.type, ack.mission_type) == (mavlink.MAV_MISSION_ACCEPTED, mt)
    for items, mt in ((mission, 0), (fence, F), (rally, R)):
        got = download(c, sid, mt)
        fields = ("seq", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z", "mission_type")
        assert [tuple(getattr(m, f) for f in fields) for m in got] == \
            [tuple(getattr(m, f) for f in fields) for m in items], f"mission type {mt}"
    assert c.wait("MISSION_CURRENT", 10, lambda m: m.total == 5).seq == 0
    # WHEN the fence alone is cleared THEN the others stay; MAV_MISSION_TYPE_ALL clears the rest
    mark = len(c.log)
    c.send(c.mav.mission_clear_all_encode(sid, 1, F))
    assert c.wait("MISSION_ACK", 10, since=mark).type == mavlink.MAV_MISSION_ACCEPTED
    assert (len(download(c, sid, 0)), len(download(c, sid, F)), len(download(c, sid, R))) == (5, 0, 2)
    mark = len(c.log)
    c.send(c.mav.mission_clear_all_encode(sid, 1, mavlink.MAV_MISSION_TYPE_ALL))
    assert c.wait("MISSION_ACK", 10, since=mark).type == mavlink.MAV_MISSION_ACCEPTED
    assert (len(download(c, sid, 0)), len(download(c, sid, R))) == (0, 0)


def test_set_current_is_told_by_mission_current(vehicle):
    inst, _, c = vehicle()
    sid = inst + 1
    assert upload(c, sid, [waypoint(c, sid, i) for i in range(3)]).type == mavlink.MAV_MISSION_ACCEPTED
    mark = len(c.log)
    c.send(c.mav.mission_set_current_encode(sid, 1, 2))
    m = c.wait("MISSION_CURRENT", 10, lambda m: m.seq == 2, since=mark)
    assert m.total == 3 and m.mission_state == mavlink.MISSION_STATE_NOT_STARTED
    mark = len(c.log)
    c.send(c.mav.mission_set_current_encode(sid, 1, 9))
    c.wait_text("WPM: WP CURR CMD: Not in list", 10)
    assert c.wait("MISSION_CURRENT", 10, since=mark).seq == 2



def test_do_set_mission_current_moves_the_mission_on_as_px4s_navigator(vehicle):
    """GIVEN 4 stored waypoints (11 m apart), on the ground
    WHEN MAV_CMD_DO_SET_MISSION_CURRENT 2 THEN ACCEPTED and MISSION_CURRENT 2; item 9: FAILED, 2
    stays; param2 0.5 (not a MAV_BOOL): DENIED; -1 with a jump reset: ACCEPTED, 2 stays.
    WHEN flying the mission, just past item 0, the current item is set to 3 THEN it flies there
    directly: MISSION_ITEM_REACHED 3 with neither 1 nor 2 reached on the way; WHEN then
    MISSION_SET_CURRENT 1 (the message, as MAVSDK's set_current_mission_item sends it) THEN it
    turns back to 1 at once, 4 not reached first."""
    inst, _, c = vehicle()
    sid, cmd = inst + 1, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
    assert upload(c, sid, [waypoint(c, sid, i) for i in range(5)]).type == mavlink.MAV_MISSION_ACCEPTED
    mark = len(c.log)
    assert c.command(cmd, 2, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert c.wait("MISSION_CURRENT", 10, lambda m: m.seq == 2, since=mark).total == 5
    assert c.command(cmd, 9, 0) == mavlink.MAV_RESULT_FAILED
    assert c.command(cmd, 1, 0.5) == mavlink.MAV_RESULT_DENIED
    assert c.command(cmd, -1, 1) == mavlink.MAV_RESULT_ACCEPTED
    mark = len(c.log)
    assert c.wait("MISSION_CURRENT", 10, since=mark).seq == 2
    assert c.command(cmd, 0, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED and c.takeoff() == mavlink.MAV_RESULT_ACCEPTED
    c.wait_text("Takeoff complete", 60)
    mark = len(c.log)
    assert c.command(mavlink.MAV_CMD_MISSION_START, 0, 0) == mavlink.MAV_RESULT_ACCEPTED
    c.wait("MISSION_ITEM_REACHED", 60, lambda m: m.seq == 0, since=mark)
    mark = len(c.log)
    assert c.command(cmd, 3, 0) == mavlink.MAV_RESULT_ACCEPTED
    c.wait("MISSION_ITEM_REACHED", 90, lambda m: m.seq == 3, since=mark)
    reached = {m.seq for _, m in c.log[mark:] if m.get_type() == "MISSION_ITEM_REACHED"}
    assert 3 in reached and not reached & {1, 2}, reached      # (0's own repeats may still come)
    mark = len(c.log)
    c.send(c.mav.mission_set_current_encode(sid, 1, 1))
    c.wait("MISSION_ITEM_REACHED", 90, lambda m: m.seq == 1, since=mark)
    reached = {m.seq for _, m in c.log[mark:] if m.get_type() == "MISSION_ITEM_REACHED"}
    assert 1 in reached and 4 not in reached, reached


def circle_fence(c, sysid, north_m, radius_m, inclusion=True):
    cmd = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if inclusion else mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    lat = LAT0 + round(north_m / 6371000.0 * 180 / 3.141592653589793 * 1e7)
    return [c.mav.mission_item_int_encode(sysid, 1, 0, mavlink.MAV_FRAME_GLOBAL_INT, cmd, 0, 1, radius_m, 0, 0, 0,
                                          lat, LON0, 0.0, mavlink.MAV_MISSION_TYPE_FENCE)]


def test_geofence_breach_lands_with_gf_action_land(vehicle):
    """GIVEN an inclusion circle (10 m) 30 m North of home and GF_ACTION 5 (Land) WHEN the vehicle
    takes off at home, outside it THEN once airborne the commander lands it: AUTO.LAND, PX4's text."""
    inst, _, c = vehicle()
    sid = inst + 1
    assert upload(c, sid, circle_fence(c, sid, 30.0, 10.0), mavlink.MAV_MISSION_TYPE_FENCE).type == 0
    reply = c.set_param("GF_ACTION", 5, integer=True)            # INT32, as PX4 declares it
    assert param_encoding.decode(reply.param_value, reply.param_type) == 5
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED and c.takeoff() == mavlink.MAV_RESULT_ACCEPTED
    c.wait_text("Geofence breached, landing", 30)
    assert c.wait("HEARTBEAT", 10, lambda m: m.custom_mode == LAND_MODE)
    assert c.wait("HEARTBEAT", 10).system_status == mavlink.MAV_STATE_CRITICAL     # a failsafe, as PX4 says


def test_geofence_breach_returns_with_gf_action_return(vehicle):
    """GIVEN the same circle and GF_ACTION 3 (Return) WHEN the vehicle takes off outside it
    THEN once airborne it flies AUTO.RTL (PX4's Return), a failsafe, and lands at home."""
    inst, _, c = vehicle()
    sid = inst + 1
    assert upload(c, sid, circle_fence(c, sid, 30.0, 10.0), mavlink.MAV_MISSION_TYPE_FENCE).type == 0
    reply = c.set_param("GF_ACTION", 3, integer=True)
    assert param_encoding.decode(reply.param_value, reply.param_type) == 3
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED and c.takeoff() == mavlink.MAV_RESULT_ACCEPTED
    c.wait_text("Geofence breached, returning", 30)
    assert c.wait("HEARTBEAT", 10, lambda m: m.custom_mode == RTL_MODE)
    assert c.wait("HEARTBEAT", 10).system_status == mavlink.MAV_STATE_CRITICAL


def test_geofence_max_altitude_holds_below_the_takeoff_altitude(vehicle):
    """GIVEN GF_MAX_VER_DIST 1.2 m, no fence items, GF_ACTION at PX4's default (2, Hold) WHEN taking
    off to 2.5 m THEN the climb stops once above 1.2 m: Hold, well below 2.5 m."""
    inst, _, c = vehicle()
    assert c.set_param("GF_MAX_VER_DIST", 1.2).param_value == pytest.approx(1.2)
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED and c.takeoff() == mavlink.MAV_RESULT_ACCEPTED
    c.wait_text("Geofence breached, holding position", 30)
    assert c.wait("HEARTBEAT", 10, lambda m: m.custom_mode == HOLD_MODE)
    c.pump_vehicle(3.0)
    alt = c.last["GLOBAL_POSITION_INT"].relative_alt / 1000.0
    assert 1.2 <= alt < 1.8, f"held at {alt:.2f} m above home"


def test_hostile_mission_messages_never_stop_the_vehicle_or_its_mission(vehicle):
    """GIVEN a stored mission WHEN 3000 mission messages with random fields (any sequence, count,
    type, frame and command; NaN, inf and huge params) arrive THEN the vehicle keeps streaming, and
    after PX4's 5 s protocol timeout a clean download and upload work."""
    import random
    inst, _, c = vehicle()
    sid = inst + 1
    assert upload(c, sid, [waypoint(c, sid, i) for i in range(3)]).type == mavlink.MAV_MISSION_ACCEPTED
    rnd = random.Random(32)
    floats = [0.0, 1.0, -1.0, 3.0, 1e30, -1e30, float("nan"), float("inf"), -float("inf"), 123.5]
    mav = c.mav

    def f():
        return rnd.choice(floats)

    def u8():
        return rnd.choice([0, 1, 2, 3, 5, 6, 7, 255, rnd.randrange(256)])

    def u16():
        return rnd.choice([0, 1, 2, 3, 65535, rnd.randrange(65536)])

    def i32():
        return rnd.choice([0, 2**31 - 1, -2**31, rnd.randrange(-2**31, 2**31)])

    makers = [
        lambda: mav.mission_count_encode(sid, rnd.choice([0, 1, 190]), u16(), u8()),
        lambda: mav.mission_item_int_encode(sid, 1, u16(), u8(), u16(), u8(), u8(), f(), f(), f(), f(), i32(),
                                            i32(), f(), u8()),
        lambda: mav.mission_item_encode(sid, 1, u16(), u8(), u16(), u8(), u8(), f(), f(), f(), f(), f(), f(), f(),
                                        u8()),
        lambda: mav.mission_request_int_encode(sid, 1, u16(), u8()),
        lambda: mav.mission_request_encode(sid, 1, u16(), u8()),
        lambda: mav.mission_request_list_encode(sid, 1, u8()),
        lambda: mav.mission_ack_encode(sid, 1, u8(), u8()),
        lambda: mav.mission_set_current_encode(sid, 1, u16()),
        lambda: mav.mission_clear_all_encode(sid, 1, rnd.choice([1, 2, 7, 200])),     # never the mission itself
    ]
    for i in range(3000):
        c.send(rnd.choice(makers)())
        if i % 100 == 0:
            c.pump(0.01)
    c.pump_vehicle(6.0)                 # any transfer the noise began times out (5 s)
    mark = len(c.log)
    c.pump_vehicle(1.0)
    assert c.count_between("HEARTBEAT", mark) >= 1 and c.count_between("MISSION_CURRENT", mark) >= 1
    got = download(c, sid)              # whatever the noise left stored (a COUNT 0 clears, as in PX4)
    total = c.wait("MISSION_CURRENT", 10, since=len(c.log)).total
    assert total == (len(got) or 65535), f"MISSION_CURRENT says {total} items, the download {len(got)}"
    assert upload(c, sid, [waypoint(c, sid, i, z=7.0) for i in range(2)]).type == mavlink.MAV_MISSION_ACCEPTED
    assert [m.z for m in download(c, sid)] == [7.0, 7.0]
