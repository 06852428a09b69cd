"""Every fast-path vehicle of a sitl process stepped in one C call (vehicle_fast_batch in
sitl/native/vehicle_kernel.c) instead of one Vehicle.step each.

A vehicle on the fast path (sitl/native/fast_path.py) changes only in C between the moments Python
touches it (a message handled, a Zenoh command, telemetry sent, a status read). So the batch keeps,
per vehicle, what Vehicle.step reads on that path (its time, when the offboard stream was last
fed and its timeout, the battery: its charge, integrated at 100 Hz as Vehicle._battery does, and
its accumulated time) in a C slot, steps every active slot with the same double arithmetic as
Vehicle.step (the same states, battery and time bit for bit: tests/unit/sitl/test_fast_batch.py; the
vehicle's `battery` reads the slot's), and hands back only the vehicles with something to do in Python:

- its offboard stream went stale: not stepped; its Python step runs now (the slow step, as
  Vehicle.step would take it);
- touched down or landed: out of the batch (its step is done);
- its telemetry is due (`next_due`, the endpoint's earliest).

Given the vehicles' endpoints, a member's telemetry streams C frames (the API link's 100 Hz, the
GCS link's) are sent from the step itself when they alone are due (sitl/native/batch_links.py); `pull`
takes them back before Python looks at the member.

After Python touched a member, `check` says whether it may stay (Vehicle.fast_entry) and syncs
what Python may have changed; a vehicle whose fast path ended leaves. The process loop
(sitl/loop/realtime.py) does the rest; while every vehicle is a member, `run` runs its wake-ups in C
(sitl/native/batch_loop.h) until one needs Python.
"""
from __future__ import annotations

import ctypes
import functools
import math
import time

from flightlink.native import build as native_build
from flightlink.native.frame_kind import UDP_MAX_DATAGRAMS, udp_buffers
from sitl.mav.link import MAX_DATAGRAMS_PER_POLL
from sitl.native.batch_links import BatchLinks, MemberTelemetry
from sitl.native.link_reader import LinkRead, rest_messages, setpoint_kind
from sitl.native.step import SIGNATURES, SOURCE, NativeTick

EV_STALE, EV_GROUND, EV_DUE = 1, 2, 8    # vehicle_fast_batch's events
NO_EVENTS = ()


class _Slot(ctypes.Structure):
    _c_struct_ = ("FastSlot", "sitl/native/vehicle_kernel.c")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("io", ctypes.c_void_p), ("p", ctypes.c_void_p), ("fit", ctypes.c_void_p)] + [
        (name, ctypes.c_double) for name in ("t", "last_offboard_s", "timeout_s", "battery_dt", "battery_period",
                                              "next_due", "touchdown", "consumed_mah", "current_a", "idle_current_a",
                                              "hover_current_a", "hover_thrust_n")] + [
        ("steps", ctypes.c_int64)] + [(name, ctypes.c_int32) for name in ("active", "event", "charged", "pad")] + [
        ("telemetry", MemberTelemetry), ("gcs", MemberTelemetry), ("third", MemberTelemetry)] + [
        (name, ctypes.c_int32) for name in ("read", "read_ok", "read_fd", "read_sysid", "read_port")] + [
        ("read_ip", ctypes.c_uint32), ("fed_datagrams", ctypes.c_int64), ("fed_frames", ctypes.c_int64),
        ("fed_last_ms", ctypes.c_double), ("fed_heard_s", ctypes.c_double), ("read_ns", ctypes.c_int64)]


class _Control(ctypes.Structure):
    _c_struct_ = ("BatchControl", "sitl/native/vehicle_kernel.c")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("n", ctypes.c_int32), ("pad", ctypes.c_int32), ("dt", ctypes.c_double)]


PACER_FIELDS = ("dt", "speed", "origin", "credit", "last", "base", "steps", "stalls")


class PacerState(ctypes.Structure):       # pacer.h's Pacer: sitl/loop/pacing.py Pacer's fields
    _c_struct_ = ("Pacer", "sitl/native/pacer.h")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [(name, ctypes.c_double) for name in PACER_FIELDS[:5]] + [
        (name, ctypes.c_int64) for name in PACER_FIELDS[5:]]


