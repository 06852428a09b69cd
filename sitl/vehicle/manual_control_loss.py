"""Manual control (stick) loss, as PX4's commander handles it: the stick link's watch, the NAV_RCL_ACT
failsafe with COM_RCL_EXCEPT's exceptions, COM_RC_IN_MODE, the Hold before the action
(COM_FAIL_ACT_T), a user's takeover by a mode change, and the Return a stick mode falls back to.

PX4 sources: commander/HealthAndArmingChecks/checks/rcAndDataLinkCheck.cpp (lost after COM_RC_LOSS_T
without valid input), checks/modeCheck.cpp (a stick mode cannot run or arm without sticks),
commander/failsafe/failsafe.cpp (checkStateAndMode: the exceptions, _manual_control_lost_at_arming,
fromNavDllOrRclActParam, checkModeFallback), commander/failsafe/framework.cpp (the delayed Hold,
updateStartDelay, takeover, clear conditions). Not modelled: a takeover by moving the sticks
(COM_RC_OVERRIDE), the data-link loss failsafe (NAV_DLL_ACT).

Pure: `watch` takes the watch's state and the vehicle's situation and returns the new state and
what the vehicle is to do; the vehicle carries it out (sitl/vehicle/nav_modes.py).
"""
from __future__ import annotations

from typing import NamedTuple

from flightlink.px4modes import Mode

# NAV_RCL_ACT (PX4 gcs_connection_loss_failsafe_mode, 1..6); 4 is no action, as PX4's default branch
RCL_HOLD, RCL_RETURN, RCL_LAND, RCL_TERMINATE, RCL_DISARM = 1, 2, 3, 5, 6
# COM_RCL_EXCEPT bits (PX4 ManualControlLossExceptionBits)
EXCEPT_MISSION, EXCEPT_HOLD, EXCEPT_OFFBOARD = 1, 2, 4
# COM_RC_IN_MODE (PX4 RcInMode): 0 an RC receiver only (this vehicle has none), 1-3 MAVLink sticks, 4 none
RC_ONLY, STICKS_DISABLED = 0, 4
# PX4 mode_req_manual_control: the modes flown from the sticks
STICK_MODES = (Mode.MANUAL, Mode.ALTCTL, Mode.POSCTL)
# framework.h Action, in PX4's order of severity (the worst of the active actions is taken)
SEVERITY = ("hold", "rtl", "land", "disarm", "terminate")
ACTION_OF_PARAM = {RCL_HOLD: "hold", RCL_RETURN: "rtl", RCL_LAND: "land", RCL_TERMINATE: "terminate",
                   RCL_DISARM: "disarm"}
ACTION_MODE = {"hold": Mode.HOLD, "rtl": Mode.RTL, "land": Mode.LAND}
ACTION_NAME = {"hold": "Hold", "rtl": "Return", "land": "Land", "disarm": "Disarm", "terminate": "Terminate"}
SEV_CRITICAL, SEV_INFO = 2, 6


class StickWatch(NamedTuple):
    """The watch's state. `action` is the failsafe's action in force ("hold" while a delay runs
    before `delayed`); `user_mode` the mode the pilot flew before it (PX4's user_intended_mode),
    `mode_set` the mode it set (the vehicle in another one: the user took over)."""

    last_s: float | None = None        # the newest valid MANUAL_CONTROL (sim s); None: none yet
    lost: bool = True                  # PX4 failsafe_flags.manual_control_signal_lost
    seen: bool = False                 # valid at a watch before (PX4 _last_valid_manual_control_setpoint > 0)
    lost_at_arming: bool = True        # PX4 _manual_control_lost_at_arming: ignored until regained
    was_armed: bool = False
    t: float | None = None             # the previous watch
    start_delay_s: float | None = None  # PX4 _current_start_delay (None: COM_FAIL_ACT_T)
    action: str | None = None
    delayed: str | None = None
    until_s: float = 0.0
    clears: bool = False               # ends when the sticks return (PX4 ClearCondition::WhenConditionClears)
    user_mode: Mode | None = None
    mode_set: Mode | None = None
    taken_over: bool = False           # PX4 _user_takeover_active


class Decision(NamedTuple):
    do: str | None = None              # None, an action of SEVERITY, or "restore"
    texts: tuple = ()                  # ((severity, text), ...)
    mode: Mode | None = None           # "restore": the mode to go back to


NOTHING = Decision()


def accepts_mavlink_sticks(rc_in_mode: int) -> bool:
    """MANUAL_CONTROL counts as stick input (PX4 ManualControlSelector: modes 1, 2 and 3 take MAVLink)."""
    return rc_in_mode not in (RC_ONLY, STICKS_DISABLED)


def sticks_valid(st: StickWatch, t: float, p) -> bool:
    """Valid stick input now: MANUAL_CONTROL younger than COM_RC_LOSS_T (rcAndDataLinkCheck.cpp)."""
    return st.last_s is not None and accepts_mavlink_sticks(p.rc_in_mode) and t - st.last_s <= p.rc_loss_timeout_s


def can_run(mode: Mode, st: StickWatch, t: float, p) -> bool:
    """A stick mode cannot be entered or armed in without sticks (modeCheck.cpp clearCanRunBits)."""
    return mode not in STICK_MODES or sticks_valid(st, t, p)


def live(st: StickWatch) -> bool:
    """Whether `watch` can do anything: sticks were seen and their loss would not be ignored, or a
    failsafe is in force. False lets the vehicle skip the watch (the offboard fast path, a C batch)."""
    return st.last_s is not None and (not (st.lost and st.lost_at_arming) or st.action is not None or st.taken_over)


