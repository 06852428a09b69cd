"""The PX4 navigation modes' control path, one position-controller period at a time: the task's
goal -> jerk-limited trajectory -> PX4 position controller -> attitude and thrust. Pure: `update`
takes the previous NavRun and returns the next one; it composes flightcore's laws with the
parameter groups of a NavConfig (sitl's vehicle builds one from its VehicleConfig, `fleet sim
--mission` from the defaults).

PX4's chain is the same: navigator -> flight_mode_manager (FlightTaskAuto* / Manual* / Orbit,
PositionSmoothing) -> mc_pos_control (PositionControl) -> mc_att_control; here the attitude loop is
the paper's backstepping law (36)-(44), which flies the attitude this returns.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from flightcore.backend import wrap_pi
from flightcore.control.position import ControlOutput, ControlState, PositionControlParams, position_control
from flightcore.mission import navigator as mn
from flightcore.mission import tasks as nt
from flightcore.mission.params import ManualParams, NavigatorParams, SpeedLimits
from flightcore.planning import position_smoothing as ps
from flightcore.planning import velocity_smoothing as vs
from flightcore.planning.params import TrajectoryParams

POSITION_PERIOD_S = 0.004   # the onboard position controller runs at 250 Hz (attitude at the physics rate)
FRESH_S = 0.05      # a previous run younger than this hands its integrator on


class NavConfig(NamedTuple):
    """The parameter groups the control path reads, each declared where it lives."""

    trajectory: TrajectoryParams = TrajectoryParams()     # MPC_XY_CRUISE, MPC_ACC_HOR, MPC_JERK_AUTO, ...
    navigator: NavigatorParams = NavigatorParams()        # NAV_ACC_RAD, RTL_*, ...
    mpc: PositionControlParams = PositionControlParams()  # the position controller's MPC_* gains and limits
    manual: ManualParams = ManualParams()                 # the stick modes'
    speeds: SpeedLimits = SpeedLimits()                   # MPC_LAND_SPEED, MPC_XY_VEL_MAX


class NavRun(NamedTuple):
    task: object
    smoothing: ps.Smoothing
    control: ControlState
    t: float
    yaw_sp: float
    out: ControlOutput | None = None
    setpoint: ps.Setpoint | None = None      # what the controller tracked (POSITION_TARGET_LOCAL_NED)
    braking: bool = False                    # a braking Loiter still bringing its velocity to zero


def goal(task, t: float, pos, yaw: float, cfg: NavConfig) -> nt.Goal:
    if isinstance(task, mn.Mission):
        return mn.goal(task, pos, yaw)
    return nt.goal(task, t, pos, yaw, cfg.manual, cfg.mpc.vel_max_up, cfg.mpc.vel_max_down)


def advance(task, t: float, pos, vel, cfg: NavConfig):
    """The task's next phase (navigator.advance for a mission, tasks.advance for the others)."""
    if isinstance(task, mn.Mission):
        return mn.advance(task, t, pos, cfg.navigator)
    return nt.advance(task, t, pos, vel, cfg.navigator)


def start(task, pos, vel, acc, yaw: float, t: float, prev: NavRun | None) -> NavRun:
    """A new task starts its trajectory from the vehicle's own state (PositionSmoothing::reset), so
    nothing jumps; the controller's integrator carries over, as PX4's does across tasks, when it was
    running until now (not after another controller flew, e.g. the STT law in OFFBOARD or takeoff)."""
    fresh = prev is not None and t - prev.t <= FRESH_S
    control = prev.control if fresh else ControlState()
    braking = isinstance(task, nt.Loiter) and task.brake
    return NavRun(task, ps.reset(acc, vel, pos), control, t - 1.0, yaw, braking=braking)


def _constraints(g: nt.Goal, cfg: NavConfig, cruise_override: float | None, max_xy: float) -> ps.Constraints:
    tr, nav, mpc = cfg.trajectory, cfg.navigator, cfg.mpc
    if g.manual:
        m = cfg.manual
        return ps.Constraints(min(m.vel_manual_m_s, max_xy), mpc.vel_max_up, mpc.vel_max_down, m.acc_hor_max_m_s2,
                              tr.acc_up_m_s2, tr.acc_down_m_s2, m.jerk_max_m_s3, max_error_xy=0.0)
    cruise = g.cruise if g.cruise is not None and g.cruise > 0 else (cruise_override or tr.cruise_m_s)
    down = cfg.speeds.land_speed_m_s if g.landing else tr.z_vel_auto_dn_m_s
    return ps.Constraints(min(cruise, max_xy), tr.z_vel_auto_up_m_s, down, tr.acc_hor_m_s2, tr.acc_up_m_s2,
                          tr.acc_down_m_s2, tr.jerk_auto_m_s3, min(nav.acceptance_radius_m, 2.0),
                          nav.alt_acceptance_m, tr.xy_err_max_m)


