"""Lockstep: one simulation clock for every vehicle and every agent of a fleet. Pure: the rules
both ends follow; the Zenoh adapters are sitl/zenoh/clock_plane.py (vehicles), fleet/live/agent/lockstep.py
(agents) and fleet/live/clock.py (the clock).

One telemetry frame k, at sim time t_k, with the modelled link delay d (`--link-delay-ms`):

    clock    grant G ──────────────────────────────────────────────► (next grant once all reached G)
    vehicle  step .. t_k ─ ODOMETRY(t_k) ─► step .. t_k+d │wait│ step .. t_k+1 ... G ─ Reached(G)
    agent                   telemetry ─► [leader state(t_k)] ─► law ─► SET_ATTITUDE_TARGET(t_k+d)
                                                                     ─► FrameDone(t_k) ──┘

* A vehicle steps only up to the clock's grant (ClockGrant.until_us), and reports Reached there.
* A vehicle whose agent is alive does not step past t_k + d before that agent's FrameDone for the
  frame of t_k has come and, if it names a setpoint, that setpoint has been read: it flies the
  setpoint from t_k + d on, exactly the real-time path's delay, on every host and load. A setpoint
  stamped t_k + d read before the FrameDone answers the frame by itself (FrameGate.answered): the
  agent sent it after everything else for the frame, on the same link, and the FrameDone behind it
  adds only the router's hop to every frame's wait.
* An agent answers each frame from the states of t_k: its own telemetry, and (a follower) the
  newest leader state not after t_k, once one at or after t_k is in (or the leader is gone).
* The clock grants the next instant when every vehicle reached the current one (--speed max), or
  paces grants to F x wall clock (--speed F). Whoever decides (the manager) decides while every
  vehicle stands at a grant, so what it does happens at the same sim instant in every run.
* A participant whose liveliness token goes is dropped from every wait: the vehicle of a dead agent
  flies on (and fails safe as in real time), the clock stops waiting for a dead vehicle.

Times: integer microseconds of sim time for grants, integer milliseconds for frames (MAVLink's
time_boot_ms), so both ends compare them exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

DEFAULT_LINK_DELAY_MS = 1      # real time, leader sample -> follower setpoint p50 0.6-0.8 ms: the nearest step
GRANT_REPEAT_S = 0.05          # the clock republishes its grant this often (wall) while it holds
STUCK_AFTER_S = 2.0            # a participant waited on this long (wall) is named in `fleet status`
SETPOINT_WAIT_S = 0.5          # a setpoint announced by FrameDone but not read by then is lost (UDP)
WAITING_S = 0.25               # before the clock runs, a vehicle's t = 0 frame goes again this often (wall),
                               # for an agent that was not there for the first (MAVLink and PX4's Zenoh interface)


def ms_of(t_s: float) -> int:
    return int(round(t_s * 1000.0))


def us_of(t_s: float) -> int:
    return int(round(t_s * 1e6))


@dataclass
class FrameGate:
    """A vehicle's side: the frames its agent still owes an answer for. pending: frame_ms -> the
    instant (ms) its setpoint applies; answers: frame_ms -> setpoint_ms (None: no setpoint).

    The setpoint instants it is given: `last_setpoint_ms`, the newest setpoint read from anyone
    (what a FrameDone's setpoint waits for), and `agent_setpoint_ms`, the newest read on the
    agent's own link, which alone may answer a frame (answered())."""

    agent_alive: bool = False      # its liveliness token is there
    joined: bool = False           # and it has answered a frame: from then on every frame is waited for
    pending: dict = field(default_factory=dict)
    answers: dict = field(default_factory=dict)
    setpoint_floor_ms: int = -1    # the agent link's newest setpoint when this agent came: older ones are not its

    def alive(self, agent_setpoint_ms: int) -> None:
        """Its agent's liveliness token came."""
        if not self.agent_alive:
            self.agent_alive, self.setpoint_floor_ms = True, agent_setpoint_ms

    def sent(self, frame_ms: int, delay_ms: int, agent_setpoint_ms: int = -1) -> None:
        """Telemetry of frame_ms went to the agent: its answer is due by frame_ms + delay_ms. An
        agent alive whose setpoint came on its link has joined, as by a FrameDone."""
        if self.agent_alive and not self.joined and agent_setpoint_ms > self.setpoint_floor_ms:
            self.joined = True
        if self.agent_alive and self.joined:
            self.pending[frame_ms] = frame_ms + delay_ms

    def answer(self, frame_ms: int, setpoint_ms: int | None) -> None:
        """An agent's FrameDone. The first one joins it: frames sent before it (to a link partner
        that was not yet the agent, say) are never waited for."""
        if self.agent_alive:
            self.joined = True
        if frame_ms in self.pending:
            self.answers[frame_ms] = setpoint_ms

    def agent_gone(self) -> None:
        self.agent_alive = self.joined = False
        self.pending.clear()
        self.answers.clear()

    def answered(self, frame: int, agent_setpoint_ms: int) -> bool:
        """Its FrameDone came, or the setpoint it answers with was read: a setpoint on the agent's
        link stamped for the frame's instant (or later) left the agent after everything it sent
        for the frame, on that link, so the vehicle need not wait for the FrameDone crossing the
        router behind it (fleet/live/agent/lockstep.py sends none then)."""
        return frame in self.answers or agent_setpoint_ms >= self.pending[frame]

    def blocking(self, t_ms: int, last_setpoint_ms: int, agent_setpoint_ms: int = -1) -> tuple[int, str] | None:
        """(frame, what is missing) that stops a step from t_ms, or None. Resolved frames are dropped."""
        for frame in sorted(self.pending):
            if self.pending[frame] > t_ms:
                return None
            if frame not in self.answers:
                if not self.answered(frame, agent_setpoint_ms):
                    return frame, "answer"
                del self.pending[frame]                          # answered by its setpoint
                continue
            sp = self.answers[frame]
            if sp is not None and last_setpoint_ms < sp:
                return frame, "setpoint"
            del self.pending[frame], self.answers[frame]
        return None

    def give_up(self, frame: int) -> None:
        """The setpoint of `frame` never came (a lost datagram): fly on without it."""
        self.pending.pop(frame, None)
        self.answers.pop(frame, None)


def leader_for_frame(leader_frames: list[int], frame_ms: int, leader_gone: bool) -> tuple[bool, int | None]:
    """A follower's rule: (ready, which leader frame to fly on) for its own frame frame_ms, given the
    frames (ms, ascending) of the leader states it holds. Ready once a state at or after frame_ms
    is in, or the leader is gone; it flies on the newest state not after frame_ms (None: none)."""
    if not leader_gone and (not leader_frames or leader_frames[-1] < frame_ms):
        return False, None
    best = None
    for f in leader_frames:
        if f <= frame_ms:
            best = f
        else:
            break
    return True, best


@dataclass
class Barrier:
    """The clock's side: who takes part (vehicles), where each stands, the grant."""

    grant_us: int = 0
    seq: int = 0
    reached: dict = field(default_factory=dict)      # vid -> t_us
    waiting_on: dict = field(default_factory=dict)   # vid -> what it waits on (its report)
    members: set = field(default_factory=set)

    def join(self, vid: str) -> None:
        self.members.add(vid)

    def drop(self, vid: str) -> None:
        self.members.discard(vid)
        self.reached.pop(vid, None)

    def report(self, vid: str, t_us: int, waiting_on: str | None) -> None:
        if vid in self.members:
            self.reached[vid] = max(t_us, self.reached.get(vid, 0))
            self.waiting_on[vid] = waiting_on

    def all_reached(self, t_us: int | None = None) -> bool:
        t = self.grant_us if t_us is None else t_us
        return all(self.reached.get(v, -1) >= t for v in self.members)

    def behind(self) -> list[str]:
        return sorted(v for v in self.members if self.reached.get(v, -1) < self.grant_us)

    def grant(self, until_us: int) -> bool:
        """Move the grant on (never back); True if it moved."""
        if until_us > self.grant_us:
            self.grant_us, self.seq = until_us, self.seq + 1
            return True
        return False

    def slowest_us(self) -> int:
        return min((self.reached.get(v, 0) for v in self.members), default=self.grant_us)


def paced_grant_us(target_us: int, start_sim_us: int, start_wall_s: float, now_wall_s: float, speed: float,
                   frame_us: int) -> int:
    """The grant at wall time now: F x wall since the start, whole frames, never past target."""
    if speed <= 0.0 or not math.isfinite(speed):
        return target_us
    paced = start_sim_us + int((now_wall_s - start_wall_s) * speed * 1e6) // frame_us * frame_us
    return min(target_us, paced)
