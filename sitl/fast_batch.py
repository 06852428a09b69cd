"""Every fast-path vehicle of a sitl process stepped in one C call (vehicle_fast_batch in
sitl/native/vehicle_kernel.c) instead of one Vehicle.step each.

A vehicle on the fast path (sitl/fast_path.py) changes only in C between the moments Python
touches it (a message handled, a Zenoh command, telemetry sent, a status read). So the batch keeps,
per vehicle, what Vehicle.step reads on that path (its time, when the offboard stream was last
fed and its timeout, the battery's accumulated time) in a C slot, steps every active slot with
the same double arithmetic as Vehicle.step (the same states, battery and time bit for bit:
tests/unit/test_fast_batch.py), and hands back only the vehicles with something to do in Python:

- its offboard stream went stale: not stepped; its Python step runs now (the slow step, as
  Vehicle.step would take it);
- touched down or landed: out of the batch (its step is done);
- its battery is due (100 Hz), or its telemetry is due (`next_due`, the endpoint's earliest).

Given the vehicles' endpoints, a member's 100 Hz API telemetry is sent from the step itself when it
alone is due (sitl/batch_telemetry.py); `pull` takes it back before Python looks at the member.

After Python touched a member, `check` says whether it may stay (Vehicle.fast_entry) and syncs
what Python may have changed; a vehicle whose fast path ended leaves. The process loop
(sitl/runtime.py) does the rest.
"""
from __future__ import annotations

import ctypes
import functools
import math
import time

from sitl import native_build
from sitl.batch_telemetry import BatchTelemetry, MemberTelemetry
from sitl.tick import SOURCE, NativeTick

EV_STALE, EV_GROUND, EV_BATTERY, EV_DUE = 1, 2, 4, 8    # vehicle_fast_batch's events
NO_EVENTS = ()


class _Slot(ctypes.Structure):
    _fields_ = [("io", ctypes.c_void_p), ("p", ctypes.c_void_p), ("fit", ctypes.c_void_p)] + [
        (name, ctypes.c_double) for name in ("t", "last_offboard_s", "timeout_s", "battery_dt", "battery_period",
                                              "next_due", "battery_due_dt", "touchdown")] + [
        ("steps", ctypes.c_int64), ("active", ctypes.c_int32), ("event", ctypes.c_int32),
        ("telemetry", MemberTelemetry)]


class _Control(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int32), ("pad", ctypes.c_int32), ("dt", ctypes.c_double)]


class FastBatch:
    """The fast-path steps of `vehicles` (a sitl process's, in its order; index i is vehicle i).
    costs: per vehicle, the list whose [0] takes its share of the batch's physics time (ns), or None;
    endpoints: per vehicle, its VehicleMavlink: the batch then computes next_due itself and sends the
    API telemetry it can (next_due arguments are for a batch without them)."""

    def __init__(self, vehicles: list, battery_period_s: float, costs: list | None = None,
                 endpoints: list | None = None):
        lib = native_build.load(SOURCE)
        self._fn = lib.vehicle_fast_batch
        self._fn.restype = ctypes.c_int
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
        self.telemetry = BatchTelemetry(endpoints) if endpoints is not None else None
        self.leaves = 0                  # how many times a member left (its fast path ended, or went stale)
        self._pullers = [functools.partial(self.pull, i) for i in range(n)]

    # -- membership ---------------------------------------------------------------------------------

    def enter(self, i: int, next_due: float = math.inf) -> bool:
        """Vehicle i into the batch if it is on the fast path (after its own step)."""
        v = self.vehicles[i]
        fast = v.fast_entry()
        if fast is None or self.inside[i]:
            return False
        tick = self._ticks[i] = fast[3]
        s = self._slots[i]
        s.io, s.p, s.fit = tick.buffer_addresses()
        s.battery_dt, s.battery_period, s.steps = v.join_batch(tick), self.battery_period_s, 0
        self._sync(i, s, v, fast, next_due)
        s.active = 1
        self.inside[i] = True
        self._members_changed()
        return True

    def check(self, i: int, next_due: float = math.inf, hand_over: bool = True) -> bool:
        """After Python touched member i: still on the fast path (synced), or out of the batch.
        hand_over=False: Python looks at it again after the next step (BatchTelemetry.push)."""
        v = self.vehicles[i]
        fast = v.fast_entry()
        if fast is None or fast[3] is not self._ticks[i]:
            self.leave(i)
            return False
        self._sync(i, self._slots[i], v, fast, next_due, hand_over)
        return True

    def set_due(self, i: int, next_due: float = math.inf) -> None:
        """After Python sent member i's telemetry: when it is next due (and the hand-over again)."""
        s = self._slots[i]
        s.next_due = next_due if self.telemetry is None else self.telemetry.push(i, s.telemetry)

    def fed(self, i: int) -> None:
        """Member i's link took only setpoints, in C (sitl/mav/fast_link.py): its offboard stream's
        instant into the slot; nothing else Python sees changed, so no check and no hand-over."""
        self._slots[i].last_offboard_s = self.vehicles[i].last_offboard_s

    def puller(self, i: int):
        """pull(i) as a callable without arguments (VehicleMavlink.poll's before_handlers)."""
        return self._pullers[i]

    def pull(self, i: int) -> None:
        """Before Python looks at member i's endpoint: what the step sent for it (BatchTelemetry.pull)."""
        if self.telemetry is not None and self.inside[i]:
            s = self._slots[i]
            self.telemetry.pull(i, s.telemetry, s)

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
        stale = due = NO_EVENTS
        if k:
            events, slots = self._events, self._slots
            stale = [events[j] for j in range(k) if slots[events[j]].event & EV_STALE]
            for i in stale:                  # not stepped: their time must not go on
                self.leave(i)
        for v in self.members:               # Vehicle.step's t += dt, the same addition as the slot's
            v.t += dt
        if k:
            due = []
            for j in range(k):
                i = events[j]
                s = slots[i]
                ev = s.event
                if ev & EV_STALE:
                    continue
                v = self.vehicles[i]
                if ev & EV_BATTERY:          # Vehicle._battery, at the realised thrust of this step
                    v.batch_charge(s.battery_due_dt, self._ticks[i].realised_u1())
                if ev & EV_GROUND:           # sitl/fast_path.py _fast_step: the slow step takes over
                    v.batch_grounded(s.touchdown)
                    self.leave(i)
                if ev & EV_DUE:
                    due.append(i)
        return stale, due

    # -- internals ----------------------------------------------------------------------------------

    def _sync(self, i: int, s, v, fast, next_due: float, hand_over: bool = True) -> None:
        s.t, s.last_offboard_s, s.timeout_s = v.t, v.last_offboard_s, fast[4]
        s.next_due = next_due if self.telemetry is None else self.telemetry.push(i, s.telemetry, hand_over)

    def _flush(self, i: int, s, v) -> None:
        v.counters["fast_steps"] += s.steps
        if self.costs is not None and self._slot_steps:
            self.costs[i][0] += round(s.steps * self._ns / self._slot_steps)
        s.steps = 0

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