def _excepted(mode: Mode, exceptions: int) -> bool:
    """COM_RCL_EXCEPT: Mission (bit 0), Hold (bit 1, also takeoff) and Offboard (bit 2) fly on."""
    return (mode is Mode.MISSION and exceptions & EXCEPT_MISSION) or \
        (mode in (Mode.HOLD, Mode.TAKEOFF) and exceptions & EXCEPT_HOLD) or \
        (mode is Mode.OFFBOARD and exceptions & EXCEPT_OFFBOARD)


def _worst(*actions) -> str | None:
    present = [a for a in actions if a is not None]
    return max(present, key=SEVERITY.index) if present else None


def _start_delay(st: StickWatch, dt: float, delaying: bool, p) -> float:
    """PX4 updateStartDelay: a delay used up shortens the next one; it refills at a quarter of the
    rate, so a link that comes and goes still gets its action in the end."""
    d = p.failsafe_delay_s if st.start_delay_s is None else st.start_delay_s
    return max(0.0, d - dt) if delaying else min(p.failsafe_delay_s, d + dt / 4.0)


def watch(st: StickWatch, t: float, armed: bool, mode: Mode, ours: bool, p) -> tuple[StickWatch, Decision]:
    """One commander cycle of the stick link at time t: lost/regained, the arming rule, a takeover
    (a mode change since the failsafe's own, or `ours` False: the commander's failsafe is no longer
    this one), then the failsafe's start, its delay's end, or its end when the sticks return.
    `p`: CommanderParams."""
    lost = not sticks_valid(st, t, p)
    texts = []
    if lost != st.lost and st.seen:      # rcAndDataLinkCheck.cpp's events, as STATUSTEXT
        texts.append((SEV_INFO, "Manual control lost" if lost else "Manual control regained"))
    # Failsafe::updateArmingState, then checkStateAndMode's reset when the sticks are back
    lost_at_arming = lost if (armed and not st.was_armed) or not armed else st.lost_at_arming
    if not lost:
        lost_at_arming = False
    dt = 0.0 if st.t is None else t - st.t
    start_delay = _start_delay(st, dt, st.delayed is not None, p)
    st = st._replace(lost=lost, seen=st.seen or not lost, lost_at_arming=lost_at_arming, was_armed=armed, t=t,
                     start_delay_s=start_delay)
    if not armed:                       # disarming clears every action and a takeover
        return st._replace(action=None, delayed=None, user_mode=None, mode_set=None,
                           taken_over=False), Decision(texts=tuple(texts))
    if st.action is not None and (mode is not st.mode_set or not ours):     # the user (or a failsafe) takes over
        st = st._replace(action=None, delayed=None, user_mode=None, mode_set=None, taken_over=True)
    if st.taken_over and not lost:
        st = st._replace(taken_over=False)
    user_mode = st.user_mode if st.action is not None else mode
    rcl = None
    if lost and not lost_at_arming and p.rc_in_mode != STICKS_DISABLED and not _excepted(user_mode,
                                                                                      p.rc_loss_exceptions):
        rcl = ACTION_OF_PARAM.get(p.rc_loss_action)
    fallback = "rtl" if lost and user_mode in STICK_MODES else None     # checkModeFallback: cannot run -> Return
    if st.action is None:
        worst = _worst(rcl, fallback)
        if worst is None or st.taken_over:
            return st, Decision(texts=tuple(texts))
        cause = "Manual control lost" if rcl is not None else None
        # Hold and a mode's fallback end when the sticks return; Return and Land on a mode change or disarm
        clears = rcl in (None, "hold")
        # UserTakeoverAllowed::Auto (the NAV_RCL_ACT actions but Terminate and Disarm): Hold first
        if rcl is not None and p.failsafe_delay_s > 0.1 and worst in ("rtl", "land") and start_delay > 0.0:
            n = int(start_delay + 0.5)
            # PX4's event "{cause}: switching to {action} in {n} seconds" within STATUSTEXT's 50 characters
            texts += [(SEV_CRITICAL, f"{cause}: {ACTION_NAME[worst]} in {n} seconds"),
                      (SEV_CRITICAL, f"Failsafe activated: entering Hold for {n} seconds")]
            st = st._replace(action="hold", delayed=worst, until_s=t + start_delay, clears=clears, user_mode=mode)
            return st, Decision("hold", tuple(texts))
        texts.append((SEV_CRITICAL, f"{cause or 'Failsafe activated'}: switching to {ACTION_NAME[worst]}"))
        st = st._replace(action=worst, delayed=None, clears=clears, user_mode=mode)
        return st, Decision(worst, tuple(texts))
    if st.clears and not lost:
        back = Decision("restore", tuple(texts), st.user_mode)
        return st._replace(action=None, delayed=None, user_mode=None, mode_set=None), back
    if st.delayed is not None and t >= st.until_s:
        worst = st.delayed
        texts.append((SEV_CRITICAL, f"Manual control lost: switching to {ACTION_NAME[worst]}"))
        return st._replace(action=worst, delayed=None), Decision(worst, tuple(texts))
    return st, Decision(texts=tuple(texts))


def entered(st: StickWatch, mode: Mode) -> StickWatch:
    """After the vehicle carried out a decision: the mode it is now in, the failsafe's own."""
    return st._replace(mode_set=mode) if st.action is not None else st
