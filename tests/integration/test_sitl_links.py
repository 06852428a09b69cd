"""`sitl` over real UDP MAVLink on loopback, as PX4 SITL clients use it: discovery, the API and GCS
links, stream rates and message intervals, and the small protocols (TIMESYNC, PING, FTP, mission).
Who a link streams to (its partner, PX4's rules) and the mavlink modes: test_px4_links.py.

Every test flies its own vehicle on its own instance numbers and ports (the `ports` fixture); the
GCS link sends to the test's `ports.gcs_port`, never to 14550. What the vehicle does is measured
in its own time, the stamps its telemetry carries (tests/mavclient.py): a slow or frozen host
changes how long a test takes, never what it sees. Wall-clock numbers below are timeouts only.
"""
import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl_helpers import HOLD_MODE, MS, RATE_TOL, assert_rates

NAN = float("nan")


def test_discovery_heartbeat_and_identity(vehicle):
    # a client listening where PX4's API link sends (14540+I) discovers the vehicle
    inst, _, c = vehicle(listen=True)
    hb = c.wait("HEARTBEAT")
    assert hb.get_srcSystem() == inst + 1 and hb.get_srcComponent() == 1
    assert hb.get_msgbuf()[0] == 0xFD                      # MAVLink 2
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode == 29 and hb.custom_mode == HOLD_MODE   # disarmed, AUTO.LOITER
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert c.peer == ("127.0.0.1", 14580 + inst)
    # PX4's onboard-link rates on the API link, in the vehicle's own time
    expected = {"ATTITUDE": 100.0, "ATTITUDE_QUATERNION": 50.0, "GLOBAL_POSITION_INT": 50.0, "HIGHRES_IMU": 50.0,
                "LOCAL_POSITION_NED": 30.0, "ODOMETRY": 30.0, "GPS_RAW_INT": 10.0, "HEARTBEAT": 1.0}
    assert_rates(c.rates_hz(expected, 3.0), expected, "API link")
    link = ("127.0.0.1", 14580 + inst)
    other = [(m.get_srcSystem(), m.get_type()) for a, m in c.foreign if a == link]
    assert not other, f"the vehicle's API link sent messages of other systems: {other[:5]}"
    assert set(c.addrs) == {link}


def test_message_intervals_requests_and_unsupported(vehicle):
    inst, _, c = vehicle()
    odom = mavlink.MAVLINK_MSG_ID_ODOMETRY
    assert c.set_interval(odom, 5000) == 0                                    # 200 Hz
    assert c.rate_hz("ODOMETRY", 2.0) == pytest.approx(200.0, rel=RATE_TOL)
    assert c.set_interval(odom, -1) == 0                                      # off
    mark = c.ack_index
    c.pump_vehicle(1.5)
    assert c.count_between("ODOMETRY", mark) == 0, "ODOMETRY still sent after SET_MESSAGE_INTERVAL -1"
    assert c.set_interval(odom, 0) == 0                                       # back to PX4's 30 Hz
    assert c.rate_hz("ODOMETRY", 2.0) == pytest.approx(30.0, rel=RATE_TOL)
    assert c.set_interval(9999, 1000) == mavlink.MAV_RESULT_FAILED
    # REQUEST_MESSAGE: the message comes with the ACK (before it, in the same poll)
    mark = len(c.log)
    assert c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    av = [m for _, m in c.log[mark:c.ack_index] if m.get_type() == "AUTOPILOT_VERSION"]
    assert av and av[0].capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert c.command(mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500, 0, 0, 0, 0, 0) == mavlink.MAV_RESULT_UNSUPPORTED
    # commands to another system id get no answer (PX4 ignores them)
    other_sysid = (inst + 50) % 254 + 1          # another vehicle's id (a uint8 for every instance)
    other = c.mav.command_long_encode(other_sysid, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert c.unanswered(other) == []
    # retries are answered, not re-run: arm three times, one "Armed" event; take off three times
    # (a re-run would restart the climb and say so again), one "Takeoff to" event
    for _ in range(3):
        assert c.arm() == 0
    for _ in range(3):
        assert c.takeoff() == 0
    c.sync()                             # every STATUSTEXT sent before has arrived
    assert sum("Armed by external command" in t for t in c.texts) == 1, c.texts
    assert sum("Takeoff to" in t for t in c.texts) == 1, c.texts
    # the same command, same ids, from another socket is a new command (a second `gcs takeoff`): it runs
    assert _from_another_socket(c, c.mav.command_long_encode(inst + 1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0,
                                                             NAN, NAN, NAN, NAN)) == 0
    c.sync()
    assert sum("Takeoff to" in t for t in c.texts) == 2, c.texts


def _from_another_socket(c, msg, timeout: float = 10.0) -> int | None:
    """msg, packed with c's system and component ids, sent from a new socket to c's link; the ACK's result."""
    mav = mavlink.MAVLink(None, srcSystem=c.mav.srcSystem, srcComponent=c.mav.srcComponent)
    mav.robust_parsing = True
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(0.2)
        end = time.monotonic() + timeout
        sock.sendto(msg.pack(mav), c.peer)
        while time.monotonic() < end:
            try:
                data = sock.recv(65536)
            except socket.timeout:
                continue
            for m in mav.parse_buffer(data) or []:
                if m.get_type() == "COMMAND_ACK":
                    return m.result
    return None


def test_timesync_ping_ftp_nak_and_mission_count(vehicle):
    inst, _, c = vehicle()
    c.send(c.mav.timesync_encode(0, 123456789))
    ts = c.wait("TIMESYNC", 10, lambda m: m.tc1 != 0)         # the answer, not the vehicle's own requests
    assert ts.ts1 == 123456789 and ts.tc1 > 0
    i = c.found_index
    lo, hi = c.stamp_before(i - 1), c.stamp_after(i + 1)          # the telemetry around the reply
    assert lo - MS <= ts.tc1 * 1e-9 <= hi + MS, \
        f"TIMESYNC tc1 {ts.tc1 * 1e-9} s is not the vehicle's clock ({lo}, {hi})"
    c.send(c.mav.ping_encode(42, 7, 0, 0))
    p = c.wait("PING", 10)
    assert (p.time_usec, p.seq, p.target_system, p.target_component) == (42, 7, 245, 190)
    req = [0] * 251
    req[0:4] = [5, 0, 9, 4]          # seq 5, session 9, OpenFileRO
    c.send(c.mav.file_transfer_protocol_encode(0, inst + 1, 1, req))
    nak = c.wait("FILE_TRANSFER_PROTOCOL", 10)
    assert list(nak.payload[:6]) == [6, 0, 9, 129, 1, 4] and nak.payload[12] == 10   # NAK FileNotFound
    assert (nak.target_system, nak.target_component) == (245, 190)
    c.send(c.mav.mission_request_list_encode(inst + 1, 1, 0))
    assert c.wait("MISSION_COUNT", 10).count == 0
