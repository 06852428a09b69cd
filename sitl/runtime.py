"""The real-time loop of a sitl process: physics at a fixed rate paced to wall clock x speed.

Each wake-up: read what arrived on the sockets (a select() that does not wait, then bounded reads
per link), then for every physics step that is due step and send the telemetry due at that step's
time; then sleep until the next step is due. Nothing blocks on I/O. The loop does not wake for a
packet: the vehicle only moves at its steps, so a setpoint read at the next step flies exactly as
one read at arrival, and not waiting on the sockets spares every sender (thirty agents at 100 Hz)
the wake-up of a sleeping process. When steps are due is sitl/pacing.py's (a fixed-rate schedule,
and a bounded catch-up after the host froze). The loop measures its own real-time factor
(simulated seconds per wall second) over a sliding window.
"""
from __future__ import annotations

import select
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from sitl.pacing import Pacer

RTF_WINDOW_S = 2.0


@dataclass
class Unit:
    """One vehicle and its adapters."""

    vehicle: object
    mavlink: object
    zenoh: object | None = None
    truth: object | None = None       # sitl/truth_log.py TruthLog (non-ideal sensors with --truth-dir)
    cost_ns: list = field(default_factory=lambda: [0, 0, 0, 0])   # COST_KEYS: where its loop's time goes


COST_KEYS = ("cost_physics_ns", "cost_mavlink_in_ns", "cost_mavlink_out_ns", "cost_zenoh_ns")


def cost_counters(unit: Unit) -> dict:
    """The time (ns, perf counter) the loop spent on this vehicle, by part: physics (commander,
    controllers, the tick), MAVLink in (parse, handle), MAVLink out (snapshot, pack, send), Zenoh."""
    return dict(zip(COST_KEYS, unit.cost_ns))


def unit_counters(unit: Unit) -> dict:
    """One vehicle's counters for its sim/status, whichever loop steps it: each link's, the
    endpoint's, the vehicle's, its loop costs, its Zenoh plane's."""
    out = {}
    for link in unit.mavlink.links:
        for k, v in link.counters.items():
            out[f"{link.name.lower()}_{k}"] = v
    out.update(unit.mavlink.counters)
    out.update(unit.vehicle.counters)
    out.update(cost_counters(unit))
    if unit.zenoh is not None:
        out.update(unit.zenoh.counters)
    return out


class RtfMeter:
    def __init__(self):
        self.samples: deque = deque()

    def add(self, wall: float, sim: float) -> None:
        self.samples.append((wall, sim))
        while len(self.samples) > 2 and wall - self.samples[0][0] > RTF_WINDOW_S:
            self.samples.popleft()

    @property
    def rtf(self) -> float:
        if len(self.samples) < 2:
            return 0.0
        (w0, s0), (w1, s1) = self.samples[0], self.samples[-1]
        return (s1 - s0) / (w1 - w0) if w1 > w0 else 0.0


class RealTimeLoop:
    def __init__(self, units: list[Unit], rate_hz: float = 1000.0, speed: float = 1.0):
        self.units, self.dt, self.speed = units, 1.0 / rate_hz, speed
        self.meter = RtfMeter()
        self.pacer = Pacer(self.dt, speed)   # restarted on the wall clock when run() starts
        self.late_max_s = 0.0          # how far the loop fell behind its schedule (max, this status period)
        self.late_over_5ms = 0         # wake-ups more than 5 ms late
        self.stop = threading.Event()

    @property
    def steps(self) -> int:
        return self.pacer.steps

    @property
    def stalls(self) -> int:
        return self.pacer.stalls

    @property
    def rtf(self) -> float:
        return self.meter.rtf

    def counters(self, unit: Unit) -> dict:
        return {"stalls": self.stalls, "late_max_ms": round(self.late_max_s * 1000, 2),
                "late_over_5ms": self.late_over_5ms, **unit_counters(unit)}

    def run(self) -> None:
        fds = [fd for u in self.units for fd in u.mavlink.fileno_list()]
        unit_fds = [(u, frozenset(u.mavlink.fileno_list())) for u in self.units]
        dt = self.dt
        pc = time.perf_counter_ns
        pacer = self.pacer = Pacer.start(time.monotonic(), dt, self.speed)
        next_status = pacer.origin
        while not self.stop.is_set():
            now = time.monotonic()
            late = pacer.lag_s(now)
            if late > self.late_max_s:
                self.late_max_s = late
            if late > 0.005:
                self.late_over_5ms += 1
            n = pacer.due(now)
            if n:
                try:                         # what arrived since the last step (see the module docstring)
                    readable = set(select.select(fds, [], [], 0.0)[0])
                except InterruptedError:
                    readable = set(fds)
            for _ in range(n):               # at most CATCHUP_BATCH steps (sitl/pacing.py)
                for u, own in unit_fds:
                    t0 = pc()
                    if readable and not own.isdisjoint(readable):     # only the vehicles something came for
                        u.mavlink.poll(readable)
                    t1 = pc()
                    if u.zenoh is not None and u.zenoh.inbox:      # most steps: nothing came
                        u.zenoh.apply_commands(u.vehicle)
                    t2 = pc()
                    u.vehicle.step(dt)
                    if u.truth is not None:
                        u.truth.sample(u.vehicle)
                    t3 = pc()
                    u.mavlink.send_due()      # per step: stream rates hold in sim time even after a late wake
                    c = u.cost_ns
                    c[0] += t3 - t2
                    c[1] += t1 - t0
                    c[2] += pc() - t3
                    c[3] += t2 - t1
                pacer.took(1)
                readable = ()
            now = time.monotonic()
            self.meter.add(now, self.steps * dt)
            if now >= next_status:
                next_status = now + 1.0
                for u in self.units:
                    if u.zenoh is not None:
                        u.zenoh.publish_status(u.vehicle, self.rtf, self.counters(u))
                self.late_max_s = 0.0
            else:
                for u in self.units:          # the operator sees a wind command applied at once, not within 1 s
                    if u.zenoh is not None and u.zenoh.changed:
                        u.zenoh.publish_status(u.vehicle, self.rtf, self.counters(u))
            timeout = pacer.wake(now) - time.monotonic()
            if timeout > 0.0:
                time.sleep(timeout)
