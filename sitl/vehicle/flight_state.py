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
C batch, whose steps and reads nobody announces: there each read goes to the kernel. While Python
holds the state its values are plain attributes (the slow step reads them at 1 kHz); while the
kernel does they are absent, and reading one asks the kernel (__getattr__). Writes go through
Vehicle's properties (`flight_property`), which take the state back first, or come from the slow
step, which has taken it back.

The battery has its own owner: a C batch's slot while the vehicle is a member (the batch charges it
in C: `join_batch`), else Python.
"""
from __future__ import annotations

from operator import attrgetter

from flightcore.control.attitude import AttitudeReference
from flightcore.control.refderiv import EstimatorState
from flightcore.dynamics.plant import PlantState
from sitl.vehicle.sensors import BatteryState

# what the kernel holds besides u1: FlightState._read's index, and the NativeTick method that reads it
_KERNEL_READS = {"plant": (0, "state"), "fit": (1, "estimator_state"), "reference": (2, "flown_reference")}


class FlightState:
    __slots__ = ("kernel", "plant", "fit", "reference", "u1", "_battery", "_slot", "_read")

    def __init__(self, plant: PlantState, reference: AttitudeReference):
        self.kernel = None              # the NativeTick holding the state, or None: Python holds it
        self.plant, self.fit, self.reference, self.u1 = plant, EstimatorState(), reference, 0.0
        self._battery, self._slot = BatteryState(), None
        self._read = [None, None, None]     # the kernel's plant state, fit, reference, as last read

    # -- the owner --------------------------------------------------------------------------------

    def hand_to(self, tick, u1: float, max_thrust_n: float, max_extrapolation_s: float,
                max_lookback_s: float) -> None:
        """The kernel holds the state from now on, flying the fit with thrust u1 (N): its io holds the
        plant state already (tick.holds); the fit, u1 and the reference flown go into its fit buffer."""
        self.take_back()
        tick.enter_fast(self.fit, u1, max_thrust_n, max_extrapolation_s, max_lookback_s)
        tick.set_flown_reference(self.reference)
        # what the kernel now holds, as read: the same values (never kept in a batch)
        self._read = [self.plant, self.fit, self.reference] if self._slot is None else [None, None, None]
        del self.plant, self.fit, self.reference, self.u1
        self.kernel = tick

    def take_back(self) -> None:
        """Python holds the state from now on: the kernel's values read into it."""
        tick = self.kernel
        if tick is None:
            return
        plant, fit, reference, u1 = self.plant, self.fit, self.reference, tick.fit_u1()
        self.kernel = None
        self.plant, self.fit, self.reference, self.u1 = plant, fit, reference, u1
        self._read = [None, None, None]

    def stepped(self) -> None:
        """The kernel flew a step: its plant state and reference flown changed."""
        read = self._read
        read[0] = read[2] = None

    def fit_changed(self) -> None:
        """The kernel's fit took setpoints."""
        self._read[1] = None

    def __getattr__(self, name: str):
        """plant, fit, reference or u1 while the kernel holds them: its value (kept as read, outside
        a batch, until it changes)."""
        tick = object.__getattribute__(self, "kernel")
        if tick is not None and name == "u1":    # the last setpoint's, clamped: what its next step flies
            return tick.fit_u1()
        if tick is None or name not in _KERNEL_READS:
            raise AttributeError(name)
        i, reader = _KERNEL_READS[name]
        read = self._read
        value = read[i]
        if value is None:
            value = getattr(tick, reader)()
            if self._slot is None:
                read[i] = value
        return value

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
    """A Vehicle property reading and writing its FlightState's `name` (Vehicle.flight): a write
    takes the state back from the kernel first, but the battery's, which has its own owner."""
    if name == "battery":
        return property(attrgetter("flight.battery"), lambda vehicle, value: setattr(vehicle.flight, name, value),
                        doc=doc)

    def write(vehicle, value) -> None:
        flight = vehicle.flight
        if flight.kernel is not None:
            flight.take_back()
        setattr(flight, name, value)
    return property(attrgetter(f"flight.{name}"), write, doc=doc)