class _Loop(ctypes.Structure):            # batch_loop.h's BatchLoop
    _c_struct_ = ("BatchLoop", "sitl/native/batch_loop.h")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("pacer", PacerState)] + [(name, ctypes.c_double) for name in ("deadline", "now", "late_max_s")] + [
        (name, ctypes.c_int64) for name in ("late_over_5ms", "step_ns", "slot_steps", "wakeups", "reads")] + [
        ("fd_slot", ctypes.c_void_p), ("alert", ctypes.c_void_p)] + [
        (name, ctypes.c_int32) for name in ("epoll_fd", "n_fd", "virtual_clock", "reason", "due", "done", "at")]


LOOP_PYTHON, LOOP_REST, LOOP_EVENTS, LOOP_TAIL = range(4)     # batch_loop.h's reasons


class FastBatch:
    """The fast-path steps of `vehicles` (a sitl process's, in its order; index i is vehicle i).
    costs: per vehicle, the list whose [0] takes its share of the batch's physics time (ns), or None;
    endpoints: per vehicle, its VehicleMavlink: the batch then computes next_due itself and sends the
    API telemetry it can (next_due arguments are for a batch without them)."""

    def __init__(self, vehicles: list, battery_period_s: float, costs: list | None = None,
                 endpoints: list | None = None):
        lib = native_build.load(SOURCE)
        self._fn = native_build.bind(lib, "vehicle_fast_batch", SIGNATURES)
        n = len(vehicles)
        self.vehicles, self.costs, self.battery_period_s = list(vehicles), costs, battery_period_s
        self._slots = (_Slot * n)()
        self._ctl = _Control(n, 0, 0.0)
        self._events = (ctypes.c_int32 * n)()
        self._refs = tuple(ctypes.c_void_p(ctypes.addressof(x)) for x in (self._slots, self._ctl, self._events))
        self._ticks = [None] * n
        self.inside = [False] * n
        self.members: list = []          # the vehicles inside (their time goes on in Python too)
        self.outside = list(range(n))    # the indices the process loop steps itself
        self._ns = self._slot_steps = 0  # the batch's time and slot-steps, for each vehicle's share
        self.links = BatchLinks(endpoints) if endpoints is not None else None
        if self.links is not None:      # the members' agent links read in C (vehicle_batch_read)
            self._read = native_build.bind(lib, "vehicle_batch_read", SIGNATURES)
            self._buffers = udp_buffers(lib)
            self._scratch, self._kind = LinkRead(), setpoint_kind()
            self._scratch.max_datagrams = min(MAX_DATAGRAMS_PER_POLL, UDP_MAX_DATAGRAMS)
            self._read_refs = (ctypes.c_void_p(ctypes.addressof(self._scratch)),
                               ctypes.c_void_p(ctypes.addressof(self._kind)))
            self._other_fds = [{link.fileno() for link in ep.links if link is not ep.agent_link} for ep in endpoints]
        for s in self._slots:
            s.fed_last_ms = -1.0
        self.leaves = 0                  # how many times a member left (its fast path ended, or went stale)
        self.reads = 0                   # members' agent links read by vehicle_batch_read
        self._pullers = [functools.partial(self.pull, i) for i in range(n)]

    # -- membership ---------------------------------------------------------------------------------

    def enter(self, i: int, next_due: float = math.inf) -> bool:
        """Vehicle i into the batch if it is on the fast path (after its own step)."""
        v = self.vehicles[i]
        fast = v.fast_entry()
        if fast is None or self.inside[i] or v.observed or v.fence_watched():   # each step: read, fence-checked
            return False
        tick = self._ticks[i] = fast.tick
        s = self._slots[i]
        s.io, s.p, s.fit = tick.buffer_addresses()
        s.battery_dt, s.battery_period, s.steps = v.join_batch(s), self.battery_period_s, 0
        self._sync(i, s, v, fast, next_due)
        s.active = 1
        self.inside[i] = True
        self._members_changed()
        return True

    def check(self, i: int, next_due: float = math.inf, hand_over: bool = True) -> bool:
        """After Python touched member i: still on the fast path (synced), or out of the batch.
        hand_over=False: Python looks at it again after the next step (BatchLinks.push)."""
        self.pull(i)
        v = self.vehicles[i]
        fast = v.fast_entry()
        if fast is None or fast.tick is not self._ticks[i] or v.observed or v.fence_watched():
            self.leave(i)
            return False
        self._sync(i, self._slots[i], v, fast, next_due, hand_over)
        return True

    def set_due(self, i: int, next_due: float = math.inf) -> None:
        """After Python sent member i's telemetry: when it is next due (and the hand-over again)."""
        s = self._slots[i]
        s.next_due = next_due if self.links is None else self.links.push(i, s)

    def fed(self, i: int) -> None:
        """Member i's link took only setpoints, in C (sitl/native/link_reader.py): its offboard stream's
        instant into the slot; nothing else Python sees changed, so no check and no hand-over."""
        self._slots[i].last_offboard_s = self.vehicles[i].last_offboard_s

    def puller(self, i: int):
        """pull(i) as a callable without arguments (VehicleMavlink.poll's before_handlers)."""
        return self._pullers[i]

    def pull(self, i: int) -> None:
        """Before Python looks at member i's endpoint: what the step sent and the reads took for it
        (BatchLinks.pull)."""
        if self.links is not None and self.inside[i]:
            s = self._slots[i]
            self.links.pull(i, s, self._ticks[i])

    def reads_in_c(self, i: int, readable) -> bool:
        """Member i's sockets in `readable` are its agent link alone, and C may read it."""
        return self.links is not None and self._slots[i].read_ok and self._other_fds[i].isdisjoint(readable)

    def read(self, indices) -> list:
        """The agent links of members `indices` (reads_in_c) read in one C call, setpoints into their
        fits (vehicle_batch_read); the members with messages for Python, as (i, messages) in order,
        each pulled (their handlers run next)."""
        slots = self._slots
        for i in indices:
            slots[i].read = 1
        self.reads += len(indices)
        return self.read_on(self._read(self._refs[0], self._refs[1], 0, *self._read_refs))

    def read_on(self, i: int) -> list:
        """From member i, whose read left messages for Python (vehicle_batch_read's answer), the
        members with messages, as read() gives them, the links still marked read after it."""
        out = []
        while i >= 0:
            self.pull(i)
            out.append((i, rest_messages(self._scratch, self._buffers, self.links.endpoints[i].agent_link)))
            i = self._read(self._refs[0], self._refs[1], i + 1, *self._read_refs)
        return out

    def leave(self, i: int) -> None:
        if not self.inside[i]:
            return
        s, v = self._slots[i], self.vehicles[i]
        s.active = 0
        self.leaves += 1
        self.pull(i)
        self._flush(i, s, v)
        v.leave_batch(s.battery_dt)
        self.inside[i] = False
        self._ticks[i] = None
        self._members_changed()

    def flush_one(self, i: int) -> None:
        """flush for vehicle i alone (its sim/status)."""
        if self.inside[i]:
            self.pull(i)
            self._flush(i, self._slots[i], self.vehicles[i])

    def flush(self) -> None:
        """The members' fast steps into their counters and their share of the time into costs, and
        what the step sent into their endpoints (pull: check or set_due hands it over again)."""
        for i, inside in enumerate(self.inside):
            if inside:
                self.pull(i)
                self._flush(i, self._slots[i], self.vehicles[i])

    # -- the step -----------------------------------------------------------------------------------

    def step(self, dt: float) -> tuple[list, list]:
        """One step of every member: (indices whose stream went stale: step them in Python now,
        indices whose telemetry is due)."""
        if not self.members:
            return NO_EVENTS, NO_EVENTS
        self._ctl.dt = dt
        t0 = time.perf_counter_ns()
        k = self._fn(*self._refs)
        self._ns += time.perf_counter_ns() - t0
        self._slot_steps += len(self.members)
        stale = self._stale(k) if k else NO_EVENTS
        for v in self.members:               # Vehicle.step's t += dt, the same addition as the slot's
            v.t += dt
        return stale, (self._ground_and_due(k) if k else NO_EVENTS)

    def _stale(self, k: int) -> list:
        """The k events' stale members, out of the batch (not stepped: their time must not go on)."""
        events, slots = self._events, self._slots
        stale = [events[j] for j in range(k) if slots[events[j]].event & EV_STALE]
        for i in stale:
            self.leave(i)
        return stale

    def _ground_and_due(self, k: int) -> list:
        """The k events' other members: those that touched down leave; those with telemetry due."""
        events, slots, due = self._events, self._slots, []
        for j in range(k):
            i = events[j]
            s = slots[i]
            ev = s.event
            if ev & EV_STALE:
                continue
            if ev & EV_GROUND:               # sitl/native/fast_path.py _fast_step: the slow step takes over
                self.vehicles[i].batch_grounded(s.touchdown)
                self.leave(i)
            if ev & EV_DUE:
                due.append(i)
        return due

    # -- the process loop in C (batch_loop.h) -------------------------------------------------------

    def loop_setup(self, epoll_fd: int, alert) -> None:
        """The loop's epoll (flightlink/ready_sockets.py) and the Zenoh planes' alert (a c_int32) for run()."""
        agent = {self.links.endpoints[i].agent_link.fileno(): i for i in range(len(self.vehicles))}
        table = self._fd_slot = (ctypes.c_int32 * (max(agent) + 1))(*([-1] * (max(agent) + 1)))
        for fd, i in agent.items():
            table[fd] = i
        self._alert = alert
        L = self._loop = _Loop()
        L.fd_slot, L.n_fd, L.epoll_fd = ctypes.addressof(table), len(table), epoll_fd
        L.alert = ctypes.addressof(alert)
        self._run = native_build.bind(native_build.load(SOURCE), "vehicle_batch_run", SIGNATURES)
        self._loop_ref = ctypes.c_void_p(ctypes.addressof(L))

    def run(self, pacer, deadline: float, now: float | None = None) -> tuple:
        """The process loop's wake-ups in C until one needs Python (batch_loop.h), every vehicle a
        member; `pacer` (sitl/loop/pacing.py) goes in and comes back; now: a test's clock (virtual, one
        wake-up). Returns (reason, late_max_s, late_over_5ms, wake-ups, due, done, at); the members' time and
        costs, and the reads, are counted as their Python steps count them."""
        L, state = self._loop, self._loop.pacer
        for name in PACER_FIELDS:
            setattr(state, name, getattr(pacer, name))
        self._ctl.dt = pacer.dt
        L.deadline, L.virtual_clock = deadline, now is not None
        L.now = 0.0 if now is None else now
        L.late_max_s, L.late_over_5ms, L.step_ns, L.slot_steps, L.reads, L.wakeups = 0.0, 0, 0, 0, 0, 0
        steps = state.steps
        reason = self._run(self._loop_ref, self._refs[0], self._refs[1], self._refs[2], *self._read_refs)
        for name in PACER_FIELDS:
            setattr(pacer, name, getattr(state, name))
        if state.steps != steps:
            self._ns += L.step_ns
            self._slot_steps += L.slot_steps
            slots, vehicles = self._slots, self.vehicles
            for i, inside in enumerate(self.inside):
                if inside:                   # its steps' t += dt, as the slot added them
                    vehicles[i].t = slots[i].t
        self.reads += L.reads
        return reason, L.late_max_s, L.late_over_5ms, L.wakeups, L.due, L.done, L.at

    def after_run(self, k: int) -> tuple[list, list]:
        """run()'s LOOP_EVENTS: (stale, due) as step() gives them after its C call."""
        return self._stale(k), self._ground_and_due(k)

    # -- internals ----------------------------------------------------------------------------------

    def _sync(self, i: int, s, v, fast, next_due: float, hand_over: bool = True) -> None:
        s.t, s.last_offboard_s, s.timeout_s = v.t, v.last_offboard_s, fast.offboard_timeout_s
        if self.links is None:
            s.next_due = next_due
            return
        s.next_due = self.links.push(i, s, hand_over)
        self.links.read_setup(i, s, v, fast.tick)

    def _flush(self, i: int, s, v) -> None:
        v.counters["fast_steps"] += s.steps
        if self.costs is not None:
            if self._slot_steps:
                self.costs[i][0] += round(s.steps * self._ns / self._slot_steps)
            self.costs[i][1] += s.read_ns
        s.steps = s.read_ns = 0

    def _members_changed(self) -> None:
        self.members = [v for v, inside in zip(self.vehicles, self.inside) if inside]
        self.outside = [i for i, inside in enumerate(self.inside) if not inside]


def make_batch(vehicles: list, battery_period_s: float, costs: list | None = None,
               endpoints: list | None = None) -> FastBatch | None:
    """A FastBatch, or None where no vehicle runs the C tick or the kernel cannot be built (each
    vehicle then steps itself)."""
    if not any(isinstance(v.tick, NativeTick) for v in vehicles):
        return None                      # --engine python: nothing compiled
    try:
        return FastBatch(vehicles, battery_period_s, costs, endpoints)
    except (native_build.KernelUnavailable, OSError):
        return None

