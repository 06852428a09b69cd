"""PX4's position_setpoint_triplet of a vehicle: where its navigator is taking it (previous, current and
next PositionSetpoint, geodetic, altitude AMSL), built from the flight task its commander flies.

PX4's navigator fills it in its own modes (navigator/mission_block.cpp mission_item_to_position_setpoint,
loiter.cpp, rtl_direct.cpp, takeoff.cpp, land.cpp); in the modes it does not run (stick modes, Offboard,
Orbit: FlightTaskOrbit) it publishes the triplet once reset, every setpoint invalid
(navigator_main.cpp `_pos_sp_triplet_published_invalid_once`). Here, by task:

    Mission (fly)   current: the NAV item flown (TAKEOFF, LAND, LOITER_* or POSITION), its acceptance
                    radius (param2, else NAV_ACC_RAD); next: the waypoint after it, when it flies on
    Mission (land)  LAND at the item's point; (done) LOITER where the last item left it
    Loiter / Hold   LOITER at the point held
    Takeoff         TAKEOFF at the takeoff point
    Land            LAND where it descends
    Rtl             POSITION over where RTL began, then home at the return altitude, home at the descend
                    altitude; LOITER over home; LAND at home
The previous setpoint is the last current one that was different (the navigator moves current to
previous when it takes the next item). cruising_speed is DO_CHANGE_SPEED's / DO_REPOSITION's, else -1
(Navigator::get_cruising_speed: the default). The publisher keeps a TripletState (for `previous`);
`triplet_key` is what the triplet says, for publishing it on a change."""
from __future__ import annotations

import math

from flightcore import frames
from flightcore.mission import items as mi
from flightcore.mission import navigator as mn
from flightcore.mission import tasks as nt
from flightlink.px4modes import Mode
from flightlink.px4zenoh import msgdef
from sitl.vehicle import flight_tasks as ft

NAN = math.nan
_SP = msgdef.load("PositionSetpoint").constants
POSITION, LOITER = int(_SP["SETPOINT_TYPE_POSITION"]), int(_SP["SETPOINT_TYPE_LOITER"])
TAKEOFF, LAND = int(_SP["SETPOINT_TYPE_TAKEOFF"]), int(_SP["SETPOINT_TYPE_LAND"])
IDLE = int(_SP["SETPOINT_TYPE_IDLE"])
ITEM_TYPE = {mi.NAV_TAKEOFF: TAKEOFF, mi.NAV_LAND: LAND, mi.NAV_LOITER_UNLIM: LOITER, mi.NAV_LOITER_TIME: LOITER}


def _mission(task: mn.Mission, pos, acc_rad: float) -> tuple:
    nav = task.nav
    if not 0 <= nav.current < len(task.items) or not all(math.isfinite(v) for v in nav.target[:2]):
        return None, None, -1.0, acc_rad
    item = task.items[nav.current]
    radius = item.param2 if item.command == mi.NAV_WAYPOINT and item.param2 > 0 else acc_rad
    speed = nav.speed if nav.speed is not None and nav.speed > 0 else -1.0
    if nav.phase == "land":
        return (LAND, nav.target), None, speed, radius
    if nav.phase == "done":
        return (LOITER, nav.target), None, speed, radius
    nxt = mn.goal(task, pos, 0.0).next_target
    return (ITEM_TYPE.get(item.command, POSITION), nav.target), \
        None if nxt is None else (POSITION, nxt), speed, radius


def _rtl(task: nt.Rtl) -> tuple:
    hx, hy, _ = task.home
    if task.phase == "climb":           # straight up from where RTL began (rtl_direct.cpp: the position then)
        return POSITION, (*task.start_xy, task.return_alt)
    if task.phase == "return":
        return POSITION, (hx, hy, task.return_alt)
    if task.phase == "descend":
        return POSITION, (hx, hy, task.descend_alt)
    return (LOITER if task.phase == "loiter" else LAND), (hx, hy, task.descend_alt)


def targets(vehicle) -> tuple:
    """(current, next, cruising speed, acceptance radius) in ENU: current and next are (type, point) or
    None."""
    c, pos = vehicle.commander, vehicle.pos
    task, acc_rad = c.task, vehicle.config.navigator.acceptance_radius_m
    if c.mode is Mode.MISSION and isinstance(task, mn.Mission):
        return _mission(task, pos, acc_rad)
    if c.mode is Mode.RTL and isinstance(task, nt.Rtl):
        return _rtl(task), None, -1.0, acc_rad
    if c.mode is Mode.HOLD and isinstance(task, nt.Loiter):
        return (LOITER, task.target), None, task.speed or -1.0, acc_rad
    if c.mode is Mode.HOLD and isinstance(task, ft.Hold):
        return (LOITER, task.pos), None, -1.0, acc_rad
    if c.mode is Mode.TAKEOFF and isinstance(task, ft.Move):
        return (TAKEOFF, task.end), None, -1.0, acc_rad
    if c.mode is Mode.LAND and isinstance(task, ft.Descend):      # a blind descent is PX4's DESCEND: none
        return (LAND, (task.start[0], task.start[1], NAN)), None, -1.0, acc_rad
    return None, None, -1.0, acc_rad


def triplet_key(vehicle) -> tuple:
    """What the triplet says (PX4 publishes it when the navigator updates it)."""
    return targets(vehicle)


def _setpoint(vehicle, time_usec: int, target, speed: float, radius: float, yaw: float) -> dict:
    if target is None:          # navigator.h reset_position_setpoint
        return {"timestamp": time_usec, "valid": False, "type": IDLE, "lat": NAN, "lon": NAN, "yaw": NAN,
                "acceptance_radius": radius, "cruising_speed": -1.0, "cruising_throttle": NAN}
    kind, (e, n, u) = target
    home = vehicle.config.home
    lat, lon, alt = frames.enu_to_geodetic((e, n, u if math.isfinite(u) else vehicle.pos[2]),
                                          home.lat_deg, home.lon_deg, home.alt_m)
    return {"timestamp": time_usec, "valid": True, "type": kind, "vx": NAN, "vy": NAN, "vz": NAN,
            "lat": lat, "lon": lon, "alt": alt if math.isfinite(u) else NAN, "yaw": yaw,
            "acceptance_radius": radius, "alt_acceptance_radius": NAN, "cruising_speed": speed,
            "cruising_throttle": NAN}


class TripletState:
    """The current setpoint last built and the one before it (the triplet's `previous`)."""

    def __init__(self):
        self.current = None
        self.previous = None


def position_setpoint_triplet(s, state: TripletState | None = None) -> dict:
    """The vehicle's triplet at the Snapshot's instant; `state` (the publisher's) keeps `previous`."""
    vehicle = s.v
    cur, nxt, speed, radius = targets(vehicle)
    if state is not None and cur != state.current:
        state.previous, state.current = state.current, cur
    previous = state.previous if state is not None else None
    yaw = frames.euler_enu_to_ned(0.0, 0.0, vehicle.nav_yaw_sp)[2] if cur is not None else NAN
    return {"timestamp": s.time_usec,
            "previous": _setpoint(vehicle, s.time_usec, previous, -1.0, radius, NAN),
            "current": _setpoint(vehicle, s.time_usec, cur, speed, radius, yaw),
            "next": _setpoint(vehicle, s.time_usec, nxt, speed, radius, NAN)}
