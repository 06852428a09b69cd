"""The onboard commander: arming, PX4 modes, the offboard gate and its loss failsafe, auto-disarm.

Denied requests answer TEMPORARILY_REJECTED, as PX4 does for arming and mode changes.

Pure: every function takes the commander state and the vehicle's situation and returns the new
state, a MAV_RESULT and the STATUSTEXT lines to send. The flight task (what the position
controller tracks) is part of the state, so a mode change and its reference change together.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

from flightcore.mission.geofence import GF_HOLD, GF_LAND, GF_NONE, GF_TERMINATE, GF_WARNING
from flightlink.px4modes import Mode
from sitl.vehicle import flight_tasks as ft
from sitl.vehicle.params import CommanderParams

# MAV_RESULT
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
# MAV_SEVERITY
SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6
FORCE_MAGIC = 21196
# MAV_LANDED_STATE
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


class Situation(NamedTuple):
    """What the commander knows of the vehicle at time t (sim seconds)."""

    t: float
    pos: tuple          # ENU, m
    yaw: float          # rad, ENU
    landed: bool
    last_offboard_s: float | None      # arrival time of the newest valid offboard setpoint
    offboard_position: bool            # the newest setpoint is a position/velocity target
    estimator_ok: bool = True          # the position estimate is valid (no EKF fault)


@dataclass(frozen=True)
class CommanderState:
    armed: bool = False
    mode: Mode = Mode.HOLD
    task: object = None                # a flight task, or None (motors follow setpoints / idle)
    armed_at_s: float | None = None
    took_off: bool = False
    landed_since_s: float | None = None
    failsafe: str | None = None        # "offboard" while the loss failsafe is active, "estimator" after an EKF fault
    failsafe_since_s: float | None = None


class Outcome(NamedTuple):
    state: CommanderState
    result: int
    texts: tuple = ()     # ((severity, text), ...)


def _hold_here(s: Situation) -> ft.Hold:
    return ft.Hold(s.pos, s.yaw)


def offboard_fresh(s: Situation, p: CommanderParams) -> bool:
    return s.last_offboard_s is not None and s.t - s.last_offboard_s <= p.offboard_loss_timeout_s


NO_ESTIMATE = "no position estimate (EKF fault)"


def _no_estimate(state: CommanderState, what: str) -> Outcome:
    return Outcome(state, TEMPORARILY_REJECTED, ((SEV_CRITICAL, f"{what} denied: {NO_ESTIMATE}"),))


def arm(state: CommanderState, s: Situation, arm_it: bool, force: bool, p: CommanderParams) -> Outcome:
    if arm_it:
        if state.armed:
            return Outcome(state, ACCEPTED)
        if not s.estimator_ok and not force:
            return _no_estimate(state, "Arming")
        if not s.landed and not force:
            return Outcome(state, TEMPORARILY_REJECTED, ((SEV_CRITICAL, "Arming denied: not landed"),))
        if state.mode is Mode.OFFBOARD and not offboard_fresh(s, p) and not force:
            return Outcome(state, TEMPORARILY_REJECTED, ((SEV_CRITICAL, "Arming denied: no offboard setpoints"),))
        task = state.task if state.mode is Mode.OFFBOARD else _hold_here(s)
        new = replace(state, armed=True, armed_at_s=s.t, took_off=not s.landed, landed_since_s=None, task=task)
        return Outcome(new, ACCEPTED, ((SEV_INFO, "Armed by external command"),))
    if not state.armed:
        return Outcome(state, ACCEPTED)
    if not s.landed and not force:
        return Outcome(state, TEMPORARILY_REJECTED, ((SEV_CRITICAL, "Disarming denied: not landed"),))
    return Outcome(_disarmed(state, s), ACCEPTED, ((SEV_INFO, "Disarmed by external command"),))


def _disarmed(state: CommanderState, s: Situation) -> CommanderState:
    mode = state.mode if state.mode in (Mode.MANUAL, Mode.ALTCTL, Mode.POSCTL, Mode.OFFBOARD) else Mode.HOLD
    return replace(state, armed=False, armed_at_s=None, took_off=False, landed_since_s=None, mode=mode,
                   task=None, failsafe=None, failsafe_since_s=None)


def set_mode(state: CommanderState, s: Situation, mode: Mode, p: CommanderParams, task=None) -> Outcome:
    """DO_SET_MODE. OFFBOARD needs a fresh setpoint (PX4's rule); the others are always accepted,
    but after an EKF fault no mode can run while armed (the Descend failsafe keeps the vehicle).
    `task`: what the new mode flies (the vehicle builds the navigation modes' tasks), else hold here."""
    if not s.estimator_ok and state.armed:
        return _no_estimate(state, "Mode change")
    if mode is Mode.OFFBOARD:
        if not offboard_fresh(s, p):
            return Outcome(state, TEMPORARILY_REJECTED,
                           ((SEV_CRITICAL, "Switching to Offboard is currently not available"),))
        return Outcome(replace(state, mode=mode, task=None, failsafe=None, failsafe_since_s=None), ACCEPTED)
    if mode is Mode.TAKEOFF:
        return takeoff(state, s, None, p)
    if mode is Mode.LAND:
        return land(state, s, p)
    keep = state.task if (state.mode is mode and state.task is not None) else _hold_here(s)
    if task is not None:
        keep = task
    return Outcome(replace(state, mode=mode, task=keep, failsafe=None, failsafe_since_s=None), ACCEPTED)


def takeoff(state: CommanderState, s: Situation, altitude_m: float | None, p: CommanderParams) -> Outcome:
    """NAV_TAKEOFF: climb to altitude_m above home (MIS_TAKEOFF_ALT when None), then Hold. A vehicle
    already higher (a takeoff sent to one in the air) stays at its altitude: it never goes down."""
    if not state.armed:
        return Outcome(state, TEMPORARILY_REJECTED, ((SEV_CRITICAL, "Takeoff denied: disarmed"),))
    if not s.estimator_ok:
        return _no_estimate(state, "Takeoff")
    alt = p.takeoff_altitude_m if altitude_m is None else altitude_m
    text = (SEV_INFO, f"Takeoff to {alt:.1f} m above home")
    if alt < s.pos[2]:
        # PX4 src/modules/navigator/takeoff.cpp set_takeoff_position: "If the suggestion is lower than
        # our current alt, let's not go down" (mavlink_log_critical), then Hold once there (at once)
        alt, text = s.pos[2], (SEV_CRITICAL, "Already higher than takeoff altitude")
    target = (s.pos[0], s.pos[1], alt)
    task = ft.move(s.pos, target, s.t, p.takeoff_speed_m_s, s.yaw)
    new = replace(state, mode=Mode.TAKEOFF, task=task, failsafe=None, failsafe_since_s=None)
    return Outcome(new, ACCEPTED, (text,))


def land(state: CommanderState, s: Situation, p: CommanderParams) -> Outcome:
    if not s.estimator_ok:
        if state.failsafe == "estimator":
            return Outcome(state, ACCEPTED)              # already coming down
        return estimator_failsafe(state, s, p)
    task = ft.Descend(s.pos, s.t, p.land_speed_m_s, s.yaw)
    return Outcome(replace(state, mode=Mode.LAND, task=task), ACCEPTED, ((SEV_INFO, "Landing at current position"),))


def estimator_failsafe(state: CommanderState, s: Situation, p: CommanderParams) -> Outcome:
    """The position estimate is lost: PX4's modes cannot run, its failsafe falls through to Descend
    (commander/failsafe: RTL -> Land -> Descend), reported as AUTO.LAND with system status CRITICAL."""
    if not state.armed or s.landed:
        return Outcome(replace(state, failsafe="estimator", failsafe_since_s=s.t), ACCEPTED)
    task = ft.BlindDescend(s.t, p.land_speed_m_s, s.yaw)
    new = replace(state, mode=Mode.LAND, task=task, failsafe="estimator", failsafe_since_s=s.t)
    return Outcome(new, ACCEPTED, ((SEV_CRITICAL, "Failsafe activated: Autopilot disengaged, switching to Descend"),))


def terminate(state: CommanderState, s: Situation, reason: str) -> Outcome:
    """No attitude estimate either: flight termination (PX4's last fallback), motors off."""
    if not state.armed:
        return Outcome(state, ACCEPTED)
    return Outcome(replace(_disarmed(state, s), failsafe="estimator", failsafe_since_s=s.t), ACCEPTED,
                   ((SEV_CRITICAL, f"Failsafe activated: flight termination ({reason})"),))


def geofence_breach(state: CommanderState, s: Situation, p: CommanderParams) -> Outcome:
    """The geofence was just breached: GF_ACTION (PX4 commander's failsafe for geofence_result).
    Return is flown by the vehicle itself (Vehicle._geofence_check sets AUTO.RTL); it comes here
    only when RTL was refused, and lands (PX4's fallback when Return is not possible)."""
    action = p.geofence_action
    if not state.armed or s.landed or action == GF_NONE:
        return Outcome(state, ACCEPTED)
    if action == GF_WARNING:
        return Outcome(state, ACCEPTED, ((SEV_CRITICAL, "Geofence breached"),))
    if action == GF_TERMINATE:
        return terminate(state, s, "geofence breached")
    if action == GF_HOLD:
        new = replace(state, mode=Mode.HOLD, task=_hold_here(s), failsafe="geofence", failsafe_since_s=s.t)
        return Outcome(new, ACCEPTED, ((SEV_CRITICAL, "Geofence breached, holding position"),))
    landing = land(state, s, p)
    what = "landing" if action == GF_LAND else "Return not available, landing"
    return Outcome(replace(landing.state, failsafe="geofence", failsafe_since_s=s.t), ACCEPTED,
                   ((SEV_CRITICAL, f"Geofence breached, {what}"),))


def offboard_task_update(state: CommanderState, task) -> CommanderState:
    """A new position/velocity setpoint while in OFFBOARD becomes the task the controller tracks."""
    return replace(state, task=task) if state.mode is Mode.OFFBOARD else state


def quiet(state: CommanderState, t: float, landed: bool, last_offboard_s: float | None, estimator_ok: bool,
          p: CommanderParams) -> bool:
    """Whether `tick` would return `state` itself and say nothing: disarmed, or in flight with no
    failsafe, no takeoff under way and the offboard stream (if flown) fresh. The vehicle asks this
    at 1 kHz before it builds a Situation and ticks (tests/unit/sitl/test_commander_quiet.py checks it
    against tick); False only means "tick to find out"."""
    if not estimator_ok and state.failsafe != "estimator":
        return False
    if not state.armed:
        return True
    return (estimator_ok and state.took_off and not landed and state.landed_since_s is None and state.failsafe is None
            and state.mode is not Mode.TAKEOFF
            and (state.mode is not Mode.OFFBOARD or
                 (last_offboard_s is not None and t - last_offboard_s <= p.offboard_loss_timeout_s)))


def tick(state: CommanderState, s: Situation, p: CommanderParams) -> Outcome:
    """Time-driven transitions: offboard loss, failsafe land, takeoff done, auto-disarm."""
    texts = []
    if not s.estimator_ok and state.failsafe != "estimator":
        return estimator_failsafe(state, s, p)
    if not state.armed:
        return Outcome(state, ACCEPTED)
    if not s.landed and not state.took_off:
        state = replace(state, took_off=True)
    # offboard loss -> Hold at the current position, then land after COM_OBL_LAND_T
    if state.mode is Mode.OFFBOARD and not offboard_fresh(s, p):
        state = replace(state, mode=Mode.HOLD, task=_hold_here(s), failsafe="offboard", failsafe_since_s=s.t)
        texts.append((SEV_CRITICAL, "Failsafe: offboard control lost, holding position"))
    if state.failsafe == "offboard" and state.mode is Mode.HOLD and \
            s.t - state.failsafe_since_s >= p.offboard_loss_land_after_s:
        state = replace(land(state, s, p).state, failsafe="offboard")
        texts.append((SEV_CRITICAL, "Failsafe: landing"))
    if state.mode is Mode.TAKEOFF and isinstance(state.task, ft.Move) and s.t >= state.task.done_at_s:
        state = replace(state, mode=Mode.HOLD, task=ft.Hold(state.task.end, state.task.yaw))
        texts.append((SEV_INFO, "Takeoff complete, holding"))
    # auto-disarm: landed after a flight, or never took off
    if s.landed:
        since = state.landed_since_s if state.landed_since_s is not None else s.t
        state = replace(state, landed_since_s=since)
        if state.took_off and p.disarm_after_land_s > 0 and s.t - since >= p.disarm_after_land_s:
            texts.append((SEV_INFO, "Landing detected, disarmed"))
            return Outcome(_disarmed(state, s), ACCEPTED, tuple(texts))
        if not state.took_off and p.disarm_preflight_s > 0 and state.mode is not Mode.TAKEOFF and \
                s.t - state.armed_at_s >= p.disarm_preflight_s:
            texts.append((SEV_INFO, "Disarmed: no takeoff"))
            return Outcome(_disarmed(state, s), ACCEPTED, tuple(texts))
    elif state.landed_since_s is not None:
        state = replace(state, landed_since_s=None)
    return Outcome(state, ACCEPTED, tuple(texts))


def landed_state(state: CommanderState, s: Situation) -> int:
    """EXTENDED_SYS_STATE.landed_state."""
    if s.landed:
        return LANDED_ON_GROUND
    if state.mode is Mode.TAKEOFF:
        return LANDED_TAKEOFF
    if state.mode is Mode.LAND:
        return LANDED_LANDING
    return LANDED_IN_AIR
