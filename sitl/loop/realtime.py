"""The real-time loop of a sitl process: physics at a fixed rate paced to wall clock x speed.

Each wake-up: read what arrived on the sockets (a poll that does not wait, then bounded reads
per link), then for every physics step that is due step and send the telemetry due at that step's
time; then sleep until the next step is due. Nothing blocks on I/O. The loop does not wake for a
packet: the vehicle only moves at its steps, so a setpoint read at the next step flies exactly as
one read at arrival, and not waiting on the sockets spares every sender (thirty agents at 100 Hz)
the wake-up of a sleeping process. When steps are due is sitl/loop/pacing.py's (a fixed-rate schedule,
and a bounded catch-up after the host froze). The loop measures its own real-time factor
(simulated seconds per wall second) over a sliding window.

The vehicles on the offboard fast path step together in one C call (sitl/native/batch.py), which also
sends their 100 Hz telemetry and the GCS link's streams, and their setpoints are read in one more
(sitl/native/batch_links.py); Python sees one of them only when a message for a handler came, other
telemetry is due, or its fast path ended. Each vehicle's 1 Hz sim/status goes out on its own
instant in the second (one vehicle every 1/N s), not all at once.

While every vehicle is such a member, the wake-ups themselves run in C (sitl/native/batch_loop.h:
the pacer, the poll, the reads, the steps and the sleep, ~50 us of Python a wake-up before) until
one needs Python: a socket C does not read, a message it leaves, a step's event, a Zenoh command,
the next status, or IN_C_MAX_S. Python then takes that wake-up on from where C stopped.
"""
from __future__ import annotations

import ctypes
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from flightlink.ready_sockets import ReadySockets
from flightlink.wire import SIM_COST_KEYS
from sitl.loop.pacing import Pacer
from sitl.native.batch import LOOP_EVENTS, LOOP_PYTHON, LOOP_REST, make_batch
from sitl.vehicle.vehicle import BATTERY_PERIOD_S
from sitl.zenoh.px4_plane import observe as px4_observe

RTF_WINDOW_S = 2.0
IN_C_MAX_S = 0.05        # the longest the wake-ups run in C before Python looks at its stop event
PX4_WATCH_S = 0.05       # how often the loop looks whether a subscriber matches a vehicle's PX4 topics
LATE_S = 0.005           # a wake-up later than this counts in late_over_5ms (batch_loop.h LOOP_LATE_S)


@dataclass
class Unit:
    """One vehicle and its adapters."""

    vehicle: object
    mavlink: object
    zenoh: object | None = None
    truth: object | None = None       # sitl/vehicle/truth_log.py TruthLog (non-ideal sensors with --truth-dir)
    px4: object | None = None         # sitl/zenoh/px4_plane.py Px4Plane: PX4's Zenoh topics (its zenoh plane's)
    cost_ns: list = field(default_factory=lambda: [0, 0, 0, 0])   # SIM_COST_KEYS: where its loop's time goes




