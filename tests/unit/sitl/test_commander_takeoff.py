"""sitl/vehicle/commander.py `takeoff`: NAV_TAKEOFF as PX4's navigator flies it (takeoff.cpp), also when
a client (MAVSDK's examples arm and take off unconditionally) sends it to a vehicle already flying."""
import pytest

from flightlink.px4modes import Mode
from sitl.vehicle import commander as cm
from sitl.vehicle import flight_tasks as ft
from sitl.vehicle.params import CommanderParams

pytestmark = pytest.mark.unit
P = CommanderParams()


def _flying(z: float) -> tuple[cm.CommanderState, cm.Situation]:
    state = cm.CommanderState(armed=True, mode=Mode.HOLD, task=ft.Hold((3.0, 4.0, z), 0.2), armed_at_s=1.0,
                              took_off=True)
    return state, cm.Situation(30.0, (3.0, 4.0, z), 0.2, False, None, False, True)


def test_takeoff_on_the_ground_climbs_to_mis_takeoff_alt():
    state, s = _flying(0.0)
    out = cm.takeoff(state, s, None, P)
    assert out.result == cm.ACCEPTED and out.state.mode is Mode.TAKEOFF
    assert out.state.task.end == (3.0, 4.0, P.takeoff_altitude_m)
    assert out.texts == ((cm.SEV_INFO, f"Takeoff to {P.takeoff_altitude_m:.1f} m above home"),)


def test_takeoff_in_the_air_above_the_takeoff_altitude_does_not_go_down():
    """GIVEN a vehicle holding at 8 m, above MIS_TAKEOFF_ALT (2.5 m)
    WHEN NAV_TAKEOFF comes without an altitude, or with one below it (4 m)
    THEN it is accepted, the mode is AUTO.TAKEOFF and the climb ends where the vehicle is, as PX4's
    takeoff.cpp "let's not go down", with its critical text "Already higher than takeoff altitude";
    then the tick ends the takeoff in Hold at 8 m."""
    state, s = _flying(8.0)
    for alt in (None, 4.0):
        out = cm.takeoff(state, s, alt, P)
        assert out.result == cm.ACCEPTED and out.state.mode is Mode.TAKEOFF
        assert out.state.task.end == (3.0, 4.0, 8.0)
        assert out.texts == ((cm.SEV_CRITICAL, "Already higher than takeoff altitude"),)
    later = cm.Situation(s.t + 1.0, s.pos, s.yaw, False, None, False, True)
    done = cm.tick(out.state, later, P)
    assert done.state.mode is Mode.HOLD
    assert ft.reference(done.state.task, later.t)[0].pos[2] == pytest.approx(8.0)


def test_takeoff_in_the_air_below_the_requested_altitude_climbs_to_it():
    state, s = _flying(8.0)
    out = cm.takeoff(state, s, 12.0, P)
    assert out.state.task.end == (3.0, 4.0, 12.0)
