"""The agent's Zenoh side: its vehicle's state out, the leader's state in, a control queryable,
a liveliness token. Callbacks only queue and wake the agents' loop (a pipe).

A leader's state is subscribed once per process and decoded once (LeaderFeeds), then handed to
every follower of that process: thirty followers cost one decode per sample, not thirty. A leader
whose agent runs in the same process hands its state to them directly, before the put (Zenoh's
callback thread is off that path; Zenoh's own local delivery of the same sample is recognised by
its bytes and dropped), while Zenoh carries it to everyone else."""
from __future__ import annotations

import time
from collections import deque

import zenoh

from flightlink import keys
from flightlink.wire import VehicleState, WireError
from flightlink.zsession import CLOCK_QOS, undeclare_all

LEADER_GONE = b"__leader_gone__"     # queued when a leader's liveliness token disappears
QUERY_QUEUE = 64                     # control queries held per agent (older ones go unanswered beyond)
LOCAL_KEPT = 16                      # a leader's states handed over here, which Zenoh's local delivery then repeats


class LeaderFeeds:
    """One subscription (state + liveliness) per leader per process, fanned out to its followers."""

    def __init__(self, session: zenoh.Session, wake):
        self.session, self.wake = session, wake
        self.feeds: dict = {}
        self.decode_ns = 0                 # time spent decoding leader states (Zenoh's threads)

    def subscribe(self, leader: str, bus: "AgentBus") -> None:
        feed = self.feeds.get(leader)
        if feed is None:
            feed = {"buses": set(), "local": deque(maxlen=LOCAL_KEPT)}
            feed["sub"] = self.session.declare_subscriber(keys.state(leader), lambda s: self._on_state(feed, s))
            feed["alive"] = self.session.liveliness().declare_subscriber(
                keys.alive_any(leader), lambda s: self._on_alive(feed, s))
            self.feeds[leader] = feed
        feed["buses"].add(bus)

    def unsubscribe(self, leader: str, bus: "AgentBus") -> None:
        feed = self.feeds.get(leader)
        if feed is None:
            return
        feed["buses"].discard(bus)
        if not feed["buses"]:
            undeclare_all((feed["sub"], feed["alive"]))
            del self.feeds[leader]

    def _deliver(self, feed, item) -> None:
        for bus in list(feed["buses"]):
            bus.leader_inbox.append(item)
            self.wake(bus.owner)

    def local(self, leader: str, state: bytes) -> None:
        """The leader's agent is in this process: its followers here get `state` now (the hub's thread)."""
        feed = self.feeds.get(leader)
        if feed is None:
            return
        feed["local"].append(state)
        t0 = time.perf_counter_ns()
        try:
            item = VehicleState.decode(state)
        except WireError as exc:
            item = exc
        self.decode_ns += time.perf_counter_ns() - t0
        self._deliver(feed, item)

    def _on_state(self, feed, sample) -> None:
        payload = sample.payload.to_bytes()
        try:
            seen = payload in feed["local"]   # delivered already, from this process's own put
        except RuntimeError:                  # the hub's thread added one meanwhile: a repeat is harmless
            seen = False
        if seen:
            return
        t0 = time.perf_counter_ns()
        try:
            item = VehicleState.decode(payload)
        except WireError as exc:
            item = exc                     # each follower counts it as a bad payload
        self.decode_ns += time.perf_counter_ns() - t0
        self._deliver(feed, item)

    def _on_alive(self, feed, sample) -> None:
        if not str(sample.kind).endswith("PUT"):       # a token went away: the leader is gone
            self._deliver(feed, LEADER_GONE)


class AgentBus:
    def __init__(self, session: zenoh.Session, vid: str, feeds: LeaderFeeds, on_query=None, lockstep: bool = False):
        """on_query(): from Zenoh's thread, a control query is queued (the hub then serves this agent's
        queries, instead of asking every agent's queryable at each of its ~700 wake-ups a second).
        lockstep: the states are never dropped (CLOCK_QOS). In real time a state dropped on a full queue
        is one a newer one replaces; in lockstep a follower in another process that missed its leader's
        state of a frame flew that frame on the one before (10 ms old), and the run's numbers were the
        host's: `fleet up --lockstep --agent-processes` differed from run to run by up to 0.1 mm."""
        self.session, self.vid = session, vid
        self.feeds = feeds
        self.owner = None                  # the agent, set by the agent
        self.leader_inbox: deque = deque(maxlen=64)
        self.queries: deque = deque(maxlen=QUERY_QUEUE)
        self._on_query_queued = on_query
        self.control = session.declare_queryable(keys.agent(vid), self._on_query)
        qos = CLOCK_QOS if lockstep else {"congestion_control": zenoh.CongestionControl.DROP, "express": True,
                                          "priority": zenoh.Priority.REAL_TIME}
        self.publisher = session.declare_publisher(keys.state(vid), **qos)
        self.token = session.liveliness().declare_token(keys.alive("agent", vid))
        self.leader = None

    def follow(self, leader: str | None) -> None:
        """Receive the leader's states and learn when its liveliness (sitl or agent) goes away."""
        if leader == self.leader:
            return
        if self.leader is not None:
            self.feeds.unsubscribe(self.leader, self)
        self.leader = leader
        if leader is not None:
            self.feeds.subscribe(leader, self)

    def publish(self, state: bytes) -> None:
        """A VehicleState's binary form (flightlink/wire.py encode_state), 100 Hz per vehicle: to this
        process's followers of it first, then on Zenoh."""
        self.feeds.local(self.vid, state)
        self.publisher.put(state)

    def _on_query(self, query) -> None:
        self.queries.append(query)          # a Query may be answered after its callback returns
        if self._on_query_queued is not None:
            self._on_query_queued()

    def next_query(self):
        return self.queries.popleft() if self.queries else None

    def close(self) -> None:
        self.follow(None)
        undeclare_all((self.control, self.publisher, self.token))