def cost_counters(unit: Unit) -> dict:
    """The time (ns, perf counter) the loop spent on this vehicle, by part: physics (commander,
    controllers, the tick), MAVLink in (parse, handle), MAVLink out (snapshot, pack, send), Zenoh."""
    return dict(zip(SIM_COST_KEYS, unit.cost_ns))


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
        self.in_c = True                # the wake-ups in C while they can be (False: Python's alone)
        self.wakeups = self.wakeups_in_c = 0
        self._now, self._sleep, self._virtual = time.monotonic, time.sleep, False
        self._alert = ctypes.c_int32(0)  # a Zenoh plane's command came (the loop in C polls it)
        # the fast-path vehicles step in one C call (None without a compiler: each steps itself)
        self.batch = make_batch([u.vehicle for u in units], BATTERY_PERIOD_S, [u.cost_ns for u in units],
                                [u.mavlink for u in units])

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
        if self.batch is not None:       # its fast steps, time and what the step sent, into its counters
            self.batch.flush_one(self._index[id(unit)])
        return {"stalls": self.stalls, "late_max_ms": round(self.late_max_s * 1000, 2),
                "late_over_5ms": self.late_over_5ms, "loop_wakeups": self.wakeups,
                "loop_wakeups_in_c": self.wakeups_in_c, **unit_counters(unit)}

    def prepare(self) -> list[int]:
        """The sockets and planes the steps look at (run() starts with it); every MAVLink fd."""
        planes = [(i, u.zenoh) for i, u in enumerate(self.units) if u.zenoh is not None]
        self._index = {id(u): i for i, u in enumerate(self.units)}
        self._fd_unit = {fd: i for i, u in enumerate(self.units) for fd in u.mavlink.fileno_list()}
        self._plane_unit = {id(p): i for i, p in planes}
        self._arrivals = list({id(p.arrivals): p.arrivals for _, p in planes}.values())
        self._changed: list = []           # units whose plane changed their wind: their status at once
        self._px4 = [i for i, u in enumerate(self.units) if u.px4 is not None]
        self._next_px4_watch = 0.0
        return list(self._fd_unit)

    def use_clock(self, now, sleep) -> None:
        """A test's clock: now() for time.monotonic and sleep(s) for time.sleep; the loop in C then
        runs one wake-up a call and lets sleep() pass the time (tests/integration/test_batch_loop_udp.py)."""
        self._now, self._sleep, self._virtual = now, sleep, True

    def run(self) -> None:
        ready = ReadySockets(self.prepare())
        try:
            self._run(ready)
        finally:
            ready.close()

    def _run(self, ready: ReadySockets) -> None:
        clock = self._now
        self.pacer = Pacer.start(clock(), self.dt, self.speed)
        # each vehicle's sim/status once a second, one vehicle at a time: 30 at once took the loop
        # away for milliseconds each second, and the setpoints arriving then waited
        self._status_every, self._status_i, self._next_status = 1.0 / len(self.units), 0, self.pacer.origin
        in_c = self._setup_in_c(ready)
        while not self.stop.is_set():
            if not (in_c and self._may_run_in_c() and self._wakeups_in_c()):
                self._wakeup(ready)
            self._after_wakeup()

    def _wakeup(self, ready: ReadySockets) -> None:
        """One wake-up in Python: what arrived since the last step (see the module docstring), then
        every step that is due."""
        pacer = self.pacer
        now = self._now()
        late = pacer.lag_s(now)
        if late > self.late_max_s:
            self.late_max_s = late
        if late > LATE_S:
            self.late_over_5ms += 1
        n = pacer.due(now)
        self.wakeups += 1
        if n:
            readable = ready.now()
        for _ in range(n):               # at most CATCHUP_BATCH steps (sitl/loop/pacing.py)
            self._step(self.dt, readable)
            pacer.took(1)
            readable = ()

    def _after_wakeup(self) -> None:
        """After a wake-up's steps: the rtf sample, a vehicle's status when due, the statuses a wind
        command changed, and the sleep to the next step."""
        now = self._now()
        self.meter.add(now, self.steps * self.dt)
        if now >= self._next_status:
            self._next_status = now + self._status_every
            i = self._status_i
            u = self.units[i]
            if u.zenoh is not None:
                u.zenoh.publish_status(u.vehicle, self.rtf, self.counters(u))
            self._check_members((i,))      # the status read it
            self._status_i += 1
            if self._status_i == len(self.units):      # every vehicle told this second's late_max
                self._status_i, self.late_max_s = 0, 0.0
        if self._px4 and now >= self._next_px4_watch:     # observed vehicles leave the batch
            self._next_px4_watch = now + PX4_WATCH_S
            self._check_members(px4_observe(self.units, self._px4))
        while self._changed:              # the operator sees a wind command applied at once, not within 1 s
            i = self._changed.pop()
            u = self.units[i]
            if u.zenoh.changed:
                u.zenoh.publish_status(u.vehicle, self.rtf, self.counters(u))
                self._check_members((i,))
        timeout = self.pacer.wake(now) - self._now()
        if timeout > 0.0:
            self._sleep(timeout)

    # -- the wake-ups in C (sitl/native/batch_loop.h) -----------------------------------------------

    def _setup_in_c(self, ready: ReadySockets) -> bool:
        """Whether this loop's wake-ups may run in C: a batch with its links, an epoll to poll."""
        batch, fd = self.batch, ready.epoll_fd()
        if not self.in_c or batch is None or batch.links is None or fd is None:
            return False
        batch.loop_setup(fd, self._alert)
        for u in self.units:
            if u.zenoh is not None:
                u.zenoh.alert = self._alert
        return True

    def _may_run_in_c(self) -> bool:
        """Every vehicle a batch member and nothing waiting for Python (a wind command, a status)."""
        self._alert.value = 0            # before the deques are read: what comes after sets it again
        return not self.batch.outside and not self._changed and not any(self._arrivals)

    def _wakeups_in_c(self) -> bool:
        """Wake-ups in C until one needs Python; False when the next is Python's whole (batch_loop.h
        LOOP_PYTHON), True when the last one's steps are done, Python's part of it included."""
        now = self._now()
        reason, late_max, late_over, wakeups, due, done, at = self.batch.run(
            self.pacer, min(self._next_status, now + IN_C_MAX_S), now if self._virtual else None)
        if late_max > self.late_max_s:
            self.late_max_s = late_max
        self.late_over_5ms += late_over
        self.wakeups += wakeups
        self.wakeups_in_c += wakeups
        dt = self.dt
        if reason == LOOP_PYTHON:
            return False
        if reason == LOOP_REST:           # its first step, from the reads on, as _step takes it
            self._after_reads(dt, self._read_rest(at))
            self.pacer.took(1)
            done = 1
        elif reason == LOOP_EVENTS:       # the rest of its step, as _step after batch.step
            stale, due_now = self.batch.after_run(at)
            self._after_batch_step(dt, [], (), stale, due_now)
        for _ in range(due - done):
            self._step(dt, ())
            self.pacer.took(1)
        return True

    def _read_rest(self, first: int) -> list:
        """batch_loop.h's LOOP_REST: member `first`'s messages handled, the other marked links read."""
        touched = []
        self._handle_reads(lambda: self.batch.read_on(first), touched, touched)
        return touched

    # -- one step in Python -------------------------------------------------------------------------

    def _step(self, dt: float, readable) -> None:
        """One physics step of every vehicle: what arrived for it, its step, the telemetry due.
        The fast-path vehicles step in the batch's one C call (sitl/native/batch.py); a vehicle
        Python touched (a message, a command) is checked first, and sends whatever is due."""
        self._after_reads(dt, self._reads(readable))

    def _reads(self, readable) -> list:
        """What came on the sockets in `readable`, read: the vehicles it touched (Python looks at them)."""
        pc = time.perf_counter_ns
        units, batch = self.units, self.batch
        touched = []
        if readable:
            reads = []
            fd_unit = self._fd_unit                  # only the vehicles something came for, in order
            for i in sorted({fd_unit[fd] for fd in readable if fd in fd_unit}):
                u = units[i]
                if batch is not None and batch.inside[i]:
                    if batch.reads_in_c(i, readable):
                        reads.append(i)          # in one C call below
                        continue
                    t0 = pc()
                    # what the batch sent for it comes back before a handler runs (batch_links.py);
                    # only setpoints, taken in C (the 100 Hz case): nothing else to look at
                    if u.mavlink.poll(readable, batch.puller(i)):
                        touched.append(i)
                    else:
                        batch.fed(i)
                else:
                    t0 = pc()
                    u.mavlink.poll(readable)
                    touched.append(i)
                u.cost_ns[1] += pc() - t0
            if reads:
                self._read_in_c(reads, touched)
        return touched

    def _after_reads(self, dt: float, touched: list) -> None:
        """The step after its reads: the Zenoh commands, the batch's step and each vehicle outside it."""
        units, batch = self.units, self.batch
        for arrivals in self._arrivals:
            if arrivals:                              # most steps: nothing came
                self._zenoh_commands(arrivals, touched)
        if batch is None:
            for u in units:
                self._step_unit(u, dt)
            return
        if touched:
            self._check_members(touched, hand_over=False)   # they send what is due after the step
        outside = batch.outside
        stale, due = batch.step(dt)
        self._after_batch_step(dt, touched, outside, stale, due)

    def _after_batch_step(self, dt: float, touched: list, outside, stale, due) -> None:
        """After the batch's step: the vehicles outside it and those gone stale step in Python,
        those now on the fast path join it, the touched and due send their telemetry."""
        pc = time.perf_counter_ns
        units, batch = self.units, self.batch
        for i in outside:
            self._step_unit(units[i], dt)
        for i in stale:
            self._step_unit(units[i], dt)
        for group in (outside, stale):
            for i in group:
                if units[i].vehicle.fast_entry() is not None:      # its step put it on the fast path
                    batch.enter(i)
        if touched or due:
            for i in set(touched).union(due).difference(outside, stale):
                u = units[i]
                t0 = pc()
                batch.pull(i)
                u.mavlink.send_due()
                u.cost_ns[2] += pc() - t0
                if batch.inside[i]:
                    batch.set_due(i)

    def _zenoh_commands(self, arrivals, touched: list) -> None:
        """The commands that came for the planes named in `arrivals`, applied (bounded per plane:
        a plane with more left names itself again for the next step)."""
        batch, pc, planes = self.batch, time.perf_counter_ns, set()
        while arrivals:
            plane = arrivals.popleft()
            plane.named = False                   # before its inbox is read: what comes next names it again
            i = self._plane_unit.get(id(plane))
            if i is not None:
                planes.add(i)
        for i in sorted(planes):
            u = self.units[i]
            t0 = pc()
            if batch is not None:
                batch.pull(i)
            u.zenoh.apply_commands(u.vehicle)
            u.cost_ns[3] += pc() - t0
            touched.append(i)
            if u.zenoh.pending() and not u.zenoh.named:
                u.zenoh.named = True
                arrivals.append(u.zenoh)
            if u.zenoh.changed:
                self._changed.append(i)

    def _read_in_c(self, reads: list, touched: list) -> None:
        """Members' agent links read in one C call (FastBatch.read); the messages C left, handled."""
        self._handle_reads(lambda: self.batch.read(reads), touched, reads)

    def _handle_reads(self, read, touched: list, share_over: list) -> None:
        """The messages the reads read() returns left for Python, handled (their vehicles into
        touched); the time shared among share_over's MAVLink-in costs."""
        t0 = time.perf_counter_ns()
        for i, msgs in read():
            ep = self.units[i].mavlink
            ep.handle(ep.agent_link, msgs)
            touched.append(i)
        share = (time.perf_counter_ns() - t0) // len(share_over)
        for i in share_over:
            self.units[i].cost_ns[1] += share

    def _step_unit(self, u: Unit, dt: float) -> None:
        pc = time.perf_counter_ns
        t2 = pc()
        u.vehicle.step(dt)
        if u.truth is not None:
            u.truth.sample(u.vehicle)
        t3 = pc()
        u.mavlink.send_due()          # per step: stream rates hold in sim time even after a late wake
        c, t4 = u.cost_ns, pc()
        c[0], c[2] = c[0] + t3 - t2, c[2] + t4 - t3
        if u.px4 is not None and u.vehicle.observed:
            u.px4.publish_due(u.vehicle)    # PX4's Zenoh topics of this instant
            c[3] += pc() - t4

    def _check_members(self, indices, hand_over: bool = True) -> None:
        batch = self.batch
        if batch is not None:
            for i in indices:
                if batch.inside[i]:
                    batch.check(i, hand_over=hand_over)
