"""`sitl` over real UDP MAVLink on loopback, as PX4 SITL clients use it."""
import math
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavclient import NAN, MavClient
from conftest import next_instance

OFFBOARD, AUTO, POSCTL = 6, 4, 3
HOLD_MODE = (4 << 16) | (3 << 24)


@pytest.fixture
def vehicle(spawn):
    """(instance, sitl process, API-link client)."""
    made = []

    def _make(*extra):
        inst = next_instance()
        proc = spawn("sitl", "--instance", inst, "--zenoh", "none", *extra)
        client = MavClient(14540 + inst, target_sysid=inst + 1)
        client.connect(10.0)
        made.append(client)
        return inst, proc, client
    yield _make
    for c in made:
        c.close()


def test_discovery_heartbeat_and_identity(vehicle):
    inst, _, c = vehicle()
    hb = c.wait("HEARTBEAT")
    assert hb.get_srcSystem() == inst + 1 and hb.get_srcComponent() == 1
    assert hb.get_msgbuf()[0] == 0xFD                      # MAVLink 2
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode == 29 and hb.custom_mode == HOLD_MODE   # disarmed, AUTO.LOITER
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert c.peer == ("127.0.0.1", 14580 + inst)
    # PX4 onboard-link rates on the API link
    att = c.rate_hz("ATTITUDE", 2.0)
    assert 90 <= att <= 110
    assert 45 <= c.counts["HIGHRES_IMU"] / max(1, c.counts["ATTITUDE"]) * att <= 55


def test_gcs_link_answers_the_peer_that_talks_to_it(vehicle):
    inst, _, c = vehicle()
    # a GCS on another port: the GCS link (18570+I) answers whoever sends to it
    g = MavClient(0, target_sysid=inst + 1)
    try:
        g.peer = ("127.0.0.1", 18570 + inst)
        g.send(g.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))
        hb = g.wait("HEARTBEAT", 3.0)
        assert hb.get_srcSystem() == inst + 1
        assert 40 <= g.rate_hz("ATTITUDE", 1.5) <= 60            # NORMAL mode + SITL's 50 Hz override
    finally:
        g.close()


