"""The offboard attitude fast path of a Vehicle (sitl/vehicle/vehicle.py): in steady offboard attitude flight
with the C tick, a step is one kernel call (vehicle_fast_step) and a setpoint goes straight into the
kernel's fit (vehicle_fast_setpoint). The kernel then holds the vehicle's flight state
(sitl/vehicle/flight_state.py says who holds it when). The numbers are the slow path's bit for bit
(tests/unit/sitl/test_tick.py, test_setpoint_kernel.py).
"""
from __future__ import annotations

from typing import NamedTuple

from flightcore.control.refderiv import MAX_EXTRAPOLATION_S, MAX_LOOKBACK_S
from flightlink.px4modes import Mode
from sitl.native.step import NativeTick
from sitl.vehicle import commander as cm
from sitl.vehicle import manual_control_loss as mcl


class FastEntry(NamedTuple):
    """What the fast path was entered with: it holds while these are the vehicle's very objects."""
    commander: object
    wind: object
    tick: NativeTick
    offboard_timeout_s: float


class FastPath:
    """Mixed into Vehicle: the fast path's entry, step and setpoints."""

    def kernel_holding_state(self) -> NativeTick | None:
        """The C tick whose buffer holds the current state, with ideal sensors (what the telemetry
        reads its values from, sitl/vehicle/state_snapshot.py), or None."""
        tick, flight = self.tick, self.flight
        if self.onboard is None and isinstance(tick, NativeTick) and (flight.kernel is tick or
                                                                      tick.holds(flight.plant)):
            return tick
        return None

    def fast_entry(self) -> FastEntry | None:
        """What the fast path was entered with, if the next step may take it (the offboard stream's
        freshness aside): the kernel still holds the flight state, and the commander, the wind and
        the tick are those very objects, the offboard setpoint an attitude. An `observed` vehicle
        may take it too: it steps one physics step at a time (outside the C batch)."""
        fast = self._fast
        if fast is not None and self.flight.kernel is fast.tick and self.commander is fast.commander \
                and self.wind is fast.wind and self.tick is fast.tick and not self.offboard_is_position:
            return fast
        return None

    # -- stepped by a sitl process's FastBatch (sitl/native/batch.py), which keeps t's twin, the
    #    offboard deadline and the battery (its charge and accumulated time) in C ------------------

    def join_batch(self, slot) -> float:
        """From now on the batch steps the kernel and charges the battery in `slot` (its fields set
        here); the battery's accumulated time, which the batch keeps."""
        p = self.config.battery
        slot.idle_current_a, slot.hover_current_a, slot.hover_thrust_n = p.idle_current_a, p.hover_current_a, \
            self.hover_thrust_n
        self.flight.join_batch(slot)
        return self._battery_dt

    def leave_batch(self, battery_dt: float) -> None:
        self._battery_dt = battery_dt
        self.flight.leave_batch()

    def batch_grounded(self, touchdown: float) -> None:
        """_fast_step's end after a batch step that touched down (the speed) or landed (-2)."""
        if touchdown >= 0.0:
            self.touchdowns.append(touchdown)
        self._fast = None

    def kernel_fit(self) -> NativeTick | None:
        """The tick whose fit takes SET_ATTITUDE_TARGETs in C with no Python per setpoint
        (sitl/native/link_reader.py): on the fast path, else None."""
        fast = self.fast_entry()
        return None if fast is None else fast.tick

    def batch_fed(self, n: int, tick: NativeTick, last_offboard_s: float) -> None:
        """took_setpoints for n setpoints a batch's reads took into the tick's fit, the newest at
        last_offboard_s."""
        self.took_setpoints(n, tick)
        self.last_offboard_s = last_offboard_s

    def took_setpoints(self, n: int, tick: NativeTick) -> None:
        """After n setpoints C took into kernel_fit()'s fit (take_attitude_target's, the link reader's)."""
        self.flight.fit_changed()
        self.thrust_sp_n = tick.setpoint_thrust_n()
        self.last_offboard_s = self.t
        self.counters["setpoints_accepted"] += n
        self.counters["kernel_setpoints"] += n

    def take_attitude_target(self, q_ned_frd, body_rates_frd, thrust: float, type_mask: int,
                             sender_time_s: float) -> bool:
        """On the fast path, a SET_ATTITUDE_TARGET's fields straight into the kernel's fit
        (sitl/native/setpoint_fit.h: attitude_setpoint + handle_attitude_setpoint in C, the same
        numbers). False: not taken, nothing changed; give it to attitude_setpoint and
        handle_attitude_setpoint."""
        fast = self.fast_entry()
        if fast is None:
            return False
        if fast.tick.take_setpoint(q_ned_frd, body_rates_frd, thrust, type_mask, sender_time_s, self.t) is None:
            return False
        self.took_setpoints(1, fast.tick)
        return True

    def _enter_fast(self) -> None:
        """After a step: whether the next steps may take the fast path, and with what. It holds while
        the commander, the wind and the tick are these very objects, Python wrote no flight state, no
        stick loss is watched and the offboard stream stays fresh: then the slow step would run no
        commander tick (cm.quiet), fly the fit's reference extrapolated to t with the same thrust,
        and add no force."""
        tick, c, flight, wind = self.tick, self.commander, self.flight, self.wind
        if not (isinstance(tick, NativeTick) and self.onboard is None and c.armed and c.mode is Mode.OFFBOARD
                and not self.offboard_is_position and flight.fit.fitted is not None and not wind.pulses
                and wind.velocity_m_s is None and not flight.plant.landed and tick.holds(flight.plant)
                and cm.quiet(c, self.t, False, self.last_offboard_s, True, self.config.commander)
                and not mcl.live(self.stick_watch)):
            return
        max_thrust = self.config.thrust.max_thrust_n
        flight.hand_to(tick, min(max(self.thrust_sp_n, 0.0), max_thrust), max_thrust, MAX_EXTRAPOLATION_S,
                       MAX_LOOKBACK_S)
        self._fast = FastEntry(c, wind, tick, self.config.commander.offboard_loss_timeout_s)

    def _fast_step(self, fast: FastEntry, dt: float) -> None:
        """`step` in steady offboard attitude flight: estimate + attitude control + plant in one C call
        (vehicle_fast_step), the same numbers as the slow step (tests/unit/sitl/test_tick.py)."""
        r = fast.tick.fast_step(self.t, dt)
        self.flight.stepped()
        self.counters["fast_steps"] += 1
        self._battery(dt, True)
        self.t += dt
        if r != -1.0:                  # touched down or landed: the slow step takes over
            if r >= 0.0:
                self.touchdowns.append(r)
            self._fast = None
