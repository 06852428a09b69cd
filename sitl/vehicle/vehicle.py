"""One simulated vehicle: physics, commander, onboard controllers, offboard setpoints, wind, battery.

No sockets here: the MAVLink and Zenoh adapters call the `handle_*` methods and read `snapshot()`.
`step(dt)` is one tick of the onboard loop:

    commander.tick -> control (offboard attitude | onboard STT position control | idle)
                   -> forces (wind) -> tick: attitude control (36)-(44), plant step (mixer, RK4, ground)

The tick runs in C or Python (sitl/native/step.py, bit for bit the same); `engine` picks. In steady
offboard attitude flight with the C tick (a quiet commander, no wind, ideal sensors) a step is
one C call that also extrapolates the setpoint fit, and a setpoint goes straight into that fit
(sitl/native/fast_path.py). The flight state (plant state, fit, reference flown, thrust, battery)
has one owner at a time, Python or the kernel (sitl/vehicle/flight_state.py).

With non-ideal sensors (`config.sensors`) the vehicle knows itself only through its estimator
(sitl/vehicle/onboard_estimator.py, stepped after each physics step): `chi`, `pos`, `vel`, `acc` are then the
estimate, which the controllers, the commander and every telemetry message use, as PX4's do with
EKF2's output; `true_chi` and `plant_state` are the truth (the truth log, the plant, the wind's
drag). An estimator fault triggers the commander's Descend failsafe (sitl/vehicle/commander.py).
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

from flightcore.control.attitude import AttitudeReference, advance_reference
from flightcore.control.refderiv import EstimatorState, add_sample, estimate
from flightcore.dynamics.plant import Plant, PlantState
from flightcore.flat import REST
from flightcore.frames import enu_to_geodetic
from flightcore.laws.stt import OwnState, stt_law
from flightcore.mission import geofence as gf
from flightcore.mission import nav_control as nc
from flightcore.mission import navigator as mn
from flightcore.mission import tasks as nt
from flightcore.mission.items import FENCE
from flightcore.mission.nav_control import POSITION_PERIOD_S
from flightcore.mission.store import MissionStore
from flightcore.sensors.models import MAG_FIELD_ENU_GAUSS
from flightlink.px4modes import Mode
from sitl.native.fast_path import FastPath
from sitl.native.step import NativeTick, estimated_tick, make_tick
from sitl.vehicle import commander as cm
from sitl.vehicle import flight_tasks as ft
from sitl.vehicle import manual_control_loss as mcl
from sitl.vehicle.config import VehicleConfig
from sitl.vehicle.flight_state import FlightState, flight_property
from sitl.vehicle.nav_modes import NAV_MODES, NAV_TASKS, NavModes
from sitl.vehicle.onboard_estimator import Onboard
from sitl.vehicle.sensors import SEA_LEVEL_PA, battery_step
from sitl.vehicle.setpoints import AttitudeSetpoint, PositionSetpoint, Rejected
from sitl.vehicle.wind import WindState, expire, step_force

REJECT_BURST_S = 1.0    # one STATUSTEXT per burst of rejected setpoints
BATTERY_PERIOD_S = 0.01
GEOFENCE_PERIOD_S = 0.02   # the geofence is checked on each 50 Hz position update (PX4 navigator)
ZERO_FORCE = (0.0, 0.0, 0.0)


class Vehicle(FastPath, NavModes):
    def __init__(self, instance: int, config: VehicleConfig, spawn_enu=(0.0, 0.0, 0.0), yaw_enu: float = 0.0,
                 engine: str = "auto"):
        self.instance = instance
        self.engine = engine
        self._fast = None            # what the fast path was entered with (FastEntry, see step)
        self.observed = False        # an adapter reads every frame of it (sitl/zenoh/px4_plane.py): not in the C batch
        self.sysid = instance + 1
        self.t = 0.0
        self.configure(config)
        x, y, z = spawn_enu
        self.home_enu = (float(x), float(y), float(z))     # home: where it spawned
        chi = (x, 0.0, y, 0.0, z, 0.0, 0.0, 0.0, 0.0, 0.0, yaw_enu, 0.0)
        self.flight = FlightState(PlantState(chi, landed=z <= 0.0), AttitudeReference((0.0, 0.0, yaw_enu)))
        self.onboard = None if config.sensors.ideal else Onboard(config.sensors, instance, chi, self.c,
                                                                 config.ekf.height_ref)
        self._fault_told = self._lost_told = False
        self.commander = cm.CommanderState(task=None)
        self.thrust_sp_n = 0.0
        self.last_offboard_s: float | None = None
        self.offboard_is_position = False
        self._position_task = None
        self._position_cmd = None      # (task, time, Command) of the last position-controller run
        self.wind = WindState()
        self._battery_dt = 0.0
        self.texts: list[tuple[int, str]] = []                   # STATUSTEXT queue for the adapters
        self.timesync_status: tuple | None = None    # (count, time_usec, TimesyncSample): the last TIMESYNC answer
        self.mission = MissionStore()    # mission, fence, rally as uploaded (sitl/mav/mission_protocol.py)
        self._fence = (None, gf.Fence())  # (the stored fence items, their areas)
        self._next_fence_s = 0.0
        self.fence_breached = False
        self.counters = {"setpoints_accepted": 0, "setpoints_rejected": 0, "fast_steps": 0, "kernel_setpoints": 0,
                         "sticks_ignored": 0}
        self._last_reject_text_s = -math.inf
        self.touchdowns: list[float] = []
        self.clock_epoch_unix_s: float | None = None   # lockstep: Unix time = this + t (SYSTEM_TIME)
        self._nav: nc.NavRun | None = None      # the navigation modes' trajectory and controller state
        self._nav_ref = None                    # (time, AttitudeReference) of its last period
        self.sticks = nt.Sticks()               # the newest MANUAL_CONTROL
        self.stick_watch = mcl.StickWatch()     # their loss (sitl/vehicle/manual_control_loss.py)
        self.cruise_override: float | None = None    # DO_CHANGE_SPEED's ground speed (None: MPC_XY_CRUISE)
        self.roi_enu, self._roi_mission = None, None  # DO_SET_ROI_LOCATION's point, the stored mission then (set_roi)

    def unix_time_s(self) -> float:
        """The vehicle's Unix time: the wall clock, or in lockstep the fleet's epoch plus sim time."""
        return time.time() if self.clock_epoch_unix_s is None else self.clock_epoch_unix_s + self.t

    # -- configuration ------------------------------------------------------------------------

    def configure(self, config: VehicleConfig) -> None:
        self.config = config
        if getattr(self, "onboard", None) is not None:       # EKF2_HGT_REF set: fused from the next step on
            self.onboard.est_params = replace(self.onboard.est_params, height_ref=config.ekf.height_ref)
        self.plant = Plant.create(config.model, config.mixer, ground=True, motors=config.motors)
        self.c = self.plant.coefficients
        self.tick = make_tick(self.plant, config.attitude, self.engine, config.realism)
        if not config.sensors.ideal:          # the attitude law on the estimate, the plant on the truth
            plant, gains = self.plant, config.attitude
            self.tick = lambda state, u1, ref, force_n, dt: estimated_tick(state, self.chi, u1, ref, force_n, dt,
                                                                           plant, gains)
        self.hover_thrust_n = self.c.mass_kg * self.c.gravity
        # what the C kernel's telemetry values need (sitl/vehicle/state_snapshot.py take; then stream_values.h's)
        self.telemetry_constants = (self.c.gravity, config.home.alt_m, *MAG_FIELD_ENU_GAUSS, SEA_LEVEL_PA,
                                    config.home.lat_deg, config.home.lon_deg, config.thrust.max_thrust_n)

    # -- the flight state (sitl/vehicle/flight_state.py holds it) ---------------------------------

    plant_state = flight_property("plant", "The plant state (the truth).")
    estimator = flight_property("fit", "The setpoint fit (refderiv's state).")
    reference = flight_property("reference", "The last attitude reference flown.")
    thrust_cmd_n = flight_property("u1", "The thrust u1 (N) flown (FlightState.u1).")
    battery = flight_property("battery", "The battery.")

    # -- situation ----------------------------------------------------------------------------

    @property
    def engine_in_use(self) -> str:
        """The engine its tick runs, "c" or "python": what `auto` chose (sitl/status, the start line)."""
        return "c" if isinstance(self.tick, NativeTick) else "python"

    @property
    def chi(self):
        """The state the vehicle believes: its estimate, or the truth with ideal sensors."""
        return self.plant_state.chi if self.onboard is None else self.onboard.seen(self.t)[0]

    @property
    def acc(self):
        """World acceleration the vehicle believes (ENU)."""
        return self.plant_state.acc if self.onboard is None else self.onboard.seen(self.t)[1]

    @property
    def true_chi(self):
        return self.plant_state.chi

    @property
    def pos(self):
        chi = self.chi
        return (chi[0], chi[2], chi[4])

    @property
    def vel(self):
        chi = self.chi
        return (chi[1], chi[3], chi[5])

    @property
    def estimator_ok(self) -> bool:
        return self.onboard is None or self.onboard.healthy

    def situation(self) -> cm.Situation:
        chi = self.chi
        return cm.Situation(self.t, (chi[0], chi[2], chi[4]), chi[10], self.plant_state.landed, self.last_offboard_s,
                            self.offboard_is_position, self.estimator_ok)

    def inject_gnss_failure(self, failure: str) -> bool:
        """MAV_CMD_INJECT_FAILURE on the GNSS ("ok", "off", "wrong", "garbage"); False: no sensors to fail."""
        if self.onboard is None:
            return False
        self.onboard.inject_gnss(failure)
        return True

    def _apply(self, outcome: cm.Outcome) -> int:
        prev = self.commander
        self.commander = outcome.state
        self.texts.extend(outcome.texts)
        if prev.mode is Mode.OFFBOARD and outcome.state.mode is not Mode.OFFBOARD:
            self.estimator = EstimatorState()
        return outcome.result

    # -- commands (from MAVLink) ----------------------------------------------------------------

    def arm(self, arm_it: bool, force: bool = False) -> int:
        if arm_it and not force and not self.commander.armed and self._stick_mode_refused(self.commander.mode, True):
            return cm.TEMPORARILY_REJECTED
        result = self._apply(cm.arm(self.commander, self.situation(), arm_it, force, self.config.commander))
        if result == cm.ACCEPTED and arm_it and self.commander.mode is Mode.MISSION and self.mission_items \
                and not isinstance(self.commander.task, mn.Mission):
            self.commander = replace(self.commander, task=self._mission_task())    # armed in MISSION: fly it
        return result

    def set_mode(self, mode: Mode, task=None) -> int:
        if mode is Mode.MISSION and not self.mission_items:
            self.texts.append((cm.SEV_CRITICAL, "Mission rejected: no mission"))     # PX4: no valid mission
            return cm.TEMPORARILY_REJECTED
        if self._stick_mode_refused(mode, False):
            return cm.TEMPORARILY_REJECTED
        if task is None and mode in NAV_MODES:
            task = self._nav_task(mode)
        result = self._apply(cm.set_mode(self.commander, self.situation(), mode, self.config.commander, task))
        if result == cm.ACCEPTED and mode is Mode.OFFBOARD and self.offboard_is_position:
            self.commander = replace(self.commander, task=self._position_task)
        return result

    def takeoff(self, altitude_m: float | None) -> int:
        return self._apply(cm.takeoff(self.commander, self.situation(), altitude_m, self.config.commander))

    def land(self) -> int:
        return self._apply(cm.land(self.commander, self.situation(), self.config.commander))

    # -- offboard setpoints -----------------------------------------------------------------------

    def reject(self, why: Rejected) -> None:
        self.counters["setpoints_rejected"] += 1
        if self.t - self._last_reject_text_s >= REJECT_BURST_S:
            self.texts.append((cm.SEV_WARNING, f"Offboard setpoint rejected: {why.reason}"))
        self._last_reject_text_s = self.t

    def setpoint_time(self, sender_time_s: float | None) -> float:
        """When a setpoint applies: the sender's time_boot_ms if it runs on our clock (an agent fills
        it from our telemetry), so a burst of late setpoints keeps its spacing and a vehicle catching
        up after a stall replays them at their own instants; else arrival time."""
        last = self.estimator.samples[-1].t if self.estimator.samples else -math.inf
        if sender_time_s is not None and self.t - 0.2 <= sender_time_s <= self.t + 1.0 and sender_time_s > last:
            return sender_time_s
        return self.t

    def handle_attitude_setpoint(self, sp: AttitudeSetpoint | Rejected, sender_time_s: float | None = None) -> bool:
        if isinstance(sp, Rejected):
            self.reject(sp)
            return False
        t = self.setpoint_time(sender_time_s)
        prev = self.estimator.fitted
        angles = sp.angles
        if angles is None:      # rates only: integrate the rates from the last reference
            base = prev.angles if prev is not None else (self.chi[6], self.chi[8], self.chi[10])
            dt = t - self.estimator.samples[-1].t if self.estimator.samples else 0.0
            angles = tuple(a + r * dt for a, r in zip(base, sp.euler_rates))
        self.estimator = add_sample(self.estimator, t, angles, sp.euler_rates)
        if sp.thrust_n is not None:
            self.thrust_sp_n = sp.thrust_n
        self.last_offboard_s = self.t
        self.offboard_is_position = False
        self.counters["setpoints_accepted"] += 1
        if self._fast is not None:          # in steady flight: on with the new fit, no slow step for it
            self._fast = None
            self._enter_fast()
        return True

    def handle_position_setpoint(self, sp: PositionSetpoint | Rejected) -> bool:
        if isinstance(sp, Rejected):
            self.reject(sp)
            return False
        yaw = sp.yaw if sp.yaw is not None else self.chi[10]
        self._position_task = ft.Track(self.pos, self.t, sp.pos, sp.vel, sp.acc, yaw, sp.yaw_rate or 0.0)
        self.commander = cm.offboard_task_update(self.commander, self._position_task)
        self.last_offboard_s = self.t
        self.offboard_is_position = True
        self.counters["setpoints_accepted"] += 1
        return True

    # -- the onboard loop -------------------------------------------------------------------------

    def _control(self):
        """Thrust u1 for this tick and the attitude reference to track (None: rotors idle)."""
        state = self.commander
        ps = self.plant_state
        if not state.armed:
            return 0.0, None
        if isinstance(state.task, ft.BlindDescend):
            return (0.0, None) if ps.landed else ft.blind_descend(state.task, self.chi, self.c,
                                                                  self.config.thrust.max_thrust_n)
        if state.mode is Mode.OFFBOARD and not self.offboard_is_position:
            ref = estimate(self.estimator, self.t)
            if ref is None:
                return 0.0, None
            u1 = self.thrust_sp_n
        else:
            task = state.task
            if task is None or (ps.landed and isinstance(task, (ft.Hold, ft.Descend, nt.Loiter, nt.Orbit))):
                return 0.0, None                         # armed on the ground: rotors idle
            if isinstance(task, NAV_TASKS):
                if ps.landed and ((isinstance(task, nt.Rtl) and task.phase == "land") or
                                  (isinstance(task, mn.Mission) and task.nav.phase in ("land", "done")) or
                                  (isinstance(task, nt.Sticks) and task.z <= 0.5 + self.config.manual.hold_deadzone)):
                    self._nav = None
                    return 0.0, None
                u1, ref = self._nav_control(task)
                return min(max(u1, 0.0), self.config.thrust.max_thrust_n), ref
            held = self._position_cmd
            if held is None or held[0] is not task or self.t - held[1] >= POSITION_PERIOD_S - 1e-9:
                flat, yaw = ft.reference(task, self.t)
                cmd = stt_law(flat, REST, OwnState(self.chi, self.acc), yaw, self.config.position, self.c)
                self._position_cmd = held = (task, self.t, cmd)
            _, t0, cmd = held
            ref, u1 = advance_reference(cmd.attitude, self.t - t0), cmd.u1
        return min(max(u1, 0.0), self.config.thrust.max_thrust_n), ref

    def fence_watched(self) -> bool:
        """Whether the 50 Hz geofence check has anything to check: fence items or GF_MAX_*_DIST. Such a
        vehicle steps in Python (`step` checks), never in the C batch, which would fly it past."""
        p = self.config.commander
        return bool(self.mission.items(FENCE)) or p.geofence_max_hor_dist_m > 0.0 or p.geofence_max_ver_dist_m > 0.0

    def _geofence_check(self) -> None:
        """PX4 Navigator::geofence_breach_check on each position update (here 50 Hz): a breach's
        rising edge hands the commander GF_ACTION (commander.geofence_breach)."""
        self._next_fence_s = self.t + GEOFENCE_PERIOD_S
        items = self.mission.items(FENCE)
        if self._fence[0] is not items:
            try:
                self._fence = (items, gf.fence_from_items(items))
            except gf.FenceError as exc:        # PX4: "Geofence: invalid polygon", the fence ignored
                self._fence = (items, gf.Fence())
                self.texts.append((cm.SEV_CRITICAL, f"Geofence ignored: {exc}"))
        p = self.config.commander
        fence = self._fence[1]
        if not self.commander.armed or self.plant_state.landed or (not fence.areas and p.geofence_max_hor_dist_m <= 0.0
                                        and p.geofence_max_ver_dist_m <= 0.0):
            self.fence_breached = False
            return
        pos, home = self.pos, self.config.home
        lat, lon, _ = enu_to_geodetic(pos, home.lat_deg, home.lon_deg, home.alt_m)
        offset = tuple(a - b for a, b in zip(pos, self.home_enu))
        breach = gf.breached(fence, lat, lon) or gf.beyond_home_limits(offset, p.geofence_max_hor_dist_m,
                                                                       p.geofence_max_ver_dist_m)
        if breach and not self.fence_breached:
            if p.geofence_action == gf.GF_RETURN and self.set_mode(Mode.RTL) == cm.ACCEPTED:   # AUTO.RTL flies home
                self.commander = replace(self.commander, failsafe="geofence", failsafe_since_s=self.t)
                self.texts.append((cm.SEV_CRITICAL, "Geofence breached, returning"))
            else:                               # the rest, and Return when RTL is refused: the commander's
                self._apply(cm.geofence_breach(self.commander, self.situation(), p))
        self.fence_breached = breach

    def step(self, dt: float) -> None:
        if self.t >= self._next_fence_s:
            self._geofence_check()
        if self.stick_watch.last_s is not None:
            self._watch_sticks()
        fast = self.fast_entry()
        if fast is not None and self.t - self.last_offboard_s <= fast.offboard_timeout_s:
            self._fast_step(fast, dt)
            return
        self._fast = None
        flight = self.flight
        flight.take_back()                   # the slow step is Python's: it holds the state, writes it directly
        if not cm.quiet(self.commander, self.t, self.plant_state.landed, self.last_offboard_s, self.estimator_ok,
                        self.config.commander):                      # most ticks change nothing
            outcome = cm.tick(self.commander, self.situation(), self.config.commander)
            if outcome.state is not self.commander or outcome.texts:
                self._apply(outcome)
        u1, ref = self._control()
        if ref is not None:
            flight.reference = ref
        flight.u1 = u1
        wind = self.wind
        if not wind.pulses and wind.velocity_m_s is None:
            force = ZERO_FORCE
        else:
            chi = self.plant_state.chi            # the air acts on the true motion
            self.wind, force = step_force(wind, self.t, dt, (chi[0], chi[2], chi[4]), (chi[1], chi[3], chi[5]),
                                          self.config.model.linear_drag_n_s_m)
        flight.plant, touchdown = self.tick(flight.plant, u1, ref, force, dt)
        if touchdown is not None:
            self.touchdowns.append(touchdown)
        self._battery(dt, self.commander.armed)
        self.t += dt
        if self.onboard is not None:
            self.onboard.step(self.plant_state.chi, self.plant_state.acc, self.t, dt)
            if not self.onboard.healthy and not self._fault_told:
                self._fault_told = True
                self.texts.append((cm.SEV_CRITICAL, f"EKF fault: {self.onboard.fault}"))
            if self.onboard.lost is not None and not self._lost_told:    # no attitude either: terminate
                self._lost_told = True
                self._apply(cm.terminate(self.commander, self.situation(), self.onboard.lost))
        if self.wind.pulses:
            self.wind = expire(self.wind, self.t)
        self._enter_fast()

    def _battery(self, dt: float, armed: bool) -> None:
        self._battery_dt += dt
        if self._battery_dt >= BATTERY_PERIOD_S:       # the charge changes slowly: integrate at 100 Hz
            self.charge(armed, self.plant_state.u[0])

    def charge(self, armed: bool, u1_realised_n: float) -> None:
        """The battery over the time accumulated in _battery_dt, at the realised thrust u1."""
        self.battery = battery_step(self.battery, u1_realised_n, self.hover_thrust_n, armed, self._battery_dt,
                                    self.config.battery)
        self._battery_dt = 0.0
