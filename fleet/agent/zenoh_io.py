"""The agent's Zenoh side: its vehicle's state out, the leader's state in, a control queryable,
a liveliness token. Callbacks only queue payloads and wake the agent's loop (a pipe)."""
from __future__ import annotations

import os
from collections import deque

import zenoh

from fleet import keys
from fleet.wire import encode

LEADER_GONE = b"__leader_gone__"     # queued when a leader's liveliness token disappears


class AgentBus:
    def __init__(self, session: zenoh.Session, vid: str):
        self.session, self.vid = session, vid
        self.wake_r, self.wake_w = os.pipe()
        os.set_blocking(self.wake_r, False)
        os.set_blocking(self.wake_w, False)
        self.leader_inbox: deque = deque(maxlen=64)
        self.control = session.declare_queryable(f"fleet/{vid}/agent", handler=zenoh.handlers.FifoChannel(64))
        self.publisher = session.declare_publisher(keys.state(vid), congestion_control=zenoh.CongestionControl.DROP, express=True,
                                                   priority=zenoh.Priority.REAL_TIME)
        self.token = session.liveliness().declare_token(keys.alive("agent", vid))
        self.leader_sub = self.leader_alive = None
        self.leader = None

    def follow(self, leader: str | None) -> None:
        """Subscribe to the leader's state and watch its liveliness (its sitl's and its agent's)."""
        if leader == self.leader:
            return
        for e in (self.leader_sub, self.leader_alive):
            if e is not None:
                e.undeclare()
        self.leader_sub = self.leader_alive = None
        self.leader = leader
        if leader is not None:
            self.leader_sub = self.session.declare_subscriber(keys.state(leader), self._on_leader)
            self.leader_alive = self.session.liveliness().declare_subscriber(f"fleet/alive/*/{leader}",
                                                                             self._on_leader_alive)

    def _on_leader_alive(self, sample) -> None:
        if not str(sample.kind).endswith("PUT"):       # a token went away: the leader is gone
            self.leader_inbox.append(LEADER_GONE)
            self._wake()

    def _on_leader(self, sample) -> None:
        self.leader_inbox.append(sample.payload.to_bytes())
        self._wake()

    def _wake(self) -> None:
        try:
            os.write(self.wake_w, b"x")
        except (BlockingIOError, OSError):
            pass

    def drain_wake(self) -> None:
        try:
            while os.read(self.wake_r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def publish(self, state) -> None:
        self.publisher.put(encode(state))

    def next_query(self):
        return self.control.try_recv()

    def close(self) -> None:
        for e in (self.leader_sub, self.leader_alive, self.control, self.publisher, self.token):
            if e is not None:
                try:
                    e.undeclare()
                except Exception:
                    pass
        os.close(self.wake_r)
        os.close(self.wake_w)
