"""The lockstep clock over Zenoh (flightlink/lockstep.py has the protocol): it grants sim time to
the fleet's vehicles and learns where each stands, in the manager (`fleet up --lockstep`) or on
its own (`fleet clock`).

`advance(dt)` moves the grant dt on and returns once every vehicle stands there with each of its
agent's answers in: the fleet is then still, and whoever called decides on the states of that
instant. --speed max grants at once; --speed F paces the grant to F x wall clock (whole frames),
so a fleet that keeps up runs at F and one that cannot runs as fast as its slowest member.
A vehicle whose sitl liveliness token goes is dropped from the barrier.
"""
from __future__ import annotations

import threading
import time

from flightlink import keys
from flightlink.lockstep import GRANT_REPEAT_S, STUCK_AFTER_S, Barrier, paced_grant_us, us_of
from flightlink.wire import ClockGrant, Reached, WireError, encode
from flightlink.zsession import CLOCK_QOS, undeclare_all

FRAME_US = 10_000          # grants move in whole 100 Hz telemetry frames
MAX_PACE_LAG_S = 1.0       # paced, further behind than this: the pace restarts from where the fleet is


class ClockError(RuntimeError):
    """The fleet stood still longer than the caller allows (its message names who it waits on)."""


class LockstepClock:
    def __init__(self, session, vids=None, speed: float = 0.0, link_delay_ms: float = 2.0):
        """speed: x wall clock, 0 for max; vids: the vehicles the barrier waits for, or None: every
        lockstep vehicle that reports to the clock (`fleet clock`), from its first report on."""
        self.session, self.speed = session, speed
        self.link_delay_us = us_of(link_delay_ms / 1000.0)
        self.dynamic = vids is None
        self.barrier = Barrier(members=set(vids or ()))
        self.epoch_unix_s = time.time()
        self.t_us = 0                              # the instant the fleet stands at (last advance)
        self.target_us = 0
        self.bad_payloads = 0
        self._cond = threading.Condition()
        self._since = time.monotonic()             # when the current wait began
        self._pace = (0, time.monotonic())         # (sim_us, wall) the pace counts from
        self._pub = session.declare_publisher(keys.CLOCK_GRANT, **CLOCK_QOS)
        self._entities = [
            self._pub,
            session.declare_subscriber(keys.CLOCK_SITL_ALL, self._on_reached),
            session.liveliness().declare_subscriber(keys.alive_all("sitl"), self._on_alive, history=True)]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lockstep-clock", daemon=True)
        self._thread.start()

    @property
    def now_s(self) -> float:
        return self.t_us / 1e6

    # -- Zenoh callbacks ----------------------------------------------------------------------------

    def _on_reached(self, sample) -> None:
        try:
            r = Reached.decode(sample.payload.to_bytes())
        except WireError:
            self.bad_payloads += 1
            return
        with self._cond:
            if self.dynamic and r.vehicle not in self.barrier.members:
                self.barrier.join(r.vehicle)
            self.barrier.report(r.vehicle, r.t_us, r.waiting_on)
            self._cond.notify_all()

    def _on_alive(self, sample) -> None:
        if str(sample.kind).endswith("PUT"):
            return
        vid = keys.vehicle_of_alive(str(sample.key_expr))
        with self._cond:
            self.barrier.drop(vid)
            self._cond.notify_all()

    # -- granting -----------------------------------------------------------------------------------

    def _grant_msg(self) -> bytes:
        b = self.barrier
        return encode(ClockGrant(b.seq, b.grant_us, self.link_delay_us, self.epoch_unix_s, self.speed))

    def _publish(self, payload: bytes) -> None:
        """Outside the lock: a put may deliver to this process's own subscribers on this thread."""
        try:
            self._pub.put(payload)
        except Exception:
            pass

    def _pace_grant(self) -> bool:
        """Paced: move the grant toward the target at F x wall clock (True: it moved)."""
        sim0, wall0 = self._pace
        now = time.monotonic()
        if self.dynamic and not self.barrier.members:     # nobody to run for: time starts with the first
            self._pace = (self.barrier.grant_us, now)
            return False
        if (now - wall0) * self.speed * 1e6 - (self.barrier.slowest_us() - sim0) > MAX_PACE_LAG_S * 1e6:
            self._pace = sim0, wall0 = self.barrier.slowest_us(), now      # could not keep up: no burst
        return self.barrier.grant(paced_grant_us(self.target_us, sim0, wall0, now, self.speed, FRAME_US))

    def _run(self) -> None:
        """Republish the grant (late joiners, a lost sample) and, paced, move it on."""
        last = 0.0
        while not self._stop.is_set():
            period = GRANT_REPEAT_S if self.speed <= 0 else min(GRANT_REPEAT_S, FRAME_US / 1e6 / self.speed / 2)
            self._stop.wait(period)
            payload = None
            with self._cond:
                moved = self.speed > 0 and self._pace_grant()
                if moved or time.monotonic() - last >= GRANT_REPEAT_S:
                    last = time.monotonic()
                    payload = self._grant_msg()
            if payload is not None:
                self._publish(payload)

    def advance(self, dt_s: float, serve=None, wall_timeout_s: float = 60.0) -> float:
        """Grant dt_s more and wait until every vehicle stands there; serve() is called every 50 ms
        meanwhile (the manager's operator desk). Returns the new instant (s)."""
        while self.dynamic and not self.barrier.members:   # `fleet clock`: time starts with the first vehicle
            with self._cond:
                self._cond.wait(0.05)
            if serve is not None:
                serve()
        target = self.t_us + max(FRAME_US, us_of(dt_s) // FRAME_US * FRAME_US)
        payload = None
        with self._cond:
            self.target_us = target
            if self.speed <= 0:
                if self.barrier.grant(target):
                    payload = self._grant_msg()
            elif self.t_us == 0 and self.barrier.grant_us == 0:
                self._pace = (0, time.monotonic())
            self._since = time.monotonic()
        if payload is not None:
            self._publish(payload)
        while True:
            with self._cond:
                if self.barrier.grant_us >= target and self.barrier.all_reached(target):
                    break
                self._cond.wait(0.05)
                waited = time.monotonic() - self._since
            if serve is not None:
                serve()
            if waited > wall_timeout_s:
                raise ClockError(f"lockstep: the fleet stood at {self.barrier.slowest_us() / 1e6:.2f} s for "
                                 f"{waited:.0f} s waiting on {', '.join(self.stuck(0.0)) or 'nobody'}")
        self.t_us = target
        return self.now_s

    def stuck(self, after_s: float = STUCK_AFTER_S) -> list[str]:
        """Who the fleet has waited on longer than after_s (wall), with what it waits on."""
        with self._cond:
            if time.monotonic() - self._since < after_s or self.barrier.all_reached(self.target_us):
                return []
            b = self.barrier
            out = []
            for v in sorted(b.members):
                if b.reached.get(v, -1) < self.target_us:
                    why = b.waiting_on.get(v)
                    out.append(f"{v} sitl at {b.reached.get(v, 0) / 1e6:.2f} s" + (f", waiting on {why}" if why else ""))
            return out

    def status(self) -> dict:
        return {"sim_time_s": self.now_s, "grant_s": self.barrier.grant_us / 1e6,
                "speed": "max" if self.speed <= 0 else self.speed, "link_delay_ms": self.link_delay_us / 1000,
                "members": sorted(self.barrier.members), "stuck": self.stuck()}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        undeclare_all(self._entities)
