"""The PX4 navigation modes of a Vehicle (a mixin of sitl/vehicle/vehicle.py): the tasks each mode and
navigation command starts (flightcore/mission/tasks.py, navigator.py) and the control path that
flies them (flightcore/mission/nav_control.py) at the position controller's period."""
from __future__ import annotations

import math
from dataclasses import replace

from flightcore import frames
from flightcore.backend import wrap_pi
from flightcore.control.attitude import AttitudeReference, advance_reference
from flightcore.mission import nav_control as nc
from flightcore.mission import navigator as mn
from flightcore.mission import tasks as nt
from flightcore.mission.items import MISSION
from flightcore.mission.nav_control import POSITION_PERIOD_S
from flightcore.mission.store import progress
from flightlink.px4modes import Mode
from sitl.vehicle import commander as cm
from sitl.vehicle import manual_control_loss as mcl

NAV_TASKS = (nt.Loiter, nt.Orbit, nt.Rtl, nt.Sticks, mn.Mission)   # flown by PX4's position controller
NAV_MODES = (Mode.HOLD, Mode.POSCTL, Mode.ALTCTL, Mode.RTL, Mode.MISSION)
STICK_MODE_NAMES = {Mode.MANUAL: "Manual", Mode.ALTCTL: "Altitude", Mode.POSCTL: "Position"}


