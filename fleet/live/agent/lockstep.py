"""An agent on the lockstep clock (flightlink/lockstep.py): it answers every telemetry frame of its
vehicle from the states of that frame's instant, and says so (FrameDone) so the vehicle steps on.

Its time is the frame's: a frame of t_k is answered at t_k + d (the modelled link delay), which is
the instant the setpoint is stamped for and flies from, and every time the agent keeps (offsets,
leader freshness, its 1 Hz heartbeat) runs on that clock, so a run is the same on any host. A
follower answers once it holds a leader state at or after t_k (or the leader is gone), and flies
on the newest one not after t_k.
"""
from __future__ import annotations

from collections import deque

from fleet.live.agent.zenoh_io import LEADER_GONE
from flightlink import keys
from flightlink.lockstep import leader_for_frame, ms_of
from flightlink.wire import ClockGrant, FrameDone, WireError, encode
from flightlink.zsession import CLOCK_QOS, undeclare_all


class AgentLockstep:
    def __init__(self, agent, session):
        self.agent = agent
        self.grant: ClockGrant | None = None
        self.frames: deque = deque()          # (frame_ms, OwnEstimate) not yet answered
        self.leader: deque = deque()          # (frame_ms, VehicleState), ascending
        self.leader_gone = False
        self._gone_told = False
        self.now_s = 0.0                      # the agent's clock: the last frame answered + d
        self.apply_ms = 0                     # time_boot_ms a setpoint sent now is for
        self.counters = {"frames_answered": 0, "clock_bad_payloads": 0}
        self._grant_raw = None
        self._sub = session.declare_subscriber(keys.CLOCK_GRANT, self._on_grant)
        self._pub = session.declare_publisher(keys.clock_agent(agent.vid), **CLOCK_QOS)

    @property
    def delay_ms(self) -> int:
        return int(round(self.grant.link_delay_us / 1000)) if self.grant is not None else 0

    def _on_grant(self, sample) -> None:         # a Zenoh thread: decode, keep, wake the hub
        try:
            g = ClockGrant.decode(sample.payload.to_bytes())
        except WireError:
            self.counters["clock_bad_payloads"] += 1
            return
        first = self.grant is None
        if first or g.seq > self.grant.seq:
            self.grant = g
        if first:
            self.agent.hub.wake(self.agent)      # frames held for the first grant go now

    # -- inputs (the hub's thread) ---------------------------------------------------------------

    def on_estimates(self, estimates) -> None:
        for est in estimates:
            self.frames.append((ms_of(est.sim_time_s), est))
        self.drive()

    def on_leader_items(self, items) -> None:
        for item in items:
            if item is LEADER_GONE:
                self.leader_gone = True
            elif isinstance(item, WireError):
                self.agent.bad_payloads += 1
            else:
                f = ms_of(item.sim_time_s)
                if not self.leader or f > self.leader[-1][0]:
                    self.leader.append((f, item))
        self.drive()

    def reset_leader(self) -> None:
        """A new leader (or none): forget the old one's states and its loss."""
        self.leader.clear()
        self.leader_gone = self._gone_told = False

    # -- answering ----------------------------------------------------------------------------------

    def _needs_leader(self) -> bool:
        """A follower waits for its leader's state of each frame in every phase, not only while it
        flies on it: the state it holds when an operation comes (form up, at a pause) is then the
        frame's, whatever the host's timing."""
        core = self.agent.core
        return core.role == "follower" and core.leader is not None

    def drive(self) -> None:
        """Answer every frame that can be answered, oldest first."""
        agent = self.agent
        core = agent.core
        while self.frames and self.grant is not None:
            frame, est = self.frames[0]
            if self._needs_leader():
                ready, _ = leader_for_frame([f for f, _ in self.leader], frame, self.leader_gone)
                if not ready:
                    return
            now = (frame + self.delay_ms) / 1000.0
            self.now_s, self.apply_ms = now, frame + self.delay_ms
            while self.leader and self.leader[0][0] <= frame:
                f, state = self.leader.popleft()
                core.on_leader_state(state, f / 1000.0)      # received at its own instant
            if self.leader_gone and not self._gone_told:
                self._gone_told = True
                core.on_leader_lost(now)
            core.own = est
            agent.learn_vehicle()
            if agent.log:
                agent.log.telemetry([est])
            agent.watch_leader(now)
            if not self.counters["frames_answered"]:
                agent.link.next_heartbeat_at(now)    # from the wall clock's schedule to the frames'
            agent.link.housekeeping(now)
            sp = agent.send_setpoint(now, self.apply_ms)
            agent.publish(est)
            self.frames.popleft()
            self.counters["frames_answered"] += 1
            try:
                self._pub.put(encode(FrameDone(agent.vid, frame, sp)))
            except Exception:
                pass

    def status(self) -> dict:
        """What the agent waits on: its frames not yet answered, the leader states it holds."""
        return {"now_s": self.now_s, "frames_ms": [f for f, _ in self.frames],
                "leader_frames_ms": [f for f, _ in self.leader], "leader_gone": self.leader_gone,
                "frames_answered": self.counters["frames_answered"], "grant": self.grant is not None}

    def close(self) -> None:
        undeclare_all((self._sub, self._pub))