def test_takeoff_hold_land_with_telemetry_consistent_in_ned(vehicle):
    # GIVEN a vehicle spawned at ENU (3, 4, 0) facing 30 deg (ENU) from East
    inst, _, c = vehicle("--spawn", "3,4,0,30")
    lp = c.wait("LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.z) == pytest.approx((4.0, 3.0, 0.0), abs=1e-4)     # N = y, E = x
    assert math.degrees(c.wait("ATTITUDE").yaw) == pytest.approx(60.0, abs=0.01)  # 90 - 30
    home = c.wait("HOME_POSITION")
    assert (home.x, home.y) == pytest.approx((4.0, 3.0))
    assert c.wait("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    # WHEN armed and told to take off (default MIS_TAKEOFF_ALT 2.5 m)
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED
    assert c.wait("HEARTBEAT", 2, lambda m: m.base_mode & 128).system_status == mavlink.MAV_STATE_ACTIVE
    assert c.takeoff() == mavlink.MAV_RESULT_ACCEPTED
    assert c.wait("HEARTBEAT", 1, lambda m: m.custom_mode == (4 << 16) | (2 << 24))
    c.wait_text("Takeoff complete", 8)
    c.pump(1.0)
    # THEN every stream tells the same story, in NED/FRD
    lp, gp = c.last["LOCAL_POSITION_NED"], c.last["GLOBAL_POSITION_INT"]
    assert (lp.x, lp.y, lp.z) == pytest.approx((4.0, 3.0, -2.5), abs=0.02)
    assert gp.relative_alt == pytest.approx(2500, abs=20) and gp.alt == pytest.approx(488000 + 2500, abs=20)
    assert gp.lat == pytest.approx(473977420 + 4.0 / 6371000 * 180 / math.pi * 1e7, abs=2)
    imu = c.last["HIGHRES_IMU"]
    assert (imu.xacc, imu.yacc, imu.zacc) == pytest.approx((0.0, 0.0, -9.806), abs=0.02)   # hover, FRD
    odo = c.last["ODOMETRY"]
    assert (odo.x, odo.y, odo.z) == pytest.approx((lp.x, lp.y, lp.z), abs=0.05)
    att, q = c.last["ATTITUDE"], c.last["ATTITUDE_QUATERNION"]
    assert 2 * math.atan2(q.q4, q.q1) == pytest.approx(att.yaw, abs=1e-3)
    assert c.last["EXTENDED_SYS_STATE"].landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    assert c.last["HEARTBEAT"].custom_mode == HOLD_MODE
    # AND lands and disarms by itself
    assert c.land() == mavlink.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", 12, lambda m: not m.base_mode & 128)
    lp = c.wait("LOCAL_POSITION_NED")
    assert lp.z == pytest.approx(0.0, abs=1e-6)


def test_offboard_attitude_roll_right_moves_east_when_facing_north(vehicle):
    # GIVEN a vehicle facing North (ENU yaw 90 deg), armed, hovering on offboard attitude setpoints
    inst, _, c = vehicle("--spawn", "0,0,0,90")
    hover = 9.806 / 25.3
    # OFFBOARD needs a fresh setpoint first (PX4's rule)
    assert c.set_mode(OFFBOARD) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    c.attitude_target(thrust=hover + 0.1)
    assert c.set_mode(OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    hb = c.after_ack("HEARTBEAT", 0.1)     # sent right after the ACK, not at the next 1 Hz beat
    assert hb.custom_mode == OFFBOARD << 16 and hb.base_mode == 17
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED
    t_end = time.monotonic() + 5.0
    while time.monotonic() < t_end:        # climb clear of the ground (0.5 m)
        c.attitude_target(thrust=hover + 0.1)
        c.pump(0.02)
        if c.last.get("LOCAL_POSITION_NED") is not None and c.last["LOCAL_POSITION_NED"].z < -0.5:
            break
    assert c.last["LOCAL_POSITION_NED"].z < -0.5
    # WHEN rolled 10 deg right (FRD), yaw north (NED yaw 0): q = (cos 5deg, sin 5deg, 0, 0), for 1.5 s
    # of vehicle time (a slow host must not shorten the manoeuvre)
    r = math.radians(10) / 2
    t0_ms = c.last["LOCAL_POSITION_NED"].time_boot_ms
    t_end = time.monotonic() + 10.0
    while time.monotonic() < t_end and c.last["LOCAL_POSITION_NED"].time_boot_ms - t0_ms < 1500:
        c.attitude_target(q=(math.cos(r), math.sin(r), 0, 0), thrust=hover / math.cos(2 * r))
        c.pump(0.02)
    # THEN it rolled right and accelerates East (+y in NED) without moving North
    att, lp = c.last["ATTITUDE"], c.last["LOCAL_POSITION_NED"]
    assert math.degrees(att.roll) == pytest.approx(10.0, abs=0.5)
    assert lp.vy > 1.0 and abs(lp.vx) < 0.1
    tgt = c.last["ATTITUDE_TARGET"]
    assert tgt.q[1] == pytest.approx(math.sin(r), abs=1e-3)


def test_offboard_loss_failsafe_holds_then_lands(vehicle):
    inst, _, c = vehicle()
    assert c.set_param("COM_OBL_LAND_T", 2.0).param_value == 2.0
    assert c.arm() == 0 and c.takeoff() == 0
    c.wait_text("Takeoff complete", 8)
    c.position_target(0.0, 0.0, -3.0)
    assert c.set_mode(OFFBOARD) == 0
    t_end = time.monotonic() + 1.0
    while time.monotonic() < t_end:
        c.position_target(0.0, 0.0, -3.0)
        t_stop = time.monotonic()          # the last setpoint sent
        c.pump(0.05)
    # WHEN the setpoints stop
    hb = c.wait("HEARTBEAT", 3.0, lambda m: m.custom_mode == HOLD_MODE)
    t_hold = time.monotonic() - t_stop
    # THEN Hold within COM_OF_LOSS_T (1 s), announced by a HEARTBEAT at once (not at the next 1 Hz beat),
    # with a CRITICAL status and a STATUSTEXT
    assert 0.95 <= t_hold <= 1.3
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL
    assert any("offboard control lost" in t for t in c.texts)
    z_hold = c.wait("LOCAL_POSITION_NED").z
    # AND after COM_OBL_LAND_T (2 s) it lands
    c.wait("HEARTBEAT", 4.0, lambda m: m.custom_mode == (4 << 16) | (6 << 24))
    assert z_hold == pytest.approx(-3.0, abs=0.3)


def test_parameters_list_read_set_and_refuse(vehicle):
    inst, _, c = vehicle()
    c.send(c.mav.param_request_list_encode(inst + 1, 1))
    c.pump(3.0)
    values = [m for _, m in c.log if m.get_type() == "PARAM_VALUE"]
    count = values[0].param_count
    assert count > 40 and {m.param_index for m in values} == set(range(count))
    names = {m.param_id: m.param_value for m in values}
    assert names["SIH_MASS"] == 1.0 and names["SIH_IXX"] == pytest.approx(2.3e-3)
    assert names["COM_OF_LOSS_T"] == 1.0 and names["STT_K7"] == 5.0 and names["SR1_ATT"] == 100.0
    c.send(c.mav.param_request_read_encode(inst + 1, 1, b"SIH_IZZ", -1))
    assert c.wait("PARAM_VALUE", 2, lambda m: m.param_id == "SIH_IZZ").param_value == pytest.approx(5.09e-3)
    by_index = {m.param_index: m.param_id for m in values}
    c.send(c.mav.param_request_read_encode(inst + 1, 1, b"", 3))
    assert c.wait("PARAM_VALUE", 2, lambda m: m.param_index == 3).param_id == by_index[3]
    # out of range: refused, old value kept, STATUSTEXT says why
    assert c.set_param("SIH_MASS", -3.0).param_value == 1.0
    c.wait_text("SIH_MASS refused", 2)
    # in range: applied, and it changes what the vehicle does
    assert c.set_param("MIS_TAKEOFF_ALT", 4.0).param_value == 4.0
    assert c.set_param("SR1_ATT", 20.0).param_value == 20.0
    assert 15 <= c.rate_hz("ATTITUDE", 1.5) <= 25
    assert c.arm() == 0 and c.takeoff() == 0
    c.wait_text("Takeoff complete", 10)
    assert c.wait("LOCAL_POSITION_NED").z == pytest.approx(-4.0, abs=0.05)


def test_message_intervals_requests_and_unsupported(vehicle):
    inst, _, c = vehicle()
    odom = mavlink.MAVLINK_MSG_ID_ODOMETRY
    assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, odom, 5000) == 0       # 200 Hz
    assert 180 <= c.rate_hz("ODOMETRY", 1.5) <= 215
    assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, odom, -1) == 0
    assert c.rate_hz("ODOMETRY", 1.0) == 0
    assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, odom, 0) == 0          # back to 30 Hz
    assert 25 <= c.rate_hz("ODOMETRY", 1.5) <= 35
    assert c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == mavlink.MAV_RESULT_FAILED
    assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    c.pump(0.2)
    av = c.last["AUTOPILOT_VERSION"]          # sent with the ACK
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert c.command(mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, 0, 0, 10) == mavlink.MAV_RESULT_UNSUPPORTED
    # commands to another system id get no answer (PX4 ignores them)
    assert c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=0.5, target=inst + 50) is None
    # retries are idempotent: arm three times, one "Armed" event
    for _ in range(3):
        assert c.arm() == 0
    c.pump(0.5)
    assert sum("Armed by external command" in t for t in c.texts) == 1


