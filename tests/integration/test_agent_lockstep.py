"""An agent on the lockstep clock (fleet/live/agent/lockstep.py) with a real Zenoh session: the
manager's requests change what a held frame waits on, and the frame is answered then, since the
vehicle sends nothing more until it is."""
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from fleet.live.agent.estimate import OwnEstimate
from fleet.live.agent.hub import AgentHub
from fleet.live.agent.runner import Agent
from fleet.live.agent_calls import call_each
from flightlink import keys, zsession
from flightlink import requests as rq
from flightlink.wire import ClockGrant, FrameDone, encode

pytestmark = pytest.mark.integration


def _request(hub, session, vid, req) -> dict:
    """req over Zenoh to the agent, its hub turned on this thread meanwhile (what AgentHub.run does)."""
    with ThreadPoolExecutor(1) as pool:
        reply = pool.submit(call_each, session, {vid: req}, 5.0)
        while not reply.done():
            hub.iterate(0.01)
            hub.serve_queries()
        return reply.result()[vid]


def _hover_estimate(t_s: float) -> OwnEstimate:
    chi = (0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return OwnEstimate(t_s, t_s, chi, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), t_s)


def _granted_agent(ports, session, hub, done: list, until_us: int) -> tuple:
    """A lockstep agent of instance 0 holding the clock's grant up to until_us, and a subscriber that
    puts its FrameDones in `done`."""
    agent = Agent(ports.instance(0), session, hub=hub, port_base=ports.agent_port_base, lockstep=True)
    sub = session.declare_subscriber(keys.clock_agent(agent.vid),
                                     lambda s: done.append(FrameDone.decode(s.payload.to_bytes())))
    session.put(keys.CLOCK_GRANT, encode(ClockGrant(1, until_us, 1_000, time.time(), 0.0)))
    end = time.monotonic() + 5.0
    while agent.lockstep.grant is None and time.monotonic() < end:
        time.sleep(0.01)
    if agent.lockstep.grant is None:
        sub.undeclare()
        raise AssertionError("the clock's grant never reached the agent")
    return agent, sub


def test_a_follower_holding_a_frame_for_its_leader_answers_it_once_made_the_leader(ports):
    """GIVEN a lockstep agent following another vehicle, holding its vehicle's frame of 1.000 s
    until that leader's state of the frame is in
    WHEN the manager makes it the leader (`gcs leader set`: ConfigureLeader), before that state came
    THEN it answers the frame at once (a FrameDone for 1000 ms): a leader waits on nobody. (It held
    the frame for good: its vehicle sent no other, the old leader's agent, made its follower, waited
    on it, and the whole fleet stood still, mid-hand-over, in test_external_leader.py.)"""
    session = zsession.open_router(ports.router)
    hub = AgentHub()
    done: list[FrameDone] = []
    other, sub = ports.vid(1), None
    try:
        agent, sub = _granted_agent(ports, session, hub, done, 2_000_000)
        assert _request(hub, session, agent.vid, rq.ConfigureFollower(other, (1.0, 1.0, 0.0)))["ok"]
        agent.lockstep.on_estimates([_hover_estimate(1.0)])
        held = agent.lockstep.status()
        assert held["frames_ms"] == [1000] and held["frames_answered"] == 0, held

        reply = _request(hub, session, agent.vid, rq.ConfigureLeader({"kind": "hover", "start": [0.0, 0.0, 2.0]}, 1.0))

        assert reply["ok"], reply
        after = agent.lockstep.status()
        assert after["frames_ms"] == [] and after["frames_answered"] == 1, after
        end = time.monotonic() + 5.0
        while not done and time.monotonic() < end:
            time.sleep(0.01)
        assert [(d.vehicle, d.frame_ms) for d in done] == [(agent.vid, 1000)]
    finally:
        if sub is not None:
            sub.undeclare()
        hub.close()
        session.close()


def test_a_frame_repeated_while_the_clock_waits_is_answered_once(ports):
    """GIVEN a lockstep agent that holds the clock's grant
    WHEN its vehicle's t = 0 frame comes three times (the vehicle repeats it until the clock runs,
    for an agent that bound its port late: sitl/loop/lockstep.py send_first_frame_again)
    THEN it answers that frame once (one FrameDone for 0 ms, one row) and counts the two repeats,
    so the rows of a run do not depend on how long the fleet took to link up; the next frame is
    answered as usual."""
    session = zsession.open_router(ports.router)
    hub = AgentHub()
    done: list[FrameDone] = []
    sub = None
    try:
        agent, sub = _granted_agent(ports, session, hub, done, 0)
        for _ in range(3):
            agent.lockstep.on_estimates([_hover_estimate(0.0)])
        agent.lockstep.on_estimates([_hover_estimate(0.01)])

        st = agent.lockstep.status()
        assert st["frames_answered"] == 2 and agent.lockstep.counters["frames_repeated"] == 2, \
            (st, agent.lockstep.counters)
        end = time.monotonic() + 5.0
        while len(done) < 2 and time.monotonic() < end:
            time.sleep(0.01)
        time.sleep(0.2)                      # a third FrameDone would be here by now
        assert [d.frame_ms for d in done] == [0, 10], [d.frame_ms for d in done]
    finally:
        if sub is not None:
            sub.undeclare()
        hub.close()
        session.close()
