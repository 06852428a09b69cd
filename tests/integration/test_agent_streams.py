"""An agent asks its vehicle for the stream rates it needs until every request is acknowledged
(fleet/live/agent/mavlink_io.py VehicleLink.streams_set), over real UDP on loopback."""
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from fleet.live.agent.mavlink_io import STREAM_BURSTS_MAX, STREAM_REQUESTS, VehicleLink


def read_requests(sock, wait_s: float = 1.0) -> list:
    """The agent's messages that reach the vehicle's socket within wait_s."""
    rx, out, end = mavlink.MAVLink(None), [], time.monotonic() + wait_s
    sock.settimeout(0.05)
    while time.monotonic() < end:
        try:
            data, addr = sock.recvfrom(65536)
        except socket.timeout:
            if out:
                break
            continue
        out.extend((m, addr) for m in rx.parse_buffer(data) or [])
    return out


def intervals(msgs) -> list:
    return [m for m, _ in msgs if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]


def test_lost_stream_requests_are_asked_again_until_all_are_acknowledged(ports):
    """GIVEN an agent linked to a vehicle that acknowledges only the last of its SET_MESSAGE_INTERVAL
    requests (the other thirteen lost, as once under host freezes) WHEN the next heartbeat comes THEN
    the agent asks for every rate again and is not ready for the lockstep clock; AND once all are
    acknowledged it is, and asks no more."""
    instance = ports.first_instance
    link = VehicleLink(instance, 100.0, 9.81, port_base=ports.agent_port_base)
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    tx = mavlink.MAVLink(None, srcSystem=instance + 1, srcComponent=1)
    agent_addr = ("127.0.0.1", ports.agent_port_base + instance)

    def say(msg):
        vehicle.sendto(msg.pack(tx), agent_addr)
        time.sleep(0.05)
        link.poll()

    def ack(n):
        for _ in range(n):
            say(tx.command_ack_encode(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 245, 191))

    try:
        say(tx.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 29, 0, 3, 3))
        assert link.peer == vehicle.getsockname()
        link.housekeeping(0.0)
        first = intervals(read_requests(vehicle))
        assert len(first) == STREAM_REQUESTS == 14
        assert {(m.param1, m.param2) for m in first} >= {(mavlink.MAVLINK_MSG_ID_ODOMETRY, 10000.0),
                                                        (mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 10000.0),
                                                        (mavlink.MAVLINK_MSG_ID_TIMESYNC, -1.0)}     # it syncs no clock
        ack(1)
        say(tx.param_value_encode(b"SIM_THR_MAX_N", 20.0, mavlink.MAV_PARAM_TYPE_REAL32, 3, 0))
        assert not link.streams_set
        link.housekeeping(1.5)
        assert len(intervals(read_requests(vehicle))) == STREAM_REQUESTS
        ack(STREAM_REQUESTS)
        assert link.streams_set
        link.housekeeping(3.0)
        assert intervals(read_requests(vehicle, 0.3)) == []
        # AND on a link that never acknowledges them all (heavy loss) it asks STREAM_BURSTS_MAX times, then flies on
        link.interval_acks, link.stream_bursts = 0, 0
        for k in range(STREAM_BURSTS_MAX + 2):
            link.housekeeping(4.0 + 1.5 * k)
            if k < STREAM_BURSTS_MAX:
                assert len(intervals(read_requests(vehicle))) == STREAM_REQUESTS, k
                ack(1)
            else:
                assert intervals(read_requests(vehicle, 0.3)) == [], k
        assert link.streams_set
    finally:
        link.close()
        vehicle.close()