def test_timesync_ping_ftp_nak_and_mission_count(vehicle):
    inst, _, c = vehicle()
    c.send(c.mav.timesync_encode(0, 123456789))
    ts = c.wait("TIMESYNC", 1)
    assert ts.ts1 == 123456789 and ts.tc1 > 0
    c.send(c.mav.ping_encode(42, 7, 0, 0))
    p = c.wait("PING", 1)
    assert (p.time_usec, p.seq, p.target_system, p.target_component) == (42, 7, 245, 190)
    req = [0] * 251
    req[0:4] = [5, 0, 9, 4]          # seq 5, session 9, OpenFileRO
    c.send(c.mav.file_transfer_protocol_encode(0, inst + 1, 1, req))
    nak = c.wait("FILE_TRANSFER_PROTOCOL", 1)
    assert list(nak.payload[:6]) == [6, 0, 9, 129, 1, 4] and nak.payload[12] == 10   # NAK FileNotFound
    assert (nak.target_system, nak.target_component) == (245, 190)
    c.send(c.mav.mission_request_list_encode(inst + 1, 1, 0))
    assert c.wait("MISSION_COUNT", 1).count == 0


def test_sigterm_exits_cleanly_within_a_second(vehicle):
    inst, proc, c = vehicle()
    t0 = time.monotonic()
    proc.p.terminate()
    assert proc.p.wait(2.0) == 0
    assert time.monotonic() - t0 < 1.0
    assert "stopped at t =" in proc.output()


def test_bad_command_line_is_one_line(cli_env):
    import subprocess
    for args, needle in ((["--instance", "-1"], "--instance"), (["--spawn", "1,2"], "--spawn"),
                         (["--config", "/nonexistent.toml"], "/nonexistent.toml: no such file"),
                         (["--speed", "0"], "--speed")):
        r = subprocess.run(["sitl"] + args, capture_output=True, text=True, env=cli_env, timeout=30)
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
