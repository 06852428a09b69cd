"""The leader of `fleet sim --mission`: a PX4 mission flown as PX4 flies it, no formation law.

The same chain a `sitl` vehicle flies in AUTO.MISSION (sitl/vehicle/nav_modes.py `_mission_task`,
`_nav_control`), composed from flightcore's pieces: navigator (flightcore/mission/navigator.py;
PX4 src/modules/navigator/mission.cpp) -> jerk-limited trajectory and PX4 position controller at
250 Hz (flightcore/mission/nav_control.py; PX4 flight_mode_manager FlightTaskAuto +
mc_pos_control PositionControl) -> the attitude reference, which `simulate`'s attitude law (36)-(44)
tracks at the physics rate on the scenario's plant. A RETURN_TO_LAUNCH item hands over to AUTO.RTL
(PX4 mission.cpp: NAV_CMD_RETURN_TO_LAUNCH sets the RTL mode), as sitl's vehicle does.

The followers see what a live external leader's agent publishes (fleet/live/agent/runner.py
`publish`, phase "external"): its measured position, velocity and acceleration, and the jerk and
snap flightcore/estimation/leader_derivatives.py derives from its attitude, acceleration and body
rates, at each sample `simulate` takes (every physics step, or the agents' telemetry rate on the
live path, fleet/sim/live_path.py).

Where the leader starts: hovering where `fleet up --leader external` releases it, at the scenario's
start lifted so every slot is at least MIN_ALTITUDE_M up (fleet/planning/formation.py `lift`), its
home on the ground below (the live spawn point). From the ground the followers' slots below the
leader (d_z > 0) would be under ground; and the live figures this is compared with are flown from
that hover too (the mission's takeoff item climbs from it). `hold_s` > 0 holds it there in Hold
(AUTO.LOITER) that long before AUTO.MISSION starts, as a live operator starts it after form-up.

State in, state out: `control(state, ...) -> (state, u1, attitude reference)`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from flightcore import frames
from flightcore.backend import wrap_pi
from flightcore.control.attitude import AttitudeReference, advance_reference
from flightcore.errors import ConfigError
from flightcore.estimation import leader_derivatives
from flightcore.flat import Flat
from flightcore.laws.stt import OwnState
from flightcore.mission import nav_control as nc
from flightcore.mission import navigator as mn
from flightcore.mission import tasks as nt
from flightcore.mission.nav_control import POSITION_PERIOD_S, NavConfig
from flightcore.mission.waypoints_file import read_mission_file

HOLD_AFTER_S = 2.0        # past the last item the leader loiters there (PX4); the run ends this much later
MAX_MISSION_S = 3600.0    # the run's bound when neither the mission nor --duration ends it
ZERO3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class MissionFile:
    """A mission to fly: its items and the geodetic origin of the local frame (the plan's planned home,
    which `sitl` has as SIM_HOME_*: QGroundControl plans about the vehicle's home)."""

    source: str
    items: tuple
    origin: tuple            # (lat_deg, lon_deg, alt_m)


def load_mission(path) -> MissionFile:
    """A QGC .plan or WPL 110 .waypoints file; ConfigError (one line, file and item) when it cannot fly."""
    plan = read_mission_file(path)
    where = str(Path(path))
    if not plan.mission:
        raise ConfigError(f"{where}: mission.items: no mission items to fly")
    if plan.home is None:
        raise ConfigError(f"{where}: mission.plannedHomePosition: missing (the mission is placed about it)")
    return MissionFile(where, plan.mission, plan.home)


class LeaderCommand(NamedTuple):
    """What `simulate` flies the leader with: thrust u1 (N) and the attitude reference to track."""

    u1: float
    attitude: AttitudeReference


class LeaderState(NamedTuple):
    task: object                           # mn.Mission, or nt.Rtl after a RETURN_TO_LAUNCH item
    run: nc.NavRun | None = None           # the control path's trajectory and controller state
    ref: tuple | None = None               # (t, AttitudeReference) of the last position-controller period
    derivatives: leader_derivatives.DerivativeState | None = None
    reached: tuple = ()                    # (seq, t) of every item reached (MISSION_ITEM_REACHED)
    done_at_s: float | None = None         # when the navigator passed the last item
    pending: tuple | None = None           # (mission, home) to start at starts_at_s: holding until then
    starts_at_s: float = 0.0               # when AUTO.MISSION starts


def home_of(start_enu) -> tuple:
    """The leader's home: on the ground below where it starts (`fleet up` spawns it there)."""
    return (float(start_enu[0]), float(start_enu[1]), 0.0)


def _mission_task(mission: MissionFile, own: OwnState, home_enu, cfg: NavConfig) -> mn.Mission:
    """AUTO.MISSION from its first item (sitl/vehicle/nav_modes.py `_mission_task`, `mn.start`)."""
    chi = own.chi
    home = mn.Home(*frames.enu_to_geodetic(home_enu, *mission.origin), tuple(home_enu))
    task = mn.Mission(mission.items, home, chi[10], cfg.speeds.land_speed_m_s)
    return mn.start(task, (chi[0], chi[2], chi[4]), 0)


def start(mission: MissionFile, own: OwnState, home_enu, cfg: NavConfig, t_s: float = 0.0,
          hold_s: float = 0.0) -> LeaderState:
    """AUTO.MISSION at t_s, or after holding where it is for hold_s (Hold: AUTO.LOITER there)."""
    if hold_s <= 0.0:
        return LeaderState(_mission_task(mission, own, home_enu, cfg), starts_at_s=t_s)
    chi = own.chi
    return LeaderState(nt.Loiter((chi[0], chi[2], chi[4]), chi[10]), pending=(mission, tuple(home_enu)),
                       starts_at_s=t_s + hold_s)


def _reached(state: LeaderState, before, after, t: float) -> LeaderState:
    if not isinstance(after, mn.Mission):
        return state
    a, b = after.nav, before.nav if isinstance(before, mn.Mission) else None
    if a.reached >= 0 and (b is None or a.reached != b.reached):
        state = state._replace(reached=state.reached + ((a.reached, t),))
    if a.phase == "done" and state.done_at_s is None:
        state = state._replace(done_at_s=t)
    return state


def control(state: LeaderState, t: float, own: OwnState, cfg: NavConfig, hover_thrust: float,
            max_thrust_n: float, home_enu) -> tuple[LeaderState, float, AttitudeReference]:
    """One physics step: the thrust (N) and the attitude reference to track (sitl's `_nav_control`)."""
    if state.pending is not None and t >= state.starts_at_s - 1e-9:     # the operator starts the mission
        mission, home = state.pending
        state = state._replace(task=_mission_task(mission, own, home, cfg), pending=None)
    chi, acc = own.chi, own.acc
    pos, vel, yaw = (chi[0], chi[2], chi[4]), (chi[1], chi[3], chi[5]), chi[10]
    task, run, ref = state.task, state.run, state.ref
    if run is None or run.task is not task:
        run = nc.start(task, pos, vel, acc, yaw, t, run)
    if t - run.t >= POSITION_PERIOD_S - 1e-9:
        prev = run.out
        nxt = nc.advance(task, t, pos, vel, cfg)
        if nxt is not task:                    # the next phase: same trajectory, on from here
            state = _reached(state, task, nxt, t)
            if isinstance(nxt, mn.Mission) and nxt.nav.phase == "rtl":
                # PX4 mission.cpp: a NAV_RETURN_TO_LAUNCH item switches to AUTO.RTL (sitl nav_modes.py)
                rtl = nt.rtl(pos, home_enu, yaw, cfg.navigator, t, cfg.speeds.land_speed_m_s)
                return control(state._replace(task=rtl), t, own, cfg, hover_thrust, max_thrust_n, home_enu)
            task, run = nxt, run._replace(task=nxt)
        run = nc.update(run, t, pos, vel, acc, yaw, cfg, hover_thrust, None)
        # the attitude setpoint's rate (finite difference over the period) as the attitude loop's
        # feed-forward, as sitl's vehicle gives it; the first period has none
        dt = t - ref[0] if ref is not None else 0.0
        rates = ZERO3 if prev is None or not 0.0 < dt <= 0.02 else \
            tuple(wrap_pi(a - b) / dt for a, b in zip(run.out.attitude, prev.attitude))
        ref = (t, AttitudeReference(run.out.attitude, rates))
    t0, att = ref
    u1 = min(max(run.out.collective * max_thrust_n, 0.0), max_thrust_n)
    return state._replace(task=task, run=run, ref=ref), u1, advance_reference(att, t - t0)


def seen_by_followers(state: LeaderState, t: float, own: OwnState, gravity: float,
                      differenced: bool) -> tuple[LeaderState, Flat]:
    """The leader's flat outputs as its live agent publishes them: measured p, v, a; jerk and snap
    from leader_derivatives (differenced only from a clean accelerometer, as fleet/live/agent/core.py)."""
    c = own.chi
    rates = frames.body_rates_from_euler_rates(c[6], c[8], c[7], c[9], c[11])
    d, jerk, snap = leader_derivatives.step(state.derivatives, t, (c[6], c[8], c[10]), own.acc, rates, gravity,
                                            differenced=differenced)
    return state._replace(derivatives=d), Flat((c[0], c[2], c[4]), (c[1], c[3], c[5]), own.acc, jerk, snap)


def setpoint_position(state: LeaderState, own: OwnState) -> tuple:
    """What the position controller tracks (its NaN axes: where the leader is), the run's reference."""
    sp = state.run.setpoint if state.run is not None else None
    here = (own.chi[0], own.chi[2], own.chi[4])
    if sp is None:
        return here
    return tuple(p if math.isfinite(p) else h for p, h in zip(sp.pos, here))


def ended(state: LeaderState, t: float, landed: bool, low: bool) -> str | None:
    """Why the mission flight is over, or None: landed, so low that a slot nears the ground (the
    live followers would land, fleet/live/external_leader.py), or HOLD_AFTER_S past its last item."""
    if landed:
        return "the leader landed"
    if low:
        return "the leader descended so low that a slot below it nears the ground"
    if state.done_at_s is not None and t - state.done_at_s >= HOLD_AFTER_S:
        return f"the last item was reached ({HOLD_AFTER_S:g} s hold)"
    return None
