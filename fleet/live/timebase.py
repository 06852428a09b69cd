"""The manager's time: the wall clock, or the lockstep clock (fleet/live/clock.py). In lockstep
every duration the manager keeps (timeouts, --duration, check periods) is sim time, and it only
looks at the fleet while the fleet stands still, so what it decides happens at the same instant
in every run."""
from __future__ import annotations

import time

from fleet.live.clock import ClockError
from fleet.live.errors import FleetError

STATES_WAIT_S = 0.5


def now(clock) -> float:
    """The fleet's clock, as its states are stamped: Unix time, or lockstep sim time."""
    return time.time() if clock is None else clock.now_s


def elapsed(clock) -> float:
    """A clock for durations: monotonic seconds, or lockstep sim seconds."""
    return time.monotonic() if clock is None else clock.now_s


def linked(status: dict) -> bool:
    """Lockstep, before the clock runs: the agent (its Status reply) is linked to its vehicle and has
    answered the vehicle's t = 0 frame. Then every check the manager makes on the clock, from the
    first one at t = 0 ("telemetry from every vehicle"), sees the same thing in every run: an agent
    linked but not yet holding its first state (an odometry waiting for its accelerometer, a grant
    not yet heard) failed that check at t = 0 in one run in several, and the whole flight started
    0.1 s later."""
    return bool(status.get("clock_ready") and (status.get("lockstep") or {}).get("frames_answered"))


def pass_time(clock, dt: float, serve, live_vids, read_states) -> None:
    """Let dt go by: sleep, or in lockstep move the clock dt on and wait until the whole fleet
    stands there, its states included (each left its agent before the agent's FrameDone, but on
    another path), serving the operator meanwhile."""
    if clock is None:
        time.sleep(dt)
        return
    try:
        t = clock.advance(dt, serve=serve)
    except ClockError as exc:
        raise FleetError(str(exc)) from None
    end = time.monotonic() + STATES_WAIT_S
    while time.monotonic() < end:
        states = read_states()
        if all(v in states and states[v].sim_time_s >= t - 0.0105 for v in live_vids):
            return
        time.sleep(0.0005)
