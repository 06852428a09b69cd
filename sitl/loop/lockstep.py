"""The lockstep loop of a sitl process (`sitl --lockstep`): physics stepped on the fleet's one
simulation clock instead of the wall clock (flightlink/lockstep.py has the protocol and a diagram).

Each physics step from t needs: the clock's grant beyond t, and for every vehicle of the process
whose agent is alive, that agent's answer (and setpoint) to every telemetry frame due by t (the
frame's instant + the link delay). Waiting, the loop reads its MAVLink sockets and the clock's
events (one select() on both), so commands, parameters and clients are served while it stands.
Setpoints stamped for a later instant wait for it (VehicleMavlink.deferred), so a run's numbers
do not depend on when the host delivered them. Vehicle time is steps / rate exactly, so streams
of every vehicle fall on the same instants (flightlink/px4_streams.py).
"""
from __future__ import annotations

import select
import threading
import time

from flightlink.lockstep import SETPOINT_WAIT_S, STUCK_AFTER_S, WAITING_S, FrameGate
from sitl.loop.realtime import RtfMeter, unit_counters
from sitl.mav import telemetry
from sitl.mav.deferral import Deferral
from sitl.vehicle import state_snapshot as snap


class LockstepLoop:
    def __init__(self, units: list, rate_hz: float, clock):
        self.units, self.rate, self.dt = units, rate_hz, 1.0 / rate_hz
        self.dt_us = int(round(1e6 / rate_hz))
        self.clock = clock
        self.gates = {u.vehicle.instance: FrameGate() for u in units}
        self.by_vid = {f"uav{u.vehicle.instance}": u for u in units}
        self.grant = None
        self.delay_ms = 0
        self.steps = 0
        self.stop = threading.Event()
        self.meter = RtfMeter()
        self.stalls = self.late_over_5ms = 0     # what `sitl` prints on exit, for either loop
        self.counters_ = {"lockstep_agent_waits": 0, "lockstep_agent_wait_ms": 0.0, "lockstep_setpoints_lost": 0}
        self._blocked_since: dict = {}           # (instance, frame, what) -> wall time first seen
        self._due_ms = float("inf")              # the first instant an answer is due (_next_due_ms, cached)
        for u in units:
            u.mavlink.deferred = Deferral()
            if u.px4 is not None:             # PX4's Zenoh interface: its setpoints wait too, and its
                u.px4.deferred = Deferral()   # arrivals wake this loop (a setpoint waited for is one)
                u.px4.notify = _also(u.px4.notify, self.clock.wake)

    @property
    def rtf(self) -> float:
        return self.meter.rtf

    @property
    def t_us(self) -> int:
        return self.steps * self.dt_us

    def counters(self, unit) -> dict:
        return {**self.counters_, "lockstep_grant_s": None if self.grant is None else self.grant.until_us / 1e6,
                **self.clock.counters, **unit_counters(unit)}

    # -- events ------------------------------------------------------------------------------------

    def _events(self) -> None:
        for kind, ev in self.clock.drain():
            if kind == "grant":
                if self.grant is None or ev.until_us > self.grant.until_us or ev.seq > self.grant.seq:
                    self.grant = ev
                    self.delay_ms = int(round(ev.link_delay_us / 1000))
                    for u in self.units:
                        u.vehicle.clock_epoch_unix_s = ev.epoch_unix_s
                        u.mavlink.deferred.window_ms = self.delay_ms
                        if u.px4 is not None:
                            u.px4.deferred.window_ms = self.delay_ms
            elif kind == "done":
                u = self.by_vid.get(ev.vehicle)
                if u is not None:
                    self.gates[u.vehicle.instance].answer(ev.frame_ms, ev.setpoint_ms)
            else:
                vid, alive = ev
                u = self.by_vid.get(vid)
                if u is not None:
                    gate = self.gates[u.vehicle.instance]
                    if alive:
                        gate.alive(u.mavlink.agent_setpoint_ms)
                    else:
                        gate.agent_gone()     # its vehicle flies on, and fails safe as in real time
                        self._due_ms = self._next_due_ms()

    def _poll(self, fds, timeout: float) -> None:
        """Wait up to timeout for a datagram or a clock event; serve what came."""
        try:
            readable = set(select.select(fds, [], [], timeout)[0])
        except InterruptedError:
            readable = set(fds)
        if readable:
            pc = time.perf_counter_ns
            for u in self.units:
                t0 = pc()
                u.mavlink.poll(readable)
                u.cost_ns[1] += pc() - t0
        for u in self.units:       # PX4's Zenoh inbox, read only here, where a step waits, as the MAVLink
            if u.px4 is not None and u.px4.inbox:     # links are: what arrives is then taken at an
                u.px4.apply(u.vehicle)                # instant the host's timing does not choose
        self._events()

    # -- the gates -----------------------------------------------------------------------------------

    def _answered_to(self, t_ms: int) -> bool:
        """Every frame sent up to t_ms has its agent's answer (a grant is reached only then: the
        clock's owner decides on states that every agent has answered)."""
        return all(g.answered(f, u.mavlink.agent_setpoint_ms) for u in self.units
                   for g in (self.gates[u.vehicle.instance],) for f in g.pending if f <= t_ms)

    @staticmethod
    def _last_setpoint_ms(u) -> int:
        """The newest setpoint's instant the vehicle read, on MAVLink or PX4's Zenoh interface."""
        return u.mavlink.last_setpoint_ms if u.px4 is None else max(u.mavlink.last_setpoint_ms, u.px4.last_setpoint_ms)

    def _next_due_ms(self) -> float:
        """The first instant a pending frame's answer is due (steps before it need not look)."""
        return min((a for g in self.gates.values() for a in g.pending.values()), default=float("inf"))

    def _blocked(self, t_ms: int) -> str | None:
        """Who stops the next step (None: nobody). A setpoint announced and not read within
        SETPOINT_WAIT_S is given up (a lost datagram) and counted."""
        now = time.monotonic()
        for u in self.units:
            inst = u.vehicle.instance
            gate = self.gates[inst]
            b = gate.blocking(t_ms, self._last_setpoint_ms(u), u.mavlink.agent_setpoint_ms)
            if b is None:
                continue
            frame, what = b
            key = (inst, frame, what)
            since = self._blocked_since.setdefault(key, now)
            if what == "setpoint" and now - since > SETPOINT_WAIT_S:
                gate.give_up(frame)
                self.counters_["lockstep_setpoints_lost"] += 1
                continue
            return f"uav{inst}'s agent ({what} for {frame} ms)" if now - since > STUCK_AFTER_S else ""
        if self._blocked_since:
            self._blocked_since.clear()
        self._due_ms = self._next_due_ms()
        return None

    # -- run -----------------------------------------------------------------------------------------

    def run(self) -> None:
        fds = [fd for u in self.units for fd in u.mavlink.fileno_list()] + [self.clock.wake_r]
        reported = None
        next_status = time.monotonic()
        idle_poll = max(1, int(round(0.01 * self.rate)))     # no agent to wait on: read the links every 10 ms
        wait_start = None
        waiting_next = time.monotonic() + WAITING_S
        self._events()
        for u in self.units:          # t = 0: the first frame to the agent, so it learns its vehicle before
            u.mavlink.send_due((u.mavlink.agent_link,))   # the clock runs (a ground station hears it from the first step)
            u.mavlink.agent_frame_ms = None
            if u.px4 is not None:
                u.px4.publish_waiting(u.vehicle)
        while not self.stop.is_set():
            t_us = self.t_us
            t_ms = t_us // 1000
            g = self.grant
            if g is None or t_us + self.dt_us > g.until_us:
                if g is not None and reported != (t_us, g.seq) and self._answered_to(t_ms):
                    for vid in self.by_vid:
                        self.clock.reached(vid, t_us, g.seq, None)
                    reported = (t_us, g.seq)
                self._poll(fds, 0.05)
                if t_us == 0:                 # an agent on PX4's Zenoh interface that matched since
                    for u in self.units:
                        if u.px4 is not None:
                            u.px4.publish_waiting(u.vehicle)
                    if time.monotonic() >= waiting_next:
                        waiting_next = time.monotonic() + WAITING_S
                        for u in self.units:
                            send_first_frame_again(u.mavlink)
                next_status = self._status(next_status)
                continue
            who = self._blocked(t_ms) if t_ms >= self._due_ms else None
            if who is not None:
                if wait_start is None:
                    wait_start = time.monotonic()
                    self.counters_["lockstep_agent_waits"] += 1
                if who:                           # stuck: the clock names it (fleet status)
                    for vid in self.by_vid:
                        self.clock.reached(vid, t_us, g.seq, who)
                self._poll(fds, 0.01)
                next_status = self._status(next_status)
                continue
            if wait_start is not None:
                self.counters_["lockstep_agent_wait_ms"] += (time.monotonic() - wait_start) * 1000.0
                wait_start = None
            self._step(t_ms)
            if self.steps % idle_poll == 0:
                if not any(g.joined for g in self.gates.values()):
                    self._poll(fds, 0.0)
                else:
                    self._events()
                next_status = self._status(next_status)

    def _step(self, t_ms: int) -> None:
        n = self.steps + 1
        pc = time.perf_counter_ns
        for u in self.units:
            t0 = pc()
            u.mavlink.fly_deferred(t_ms)
            if u.px4 is not None:
                u.px4.fly_deferred(u.vehicle, t_ms)
            if u.zenoh is not None:
                u.zenoh.apply_commands(u.vehicle, px4=False)
            t1 = pc()
            u.vehicle.step(self.dt)
            u.vehicle.t = n / self.rate           # exact instants: every vehicle's streams on the same ticks
            if u.truth is not None:
                u.truth.sample(u.vehicle)
            t2 = pc()
            u.mavlink.send_due()
            t3 = pc()
            if u.px4 is not None and u.px4.active:     # PX4's Zenoh topics of this instant (px4_plane.py)
                u.px4.publish_due(u.vehicle)
            c = u.cost_ns
            c[0] += t2 - t1
            c[2] += t3 - t2
            c[3] += t1 - t0 + pc() - t3
            frame = u.mavlink.agent_frame_ms
            if u.px4 is not None and u.px4.agent_frames:      # its agent flies PX4's Zenoh interface
                frame, u.px4.frame_ms = u.px4.frame_ms, None
            if frame is not None:
                gate = self.gates[u.vehicle.instance]
                gate.sent(frame, self.delay_ms, u.mavlink.agent_setpoint_ms)
                if frame in gate.pending and gate.pending[frame] < self._due_ms:
                    self._due_ms = gate.pending[frame]
            u.mavlink.agent_frame_ms = None
        self.steps = n

    def _status(self, next_status: float) -> float:
        now = time.monotonic()
        self.meter.add(now, self.steps * self.dt)
        if now < next_status:
            for u in self.units:
                if u.zenoh is not None and u.zenoh.changed:
                    u.zenoh.publish_status(u.vehicle, self.rtf, self.counters(u))
            return next_status
        for u in self.units:
            if u.zenoh is not None:
                u.zenoh.publish_status(u.vehicle, self.rtf, self.counters(u))
        return now + 1.0


def send_first_frame_again(mav) -> None:
    """Before the clock runs (t = 0): the agent link's t = 0 frame once more. The first went as the loop
    started, maybe before the agent had bound its port (a `fleet agent` process takes longer to start
    than a `sitl`), and an agent that never hears its vehicle never links: the fleet waited for it
    until it timed out. px4_plane.py's publish_waiting does the same on PX4's Zenoh interface; the
    agent drops the repeats (fleet/live/agent/lockstep.py). The schedulers are not touched: the
    streams' instants stay what they are in every run."""
    link = mav.agent_link
    names = mav.schedulers[link].streams_on
    if names:
        s = snap.take(mav.vehicle)
        link.send_frames([telemetry.ENCODERS[name](link.tx, s) for name in names])


def _also(first, then):
    """A callback that calls first() (if any), then then()."""
    def both():
        if first is not None:
            first()
        then()
    return both
