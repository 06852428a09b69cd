"""A vehicle's flight state, and its one owner at a time.

The flight state is what a physics step reads and writes: the plant state (7), the setpoint fit
(refderiv's window and fitted reference), the attitude reference flown, the thrust u1 and the
battery. Its current values are in exactly one place:

* Python (`kernel is None`): the objects kept here; the slow step (Vehicle.step) reads and writes them.
* The C kernel (`kernel` a NativeTick, from `hand_to` on: the offboard attitude fast path,
  sitl/native/fast_path.py): its io buffer holds the plant state, its fit buffer the fit, the
  reference flown and u1, and the fast step, the setpoints C takes and a sitl process's C batch
  change them without Python. Reads come from there. The first write from Python takes the whole
  state back (`take_back`) before it changes anything, so Python and C never both hold a value, and
  every value read is the one the next step goes on from.

A read from the kernel is kept until the kernel changes it (`stepped`, `fit_changed`), except in a
C batch, whose steps and reads nobody announces: there each read goes to the kernel.

The battery has its own owner: a C batch's slot while the vehicle is a member (the batch charges it
in C: `join_batch`), else Python.
"""
from __future__ import annotations

from operator import attrgetter

from flightcore.control.attitude import AttitudeReference
from flightcore.control.refderiv import EstimatorState
from flightcore.dynamics.plant import PlantState
from sitl.vehicle.sensors import BatteryState

_PLANT, _FIT, _REFERENCE = range(3)      # FlightState._read's


class FlightState:
    __slots__ = ("kernel", "_plant", "_fit", "_reference", "_u1", "_battery", "_slot", "_read")

    def __init__(self, plant: PlantState, reference: AttitudeReference):
        self.kernel = None              # the NativeTick holding the state, or None: Python holds it
        self._plant, self._fit, self._reference, self._u1 = plant, EstimatorState(), reference, 0.0
        self._battery, self._slot = BatteryState(), None
        self._read = [None, None, None]     # the kernel's plant state, fit, reference, as last read

    # -- the owner --------------------------------------------------------------------------------

    def hand_to(self, tick, u1: float, max_thrust_n: float, max_extrapolation_s: float,
                max_lookback_s: float) -> None:
        """The kernel holds the state from now on, flying the fit with thrust u1 (N): its io holds the
        plant state already (tick.holds); the fit, u1 and the reference flown go into its fit buffer."""
        self.take_back()
        tick.enter_fast(self._fit, u1, max_thrust_n, max_extrapolation_s, max_lookback_s)
        tick.set_flown_reference(self._reference)
        self.kernel = tick
        if self._slot is None:          # what the kernel now holds, as read: the same values
            self._read = [self._plant, self._fit, self._reference]

    def take_back(self) -> None:
        """Python holds the state from now on: the kernel's values read into it."""
        tick = self.kernel
        if tick is None:
            return
        self._plant, self._fit, self._reference, self._u1 = self.plant, self.fit, self.reference, tick.fit_u1()
        self.kernel = None
        self._read = [None, None, None]

    def stepped(self) -> None:
        """The kernel flew a step: its plant state and reference flown changed."""
        read = self._read
        read[_PLANT] = read[_REFERENCE] = None

    def fit_changed(self) -> None:
        """The kernel's fit took setpoints."""
        self._read[_FIT] = None

    def _from_kernel(self, i: int, read):
        """The kernel's value i, as last read, or read() now (and kept, outside a batch)."""
        value = self._read[i]
        if value is None:
            value = read()
            if self._slot is None:
                self._read[i] = value
        return value

    # -- the values -------------------------------------------------------------------------------

    @property
    def plant(self) -> PlantState:
        tick = self.kernel
        return self._plant if tick is None else self._from_kernel(_PLANT, tick.state)

    @plant.setter
    def plant(self, value: PlantState) -> None:
        self.take_back()
        self._plant = value

    @property
    def fit(self) -> EstimatorState:
        tick = self.kernel
        return self._fit if tick is None else self._from_kernel(_FIT, tick.estimator_state)

    @fit.setter
    def fit(self, value: EstimatorState) -> None:
        self.take_back()
        self._fit = value

    @property
    def reference(self) -> AttitudeReference:
        tick = self.kernel
        return self._reference if tick is None else self._from_kernel(_REFERENCE, tick.flown_reference)

    @reference.setter
    def reference(self, value: AttitudeReference) -> None:
        self.take_back()
        self._reference = value

    @property
    def u1(self) -> float:
        """The thrust u1 (N): the last slow step's; the kernel's, what its next step flies (the
        last setpoint's, clamped: setpoint_fit.h)."""
        tick = self.kernel
        return self._u1 if tick is None else tick.fit_u1()

    @u1.setter
    def u1(self, value: float) -> None:
        self.take_back()
        self._u1 = value

    # -- the battery ------------------------------------------------------------------------------

    @property
    def battery(self) -> BatteryState:
        s = self._slot
        if s is not None and s.charged:
            s.charged = 0
            self._battery = BatteryState(s.consumed_mah, s.current_a)
        return self._battery

    @battery.setter
    def battery(self, value: BatteryState) -> None:
        self._battery = value
        s = self._slot
        if s is not None:
            s.consumed_mah, s.current_a, s.charged = value.consumed_mah, value.current_a, 0

    @property
    def in_batch(self) -> bool:
        return self._slot is not None

    def join_batch(self, slot) -> None:
        """A C batch steps the kernel from now on and charges the battery in `slot`: the charge goes
        in, and every read from now on goes to the kernel."""
        battery = self.battery
        self._slot = slot
        self.battery = battery
        self._read = [None, None, None]

    def leave_batch(self) -> None:
        self._battery = self.battery         # the last charge the batch made
        self._slot = None


def flight_property(name: str, doc: str) -> property:
    """A Vehicle property reading and writing its FlightState's `name` (Vehicle.flight)."""
    return property(attrgetter(f"flight.{name}"), lambda vehicle, value: setattr(vehicle.flight, name, value),
                    doc=doc)
