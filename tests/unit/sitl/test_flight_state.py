"""A vehicle's flight state has one owner at a time (sitl/vehicle/flight_state.py): the C kernel on
the fast path, Python otherwise; a read never moves it, a write from Python takes it all back."""
import math

import pytest

from flightcore.control.attitude import AttitudeReference
from flightcore.dynamics.plant import PlantState
from flightlink.native import build as native_build
from flightlink.px4modes import Mode
from sitl.native.step import SOURCE
from sitl.vehicle.config import load_vehicle_config
from sitl.vehicle.vehicle import Vehicle
from tests.unit.sitl.offboard_setpoints import deliver

pytestmark = [pytest.mark.unit, pytest.mark.native]


@pytest.fixture
def flying():
    """A C-engine vehicle and its Python-engine twin 0.5 s into offboard attitude flight, setpoints at 100 Hz."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    cfg = load_vehicle_config(None)
    pair = [Vehicle(0, cfg, (0.0, 0.0, 0.0), 0.2, engine=e) for e in ("c", "python")]
    for k in range(500):
        for v in pair:
            fly_one_step(v, k)
    return pair


def fly_one_step(v: Vehicle, k: int) -> None:
    if k == 3:
        v.arm(True)
        v.set_mode(Mode.OFFBOARD)
    if k % 10 == 0:
        deliver(v, v.t, 0, 1.2 + 0.2 * math.sin(0.01 * k))
    v.step(0.001)


def test_on_the_fast_path_the_kernel_holds_the_state_and_reads_leave_it_there(flying):
    """GIVEN a C vehicle on the fast path WHEN its plant state, fit, reference and thrust are read
    between steps THEN the kernel still holds them, the values are the Python twin's, and the next
    steps are fast steps."""
    c, py = flying
    assert c.flight.kernel is c.tick and c.fast_entry() is not None and py.flight.kernel is None
    for k in range(500, 700):
        assert (c.plant_state, c.estimator.fitted, c.reference, c.battery) == \
            (py.plant_state, py.estimator.fitted, py.reference, py.battery), k
        assert c.flight.kernel is c.tick, k
        before = c.counters["fast_steps"]
        for v in flying:
            fly_one_step(v, k)
        assert c.counters["fast_steps"] == before + 1, k


@pytest.mark.parametrize("field", ["plant_state", "estimator", "reference", "thrust_cmd_n"])
def test_a_write_from_python_takes_the_whole_state_back_before_it_changes_it(flying, field):
    """GIVEN a C vehicle on the fast path WHEN Python writes one field of its flight state THEN the
    others are what the kernel held at that moment, the written one is the new value, the kernel
    no longer holds them (no fast step until the slow step hands them back), and the vehicle flies
    on as its Python twin given the same write."""
    c, py = flying
    tick = c.tick
    held = {"plant_state": tick.state(), "estimator": tick.estimator_state(), "reference": tick.flown_reference(),
            "thrust_cmd_n": tick.fit_u1()}
    new = {"plant_state": PlantState(tuple(x + 0.01 for x in held["plant_state"].chi)),
           "estimator": c.estimator._replace(samples=c.estimator.samples[-2:]),
           "reference": AttitudeReference((0.01, -0.02, 0.2)), "thrust_cmd_n": 7.5}[field]
    for v in flying:
        setattr(v, field, new)
    assert c.flight.kernel is None and c.fast_entry() is None
    for name, value in held.items():
        got = getattr(c, name)
        assert got == (new if name == field else value), name
    fast = c.counters["fast_steps"]
    for k in range(500, 520):
        for v in flying:
            fly_one_step(v, k)
        assert c.plant_state == py.plant_state, k
    assert c.counters["fast_steps"] == fast + 19 and c.flight.kernel is c.tick     # one slow step, then fast
