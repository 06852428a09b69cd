"""An agent's telemetry received in C (one recvmmsg, each datagram read by frames_kernel.c,
TelemetryReader.receive) against the Python loop (recvfrom, VehicleLink._poll_python), over real
loopback UDP: the same datagrams, the same estimates and link state."""
import math
import random
import select
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink

from fleet.live.agent import mavlink_io
from fleet.live.agent.mavlink_io import VehicleLink
from flightlink import signing

pytestmark = pytest.mark.unit
KINDS = ["tick"] * 10 + ["imu first", "odometry alone", "other system", "heartbeat", "ack", "garbage", "bad crc",
                         "mavlink 1", "text", "burst", "mixed burst", "unsigned tick", "nothing"]
KEY = bytes(range(32))


class Side:
    def __init__(self, instance: int, port_base: int, python: bool, signed: bool):
        self.link = VehicleLink(instance, 100.0, 9.81, port_base=port_base, signing_key=KEY if signed else None)
        self.link.sim_clock = True                    # stamps from sim time: the two sides comparable
        self.python = python
        self.tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.tx.bind(("127.0.0.1", 0))
        self.to = self.link.sock.getsockname()
        self.mav = mavlink.MAVLink(None, self.link.sysid, 1)
        self.plain = mavlink.MAVLink(None, self.link.sysid, 1)
        if signed:
            signing.enable(self.mav, KEY)
        self.other = mavlink.MAVLink(None, self.link.sysid + 9, 1)
        self.v1 = mavlink.MAVLink(None, self.link.sysid, 1)
        self.v1.WIRE_PROTOCOL_VERSION = "1.0"

    def frames(self, kind: str, k: int, rnd) -> list[bytes]:
        t_us = 1000 * (10 * k + 7)
        a = 0.3 * math.sin(k / 7.0)
        q = [math.cos(a / 2), 0.0, 0.1 * math.sin(a / 2), math.sin(a / 2)]

        def odo(mav):
            return mav.odometry_encode(t_us, 1, 2, 0.1 * k, -0.2 * k, -5.0 - a, q, 1.0 + a, 0.5, -0.1, 0.01, a, -0.2,
                                       [math.nan] * 21, [math.nan] * 21).pack(mav)

        def imu(mav, dt_us=0):
            return mav.highres_imu_encode(t_us + dt_us, 0.1 * a, -0.2, -9.81 + a, a, 0.2, -0.3, 0.2, 0.0, 0.4,
                                          1013.0, 0.0, 10.0 + a, 20.0, 0x1FFF).pack(mav)
        m = self.mav
        return {
            "tick": [odo(m) + imu(m)],
            "imu first": [imu(m) + odo(m)],
            "odometry alone": [odo(m)],
            "other system": [odo(self.other) + imu(self.other)],
            "heartbeat": [m.heartbeat_encode(2, 12, 129, 393216, 4).pack(m)],
            "ack": [m.command_ack_encode(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0).pack(m)],
            "garbage": [bytes(rnd.randrange(256) for _ in range(60))],
            "bad crc": [(lambda d: d[:-1] + bytes((d[-1] ^ 0x33,)))(odo(m) + imu(m))],
            "mavlink 1": [imu(self.v1)],
            "text": [m.statustext_encode(4, b"hello from uav", 0, 0).pack(m)],
            "burst": [odo(m) + imu(m, 1000 * j) for j in range(70)],      # more than one recvmmsg holds
            "mixed burst": [odo(m), odo(m) + imu(m), imu(m, 1000), odo(m), m.heartbeat_encode(2, 12, 0, 0, 4).pack(m),
                            odo(m) + imu(m, 2000)],
            "unsigned tick": [odo(self.plain) + imu(self.plain)],
            "nothing": [],
        }[kind]

    def poll(self, monkeypatch):
        select.select([self.link.sock], [], [], 0.05)
        if self.python:
            monkeypatch.setattr(mavlink_io.TELEMETRY_READER, "receive", lambda fd: None)
        try:
            return self.link.poll()
        finally:
            monkeypatch.undo()

    def state(self):
        ln = self.link
        hb = ln.heartbeat.to_dict() if ln.heartbeat is not None else None
        return (ln.counters, hb, ln.acks, ln.texts, ln.imu_prev, ln.imu_last, ln.peer == self.tx.getsockname(),
                ln.interval_acks)


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_received_in_c_the_agent_sees_what_the_python_loop_sees(monkeypatch, ports, signed):
    """GIVEN two agents' links, one reading in C, one with recvfrom, fed the same datagrams
    (telemetry ticks in either order, another system's, HEARTBEAT, COMMAND_ACK, STATUSTEXT, MAVLink
    1, garbage, a bad CRC, a burst of 70 queued datagrams, a mixed burst; on signed links, unsigned
    ticks too) WHEN each is polled THEN both give the same estimates and end with the same counters,
    heartbeat, acks, texts, IMU samples and peer."""
    if not mavlink_io.TELEMETRY_READER.available:
        pytest.skip("no C compiler here")
    rnd = random.Random(5)
    base = ports.agent_port_base
    sides = [Side(0, base, False, signed), Side(1, base, True, signed)]
    try:
        for k in range(300):
            kind = KINDS[rnd.randrange(len(KINDS))]
            got = []
            for s in sides:
                for data in s.frames(kind, k, random.Random(k)):
                    s.tx.sendto(data, s.to)
                got.append(s.poll(monkeypatch))
            assert got[0] == got[1], (k, kind)
            assert sides[0].state() == sides[1].state(), (k, kind)
        c = sides[0].link.counters
        assert c["rx"] > 300 and c["bad"] > 5 and sides[0].link.heartbeat is not None and sides[0].link.acks
        assert (c["refused"] > 5) == signed
    finally:
        for s in sides:
            s.link.close()
            s.tx.close()
