"""An agent flies each telemetry sample for the instant it was read, not for the instant its hub's
round began: a datagram that arrives while the round runs (a loaded host) is read after the round's
`now`, and a command computed for that `now` is for a moment before the sample was even heard
(OwnEstimate.tau_at clamps to 0), so its setpoint is stamped early. A real agent, a real UDP link
to a stand-in vehicle and a real Zenoh session (its own loopback router); the link's clock is the
test's, so the instants are exact."""
import math
import select
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink

from fleet.live.agent.estimate import MAX_TRANSPORT_S
from fleet.live.agent.hub import AgentHub
from fleet.live.agent.runner import Agent
from flightlink.wire import VehicleState
from flightlink.zsession import open_router
from harness import allocate_ports

pytestmark = pytest.mark.integration
T0 = 1_800_000_000.0          # wall time of the vehicle's sample at 6 s
LATE_S = 0.004                # the late sample is read this long after the round began


def _frames(mav, k: int) -> bytes:
    t_us = 6_000_000 + 10_000 * k
    q = [1.0, 0.0, 0.0, 0.0]
    odo = mav.odometry_encode(t_us, 1, 2, 1.0, -2.0, -3.0, q, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, [math.nan] * 21,
                              [math.nan] * 21).pack(mav)
    imu = mav.highres_imu_encode(t_us, 0.0, 0.0, -9.8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0).pack(mav)
    return odo + imu


def test_a_sample_read_after_the_round_began_is_flown_for_its_read_instant():
    """GIVEN a follower flying on its own telemetry (its leader's one sample gone stale) whose clock
    has learnt its vehicle's samples on time WHEN a sample 10 ms on is read 4 ms late, in a hub
    round that began at the sample's own instant THEN the setpoint sent is for the vehicle's time
    at the read (OwnEstimate.stamp_at: the sample's time plus the transport it allows, 2 ms), as
    for a sample read 30 ms late; the round's instant stamped it 2 ms before the sample itself."""
    ports = allocate_ports()
    instance = ports.first_instance
    session = open_router(f"tcp/127.0.0.1:{ports.zenoh_port}")
    hub = AgentHub()
    agent = Agent(instance, session, hub=hub, port_base=ports.agent_port_base)
    agent.fast = None                                      # the Python path (the C one reads at its own instant)
    clock = [T0]
    agent.link.wall_clock = lambda: clock[0]
    agent.link._next_heartbeat = math.inf
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    mav = mavlink.MAVLink(None, instance + 1, 1)
    to = ("127.0.0.1", ports.agent_port_base + instance)
    parser = mavlink.MAVLink(None)

    def tick(k: int, read_at: float, round_now: float) -> list:
        vehicle.sendto(_frames(mav, k), to)
        assert select.select([agent.link.sock], [], [], 2.0)[0], "the datagram did not arrive"
        clock[0] = read_at
        agent.on_telemetry(round_now)
        sent = []
        vehicle.settimeout(0.05)
        try:
            while True:
                sent += [m for m in parser.parse_buffer(vehicle.recv(4096)) or [] if m.get_type() == "SET_ATTITUDE_TARGET"]
        except socket.timeout:
            pass
        return sent

    try:
        core = agent.core
        leader = "uav" + str(instance + 101)                      # not itself
        core.configure_follower(leader, (1.5, -1.0, 0.0))
        agent.max_thrust_n = 27.0
        for k in range(5):                                # on time: the clock learns wall = T0 + (sim - 6 s)
            tick(k, T0 + 0.01 * k, T0 + 0.01 * k)
        core.phase = "fly"
        agent.bus.leader_inbox.append(VehicleState(leader, 1, T0 + 0.03, 6.03, (2.0, 1.0, 3.0), (1.0, 0.0, 0.0),
                                                   (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                                   (0.0, 0.0, 0.0), True, "OFFBOARD", "leader"))
        hub.wake(agent)
        hub._serve_leaders(T0 + 0.04)
        on_time = tick(5, T0 + 0.05 + 0.03, T0 + 0.05 + 0.03)          # 30 ms after it: the leader stale
        assert core.leader_stale(T0 + 0.08) and on_time, on_time
        late = tick(6, T0 + 0.09 + LATE_S, T0 + 0.09)                   # read 4 ms into a round at its instant
        assert len(late) == 1, late
        transport_ms = round(MAX_TRANSPORT_S * 1000)
        assert on_time[-1].time_boot_ms == 6050 + transport_ms, on_time[-1].time_boot_ms
        assert late[0].time_boot_ms == 6060 + transport_ms, late[0].time_boot_ms
    finally:
        vehicle.close()
        hub.close()
        session.close()
