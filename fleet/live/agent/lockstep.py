"""An agent on the lockstep clock (flightlink/lockstep.py): it answers every telemetry frame of its
vehicle from the states of that frame's instant, and says so (FrameDone) so the vehicle steps on.

Its time is the frame's: a frame of t_k is answered at t_k + d (the modelled link delay), which is
the instant the setpoint is stamped for and flies from, and every time the agent keeps (offsets,
leader freshness, its 1 Hz heartbeat) runs on that clock, so a run is the same on any host. A
follower answers once it holds a leader state at or after t_k (or the leader is gone), and flies
on the newest one not after t_k.
"""
from __future__ import annotations

import time
from collections import deque

from fleet.live.agent.px4zenoh_io import Px4ZenohLink
from fleet.live.agent.zenoh_io import LEADER_GONE
from flightlink import keys
from flightlink.lockstep import leader_for_frame, ms_of
from flightlink.wire import ClockGrant, FrameDone, WireError, encode
from flightlink.zsession import CLOCK_QOS, undeclare_all

# A frame answered with a setpoint needs no FrameDone: the vehicle reads the setpoint, stamped for
# the frame's instant, on the link it came on, after everything else the agent sent for the frame
# (flightlink/lockstep.py FrameGate.answered). A FrameDone still goes for an answer without one,
# for the first frames (the vehicle joins on a FrameDone), and ANNOUNCE_AFTER_S (wall) after the
# last answer when no frame came since: its setpoint may have been a datagram lost, which the
# vehicle then waits for SETPOINT_WAIT_S and gives up on, as when every FrameDone went.
ANNOUNCED_FIRST_FRAMES = 100
ANNOUNCE_AFTER_S = 0.02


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
        self.counters = {"frames_answered": 0, "frames_announced": 0, "frames_repeated": 0, "clock_bad_payloads": 0}
        self._last_frame_ms: int | None = None
        self._unannounced: tuple | None = None      # (frame_ms, setpoint_ms, wall time answered)
        # only a MAVLink setpoint answers for itself: on PX4's Zenoh interface anyone may publish one
        self._setpoint_answers = not isinstance(agent.link, Px4ZenohLink)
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
            f = ms_of(est.sim_time_s)
            if f == self._last_frame_ms:      # a repeat: the vehicle's t = 0 frame while the clock waits
                self.counters["frames_repeated"] += 1
                continue
            self._last_frame_ms = f
            self.frames.append((f, est))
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
            if sp is None or not self._setpoint_answers or self.counters["frames_answered"] < ANNOUNCED_FIRST_FRAMES:
                self._announce(frame, sp)
            else:
                self._unannounced = (frame, sp, time.monotonic())
            self.counters["frames_answered"] += 1

    def _announce(self, frame: int, sp: int | None) -> None:
        self._unannounced = None
        self.counters["frames_announced"] += 1
        try:
            self._pub.put(encode(FrameDone(self.agent.vid, frame, sp)))
        except Exception:
            pass

    def on_timer(self) -> None:
        """The hub's timer: the last answer announced once no frame came for ANNOUNCE_AFTER_S."""
        late = self._unannounced
        if late is not None and not self.frames and time.monotonic() - late[2] >= ANNOUNCE_AFTER_S:
            self._announce(late[0], late[1])

    def status(self) -> dict:
        """What the agent waits on: its frames not yet answered, the leader states it holds."""
        return {"now_s": self.now_s, "frames_ms": [f for f, _ in self.frames],
                "leader_frames_ms": [f for f, _ in self.leader], "leader_gone": self.leader_gone,
                "frames_answered": self.counters["frames_answered"],
                "frames_announced": self.counters["frames_announced"], "grant": self.grant is not None}

    def close(self) -> None:
        undeclare_all((self._sub, self._pub))
