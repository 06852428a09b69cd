"""The offboard attitude fast path of a Vehicle (sitl/vehicle/vehicle.py): in steady offboard attitude flight
with the C tick, a step is one kernel call (vehicle_fast_step), a setpoint goes straight into the
kernel's fit (vehicle_fast_setpoint), and the plant state, the fit and the reference flown stay in
the kernel's buffers, read back only when something asks for them (the properties below). The
numbers are the slow path's bit for bit (tests/unit/sitl/test_tick.py, test_setpoint_kernel.py).
"""
from __future__ import annotations

from flightcore.control.attitude import AttitudeReference
from flightcore.control.refderiv import MAX_EXTRAPOLATION_S, MAX_LOOKBACK_S, EstimatorState
from flightcore.dynamics.plant import PlantState
from flightlink.px4modes import Mode
from sitl.native.step import NativeTick
from sitl.vehicle import commander as cm
from sitl.vehicle.sensors import BatteryState


class FastPath:
    """Mixed into Vehicle: what the fast path keeps in C, and its entry, step and setpoints."""

    @property
    def plant_state(self) -> PlantState:
        if self._ahead is not None:
            self._plant_state = self._ahead.state()
            if not self.in_batch:           # a batch steps the buffer on without telling: read it each time
                self._ahead = None
        return self._plant_state

    @plant_state.setter
    def plant_state(self, value: PlantState) -> None:
        self._ahead = self._fast = None        # a state set from outside: the slow step goes on from it
        self._plant_state = value

    def kernel_holding_state(self) -> NativeTick | None:
        """The C tick whose buffer holds the current state, with ideal sensors (what the telemetry
        reads its values from, sitl/vehicle/state_snapshot.py), or None."""
        tick = self.tick
        if self.onboard is None and isinstance(tick, NativeTick) and (self._ahead is tick or
                                                                      tick.holds(self._plant_state)):
            return tick
        return None

    @property
    def estimator(self) -> EstimatorState:
        """The setpoint fit (refderiv's state); read back from the kernel after setpoints the fast
        path took there (take_attitude_target)."""
        if self._estimator is None:
            self._estimator = self._estimator_in.estimator_state()
            self._estimator_in = None
        return self._estimator

    @estimator.setter
    def estimator(self, value: EstimatorState) -> None:
        self._estimator, self._estimator_in = value, None

    @property
    def reference(self) -> AttitudeReference:
        """The last attitude reference flown."""
        if self._reference_lazy is not None:
            self._reference = self._reference_lazy.flown_reference()
            if not self.in_batch:
                self._reference_lazy = None
        return self._reference

    @reference.setter
    def reference(self, value: AttitudeReference) -> None:
        self._reference_lazy = None
        self._reference = value

    @property
    def thrust_cmd_n(self) -> float:
        """The thrust u1 (N) of the last step; on the fast path its fit's (the last setpoint's,
        clamped: setpoint_fit.h), which each setpoint C takes changes."""
        tick = self._thrust_in
        return self._thrust_cmd_n if tick is None else tick.fit_u1()

    @thrust_cmd_n.setter
    def thrust_cmd_n(self, value: float) -> None:
        self._thrust_in = None
        self._thrust_cmd_n = value

    @property
    def battery(self) -> BatteryState:
        """The battery; in a batch, charged in C by its step (vehicle_fast_batch) and read back here."""
        s = self._battery_slot
        if s is not None and s.charged:
            s.charged = 0
            self._battery_state = BatteryState(s.consumed_mah, s.current_a)
        return self._battery_state

    @battery.setter
    def battery(self, value: BatteryState) -> None:
        self._battery_state = value
        s = self._battery_slot
        if s is not None:
            s.consumed_mah, s.current_a, s.charged = value.consumed_mah, value.current_a, 0

    def fast_entry(self) -> tuple | None:
        """What the fast path was entered with, if the next step may take it (the offboard stream's
        freshness aside): the commander, the setpoint fit, the wind and the tick are those very
        objects and the offboard setpoint is an attitude. An `observed` vehicle may take it too: it
        steps one physics step at a time (outside the C batch), its state read from the kernel."""
        fast = self._fast
        if fast is not None and self.commander is fast[0] and self._estimator is fast[1] and self.wind is fast[2] \
                and self.tick is fast[3] and not self.offboard_is_position:
            return fast
        return None

    # -- stepped by a sitl process's FastBatch (sitl/native/batch.py), which keeps t's twin, the
    #    offboard deadline and the battery (its charge and accumulated time) in C ------------------

    def join_batch(self, tick: NativeTick, slot) -> float:
        """From now on the batch steps the tick's buffer (state, reference flown) and charges the
        battery in `slot` (its fields set here); the battery's accumulated time, which the batch keeps."""
        tick.set_flown_reference(self.reference)    # what was flown last, until the batch flies a step
        self.in_batch = True
        self._ahead = self._reference_lazy = self._thrust_in = tick
        b, p = self.battery, self.config.battery
        slot.idle_current_a, slot.hover_current_a, slot.hover_thrust_n = p.idle_current_a, p.hover_current_a, \
            self.hover_thrust_n
        self._battery_slot = slot
        self.battery = b
        return self._battery_dt

    def leave_batch(self, battery_dt: float) -> None:
        self._battery_dt = battery_dt
        self._battery_state = self.battery      # the last charge the batch made
        self._battery_slot = None
        self.in_batch = False

    def batch_grounded(self, touchdown: float) -> None:
        """_fast_step's end after a batch step that touched down (the speed) or landed (-2)."""
        if touchdown >= 0.0:
            self.touchdowns.append(touchdown)
        self._fast = None

    def kernel_fit(self) -> NativeTick | None:
        """The tick whose fit takes SET_ATTITUDE_TARGETs in C with no Python per setpoint
        (sitl/native/link_reader.py): on the fast path with the fit already in the kernel, else None."""
        fast = self.fast_entry()
        return fast[3] if fast is not None and fast[1] is None else None

    def batch_fed(self, n: int, tick: NativeTick, last_offboard_s: float) -> None:
        """took_setpoints for n setpoints a batch's reads took into the tick's fit, the newest at
        last_offboard_s."""
        self.took_setpoints(n, tick)
        self.last_offboard_s = last_offboard_s

    def took_setpoints(self, n: int, tick: NativeTick) -> None:
        """What take_attitude_target does after each of n setpoints C took into kernel_fit()'s fit."""
        self.thrust_sp_n = tick.setpoint_thrust_n()
        self.last_offboard_s = self.t
        self.counters["setpoints_accepted"] += n
        self.counters["kernel_setpoints"] += n

    def take_attitude_target(self, q_ned_frd, body_rates_frd, thrust: float, type_mask: int,
                             sender_time_s: float) -> bool:
        """On the fast path, a SET_ATTITUDE_TARGET's fields straight into the kernel's fit
        (sitl/native/setpoint_fit.h: attitude_setpoint + handle_attitude_setpoint in C, the same
        numbers); the fit stays there until something reads `estimator`. False: not taken, nothing
        changed; give it to attitude_setpoint and handle_attitude_setpoint."""
        fast = self.fast_entry()
        if fast is None:
            return False
        tick = fast[3]
        thrust_n = tick.take_setpoint(q_ned_frd, body_rates_frd, thrust, type_mask, sender_time_s, self.t)
        if thrust_n is None:
            return False
        self.thrust_sp_n = thrust_n
        self.last_offboard_s = self.t
        self.counters["setpoints_accepted"] += 1
        self.counters["kernel_setpoints"] += 1
        if fast[1] is not None:              # the fit lives in the kernel from now on
            self._estimator, self._estimator_in = None, tick
            self._fast = (fast[0], None, fast[2], tick, fast[4])
        return True

    def _enter_fast(self) -> None:
        """After a step: whether the next steps may take the fast path, and with what. It holds while
        the commander, the setpoint fit, the wind and the tick are these very objects and the offboard
        stream stays fresh: then the slow step would run no commander tick (cm.quiet), fly the
        fit's reference extrapolated to t with the same thrust, and add no force."""
        tick, c, est, wind = self.tick, self.commander, self.estimator, self.wind
        if not (isinstance(tick, NativeTick) and self.onboard is None and c.armed and c.mode is Mode.OFFBOARD
                and not self.offboard_is_position and est.fitted is not None and not wind.pulses
                and wind.velocity_m_s is None and not self.plant_state.landed and tick.holds(self.plant_state)
                and cm.quiet(c, self.t, False, self.last_offboard_s, True, self.config.commander)):
            return
        u1 = min(max(self.thrust_sp_n, 0.0), self.config.thrust.max_thrust_n)
        tick.enter_fast(est, u1, self.config.thrust.max_thrust_n, MAX_EXTRAPOLATION_S, MAX_LOOKBACK_S)
        self._fast = (c, est, wind, tick, self.config.commander.offboard_loss_timeout_s)

    def _fast_step(self, fast, dt: float) -> None:
        """`step` in steady offboard attitude flight: estimate + attitude control + plant in one C call
        (vehicle_fast_step), the same numbers as the slow step (tests/unit/sitl/test_tick.py)."""
        tick = fast[3]
        self._reference_lazy = self._thrust_in = tick     # the reference flown and u1 are left in its buffers
        r = tick.fast_step(self.t, dt)
        self._ahead = tick
        self.counters["fast_steps"] += 1
        self._battery(dt, True)
        self.t += dt
        if r != -1.0:                  # touched down or landed: the slow step takes over
            if r >= 0.0:
                self.touchdowns.append(r)
            self._fast = None