def _pinned(sm: ps.Smoothing, axes, pos, vel, acc) -> ps.Smoothing:
    """The trajectory of `axes` put back on the vehicle's own state (those axes are flown without it)."""
    new = list(sm.axes)
    for i in axes:
        new[i] = vs.reset(acc[i], vel[i], pos[i])
    return sm._replace(axes=tuple(new))


def _yaw_setpoint(run: NavRun, g: nt.Goal, dt: float) -> float:
    if math.isfinite(g.yaw):          # towards the goal's heading at MPC_YAWRAUTO_MAX
        err = wrap_pi(g.yaw - run.yaw_sp)
        step = nt.YAW_RATE_AUTO * dt
        return wrap_pi(run.yaw_sp + max(-step, min(step, err)))
    return wrap_pi(run.yaw_sp + g.yaw_rate * dt)


def update(run: NavRun, t: float, pos, vel, acc, yaw: float, cfg: NavConfig, hover_thrust: float,
           cruise_override: float | None) -> NavRun:
    """One period (t - run.t seconds, at most 0.02 s) of the task's control path."""
    dt = min(max(t - run.t, 0.0), 0.02)
    mpc = cfg.mpc
    g = goal(run.task, t, pos, yaw, cfg)
    c = _constraints(g, cfg, cruise_override, cfg.speeds.max_speed_m_s)
    sm = run.smoothing
    braking = run.braking
    if braking:        # each horizontal axis to rest on its own: it stops on the Loiter's point
        g = g._replace(target=(math.nan, math.nan, g.target[2]), vel=(0.0, 0.0, math.nan))
    sm = ps.step(sm, pos, g.target, dt, c, g.next_target, g.vel, sync=not braking)
    if braking and all(abs(p.state.v) < 1e-3 and abs(p.state.a) < 1e-3 for p in sm.axes[:2]):
        braking = False
    sp_pos, sp_vel, sp_acc = (list(v) for v in sm.setpoint)
    if g.manual:
        # ManualVelocitySmoothing: while a stick moves its axis, velocity control (no position), the
        # trajectory kept at the vehicle; centred, the trajectory brakes and its stop is held
        moving = [abs(g.vel[0]) + abs(g.vel[1]) > 0.0] * 2 + [g.vel[2] != 0.0]
        for i in range(3):
            if moving[i]:
                sp_pos[i] = math.nan
        sm = sm._replace(axes=tuple(p._replace(state=p.state._replace(x=pos[i]),
                                               start=p.start._replace(x=p.start.x + pos[i] - p.state.x))
                                    if moving[i] else p for i, p in enumerate(sm.axes)))
    if g.direct_xy is not None:      # FlightTaskOrbit: velocity and acceleration straight to the controller
        (sp_vel[0], sp_vel[1]), (sp_acc[0], sp_acc[1]) = g.direct_xy
        sp_pos[0] = sp_pos[1] = math.nan
        sm = _pinned(sm, (0, 1), pos, vel, acc)
    if g.acc_xy is not None:         # FlightTaskManualAltitude: sticks tilt, xy neither position nor velocity
        sp_pos[0] = sp_pos[1] = sp_vel[0] = sp_vel[1] = math.nan
        sp_acc[0], sp_acc[1] = g.acc_xy
        sm = _pinned(sm, (0, 1), pos, vel, acc)
    yaw_sp = _yaw_setpoint(run, g, dt)
    control, out = position_control(run.control, sp_pos, sp_vel, sp_acc, yaw_sp, pos, vel, acc, hover_thrust,
                                    mpc, cfg.speeds.max_speed_m_s, dt)
    setpoint = ps.Setpoint(tuple(sp_pos), tuple(sp_vel), tuple(out.acc_sp))
    return NavRun(run.task, sm, control, t, yaw_sp, out, setpoint, braking)
