"""A leader's state to the followers of its own process (fleet/live/agent/zenoh_io.py LeaderFeeds):
handed over directly at the put, once; Zenoh still carries it to everyone else, and a leader in
another process still comes through Zenoh. Real sessions on a loopback router (the test's port)."""
import time

import pytest

from fleet.live.agent.zenoh_io import AgentBus, LeaderFeeds
from flightlink import keys
from flightlink.wire import VehicleState, encode_state
from flightlink.zsession import open_client, open_router
from waiting import wait_for

pytestmark = pytest.mark.integration
Z3 = (0.0, 0.0, 0.0)


def state(vid: str, seq: int) -> bytes:
    return encode_state(vid, seq, 1000.0 + seq * 0.01, seq * 0.01, (float(seq), 0.0, 2.0), Z3, Z3, Z3, Z3, Z3, Z3,
                        True, "OFFBOARD", "leader")


class Owner:
    pass


def test_a_leader_in_the_process_reaches_its_followers_once_and_zenoh_carries_it_on(ports):
    """GIVEN a leader's bus and a follower's bus on one process's LeaderFeeds, and a subscriber in
    another session WHEN the leader publishes three states THEN the follower has each exactly once,
    in order, at once (before any Zenoh thread ran: in the inbox when publish returns), and stays at
    three after Zenoh's own local delivery had time to come; the other session hears all three;
    a state published by another process on the leader's key (a leader agent elsewhere) reaches
    the follower through Zenoh."""
    router = open_router(ports.router)
    s1, s2 = open_client(ports.router), open_client(ports.router)
    woken = []
    try:
        feeds = LeaderFeeds(s1, woken.append)
        lead, fol = AgentBus(s1, "uav7", feeds), AgentBus(s1, "uav8", feeds)
        fol.owner = Owner()
        fol.follow("uav7")
        heard = []
        s2.declare_subscriber(keys.state("uav7"), lambda smp: heard.append(smp.payload.to_bytes()))
        time.sleep(0.5)                                  # the subscriptions known to the router
        for seq in (1, 2, 3):
            lead.publish(state("uav7", seq))
            assert len(fol.leader_inbox) == seq          # handed over in the publishing thread
        wait_for("the other session's three states", lambda: len(heard) == 3, 10)
        time.sleep(0.5)                                  # Zenoh's own local delivery: recognised, dropped
        got = list(fol.leader_inbox)
        assert [g.seq for g in got] == [1, 2, 3] and all(isinstance(g, VehicleState) for g in got)
        assert woken.count(fol.owner) == 3
        remote = s2.declare_publisher(keys.state("uav7"))
        remote.put(state("uav7", 4))
        wait_for("the state from another process", lambda: len(fol.leader_inbox) == 4, 10)
        assert fol.leader_inbox[-1].seq == 4
        lead.close()
        fol.close()
    finally:
        for s in (s1, s2, router):
            s.close()
