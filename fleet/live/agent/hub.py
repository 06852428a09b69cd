"""One thread for every agent of a process (fleet/live/agent/runner.py's Agent): a single wait
over their vehicle links and one wake pipe (flightlink/ready_sockets.py: epoll on Linux, else select())."""
from __future__ import annotations

import threading
import time
from collections import deque

from fleet.live.agent.mavlink_io import TELEMETRY_READER
from fleet.live.agent.native.follower import FollowerBatch
from fleet.live.agent.zenoh_io import LeaderFeeds
from flightlink.ready_sockets import ReadySockets, WakePipe


def name_os_thread(name: bytes) -> None:
    """The OS name of the calling thread (Linux prctl PR_SET_NAME), so per-thread CPU in /proc
    tells the agents' thread from the manager's (`fleet bench live`); elsewhere a no-op."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(15, ctypes.c_char_p(name[:15]), 0, 0, 0)
    except (OSError, AttributeError):
        pass


class AgentHub:
    """One thread for every agent of a process: a single select() over their vehicle links and one
    wake pipe, so dozens of agents do not contend for the GIL as threads would (that contention
    is what makes latency tails). Zenoh callbacks queue an agent as pending and wake the pipe."""

    TIMER_S = 0.02
    QUERY_SWEEP_S = 0.5          # every agent's queries looked at anyway (a wake-up lost to a bug costs no more)

    def __init__(self):
        self.agents: list = []
        self.by_fd: dict = {}
        self.pending: deque = deque()
        self.asking: deque = deque()         # agents with a control query queued (Zenoh's threads add)
        self._next_query_sweep = 0.0
        self._wake = WakePipe()
        self.wake_r = self._wake.r
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, name="agents", daemon=True)
        self._next_timer = 0.0
        self._feeds: LeaderFeeds | None = None
        # epoll: select() rebuilt and scanned every fd at each of ~100 wake-ups per agent per second
        # (14 % of the manager's CPU at N = 30); epoll returns only the ready ones
        self._ready = ReadySockets([self.wake_r])
        # the setpoints of the followers a leader sample moves that C serves, in one call
        self._followers = FollowerBatch(TELEMETRY_READER) if TELEMETRY_READER.available else None

    def feeds_for(self, session) -> LeaderFeeds:
        """The process-wide leader subscriptions of `session` (created with the first agent)."""
        if self._feeds is None:
            self._feeds = LeaderFeeds(session, self.wake)
        return self._feeds

    def add(self, agent) -> None:
        self.agents.append(agent)
        fd = agent.link.fileno()
        self.by_fd[fd] = agent
        self._ready.add(fd)

    def wake(self, agent) -> None:
        """From any thread: `agent` has news; wake the loop. One byte per wake-up, not per agent:
        a leader sample wakes its thirty followers with one write, not thirty system calls."""
        self.pending.append(agent)
        self._wake.signal()

    def asked(self, agent) -> None:
        """From any thread: a control query for `agent` is queued; the loop serves it next."""
        self.asking.append(agent)
        self._wake.signal()

    def start(self) -> "AgentHub":
        self.thread.start()
        return self

    def iterate(self, timeout: float) -> None:
        ready = self._ready.wait(timeout)
        if ready is None:                    # interrupted, or an fd closed meanwhile: the next round
            return
        now = time.time()
        if self.wake_r in ready:
            # before the pending queue (WakePipe.drain): a wake-up lost there left every leader
            # sample waiting for the next telemetry datagram of any agent (the latency drawn at start-up)
            self._wake.drain()
        self._serve_leaders(now)             # leader samples first: the followers' setpoints wait on them
        for fd in ready:
            agent = self.by_fd.get(fd)
            if agent is not None:
                self._guard(agent, agent.on_telemetry, now)
                if self.pending:             # a leader sample that came in meanwhile goes next
                    now = time.time()
                    self._serve_leaders(now)
        if time.monotonic() >= self._next_timer:
            self._next_timer = time.monotonic() + self.TIMER_S
            for agent in self.agents:
                self._guard(agent, agent.on_timer, now)

    def _serve_leaders(self, now: float) -> None:
        # in batches: an agent woken again while it is served (a sample that came meanwhile) is
        # served again in the next batch, not skipped (a lockstep follower would wait forever on it)
        while self.pending:
            batch = []
            while self.pending:
                batch.append(self.pending.popleft())
            woken, in_c = set(), []
            for agent in batch:
                if agent not in woken:
                    woken.add(agent)
                    self._guard(agent, agent.on_leader, now, in_c)
            if in_c:
                self._serve_in_c(in_c, now)

    def _serve_in_c(self, agents: list, now: float) -> None:
        """The setpoints of `agents` (each in C, with a fresh leader sample) in one call; those C
        leaves to Python (its own sample too old, ...) are sent the Python way."""
        try:
            left = self._followers.serve(agents, now)
        except Exception:                    # the batch's Python side failed: each the Python way
            left = agents
            for agent in agents:
                agent.fast.leave()
        for agent in left:
            self._guard(agent, agent.send_setpoint, now)
            self._guard(agent, agent.fast.enter, now)

    def _guard(self, agent, fn, *args) -> None:
        """One agent's failure (a bug, a state no check foresaw) must not stop the others: it is
        counted, the agent holds where it is, and the hub goes on."""
        try:
            fn(*args)
        except Exception as exc:
            try:                             # the agent's objects current before it holds
                if getattr(agent, "fast", None) is not None:
                    agent.fast.leave()
            except Exception:
                pass
            agent.failures += 1
            agent.events.append(f"error: {type(exc).__name__}: {str(exc)[:80]}")
            try:
                if agent.core.own is not None:
                    agent.core.hold_here()
            except Exception:
                pass

    def run(self) -> None:
        name_os_thread(b"agents")
        while not self.stop.is_set():
            self.iterate(self.TIMER_S)
            self.serve_queries()

    def serve_queries(self) -> None:
        """The agents a query came for since the last call; every agent every QUERY_SWEEP_S."""
        while self.asking:
            agent = self.asking.popleft()
            self._guard(agent, agent.serve_queries)
        if time.monotonic() >= self._next_query_sweep:
            self._next_query_sweep = time.monotonic() + self.QUERY_SWEEP_S
            for agent in list(self.agents):
                self._guard(agent, agent.serve_queries)

    def close(self) -> None:
        self.stop.set()
        if self.thread.is_alive() and threading.current_thread() is not self.thread:
            self.thread.join(2.0)
        for agent in self.agents:
            agent.close()
        self.agents.clear()
        self._ready.close()
        self._wake.close()