class NavModes:
    """Vehicle's navigation-mode methods; they use its commander, state, config and _nav."""

    @property
    def flying(self) -> bool:
        return self.commander.armed and not self.plant_state.landed

    @property
    def mission_items(self) -> tuple:
        """The stored mission AUTO.MISSION flies (MissionItem, seq order), as uploaded."""
        return self.mission.items(MISSION)

    def mission_progress(self, current_seq: int | None = None, reached_seq: int | None = None,
                         finished: bool | None = None) -> None:
        """The navigator's mission_result: the links then send MISSION_CURRENT on a new current item
        and MISSION_ITEM_REACHED for an item reached (sitl/mav/mission_protocol.py tick)."""
        self.mission = progress(self.mission, current_seq, reached_seq, finished)

    def _mission_task(self) -> mn.Mission:
        h = self.config.home
        # the navigator's Home is the home point (HOME_POSITION's: where it spawned), config.home the
        # local frame's geodetic origin, which GLOBAL_POSITION_INT is reckoned from
        home = mn.Home(*frames.enu_to_geodetic(self.home_enu, h.lat_deg, h.lon_deg, h.alt_m), self.home_enu)
        # PX4 Mission::update_mission resets the ROI when a mission is uploaded: it goes on only into the mission
        # stored when it was set
        roi = self.roi_enu if self._roi_mission is self.mission_items else None
        task = mn.Mission(self.mission_items, home, self.chi[10], self.config.commander.land_speed_m_s,
                          mn.NavigatorState(roi=roi))
        store = self.mission           # PX4 checkMissionRestart: a finished mission starts over
        return mn.start(task, self.pos, 0 if store.finished else store.current_seq)

    def _nav_task(self, mode: Mode):
        """The task a navigation mode starts with here and now; None: hold as before (on the ground,
        or HOLD re-selected). A mission starts on the ground too (armed, its takeoff item lifts it)."""
        if mode is Mode.MISSION and self.commander.armed:
            return self._mission_task()
        if not self.flying:
            return None
        c, yaw = self.config, self.chi[10]
        if mode is Mode.HOLD:
            if self.commander.mode is Mode.HOLD and self.commander.task is not None:
                return None                      # already loitering: stay on the same point
            return nt.braking_loiter(self.pos, self.vel, yaw, c.trajectory.jerk_auto_m_s3, c.trajectory.acc_hor_m_s2,
                                    self.acc)
        if mode in (Mode.POSCTL, Mode.ALTCTL):
            return replace(self.sticks, altitude_only=mode is Mode.ALTCTL)
        if mode is Mode.RTL:
            return nt.rtl(self.pos, self.home_enu, yaw, c.navigator, self.t, c.commander.land_speed_m_s)
        return None

    def set_mission_current(self, seq: int, reset_jumps: bool) -> int:
        """MAV_CMD_DO_SET_MISSION_CURRENT (PX4 navigator_main.cpp, MissionBase::set_current_mission_index):
        item `seq` current (-1: the current one stays), the DO_JUMP counters reset when asked; flying
        AUTO.MISSION the vehicle goes on to it at once. FAILED with no mission or `seq` past its end."""
        items = self.mission_items
        if not items or seq >= len(items):
            return cm.FAILED
        if seq >= 0:
            self.mission = replace(self.mission, current_seq=seq, finished=False)
        task = self.commander.task
        if isinstance(task, mn.Mission) and (seq >= 0 or reset_jumps):
            if reset_jumps:
                task = replace(task, nav=task.nav._replace(jumps=()))
            self.commander = replace(self.commander, task=mn.start(task, self.pos, self.mission.current_seq))
        return cm.ACCEPTED

    def set_home(self, home_enu) -> int:
        """MAV_CMD_DO_SET_HOME: the home point (HOME_POSITION, where RTL returns and lands) moves to
        home_enu; a return under way keeps the destination its task started with."""
        self.home_enu = tuple(float(c) for c in home_enu)
        return cm.ACCEPTED

    def reposition(self, target_enu, yaw: float, speed: float | None) -> int:
        """MAV_CMD_DO_REPOSITION: AUTO.LOITER at a new point (PX4 navigator: the reposition triplet)."""
        if not self.flying:
            self.texts.append((cm.SEV_CRITICAL, "Reposition denied: not flying"))
            return cm.TEMPORARILY_REJECTED
        yaw = yaw if math.isfinite(yaw) else self.chi[10]
        target = tuple(self.pos[i] if not math.isfinite(v) else v for i, v in enumerate(target_enu))
        return self.set_mode(Mode.HOLD, nt.Loiter(target, yaw, speed))

    def orbit(self, center_enu, radius: float, velocity: float, yaw_behaviour: int) -> int:
        """MAV_CMD_DO_ORBIT (FlightTaskOrbit): NaN centre components and altitude: where it is."""
        if not self.flying:
            self.texts.append((cm.SEV_CRITICAL, "Orbit denied: not flying"))
            return cm.TEMPORARILY_REJECTED
        c = self.config
        prev = self.commander.task if isinstance(self.commander.task, nt.Orbit) else None
        center = tuple(v if math.isfinite(v) else (prev.center[i] if prev else self.pos[i])
                       for i, v in enumerate(center_enu))
        radius = radius if math.isfinite(radius) and radius != 0.0 else (prev.radius if prev else 1.0)
        velocity = velocity if math.isfinite(velocity) else (prev.velocity if prev else 1.0)
        task = nt.orbit(center, radius, math.copysign(velocity, radius) if velocity > 0 else velocity,
                        yaw_behaviour, self.chi[10], c.trajectory.acc_hor_m_s2, c.navigator.orbit_radius_max_m)
        result = self._apply(cm.set_mode(self.commander, self.situation(), Mode.ORBIT, c.commander, task))
        return result

    def change_speed(self, speed_type: int, speed: float) -> int:
        """MAV_CMD_DO_CHANGE_SPEED: the cruise (ground) speed of auto modes; -2: back to MPC_XY_CRUISE."""
        if speed_type not in (0, 1):
            return cm.UNSUPPORTED if speed_type in (2, 3) else cm.DENIED
        if speed == -2.0:
            self.cruise_override = None
        elif speed > 0.0 and math.isfinite(speed):
            self.cruise_override = float(speed)
        elif speed != -1.0:
            return cm.DENIED
        return cm.ACCEPTED

    def set_roi(self, roi_enu: tuple | None) -> int:
        """MAV_CMD_DO_SET_ROI_LOCATION (a point, ENU) or DO_SET_ROI_NONE (None): the navigator's one
        region of interest (PX4 navigator_main.cpp _vroi), which a mission's DO_SET_ROI_LOCATION sets
        too, and AUTO.MISSION heads towards where an item sets no yaw (MissionBase::heading_sp_update)."""
        self.roi_enu, self._roi_mission = roi_enu, self.mission_items
        task = self.commander.task
        if isinstance(task, mn.Mission):            # the mission flown heads there from now on, on its trajectory
            self.commander = replace(self.commander, task=replace(task, nav=task.nav._replace(roi=roi_enu)))
            if self._nav is not None and self._nav.task is task:
                self._nav = self._nav._replace(task=self.commander.task)
        return cm.ACCEPTED

    def manual_control(self, x: float, y: float, z: float, r: float) -> None:
        """MANUAL_CONTROL (x, y, r in -1..1, z throttle 0..1): the sticks POSCTL/ALTCTL fly, unless
        COM_RC_IN_MODE takes no MAVLink sticks. Their loss is watched from now on (_watch_sticks)."""
        if not mcl.accepts_mavlink_sticks(self.config.commander.rc_in_mode):
            self.counters["sticks_ignored"] += 1
            return
        self.sticks = nt.Sticks(x, y, z, r, self.t)
        self.stick_watch = self.stick_watch._replace(last_s=self.t)
        self._fast = None                  # the slow step watches the sticks (the fast path does not)
        task = self.commander.task
        if isinstance(task, nt.Sticks):
            self.commander = replace(self.commander, task=replace(self.sticks, altitude_only=task.altitude_only))
            if self._nav is not None:
                self._nav = self._nav._replace(task=self.commander.task)

    def _stick_mode_refused(self, mode: Mode, arming: bool) -> bool:
        """A stick mode without valid sticks cannot be armed in nor entered in flight (PX4 modeCheck.cpp;
        any mode change is allowed while disarmed, UserModeIntention::change). True: refused, said why."""
        if mcl.can_run(mode, self.stick_watch, self.t, self.config.commander) or not (arming or self.commander.armed):
            return False
        self.texts.append((cm.SEV_CRITICAL, "Arming denied: No manual control input" if arming else
                           f"Switching to {STICK_MODE_NAMES[mode]} is currently not available"))
        return True

    def _watch_sticks(self) -> None:
        """The stick link's failsafe (sitl/vehicle/manual_control_loss.py), carried out here."""
        c = self.commander
        self.stick_watch, d = mcl.watch(self.stick_watch, self.t, c.armed, c.mode, c.failsafe == "manual_control",
                                        self.config.commander)
        self.texts.extend(d.texts)
        if d.do == "restore":
            self.set_mode(d.mode)
        elif d.do in ("hold", "rtl"):
            self.set_mode(mcl.ACTION_MODE[d.do])
        elif d.do == "land":
            self.land()
        elif d.do == "terminate":
            self._apply(cm.terminate(self.commander, self.situation(), "manual control lost"))
        elif d.do == "disarm":              # PX4's lockdown: motors off wherever it is
            self.arm(False, force=True)
        if d.do not in (None, "restore") and self.commander.armed:
            self.commander = replace(self.commander, failsafe="manual_control", failsafe_since_s=self.t)
        elif self.stick_watch.action is None and self.commander.failsafe == "manual_control":
            # taken over, or back where it was (or refused that: it stays, out of the failsafe)
            self.commander = replace(self.commander, failsafe=None, failsafe_since_s=None)
        self.stick_watch = mcl.entered(self.stick_watch, self.commander.mode)

    @property
    def nav_setpoint(self):
        """The setpoint the position controller tracks in a navigation mode (ENU), else None."""
        run = self._nav
        return run.setpoint if run is not None and run.task is self.commander.task else None

    @property
    def nav_yaw_sp(self) -> float:
        """The heading setpoint of that setpoint (ENU, rad)."""
        return self._nav.yaw_sp if self._nav is not None else self.chi[10]

    def _report_mission(self, before, after) -> None:
        """The navigator's progress to the stored mission, as PX4's mission_result: the item now
        flown, the item just reached, and finished past the last one."""
        b, a = before.nav if isinstance(before, mn.Mission) else None, after.nav
        items = after.items
        current = items[a.current].seq if 0 <= a.current < len(items) else None
        self.mission_progress(current_seq=current if b is None or a.current != b.current else None,
                              reached_seq=a.reached if b is None or a.reached != b.reached else None,
                              finished=True if a.phase == "done" and (b is None or b.phase != "done") else None)

    def _nav_control(self, task):
        run = self._nav
        if run is None or run.task is not task:
            run = nc.start(task, self.pos, self.vel, self.acc, self.chi[10], self.t, run)
        if self.t - run.t >= POSITION_PERIOD_S - 1e-9:
            prev = run.out
            nxt = nc.advance(task, self.t, self.pos, self.vel, self.config.nav)
            if nxt is not task:                 # the next phase: same trajectory, on from here
                self.commander = replace(self.commander, task=nxt)
                run = run._replace(task=nxt)
                if isinstance(nxt, mn.Mission):     # MISSION_CURRENT / MISSION_ITEM_REACHED (mission_link.py)
                    self._report_mission(task, nxt)
                    self.roi_enu, self._roi_mission = nxt.nav.roi, nxt.items   # its ROI item is the navigator's
                if isinstance(nxt, mn.Mission) and nxt.nav.phase == "rtl":     # a RETURN_TO_LAUNCH item
                    self.set_mode(Mode.RTL)
                    return self._control()
            run = nc.update(run, self.t, self.pos, self.vel, self.acc, self.chi[10], self.config.nav,
                            self.hover_thrust_n / self.config.thrust.max_thrust_n, self.cruise_override)
            # the attitude setpoint's rate (finite difference over the period) as the attitude loop's
            # feed-forward, as the STT path gives it analytically; the first period has none
            dt = self.t - self._nav_ref[0] if self._nav_ref is not None else 0.0
            rates = (0.0, 0.0, 0.0) if prev is None or not 0.0 < dt <= 0.02 else \
                tuple(wrap_pi(a - b) / dt for a, b in zip(run.out.attitude, prev.attitude))
            self._nav_ref = (self.t, AttitudeReference(run.out.attitude, rates))
        self._nav = run
        t0, ref = self._nav_ref
        return run.out.collective * self.config.thrust.max_thrust_n, advance_reference(ref, self.t - t0)

