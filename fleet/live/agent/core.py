"""The agent's decisions, without I/O: what to fly, given its role, phase, own state and the
leader's state. The same laws as `fleet sim`, through the registry's state-in/state-out Law
(flightcore/laws/registry.py): followers fly `law` (default stt), the leader `leader_law_name(law)`
(STT; STT-DOB with stt-dob, which cancels the wind on the leader too); the agent keeps the state.

Roles: the leader tracks the trajectory (d = 0); a follower tracks the leader's state received
over Zenoh with its offset d_i(t) (minimum-jerk transitions, derivatives fed to (12), (27)).
Frames: d_i(t) is kept in the formation's frame; in the heading frame the law gets the world
offset Rz(psi_f) d_h (flightcore/frames.py heading_offset), psi_f the leader's yaw and yaw rate
(Euler, from its state) tracked by a smooth filter whose derivatives the law feeds forward
(leader_samples.FormationHeading), on the Python path (the C cycle knows d in ENU).
Phases: idle (no setpoints) -> formup (offboard, moving into the slot) -> fly (leader on the
trajectory) ; hold (offboard at a fixed point, e.g. while the leader is lost); external (a leader
left to its operator, `fleet up --leader external`: no setpoints, its measured state published
with the jerk and snap flightcore/estimation/leader_derivatives.py derives from it).
Times: the law works at its vehicle's instant (OwnEstimate.stamp_at: behind the wall clock while the
vehicle catches up after a host freeze); the leader's trajectory runs on its vehicle's clock,
offsets and staleness on the wall clock.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from fleet.live.agent.estimate import OwnEstimate, leader_flat, own_now
from fleet.live.agent.leader_samples import FormationHeading, LeaderSamples
from fleet.live.agent.native.stt import native_stt
from fleet.planning.trajectories import AscendingCircle, Blend, Delayed, Hover, Lifted, RampedStart
from fleet.sim.user_law import ExternalLaw, LawFault, bind, law_choices, law_key
from flightcore import frames
from flightcore.dynamics.model import Coefficients
from flightcore.estimation import leader_derivatives
from flightcore.flat import REST, Flat, flat_now
from flightcore.gains import BacksteppingGains, PidGains
from flightcore.heading_track import BANDWIDTH_RAD_S
from flightcore.laws.registry import leader_law_name, make_law
from flightcore.laws.stt import Command, OwnState
from flightcore.laws.stt_dob import DobGains
from flightcore.minjerk import Brake, MinJerk, Settle, min_jerk_duration
from flightcore.vehicle_params import ModelParams

# A stall of up to 0.5 s (a frozen leader process, late telemetry) is flown through on the leader
# extrapolated; the margin covers a telemetry period and the host's jitter on top.
LEADER_TIMEOUT_S = 0.6
MAX_OWN_AGE_S = 0.25        # no setpoint from own telemetry older than this (its vehicle stalled)
# The leader is brought to our vehicle's instant along its published derivatives: forward for as
# long as it may be silent before it counts as lost (a stalled leader process, late telemetry);
# a sample from ahead of our vehicle (which runs behind after a freeze of its own) is replaced by
# the kept one from our instant (leader_samples.py), or brought back no more than our own samples
# may be old when none is kept from that far back.
LEADER_EXTRAPOLATION_S = LEADER_TIMEOUT_S
MAX_LEADER_AHEAD_S = MAX_OWN_AGE_S
# A leader sample older than this at our own telemetry: the leader is late, and the follower's
# setpoints go on at its own telemetry's rate (extrapolating the leader) instead of waiting for it.
LEADER_STALE_S = 0.02
FORMUP_SPEED_M_S = 1.0      # peak speed of formation transitions
GOTO_SPEED_M_S = 1.5        # peak speed of a leader's goto
START_RAMP_S = 2.0          # the leader's ramp from rest to its trajectory's speed when the mission starts


@dataclass
class AgentCore:
    vid: str
    gains: BacksteppingGains = field(default_factory=BacksteppingGains)
    model: ModelParams = field(default_factory=ModelParams)
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0            # leader: its yaw reference turns at this rate while flying the mission
    role: str = "idle"                     # "leader" | "follower" | "idle"
    phase: str = "idle"                    # "idle" | "formup" | "fly" | "hold" | "external"
    leader: str | None = None              # follower: the leader's vid
    slot_offset: tuple | None = None       # follower: d_i it should hold
    trajectory: object = None              # leader: trajectory (sample(t) -> Flat), in mission time
    own: OwnEstimate | None = None
    leader_state: object = None            # latest VehicleState of the leader
    leader_rx_wall: float = -math.inf
    leader_lost_wall: float = -math.inf    # when the leader's liveliness went (wall)
    offset_path: MinJerk | None = None     # follower: d(t) on its vehicle's clock (vehicle_now)
    reference: object = None               # leader / hold: a MinJerk, Brake or Flat in vehicle time
    mission_t0_sim: float | None = None
    last_command: Command | None = None
    last_error_m: tuple | None = None
    last_latency_s: float | None = None
    last_leader_stamp: float | None = None
    flew: bool = False                     # follower: it flew the mission (phase fly) since it formed up
    resume_fly: bool = False               # follower: re-forming after a leader hiccup, to fly on once there
    last_reference_pos: tuple | None = None
    last_offset_enu: tuple | None = None   # follower: the world offset d its last command flew (logs)
    law: object = "stt"                    # the followers' law: a LAW_NAMES name or a user law (ExternalLaw)
    dob: DobGains = field(default_factory=DobGains)
    pid: PidGains = field(default_factory=PidGains)
    law_params: dict = field(default_factory=dict)   # a user law's [laws.<name>.params] (its scenario's)
    engine_choice: str = "auto"            # "auto": the built-in STT in C where it builds; "python": never
    frame: str = "world"                   # follower: d_i's frame, "world" (ENU) or "heading" (FLU about psi_l)

    def __post_init__(self):
        self.c = Coefficients.from_params(self.model)
        if isinstance(self.law, str):          # a built-in name, FILE.py:ATTR, module:ATTR, an installed name
            self.law, = law_choices(self.law, "--law")
        self.law_name = law_key(self.law)      # the key of its state, and what `fleet status` names
        lead = leader_law_name(self.law_name)
        self.laws = {lead: make_law(lead, self.gains, self.pid, self.c, dob=self.dob)}
        if isinstance(self.law, ExternalLaw):  # the user's file, on the Python path (fleet/sim/user_law.py)
            self.laws[self.law_name] = bind(self.law, self.gains, self.c, self.law_params, "scenario")
        else:
            self.laws[self.law_name] = make_law(self.law_name, self.gains, self.pid, self.c, dob=self.dob)
        use_c = "stt" in self.laws and self.engine_choice != "python"
        native = native_stt(self.gains, self.c) if use_c else None
        if native is not None:                 # the same law in C where it builds (stt_native.py), else Python's
            self.laws["stt"] = native.law()
        # a follower's whole step in one C call (the same floats as the Python one below), for stt
        self.native_follow = native.follow if native is not None and self.law_name == "stt" else None
        self.native_params = tuple(native.params) if native is not None else None   # fast_follower.py's
        self.law_fault: str | None = None      # the user law's last failure (one line), when it put us in hold
        self._law_fault_told: str | None = None
        self.last_frd: tuple | None = None     # the last command's attitude setpoint in PX4's frames, if made
        self.law_states: dict = {}             # per law: its state, kept between commands
        self.law_t: float | None = None        # vehicle time of the last command
        self.derivatives = None                # external leader: leader_derivatives' state
        self.accel_noisy = False               # its vehicle's accelerometer is noisy (a sensors profile)
        self.yaw_held: float | None = None     # leader: the turning yaw reference's last angle
        self.yaw_base = self.yaw_rad           # leader: where it starts turning at the mission's (re)start
        self.leader_samples = LeaderSamples()  # follower: the leader's recent samples (leader_samples.py)
        self.heading = FormationHeading()      # follower, heading frame: the heading its slots turn with

    @property
    def in_c(self) -> bool:
        """A follower's step runs in C: the built-in STT in the world frame (the C step takes d in ENU;
        the heading frame's d = Rz(psi_l) d_h is made here in Python, as user laws fly)."""
        return self.native_follow is not None and self.frame == "world"

    @property
    def engine(self) -> str:
        """What its followers' law runs (fleet status): C only for the built-in STT in the world frame."""
        return "c" if self.in_c else "python"

    def new_law_fault(self) -> str | None:
        """The user law's failure once, when it is new (the agent tells it: stderr, its events)."""
        if self.law_fault is None or self.law_fault == self._law_fault_told:
            return None
        self._law_fault_told = self.law_fault
        return self.law_fault

    def _fly(self, name: str, reference: Flat, offset: Flat, own: OwnState, yaw, t_vehicle: float) -> Command:
        """One step of law `name` (its state kept here), over the vehicle time since the last command."""
        law = self.laws[name]
        dt = 0.0 if self.law_t is None else min(max(t_vehicle - self.law_t, 0.0), MAX_OWN_AGE_S)
        state = self.law_states.get(name, law.initial())
        self.law_states[name], cmd = law.step(state, reference, offset, own, yaw, dt)
        self.law_t = t_vehicle
        return cmd

    def _rest_law(self) -> None:
        """Not flying offboard: the laws start afresh (an observer's estimate, an integral) next time."""
        self.law_states.clear()
        self.law_t = None

    # -- configuration and phases -----------------------------------------------------------

    def configure_leader(self, trajectory, lift=(0.0, 0.0, 0.0)) -> None:
        """The leader flies `trajectory` (mission time) displaced by `lift`, in absolute ENU.
        A vehicle reconfigured in flight holds where it is until told to form up and fly."""
        self._hold_if_flying()
        self.role, self.leader, self.yaw_held = "leader", None, None
        self.trajectory = Lifted(trajectory, tuple(lift))

    def _hold_if_flying(self) -> None:
        if self.phase in ("formup", "fly") and self.own is not None:
            self.hold_here()

    def configure_follower(self, leader: str, offset, frame: str = "world", heading_w: float = BANDWIDTH_RAD_S) -> None:
        self._hold_if_flying()
        self.role, self.leader, self.slot_offset = "follower", leader, tuple(offset)
        self.frame, self.yaw_held, self.heading = frame, None, FormationHeading(heading_w)   # w: [formation]'s
        self.offset_path = None

    def start_point(self) -> tuple:
        return self.trajectory.sample(0.0).pos

    def change_trajectory(self, kind: str, params: dict, blend_s: float = 3.0) -> None:
        """The leader's new reference from where it is now, blended in over blend_s (smooth up to
        snap): a circle through the current point, a hover (here or at a point), or a goto."""
        if self.role != "leader" or self.phase != "fly":
            raise ValueError(f"{self.vid} is not a leader flying its trajectory (phase {self.phase})")
        t = self.own.sim_time_s - self.mission_t0_sim
        here = self.trajectory.sample(t).pos
        if kind == "circle":
            new = AscendingCircle(float(params["radius"]), float(params["period"]),
                                  float(params.get("climb_rate", 0.0)), here, clockwise=bool(params.get("clockwise")))
        elif kind == "hover":
            new = Hover(tuple(params["point"]) if params.get("point") else here)
        elif kind == "goto":
            target = tuple(float(v) for v in params["point"])
            new = MinJerk(here, target, 0.0, min_jerk_duration(math.dist(here, target), GOTO_SPEED_M_S, 1.0))
        else:
            raise ValueError(f"unknown trajectory {kind!r}")
        self.trajectory = Blend(self.trajectory, Delayed(new, t), t, blend_s)

    def formup(self, now_wall: float) -> None:
        """Start flying into the slot from wherever the vehicle is (smoothly)."""
        own = self.own
        pos = (own.chi[0], own.chi[2], own.chi[4])
        if self.role == "leader":
            target = self.start_point()
            self.reference = MinJerk(pos, target, own.sim_time_s,
                                     min_jerk_duration(math.dist(pos, target), FORMUP_SPEED_M_S, 0.5))
        elif self.role == "follower" and self.leader_fresh(now_wall):
            self.set_offset(self.slot_offset, now_wall, start_from_current=True)
        else:
            self.hold_here()
            return
        self.phase = "formup"

    def fly(self) -> None:
        """Start the mission. The leader, at rest on the trajectory's start, speeds up along it
        over START_RAMP_S (RampedStart: same path, smooth up to snap) instead of stepping to its
        initial speed: the step cost the leader 0.6 m and its followers 0.28 m on `live-circle`."""
        if self.role == "leader":
            self.mission_t0_sim = self.own.sim_time_s
            self.yaw_base = self.yaw_rad if self.yaw_held is None else self.yaw_held
            base = self.trajectory.inner if isinstance(self.trajectory, RampedStart) else self.trajectory
            self.trajectory = RampedStart(base, START_RAMP_S)     # a second fly (resume) does not nest ramps
        self.phase, self.flew = "fly", True

    def release(self) -> None:
        """The leader's vehicle to its operator: no more setpoints; what it flies is measured."""
        if self.role != "leader":
            raise ValueError(f"{self.vid} is not the leader (role {self.role})")
        self.phase, self.derivatives = "external", None
        self._rest_law()

    def measured_derivatives(self, est) -> tuple[tuple, tuple]:
        """(jerk, snap) ENU of our vehicle at sample est, from its measurements (external leader)."""
        c = est.chi
        self.derivatives, jerk, snap = leader_derivatives.step(
            self.derivatives, est.sim_time_s, (c[6], c[8], c[10]), est.acc, est.rates_flu, self.c.gravity,
            differenced=not self.accel_noisy)
        return jerk, snap

    def leader_back(self, now_wall: float) -> None:
        """The leader heard again after a hold for its loss: re-form into the slot, and fly on once
        there if the mission was flying (so a hiccup does not end the flight for `fleet report`)."""
        self.formup(now_wall)
        self.resume_fly = self.flew and self.phase == "formup"

    def track_phase(self, now_wall: float) -> bool:
        """Called at the agent's timer: True when a follower re-formed after a hiccup reached its
        slot (d(t) settled) and flies on."""
        if self.phase == "fly":
            self.flew = True
        elif self.phase == "idle":
            self.flew = self.resume_fly = False
        elif self.phase == "formup" and self.resume_fly and self.offset_settled(self.vehicle_now(now_wall)):
            self.phase, self.resume_fly = "fly", False
            return True
        return False

    def hold_here(self) -> None:
        """Hold: brake from the current motion to a stop, then stay there (PX4's Hold from speed)."""
        own = self.own
        self.reference = Brake.from_motion((own.chi[0], own.chi[2], own.chi[4]), (own.chi[1], own.chi[3], own.chi[5]),
                                           own.acc, own.sim_time_s)
        self.phase = "hold"

    def vehicle_now(self, now_wall: float) -> float:
        """Our vehicle's time at wall time now, on its stamps' clock (OwnEstimate.stamp_at; the wall
        clock before the first sample): what d(t) runs on, as the law does."""
        return self.own.stamp_at(now_wall) if self.own is not None else now_wall

    def set_offset(self, offset, now_wall: float, duration_s: float | None = None,
                   start_from_current: bool = False) -> float:
        """A minimum-jerk d(t) to `offset`; from the measured relative position or the current d(t).
        It starts at our vehicle's instant now (vehicle_now), the clock command() samples it on."""
        self.slot_offset = tuple(offset)
        t0 = self.vehicle_now(now_wall)
        if start_from_current and self.leader_state is not None and self.own is not None:
            # from the measured d = p_l - p and its rates: no step in d' or d'' (re-forming at circle speed
            # from a MinJerk at rest stepped the tilt by ~23 deg)
            ls, chi = self.leader_state, self.own.chi
            start = tuple(lv - ov for lv, ov in zip(ls.pos_enu_m, (chi[0], chi[2], chi[4])))
            rate = tuple(lv - ov for lv, ov in zip(ls.vel_enu_m_s, (chi[1], chi[3], chi[5])))
            acc = tuple(lv - ov for lv, ov in zip(ls.acc_enu_m_s2, self.own.acc))
            if self.frame == "heading":      # the measured d in the leader's heading frame, with its rates
                lt = min(max(t0 - ls.stamp_unix_s, -MAX_LEADER_AHEAD_S), LEADER_EXTRAPOLATION_S)
                start, rate, acc = frames.world_to_heading(Flat(start, rate, acc), self.heading.at(ls, lt, t0))[:3]
            path = Settle.from_motion(start, rate, acc, offset, t0, FORMUP_SPEED_M_S)
            if duration_s is not None and duration_s > path.duration:
                path = Settle(path.p0, path.v0, path.a0, path.pf, t0, duration_s)
            self.offset_path = path
            return path.duration
        start = self.current_offset(t0).pos if self.offset_path is not None else tuple(offset)
        if duration_s is None:
            duration_s = min_jerk_duration(math.dist(start, offset), FORMUP_SPEED_M_S, 0.5)
        self.offset_path = MinJerk(tuple(start), tuple(offset), t0, duration_s)
        return duration_s

    def current_offset(self, t_vehicle: float) -> Flat:
        """d(t) at our vehicle's instant t_vehicle (vehicle_now), in the formation's frame."""
        if self.offset_path is None:
            return Flat(self.slot_offset or (0.0, 0.0, 0.0))
        return self.offset_path.sample(t_vehicle)

    def offset_settled(self, t_vehicle: float) -> bool:
        """d(t) has reached its slot (no transition under way)."""
        path = self.offset_path
        return path is None or t_vehicle >= path.t0 + path.duration

    # -- inputs ----------------------------------------------------------------------------------

    def leader_fresh(self, now_wall: float) -> bool:
        return self.leader_state is not None and now_wall - self.leader_rx_wall <= LEADER_TIMEOUT_S

    def leader_stale(self, now_wall: float) -> bool:
        """No leader sample for longer than LEADER_STALE_S (fresh or not): setpoints go on without it."""
        return now_wall - self.leader_rx_wall > LEADER_STALE_S

    def on_leader_lost(self, now_wall: float) -> None:
        self.leader_rx_wall, self.leader_lost_wall = -math.inf, now_wall
        self.leader_samples.clear()

    def on_leader_state(self, state, now_wall: float) -> bool:
        """Take a leader sample; False for one taken before its leader was lost, and for one no
        newer than the sample held (a duplicate, or a replay of an old state: Zenoh delivers each
        once, so only a forged or looped publisher sends one, and flying on it pulled followers
        metres off their slots). Liveliness and state come on different subscriptions, so the last
        sample of a dead leader can arrive after the loss: taken, it made the leader fresh again and
        a holding follower flew back towards that stale position for LEADER_TIMEOUT_S."""
        if state.stamp_unix_s <= self.leader_lost_wall:
            return False
        held = self.leader_state
        if held is not None and held.vehicle == state.vehicle and state.stamp_unix_s <= held.stamp_unix_s:
            return False
        self.leader_state, self.leader_rx_wall = state, now_wall
        self.leader_samples.add(state)
        return True

    # -- the law -------------------------------------------------------------------------------------

    def yaw_reference(self, t_sim: float) -> tuple:
        """(psi, psi', psi'') to fly at the vehicle's sim time t_sim: a leader flying its mission turns
        from yaw_rad at yaw_rate_rad_s (the scenario's yaw_deg + yaw_rate_deg_s t, as `fleet sim`);
        otherwise the yaw it had last, held (a hold after the turn keeps the heading reached, a resume
        turns on from there)."""
        if self.yaw_rate_rad_s and self.role == "leader" and self.phase == "fly" and self.mission_t0_sim is not None:
            self.yaw_held = self.yaw_base + self.yaw_rate_rad_s * (t_sim - self.mission_t0_sim)
            return (self.yaw_held, self.yaw_rate_rad_s, 0.0)
        return (self.yaw_rad if self.yaw_held is None else self.yaw_held, 0.0, 0.0)

    def _reference_at(self, t_sim: float) -> Flat:
        if self.phase == "fly" and self.role == "leader" and self.mission_t0_sim is not None:
            return self.trajectory.sample(t_sim - self.mission_t0_sim)
        ref = self.reference
        return ref.sample(t_sim) if isinstance(ref, (MinJerk, Brake)) else ref

    def command(self, now_wall: float) -> Command | None:
        """The command to send now, or None when not flying offboard."""
        if self.own is None or self.phase in ("idle", "external"):
            self._rest_law()
            return None
        if now_wall - self.own.rx_unix_s > MAX_OWN_AGE_S:   # the vehicle went quiet: it holds the last setpoint
            self._rest_law()
            return None
        t_vehicle = self.own.stamp_at(now_wall)      # the vehicle's time now (behind the wall while it catches up)
        tau = max(0.0, t_vehicle - self.own.stamp_unix_s)     # OwnEstimate.tau_at(now_wall)
        jerk = self.last_command.jerk_cmd if self.last_command else (0.0, 0.0, 0.0)
        yaw = self.yaw_reference(self.own.sim_time_s + tau)
        self.last_frd = None
        if self.role == "follower" and self.phase in ("formup", "fly"):
            ls, lt = self.leader_samples.at(self.leader_state, t_vehicle, MAX_LEADER_AHEAD_S, LEADER_EXTRAPOLATION_S)
            offset = self.current_offset(t_vehicle)     # d(t) at the instant the states are brought to
            if self.frame == "heading":                 # d = Rz(psi_f) d_h: the leader's yaw brought there, tracked
                offset = frames.heading_offset(offset, self.heading.at(ls, lt, t_vehicle))
            self.last_offset_enu = offset.pos
            if self.in_c:
                f = self.native_follow(self.own.chi, self.own.acc, jerk, tau, (ls.pos_enu_m, ls.vel_enu_m_s,
                                       ls.acc_enu_m_s2, ls.jerk_enu_m_s3, ls.snap_enu_m_s4), lt, offset, yaw)
                cmd, self.last_reference_pos, self.last_frd = f.command, f.reference_pos, f[2:]
                self.law_states[self.law_name], self.law_t = None, t_vehicle      # as _fly (stt keeps no state)
            else:
                leader = flat_now(leader_flat(ls), lt)
                try:
                    cmd = self._fly(self.law_name, leader, offset, OwnState(*own_now(self.own, tau, jerk)), yaw,
                                    t_vehicle)
                except LawFault as fault:      # the user's law failed: this follower holds, the fleet flies on
                    self.law_fault = str(fault.at(self.own.sim_time_s + tau))    # the vehicle's sim time
                    self.hold_here()
                    return self.command(now_wall)
                self.last_reference_pos = tuple(p - d for p, d in zip(leader.pos, offset.pos))
            # the leader sample's age at the instant this setpoint is for, on the vehicles' clock:
            # pipeline delays count, a host freeze that stopped every clock (and its catch-up) does not
            self.last_latency_s, self.last_leader_stamp = t_vehicle - ls.stamp_unix_s, ls.stamp_unix_s
        else:
            ref = self._reference_at(self.own.sim_time_s + tau)
            own = OwnState(*own_now(self.own, tau, jerk))
            cmd = self._fly(leader_law_name(self.law_name), ref, REST, own, yaw, t_vehicle)
            self.last_latency_s = self.last_leader_stamp = None
            self.last_reference_pos = ref.pos
        self.last_command = cmd
        self.last_error_m = cmd.e1
        return cmd

