"""The auto and stick flight tasks behind PX4's navigation modes, and what each asks of the
trajectory at a given instant (a Goal). Pure: a task is a frozen description; `goal(task, ...)`
says where to go; `advance(task, ...)` returns the task's next phase (or the task itself).

    Loiter   AUTO.LOITER / DO_REPOSITION: go to a point and hold it (navigator/loiter.cpp)
    Orbit    DO_ORBIT: circle a centre (flight_mode_manager/tasks/Orbit/FlightTaskOrbit.cpp)
    Rtl      AUTO.RTL: climb, return, descend, land at home (navigator/rtl.cpp, RTL_STATE_*)
    Sticks   POSCTL / ALTCTL from MANUAL_CONTROL (tasks/ManualPosition, tasks/ManualAltitude)
ENU, metres, radians; home is the ENU origin of the vehicle's local frame plus home_enu.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

from flightcore.mission.params import ManualParams, NavigatorParams
from flightcore.planning import velocity_smoothing as vs

NAN = math.nan
NAN3 = (NAN, NAN, NAN)
YAW_RATE_AUTO = math.radians(45.0)      # MPC_YAWRAUTO_MAX: how fast auto modes turn the heading
STICK_STALE_S = 1.0                     # sticks older than this count as centred


class Goal(NamedTuple):
    """What the trajectory should do now: a target point (NaN: not controlled) and/or a velocity
    (feed-forward, or the target itself where the point is NaN), the heading, the speed limit."""

    target: tuple = NAN3
    vel: tuple = NAN3
    yaw: float = NAN                  # NaN: keep the heading
    yaw_rate: float = 0.0             # rad/s, stick yaw
    cruise: float | None = None       # horizontal speed limit (None: MPC_XY_CRUISE)
    next_target: tuple | None = None  # the waypoint after target (corner speed)
    direct_xy: tuple | None = None    # (vel, acc) given straight to the controller (orbit)
    acc_xy: tuple | None = None       # acceleration setpoint for xy with no position/velocity (ALTCTL)
    landing: bool = False             # descending to touch down: idle once on the ground
    manual: bool = False              # stick limits (MPC_ACC_HOR_MAX, MPC_JERK_MAX)


@dataclass(frozen=True)
class Loiter:
    target: tuple                     # ENU
    yaw: float = NAN
    speed: float | None = None        # DO_REPOSITION's ground speed (None: cruise)
    brake: bool = False               # first bring the horizontal velocity to zero, then hold target


@dataclass(frozen=True)
class Orbit:
    center: tuple                     # ENU (x, y, z)
    radius: float                     # m
    velocity: float                   # m/s, > 0 clockwise seen from above (MAVLink DO_ORBIT)
    yaw_behaviour: int = 0            # ORBIT_YAW_BEHAVIOUR
    initial_yaw: float = 0.0
    on_circle: bool = False           # past the approach


@dataclass(frozen=True)
class Rtl:
    home: tuple                       # ENU of home
    return_alt: float                 # ENU z of the return leg
    descend_alt: float                # ENU z at which it loiters before landing
    yaw: float
    start_xy: tuple                   # ENU x, y where RTL began: its climb goes straight up there
    land_speed: float = 0.7           # MPC_LAND_SPEED
    phase: str = "climb"              # climb, return, descend, loiter, land
    since_s: float = 0.0


@dataclass(frozen=True)
class Sticks:
    x: float = 0.0                    # MANUAL_CONTROL, -1..1 forward
    y: float = 0.0                    # -1..1 right
    z: float = 0.5                    # 0..1 throttle
    r: float = 0.0                    # -1..1 yaw right
    t: float = -math.inf              # when they arrived
    altitude_only: bool = False       # ALTCTL: sticks tilt, nothing holds the horizontal position


# -- construction ---------------------------------------------------------------------------------

def braking_loiter(pos, vel, yaw: float, jerk: float, acc_hor: float, acc=(0.0, 0.0, 0.0)) -> Loiter:
    """AUTO.LOITER entered in flight: hold where a jerk-limited stop ends, not where it switched
    (PX4 navigator.cpp calculate_breaking_stop). PX4 takes the closed form
    computeBrakingDistanceFromVelocity(v, MPC_JERK_AUTO, MPC_ACC_HOR, 0.6 MPC_JERK_AUTO) along the
    velocity; here each horizontal axis's own VelocitySmoothing stop from its (a, v), which the
    trajectory then flies exactly (brake=True: velocity to zero first), so a stop begun with an
    acceleration still under way does not pass the point and turn back. The altitude is held."""
    lim = vs.Limits(jerk, acc_hor, math.inf)
    stop = []
    for i in (0, 1):
        p = vs.plan(vs.reset(acc[i], vel[i], pos[i]), 0.0, lim)
        stop.append(vs.advance(p, p.total_time, jerk).state.x)
    return Loiter((stop[0], stop[1], pos[2]), yaw, brake=True)


def rtl(pos, home, yaw: float, p: NavigatorParams, t: float, land_speed: float) -> Rtl:
    """RTL from pos: return at RTL_RETURN_ALT above home, or higher if already higher (rtl.cpp)."""
    ret = max(home[2] + p.rtl_return_alt_m, pos[2])
    descend = home[2] + min(p.rtl_descend_alt_m, ret - home[2])
    return Rtl(tuple(home), ret, descend, yaw, (pos[0], pos[1]), land_speed, "climb", t)


def orbit(center, radius: float, velocity: float, yaw_behaviour: int, yaw: float, acc_hor: float,
          radius_max: float) -> Orbit:
    """FlightTaskOrbit's limits: radius in [1, MC_ORBIT_RAD_MAX], |v| at most sqrt(a r) so the
    centripetal acceleration stays within MPC_ACC_HOR."""
    r = min(max(abs(radius), 1.0), radius_max)
    v = math.copysign(min(abs(velocity), math.sqrt(acc_hor * r)), velocity if velocity else 1.0)
    return Orbit(tuple(center), r, v, yaw_behaviour, yaw)


# -- what each wants now --------------------------------------------------------------------------

def _heading(yaw: float, x: float, y: float) -> tuple:
    """Forward/right stick in the heading frame -> ENU (x east, y north); yaw ENU."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * x + s * y, s * x - c * y)


