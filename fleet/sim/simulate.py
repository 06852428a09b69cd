"""In-process closed-loop runs of a scenario (what `fleet sim` does). No sockets, no threads.

The leader flies STT along the scenario's trajectory (d = 0; STT-DOB when the followers fly it,
flightcore/laws/registry.py `leader_law_name`); the law under comparison flies the followers,
which see the leader's state (position, velocity, measured acceleration, and its commanded jerk
and snap, Assumption 1). With a mission (`fleet sim --mission`, fleet/sim/mission_leader.py) the
leader flies it through PX4's chain instead and the followers see its measured jerk and snap;
`fleet sim --mission` flies them as the live agents do (fleet/sim/live_path.py).
Each vehicle: sensors -> estimator (fleet/sim/onboard.py; the truth itself with ideal sensors) ->
law -> attitude control (36)-(44) -> plant step (mixer -> motors -> forces -> RK4 of (7) ->
ground). Scalar float path throughout.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from fleet.planning import formation
from fleet.planning.scenario import Scenario
from fleet.sim import mission_leader as ml
from fleet.sim.live_path import LeaderView, LivePath, SampledHeading
from fleet.sim.onboard import Onboard
from fleet.sim.user_law import ExternalLaw, LawFault, bind, law_key
from fleet.sim.wind_force import initial_airs, with_wind
from flightcore import heading_track as ht
from flightcore.control.attitude import attitude_control
from flightcore.control.refderiv import EstimatorState, add_sample, estimate
from flightcore.dynamics.plant import Plant, PlantState, plant_step
from flightcore.flat import REST, Flat
from flightcore.frames import heading_offset
from flightcore.laws.registry import Law, leader_law_name, make_law
from flightcore.mission.nav_control import NavConfig
from flightcore.thrust import ThrustParams

DIVERGENCE_RADIUS_M = 1000.0
TURNED_OVER_RAD = math.pi
LOST_BOUND = 1e6                 # m, m/s, rad, rad/s: a diverged run flies on until a state passes it
ZERO3 = (0.0, 0.0, 0.0)
# Columns of a vehicle's log row.
LOG_COLUMNS = ("x", "vx", "y", "vy", "z", "vz", "phi", "phi_rate", "theta", "theta_rate", "psi", "psi_rate",
               "phi_d", "theta_d", "psi_d", "u1", "u2", "u3", "u4")


@dataclass
class Run:
    """Time series of one run: t (K,), logs (K, n_vehicles, len(LOG_COLUMNS)), offsets (n_f, 3).

    `errors` (K, n_f, 3), when set, are the formation errors as logged (a live run, or heading-frame
    offsets turning with the leader's yaw, whose offsets vary in time); otherwise they are computed
    from the positions and the constant offsets (in ENU).
    """

    law: str
    t: np.ndarray
    logs: np.ndarray
    offsets: np.ndarray
    diverged: bool
    diverged_at_s: float | None
    reference: np.ndarray          # (K, 3) the leader's reference position
    errors: np.ndarray | None = None
    diverged_reason: str | None = None   # which vehicle and why (`divergence`), when diverged
    estimates: np.ndarray | None = None  # (K, n_vehicles, 12) estimated chi beside the true logs (fleet/sim/onboard.py)
    mission: dict | None = None          # a mission's flight: items reached (seq, t), why and when it ended

    def positions(self) -> np.ndarray:
        return self.logs[:, :, [0, 2, 4]]

    def formation_errors(self) -> np.ndarray:
        """e = (p_l - p_f) - d for every follower: (K, n_f, 3); the logged `errors` when set."""
        if self.errors is not None:
            return self.errors
        return _formation(self.positions(), self.offsets)

    def estimated_positions(self) -> np.ndarray | None:
        """(K, n_vehicles, 3) of the estimated positions, or None (ideal sensors: the truth is seen)."""
        return None if self.estimates is None else self.estimates[:, :, [0, 2, 4]]

    def seen_formation_errors(self) -> np.ndarray | None:
        """The formation errors of the estimates, which the laws fly on: (K, n_f, 3), or None."""
        est = self.estimated_positions()
        return None if est is None else _formation(est, self.offsets)


def _formation(p: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """e = (p_l - p_f) - d of positions p (K, n_vehicles, 3), vehicle 0 leading."""
    return (p[:, :1, :] - p[:, 1:, :]) - offsets[None, :, :]


def initial_state(start, yaw: float = 0.0) -> PlantState:
    """At rest at `start`, level, yaw 0 (the paper's initial condition) unless given. On the ground if z <= 0."""
    chi = (start[0], 0.0, start[1], 0.0, start[2], 0.0, 0.0, 0.0, 0.0, 0.0, yaw, 0.0)
    return PlantState(chi, landed=False)


def external_force(scenario: Scenario, instance: int, t: float) -> tuple:
    fx = fy = fz = 0.0
    for d in scenario.disturbances:
        if d.applies_to(instance):
            f = d.force_at(t)
            if f is not None:
                fx, fy, fz = fx + f[0], fy + f[1], fz + f[2]
    return (fx, fy, fz)


def lost(chi) -> bool:
    """Past any use: non-finite, or so far out that the next steps would overflow."""
    return not all(math.isfinite(v) and abs(v) < LOST_BOUND for v in chi)


# why a run diverged (`divergence`), in the order the rules are checked; fleet/sim/formation_batch.py too
NON_FINITE = "non-finite state"
TURNED_OVER = "turned over (roll or pitch past 180 deg)"
LEFT_SPHERE = f"left the {DIVERGENCE_RADIUS_M:g} m sphere"
DIVERGENCE_REASONS = (NON_FINITE, TURNED_OVER, LEFT_SPHERE)


def divergence_reason(vehicle: int, reason: str) -> str:
    """`diverged_reason`: which vehicle (0 the leader) and why."""
    return f"{'leader' if vehicle == 0 else f'uav{vehicle}'}: {reason}"


def divergence(chi) -> str | None:
    """Why the state chi of (7) counts as diverged, or None.

    Model (5) has no singularity, so a flipping vehicle integrates on, and may even come back. A run
    counts as diverged from the first step at which a vehicle has turned over, roll or pitch past
    +-180 deg (Assumption 2, |phi|, |theta| < pi/2, long since broken; a crash in any real flight),
    has left DIVERGENCE_RADIUS_M, or has a non-finite state. `simulate` flies on (`lost` ends it).
    """
    for v in chi:
        if not math.isfinite(v):
            return NON_FINITE
    if abs(chi[6]) > TURNED_OVER_RAD or abs(chi[8]) > TURNED_OVER_RAD:
        return TURNED_OVER
    if math.hypot(chi[0], chi[2], chi[4]) > DIVERGENCE_RADIUS_M:
        return LEFT_SPHERE
    return None


FEEDFORWARD_SOURCES = ("analytic", "rates", "angles")


class SetpointLink:
    """Emulates an offboard setpoint stream into the vehicle's attitude controller.

    With `period_steps` = 1 and "analytic" feed-forward the law's command is used directly every
    step. Otherwise the command is sampled every `period_steps` steps (as an agent sending
    SET_ATTITUDE_TARGET would), thrust is held, and the attitude reference between samples comes
    from flightcore/control/refderiv.py: with "rates" the law's angle rates arrive and accelerations are
    estimated; with "angles" both are estimated.
    """

    def __init__(self, period_steps: int, source: str, phase_steps: int = 0):
        """phase_steps: the setpoints are for the steps k = phase_steps (mod period_steps)."""
        self.period, self.source, self.phase = period_steps, source, phase_steps
        self.estimator = EstimatorState()
        self.held = None

    def command(self, k: int, t: float, fresh):
        if self.period == 1 and self.source == "analytic":
            return fresh()
        if (k - self.phase) % self.period == 0 or self.held is None:
            cmd = fresh()
            ref = cmd.attitude
            self.estimator = add_sample(self.estimator, t, ref.angles, ref.rates if self.source == "rates" else None)
            self.held = cmd
        if self.source == "analytic":
            return self.held
        return self.held._replace(attitude=estimate(self.estimator, t))


def simulate(scenario: Scenario, law_name: str | ExternalLaw, progress: Callable[[float], None] | None = None,
             setpoint_period_steps: int = 1, feedforward: str = "analytic",
             law_factory: Callable[..., Law] | None = None, mission: ml.MissionFile | None = None,
             live: LivePath | None = None) -> Run:
    """Fly the scenario with the leader on STT (STT-DOB with stt-dob) and the followers on `law_name`.

    By default every law runs at the physics rate with its analytic feed-forward; a larger
    `setpoint_period_steps` and `feedforward` "rates" or "angles" emulate the live setpoint path.
    `law_factory(law_name, gains, pid, coefficients)` makes the followers' law: the registry's by
    default (with the scenario's [dob]), or a researcher's own with the same state-in/state-out
    signature. A [wind] table adds its drag on every vehicle (fleet/sim/wind_force.py).
    `law_name` may be a user law (fleet/sim/user_law.py ExternalLaw): a step where it fails ends
    the run with its LawFault, the sim time in the message. With `mission` the leader flies it
    (fleet/sim/mission_leader.py) from a hover in formation, and the run ends with the mission.
    `live` (a mission's): the followers fly as the live agents do (fleet/sim/live_path.py), on the
    leader's telemetry samples, their setpoints through the vehicle's fit, after a hover of live.hold_s.
    """
    if live is not None:
        if mission is None:
            raise ValueError("the live setpoint path flies a mission's followers (mission=...)")
        setpoint_period_steps, feedforward = live.telemetry_steps, "rates"
    plant = Plant.create(scenario.model, scenario.mixer, ground=scenario.ground, motors=scenario.motors)
    c = plant.coefficients
    if isinstance(law_name, ExternalLaw):
        law = bind(law_name, scenario.gains, c, scenario.law_params, scenario.source)
    else:
        law = (law_factory or functools.partial(make_law, dob=scenario.dob))(law_name, scenario.gains, scenario.pid, c)
    law_name = law_key(law_name)
    dt, gains, att = scenario.dt_s, scenario.gains, scenario.attitude
    steps = int(round(scenario.duration_s / dt))
    yaw_ref = (scenario.yaw_rad, 0.0, 0.0)           # the followers'; the leader's turns at yaw_rate_rad_s
    offsets = [Flat(tuple(d)) for d in scenario.world_offsets]   # the heading frame at the yaw reference
    # a mission's leader yaws as its navigator says: heading-frame slots turn with its measured yaw
    turning = scenario.frame == "heading" and (scenario.yaw_rate_rad_s != 0.0 or mission is not None)
    flown = []                                       # the world offsets d(t) of each step, when they turn
    n = 1 + len(offsets)
    states = [initial_state(scenario.start) for _ in range(n)]
    if mission is not None:      # formed up around the hovering leader, as `fleet up --leader external` releases it
        lead0 = tuple(a + b for a, b in zip(scenario.start, formation.lift(scenario.start, scenario.world_offsets)))
        states = [initial_state(lead0, scenario.yaw_rad)] + [
            initial_state(tuple(p - q for p, q in zip(lead0, d)), scenario.yaw_rad) for d in scenario.world_offsets]
        home = ml.home_of(lead0)
        nav_cfg, max_thrust = NavConfig(), ThrustParams().max_thrust_n
        hover = c.mass_kg * c.gravity / max_thrust
        mstate, ended, heading = None, None, None     # heading: the formation's (heading_track.py)
        w = scenario.heading.heading_bandwidth_rad_s
        sampled = SampledHeading(w)                   # the live path's: at the followers' instants
    try:
        law_states = [law.initial() for _ in offsets]
    except LawFault as fault:
        raise fault.at(0.0) from None
    lead_law = make_law(leader_law_name(law_name), gains, scenario.pid, c, dob=scenario.dob)
    lead_state = [lead_law.initial()]
    links = [SetpointLink(setpoint_period_steps, feedforward, live.delay_steps if live is not None else 0)
             for _ in range(n)]
    view = LeaderView()
    airs = initial_airs(scenario, n)
    onboard = Onboard(scenario, [s.chi for s in states], c)
    rows, times, refs = [], [], []
    diverged_at, why = None, None
    report_every = max(1, steps // 100)
    t = 0.0
    try:
        for k in range(steps + 1):
            t = k * dt
            seen = onboard.see(k, t, states)    # each vehicle's OwnState: its estimate, or the truth (ideal sensors)
            leader = seen[0]
            if mission is not None:             # PX4's chain flies the leader; followers see its measured state
                if mstate is None:
                    mstate = ml.start(mission, leader, home, nav_cfg, t, live.hold_s if live is not None else 0.0)
                mstate, u1, attitude = ml.control(mstate, t, leader, nav_cfg, hover, max_thrust, home)
                cmd = ml.LeaderCommand(u1, attitude)
                ref = Flat(ml.setpoint_position(mstate, leader))
                psi, rate = leader.chi[10], leader.chi[11]
                if live is None:                # the leader seen every step
                    mstate, leader_seen = ml.seen_by_followers(mstate, t, leader, c.gravity, scenario.sensors.ideal)
                    if turning:                 # the heading frame turns with its yaw, tracked as live
                        heading = ht.start(psi, rate, t) if heading is None else heading
                        heading, lead_yaw = ht.follow(heading, psi, rate, t, w)
                else:                           # its telemetry samples, brought to the followers' instant
                    if k % live.telemetry_steps == 0:
                        mstate, sample = ml.seen_by_followers(mstate, t, leader, c.gravity, scenario.sensors.ideal)
                        view.take(t, sample)
                        if turning:
                            sampled.take(t, psi, rate)
                    leader_seen = view.at(t)
                    if turning:
                        track, lead_yaw = sampled.at(t)
                        if k % live.telemetry_steps == live.delay_steps:     # the followers fly on it
                            sampled.commit(track)
            else:
                ref = scenario.trajectory.sample(t)
                lead_yaw = scenario.leader_yaw(t)
            if turning:                         # d = Rz(psi_l) d_h with psi_l the leader's yaw (reference)
                offsets = [heading_offset(Flat(tuple(d)), lead_yaw) for d in scenario.offsets]
                flown.append([o.pos for o in offsets])
            if mission is None:
                def lead(ref=ref, own=leader):
                    lead_state[0], lcmd = lead_law.step(lead_state[0], ref, REST, own, lead_yaw,
                                                        dt * setpoint_period_steps)
                    return lcmd
                cmd = links[0].command(k, t, lead)
                leader_seen = Flat((leader.chi[0], leader.chi[2], leader.chi[4]),
                                   (leader.chi[1], leader.chi[3], leader.chi[5]), leader.acc, cmd.jerk_cmd, cmd.snap_cmd)
            commands = [cmd]
            for i, offset in enumerate(offsets):
                def fresh(i=i, own=seen[i + 1], offset=offset):
                    law_states[i], fcmd = law.step(law_states[i], leader_seen, offset, own, yaw_ref,
                                                   dt * setpoint_period_steps)
                    return fcmd
                commands.append(links[i + 1].command(k, t, fresh))
            row, new_states = [], []
            for i, (s, cm) in enumerate(zip(states, commands)):
                torques = attitude_control(seen[i].chi, cm.attitude, s.omega_r, att, c)
                u = (cm.u1,) + torques
                row.append(s.chi + cm.attitude.angles + u)
                if k < steps:
                    force = external_force(scenario, i, t)
                    if airs is not None:
                        airs[i], force = with_wind(scenario, airs[i], force, s.chi, t, dt)
                    new_states.append(plant_step(s, u, force, dt, plant)[0])
            rows.append(row)
            times.append(t)
            refs.append(ref.pos)
            if mission is not None and k < steps:
                ended = ml.ended(mstate, t, new_states[0].landed,
                                 formation.too_low(new_states[0].chi[4], [o.pos for o in offsets]))
                if ended is not None:
                    steps = k + 1                       # one more row: the state it ended in
            if k == steps:
                break
            states = new_states
            if diverged_at is None:
                reasons = [divergence(s.chi) or onboard.fault(i) for i, s in enumerate(states)]
                if any(reasons):
                    diverged_at = t + dt
                    why = next(divergence_reason(i, r) for i, r in enumerate(reasons) if r)
            if diverged_at is not None and any(lost(s.chi) for s in states):
                break      # flown on after diverging, as the paper's Figs 19-22 show it, until numbers fail
            if progress is not None and k % report_every == 0:
                progress(k / steps)
    except LawFault as fault:
        raise fault.at(t) from None
    if progress is not None:
        progress(1.0)
    offsets_enu = np.array(scenario.world_offsets, dtype=float).reshape(-1, 3)    # what the followers flew
    logs = np.array(rows, dtype=float)
    errors = None
    if turning:                                 # e = (p_l - p_f) - d(t) against the turning offsets
        p = logs[:, :, [0, 2, 4]]
        errors = (p[:, :1, :] - p[:, 1:, :]) - np.array(flown[:len(logs)], dtype=float).reshape(len(logs), -1, 3)
    flight = None
    if mission is not None:
        flight = {"file": mission.source, "started_at_s": float(mstate.starts_at_s),
                  "reached": [list(r) for r in mstate.reached], "ended": ended or "--duration",
                  "ended_at_s": float(times[-1])}
    return Run(law_name, np.array(times), logs, offsets_enu,
               diverged_at is not None, diverged_at, np.array(refs), errors=errors, diverged_reason=why,
               estimates=onboard.estimates(), mission=flight)
