"""AUTO.MISSION: the navigator that flies a list of MissionItems, one item after the other. Pure:
`advance(task, t, pos, params)` returns the task with its navigator state moved on (or the same
object), `goal(task, pos, yaw)` what the trajectory should do now (PX4 src/modules/navigator/
mission.cpp, mission_block.cpp is_mission_item_reached, mission_feasibility_checker).

Items flown: NAV_TAKEOFF, NAV_WAYPOINT (param1 hold s, param2 acceptance radius m, param4 yaw deg),
NAV_LOITER_TIME (param1 s), NAV_LOITER_UNLIM, NAV_LAND, NAV_RETURN_TO_LAUNCH (hands over to AUTO.RTL),
DO_CHANGE_SPEED (param2 m/s), DO_JUMP (param1 seq, param2 repeats; -1 for ever),
DO_SET_ROI_LOCATION (heading towards the point). Positions: global frames (x, y degE7; z AMSL for
GLOBAL, above home for *_RELATIVE_ALT); lat/lon 0 on TAKEOFF/LAND: where the vehicle is. At the end
it holds at the last point (PX4: loiter after the last item).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

from flightcore import frames
from flightcore.mission import items as mi
from flightcore.mission.params import NavigatorParams
from flightcore.mission.tasks import NAN, Goal

NAV_ITEMS = (mi.NAV_WAYPOINT, mi.NAV_LOITER_UNLIM, mi.NAV_LOITER_TIME, mi.NAV_RETURN_TO_LAUNCH, mi.NAV_LAND,
             mi.NAV_TAKEOFF)
RELATIVE_FRAMES = (mi.FRAME_GLOBAL_RELATIVE_ALT, mi.FRAME_GLOBAL_RELATIVE_ALT_INT)
MAX_DO_ITEMS = 1000      # DO_* items taken in one advance (a DO_JUMP loop with no NAV item ends here)


class Home(NamedTuple):
    lat_deg: float        # home (the spawn point, HOME_POSITION's), geodetic
    lon_deg: float
    alt_m: float          # AMSL
    enu: tuple            # home in the vehicle's local ENU frame (whose geodetic origin is SIM_HOME_*)


class NavigatorState(NamedTuple):
    current: int = -1                 # index of the NAV item flown (-1: not started)
    target: tuple = (NAN, NAN, NAN)   # its point, ENU (fixed when the item starts)
    reached_at_s: float | None = None # when it was reached (hold / loiter time runs from here)
    jumps: tuple = ()                 # (index, times taken) of DO_JUMPs
    speed: float | None = None        # DO_CHANGE_SPEED, m/s
    roi: tuple | None = None          # DO_SET_ROI_LOCATION, ENU
    reached: int = -1                 # seq of the last item reached (MISSION_ITEM_REACHED)
    phase: str = "fly"                # fly, land, rtl (handed over), done (holding after the last item)


@dataclass(frozen=True)
class Mission:
    """The AUTO.MISSION task: the items and where the navigator is in them."""

    items: tuple                      # MissionItem, in seq order
    home: Home
    yaw: float                        # heading held where no item sets one
    land_speed: float = 0.7           # MPC_LAND_SPEED
    nav: NavigatorState = NavigatorState()


def item_position(item: mi.MissionItem, home: Home, here) -> tuple:
    """An item's point in ENU; lat/lon 0 (TAKEOFF, LAND, LOITER) or a NaN altitude: the vehicle's own."""
    if item.x == 0 and item.y == 0:
        e, n = here[0], here[1]
    else:       # about home's lat/lon (HOME_POSITION's), then where home is in the frame
        e, n, _ = frames.geodetic_to_enu(item.x / 1e7, item.y / 1e7, 0.0, home.lat_deg, home.lon_deg, 0.0)
        e, n = e + home.enu[0], n + home.enu[1]
    if not math.isfinite(item.z):
        up = here[2]
    elif item.frame in RELATIVE_FRAMES:
        up = home.enu[2] + item.z                   # above home
    else:
        up = home.enu[2] + item.z - home.alt_m      # AMSL: home is at alt_m
    return (e, n, up)


def _next_nav(task: Mission, start: int, nav: NavigatorState, here):
    """From index `start`: take the DO items (speed, ROI, jumps) up to the next NAV item; returns the
    state positioned on it, or with phase "done" past the end."""
    items = task.items
    i = start
    for _ in range(MAX_DO_ITEMS):
        if i >= len(items):
            return nav._replace(phase="done", reached_at_s=None)
        it = items[i]
        if it.command in NAV_ITEMS:
            target = item_position(it, task.home, here)
            if it.command == mi.NAV_TAKEOFF:
                target = (here[0], here[1], target[2]) if it.x == 0 and it.y == 0 else target
            if it.command == mi.NAV_RETURN_TO_LAUNCH:
                return nav._replace(current=i, phase="rtl", reached_at_s=None)
            if it.command == mi.NAV_LAND:          # over the landing point at this altitude first
                target = (target[0], target[1], here[2])
            return nav._replace(current=i, target=target, reached_at_s=None, phase="fly")
        if it.command != mi.DO_JUMP:
            # PX4 mission_base.cpp on_active: a DO item is the current item, done at once
            # (mission_block.cpp is_mission_item_reached_or_completed), and set_mission_item_reached
            # reports it: MISSION_ITEM_REACHED carries its seq (MAVSDK's mission_impl.cpp
            # is_mission_finished counts on the one after the last waypoint); getNonJumpItem never
            # makes a DO_JUMP current
            nav = nav._replace(reached=it.seq)
        if it.command == mi.DO_CHANGE_SPEED and it.param2 > 0:
            nav = nav._replace(speed=float(it.param2))
        elif it.command == mi.DO_CHANGE_SPEED and it.param2 == -2:
            nav = nav._replace(speed=None)
        elif it.command == mi.DO_SET_ROI_LOCATION:
            nav = nav._replace(roi=item_position(it, task.home, here))
        elif it.command == mi.DO_JUMP:
            taken = dict(nav.jumps).get(i, 0)
            repeats = int(it.param2)
            if repeats < 0 or taken < repeats:             # PX4 mission.cpp: do_jump_current_count
                nav = nav._replace(jumps=tuple(sorted({**dict(nav.jumps), i: taken + 1}.items())))
                target_seq = int(it.param1)
                i = next((k for k, x in enumerate(items) if x.seq == target_seq), len(items))
                continue
        i += 1
    return nav._replace(phase="done", reached_at_s=None)


def start(task: Mission, here, from_seq: int = 0) -> Mission:
    """MISSION_START / AUTO.MISSION: on to the first NAV item from item `from_seq` on. PX4
    mission_base.cpp on_activation resumes at _mission.current_seq (a paused mission goes on, a
    MISSION_SET_CURRENT is honoured); its checkMissionRestart starts a finished one over (the caller's)."""
    i = next((k for k, x in enumerate(task.items) if x.seq == from_seq), 0)
    return replace(task, nav=_next_nav(task, i, task.nav, here))


def _reached(item: mi.MissionItem, target, pos, p: NavigatorParams) -> bool:
    """mission_block.cpp is_mission_item_reached for a multicopter."""
    dz = abs(pos[2] - target[2])
    if item.command == mi.NAV_TAKEOFF:
        return pos[2] >= target[2] - p.alt_acceptance_m
    radius = item.param2 if item.command == mi.NAV_WAYPOINT and item.param2 > 0 else p.acceptance_radius_m
    return math.hypot(pos[0] - target[0], pos[1] - target[1]) <= radius and dz <= p.alt_acceptance_m


def _do_item_follows(task: Mission, i: int) -> bool:
    return i + 1 < len(task.items) and task.items[i + 1].command not in NAV_ITEMS \
        and task.items[i + 1].command != mi.DO_JUMP


def _wait_s(item: mi.MissionItem) -> float:
    if item.command in (mi.NAV_WAYPOINT, mi.NAV_LOITER_TIME):
        return max(item.param1, 0.0)
    if item.command == mi.NAV_LOITER_UNLIM:
        return math.inf
    return 0.0


def advance(task: Mission, t: float, pos, p: NavigatorParams) -> Mission:
    """Move the navigator on: an item reached (then held for its time) gives way to the next."""
    nav = task.nav
    if nav.phase != "fly":
        return task
    item = task.items[nav.current]
    if nav.reached_at_s is None:
        if not _reached(item, nav.target, pos, p):
            return task
        nav = nav._replace(reached_at_s=t, reached=item.seq)
        if item.command == mi.NAV_LAND:
            return replace(task, nav=nav._replace(phase="land"))
        if _do_item_follows(task, nav.current):
            return replace(task, nav=nav)       # this item's reached goes out before the DO items' (next cycle)
    if t - nav.reached_at_s < _wait_s(item):
        return replace(task, nav=nav)
    last = nav.target
    nxt = _next_nav(task, nav.current + 1, nav, pos)
    if nxt.phase == "done":
        nxt = nxt._replace(target=last)
    return replace(task, nav=nxt)


def _heading(task: Mission, pos, item) -> float:
    nav = task.nav
    if item is not None and item.command == mi.NAV_WAYPOINT and math.isfinite(item.param4):
        return math.pi / 2 - math.radians(item.param4)          # NED degrees -> ENU radians
    if nav.roi is not None:
        return math.atan2(nav.roi[1] - pos[1], nav.roi[0] - pos[0])
    return NAN


def _next_point(task: Mission, pos):
    """The NAV item after the current one, for the corner speed (none if the current one holds)."""
    nav = task.nav
    item = task.items[nav.current]
    if _wait_s(item) > 0.0:
        return None
    for it in task.items[nav.current + 1:]:
        if it.command == mi.NAV_WAYPOINT:
            return item_position(it, task.home, pos)
        if it.command in NAV_ITEMS:
            return None
    return None


def goal(task: Mission, pos, yaw: float) -> Goal:
    nav = task.nav
    item = task.items[nav.current] if 0 <= nav.current < len(task.items) else None
    heading = _heading(task, pos, item)
    if nav.phase == "land":
        x, y, _ = nav.target
        return Goal((x, y, NAN), (NAN, NAN, -task.land_speed), yaw=heading, landing=True)
    if nav.phase == "done":
        return Goal(nav.target, yaw=heading)
    return Goal(nav.target, yaw=heading, cruise=nav.speed, next_target=_next_point(task, pos))