def _deadzone(v: float, dz: float) -> float:
    """PX4 math::deadzone: zero inside +-dz, then rescaled to reach +-1."""
    if abs(v) <= dz:
        return 0.0
    return math.copysign((abs(v) - dz) / (1.0 - dz), v)


def goal(task, t: float, pos, yaw: float, manual: ManualParams, up_max: float, down_max: float) -> Goal:
    """The Goal of `task` at time t for a vehicle at pos, heading yaw."""
    if isinstance(task, Loiter):
        return Goal(task.target, yaw=task.yaw, cruise=task.speed)
    if isinstance(task, Orbit):
        return _orbit_goal(task, pos, yaw)
    if isinstance(task, Rtl):
        hx, hy, _ = task.home
        if task.phase == "climb":
            return Goal((NAN, NAN, task.return_alt), yaw=task.yaw)     # straight up (RTL_STATE_CLIMB)
        if task.phase == "return":
            return Goal((hx, hy, task.return_alt), yaw=task.yaw)
        if task.phase in ("descend", "loiter"):
            return Goal((hx, hy, task.descend_alt), yaw=task.yaw)
        return Goal((hx, hy, NAN), (NAN, NAN, -task.land_speed), yaw=task.yaw, landing=True)
    if isinstance(task, Sticks):
        return _stick_goal(task, t, yaw, manual, up_max, down_max)
    raise TypeError(f"not a navigation task: {task!r}")


def _orbit_goal(task: Orbit, pos, yaw: float) -> Goal:
    cx, cy, cz = task.center
    dx, dy = pos[0] - cx, pos[1] - cy
    d = math.hypot(dx, dy)
    ux, uy = (dx / d, dy / d) if d > 1e-6 else (0.0, 1.0)       # from the centre: north if on it
    face = math.atan2(-uy, -ux)                                  # front to the centre
    if task.yaw_behaviour in (1, 2, 4):          # initial heading (uncontrolled, RC: held too)
        face = task.initial_yaw
    if not task.on_circle:                                       # _generate_circle_approach_setpoints
        return Goal((cx + ux * task.radius, cy + uy * task.radius, cz), yaw=face)
    v = task.velocity
    # FlightTaskOrbit::_generate_circle_setpoints, ENU: clockwise tangent (uy, -ux) for v > 0, plus a
    # radial correction back to the radius, and the centripetal acceleration feed-forward
    tx, ty = uy * v, -ux * v
    err = task.radius - d
    vel = (tx + err * ux, ty + err * uy)
    acc = (-ux * v * v / task.radius, -uy * v * v / task.radius)
    if task.yaw_behaviour == 3:
        face = math.atan2(ty, tx)
    return Goal((NAN, NAN, cz), yaw=face, direct_xy=(vel, acc))


def _stick_goal(task: Sticks, t: float, yaw: float, p: ManualParams, up_max: float, down_max: float) -> Goal:
    fresh = t - task.t <= STICK_STALE_S
    x, y, z, r = (task.x, task.y, task.z, task.r) if fresh else (0.0, 0.0, 0.5, 0.0)
    x, y = _deadzone(x, p.hold_deadzone), _deadzone(y, p.hold_deadzone)
    throttle = _deadzone(2.0 * z - 1.0, p.hold_deadzone)           # 0..1 -> -1..1, centre holds
    vz = throttle * (up_max if throttle > 0 else down_max)
    yaw_rate = -_deadzone(r, p.hold_deadzone) * math.radians(p.yaw_rate_max_deg_s)   # stick right: yaw cw
    if task.altitude_only:                                          # ManualAltitude: stick -> tilt
        tilt = math.radians(p.tilt_max_deg)
        ax, ay = _heading(yaw, math.tan(x * tilt) * 9.80665, math.tan(y * tilt) * 9.80665)
        return Goal(NAN3, (NAN, NAN, vz), yaw_rate=yaw_rate, acc_xy=(ax, ay), manual=True)
    vx, vy = _heading(yaw, x * p.vel_manual_m_s, y * p.vel_manual_m_s)   # ManualPosition: stick -> velocity
    return Goal(NAN3, (vx, vy, vz), yaw_rate=yaw_rate, manual=True)


# -- phases ---------------------------------------------------------------------------------------

def advance(task, t: float, pos, vel, p: NavigatorParams):
    """The task's next phase once this one is done (the same object while it is not)."""
    if isinstance(task, Orbit) and not task.on_circle:
        d = math.hypot(pos[0] - task.center[0], pos[1] - task.center[1])
        if abs(d - task.radius) < 0.5:
            return replace(task, on_circle=True)
        return task
    if isinstance(task, Rtl):
        hx, hy, _ = task.home
        xy = math.hypot(pos[0] - hx, pos[1] - hy)
        if task.phase == "climb" and pos[2] >= task.return_alt - p.alt_acceptance_m:
            return replace(task, phase="return", since_s=t)
        if task.phase == "return" and xy <= p.acceptance_radius_m:
            return replace(task, phase="descend", since_s=t)
        if task.phase == "descend" and abs(pos[2] - task.descend_alt) <= p.alt_acceptance_m and xy <= 1.0:
            return replace(task, phase="loiter", since_s=t)
        if task.phase == "loiter" and p.rtl_land_delay_s >= 0.0 and t - task.since_s >= p.rtl_land_delay_s:
            return replace(task, phase="land", since_s=t)
    return task
