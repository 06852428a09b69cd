"""Stick (manual control) loss flown in-process by a Vehicle, in sim time: PX4's NAV_RCL_ACT failsafe
with its Hold first (COM_FAIL_ACT_T), COM_RCL_EXCEPT, COM_RC_IN_MODE, the ignored loss of sticks
never seen, a user's takeover, and the stick modes that cannot run without sticks
(sitl/vehicle/manual_control_loss.py; PX4 commander/failsafe/failsafe.cpp, framework.cpp)."""
from dataclasses import replace

import pytest

from flightlink.px4modes import Mode
from sitl.vehicle import commander as cm
from sitl.vehicle.config import VehicleConfig
from sitl.vehicle.setpoints import PositionSetpoint
from sitl.vehicle.vehicle import Vehicle

pytestmark = pytest.mark.unit
DT = 0.001


def _run(v, seconds, sticks=False):
    """Fly `seconds`; with `sticks`, centred MANUAL_CONTROL at 10 Hz as a joystick sends them."""
    for i in range(int(round(seconds / DT))):
        if sticks and i % 100 == 0:
            v.manual_control(0.0, 0.0, 0.5, 0.0)
        v.step(DT)


def _until(v, what, seconds):
    """Sim time until what(v) holds (at most `seconds`), or None."""
    t0 = v.t
    while v.t - t0 < seconds:
        v.step(DT)
        if what(v):
            return v.t - t0
    return None


def _texts(v):
    return [t for _, t in v.texts]


@pytest.fixture
def flying():
    """A vehicle hovering at 5 m in Hold after its takeoff, with these [commander] values."""
    def make(**commander):
        cfg = VehicleConfig()
        cfg = replace(cfg, commander=replace(cfg.commander, **commander),
                      navigator=replace(cfg.navigator, rtl_return_alt_m=8.0, rtl_descend_alt_m=4.0))
        v = Vehicle(0, cfg)
        assert v.arm(True) == cm.ACCEPTED and v.takeoff(5.0) == cm.ACCEPTED
        _run(v, 7.0)
        assert v.commander.mode is Mode.HOLD and v.pos[2] == pytest.approx(5.0, abs=0.1)
        return v
    return make


def _in_position_mode(v):
    v.manual_control(0.0, 0.0, 0.5, 0.0)
    assert v.set_mode(Mode.POSCTL) == cm.ACCEPTED
    _run(v, 1.0, sticks=True)
    v.texts.clear()
    return v.t - 0.1          # the last MANUAL_CONTROL's time (the loop sends one each 0.1 s)


def test_sticks_lost_in_position_mode_hold_five_seconds_then_return(flying):
    """GIVEN PX4 SITL's defaults (NAV_RCL_ACT 2 Return, COM_RC_LOSS_T 0.5 s, COM_FAIL_ACT_T 5 s) and
    POSCTL flown from sticks WHEN the sticks stop THEN 0.5 s after the last one the vehicle holds with
    the failsafe in force and PX4's texts ("Manual control lost: Return in 5 seconds"),
    and 5 s later it returns (AUTO.RTL), lands at home and disarms."""
    v = flying()
    last = _in_position_mode(v)
    held = _until(v, lambda v: v.commander.mode is Mode.HOLD, 2.0)
    assert held is not None and v.t - last == pytest.approx(0.5, abs=0.003)
    assert v.commander.failsafe == "manual_control"
    assert _texts(v)[:3] == ["Manual control lost", "Manual control lost: Return in 5 seconds",
                             "Failsafe activated: entering Hold for 5 seconds"]
    rtl = _until(v, lambda v: v.commander.mode is Mode.RTL, 8.0)
    assert rtl == pytest.approx(5.0, abs=0.003) and "Manual control lost: switching to Return" in _texts(v)
    assert _until(v, lambda v: not v.commander.armed, 90.0) is not None
    assert abs(v.pos[0]) < 0.5 and abs(v.pos[1]) < 0.5 and v.plant_state.landed


def test_sticks_never_seen_are_never_lost_and_stick_modes_cannot_run(flying):
    """GIVEN a vehicle armed and flown without MANUAL_CONTROL (an offboard fleet, a MAVSDK script)
    WHEN it hovers 10 s THEN no failsafe (PX4 _manual_control_lost_at_arming); AND POSCTL / ALTCTL are
    refused in flight with PX4's reason; AND disarmed, POSCTL may be chosen but not armed in."""
    v = flying()
    _run(v, 10.0)
    assert v.commander.mode is Mode.HOLD and v.commander.failsafe is None
    for mode, name in ((Mode.POSCTL, "Position"), (Mode.ALTCTL, "Altitude")):
        assert v.set_mode(mode) == cm.TEMPORARILY_REJECTED
        assert _texts(v)[-1] == f"Switching to {name} is currently not available"
    ground = Vehicle(1, VehicleConfig())
    assert ground.set_mode(Mode.POSCTL) == cm.ACCEPTED
    assert ground.arm(True) == cm.TEMPORARILY_REJECTED and not ground.commander.armed
    assert _texts(ground)[-1] == "Arming denied: No manual control input"
    ground.manual_control(0.0, 0.0, 0.5, 0.0)
    assert ground.arm(True) == cm.ACCEPTED


def test_sticks_lost_before_arming_are_ignored_until_they_come_back(flying):
    """GIVEN sticks sent once, then silent for 1 s, then the vehicle armed in Hold (lost at arming)
    WHEN it flies 3 s THEN no failsafe; WHEN sticks come back for 1 s and stop THEN the failsafe holds."""
    v = Vehicle(0, VehicleConfig())
    v.manual_control(0.0, 0.0, 0.5, 0.0)
    _run(v, 1.0)
    assert v.arm(True) == cm.ACCEPTED and v.takeoff(5.0) == cm.ACCEPTED
    _run(v, 7.0)
    assert v.commander.mode is Mode.HOLD and v.commander.failsafe is None
    assert _texts(v).count("Manual control lost") == 1 and "Manual control regained" not in _texts(v)
    _run(v, 1.0, sticks=True)
    assert "Manual control regained" in _texts(v)
    assert _until(v, lambda v: v.commander.failsafe == "manual_control", 1.0) is not None


@pytest.mark.parametrize("exceptions, mode, excepted", [(0, Mode.HOLD, False), (2, Mode.HOLD, True),
                                                        (4, Mode.OFFBOARD, True), (0, Mode.OFFBOARD, False),
                                                        (1, Mode.OFFBOARD, False)])
def test_com_rcl_except_lets_its_modes_fly_on(flying, exceptions, mode, excepted):
    """GIVEN COM_RCL_EXCEPT `exceptions` (bit 0 Mission, 1 Hold, 2 Offboard) and sticks seen in flight
    WHEN they stop in Hold or Offboard (a position setpoint stream) THEN an excepted mode flies on
    for 3 s, any other holds with the failsafe 0.5 s after the last stick."""
    v = flying(rc_loss_exceptions=exceptions)
    sp = PositionSetpoint((0.0, 0.0, 5.0), None, None, None, None)
    if mode is Mode.OFFBOARD:
        v.handle_position_setpoint(sp)
        assert v.set_mode(Mode.OFFBOARD) == cm.ACCEPTED
    for i in range(3500):
        if i < 500 and i % 100 == 0:
            v.manual_control(0.0, 0.0, 0.5, 0.0)
        if mode is Mode.OFFBOARD and i % 20 == 0:
            v.handle_position_setpoint(sp)
        v.step(DT)
    expected = (mode, None) if excepted else (Mode.HOLD, "manual_control")
    assert (v.commander.mode, v.commander.failsafe) == expected


def test_a_mode_change_during_the_hold_takes_over(flying):
    """GIVEN the failsafe's Hold before Return WHEN the user selects Land 2 s into it THEN the vehicle
    lands (no Return), the failsafe is no longer in force, and it does not start again while the
    sticks stay lost."""
    v = flying()
    _in_position_mode(v)
    assert _until(v, lambda v: v.commander.failsafe == "manual_control", 1.0) is not None
    _run(v, 2.0)
    assert v.land() == cm.ACCEPTED
    assert _until(v, lambda v: v.commander.mode is Mode.RTL or v.commander.failsafe is not None, 6.0) is None
    assert v.commander.mode is Mode.LAND
    assert _until(v, lambda v: not v.commander.armed, 30.0) is not None


def test_hold_action_ends_when_the_sticks_come_back(flying):
    """GIVEN NAV_RCL_ACT 1 (Hold) and POSCTL WHEN the sticks stop THEN Hold, then Return after the
    delay is due (a stick mode cannot run without sticks: PX4's mode fallback); WHEN they come back
    2 s into the delay THEN the vehicle is back in POSCTL and the failsafe ends."""
    v = flying(rc_loss_action=1)
    _in_position_mode(v)
    assert _until(v, lambda v: v.commander.mode is Mode.HOLD, 1.0) is not None
    _run(v, 2.0)
    assert v.commander.failsafe == "manual_control"
    v.manual_control(0.0, 0.0, 0.5, 0.0)
    _run(v, 0.01)
    assert (v.commander.mode, v.commander.failsafe) == (Mode.POSCTL, None)


def test_return_stays_when_the_sticks_come_back(flying):
    """GIVEN NAV_RCL_ACT 2 (Return) WHEN the sticks come back 1 s into the Hold THEN the Return still
    follows at the delay's end (PX4 clears Return on a mode change or disarm only)."""
    v = flying()
    _in_position_mode(v)
    assert _until(v, lambda v: v.commander.mode is Mode.HOLD, 1.0) is not None
    held = v.t
    _run(v, 1.0)
    while v.commander.mode is not Mode.RTL and v.t - held < 7.0:
        _run(v, 0.1, sticks=True)
    assert "Manual control regained" in _texts(v)
    assert v.commander.mode is Mode.RTL and v.t - held == pytest.approx(5.0, abs=0.101)


def test_no_delay_and_the_immediate_actions(flying):
    """GIVEN COM_FAIL_ACT_T 0 THEN Return at once on the loss; GIVEN NAV_RCL_ACT 3 THEN Land after the
    Hold; GIVEN 6 (Disarm) THEN motors off at once, no Hold (PX4: no takeover, no delay)."""
    v = flying(failsafe_delay_s=0.0)
    last = _in_position_mode(v)
    assert _until(v, lambda v: v.commander.mode is not Mode.POSCTL, 1.0) is not None
    assert v.commander.mode is Mode.RTL and v.t - last == pytest.approx(0.5, abs=0.003)
    assert _texts(v)[-1] == "Manual control lost: switching to Return"
    v = flying(rc_loss_action=3)
    last = _in_position_mode(v)
    assert _until(v, lambda v: v.commander.mode is Mode.LAND, 7.0) is not None
    assert v.t - last == pytest.approx(5.5, abs=0.003)
    v = flying(rc_loss_action=6)
    last = _in_position_mode(v)
    assert _until(v, lambda v: not v.commander.armed, 1.0) is not None
    assert v.t - last == pytest.approx(0.5, abs=0.003)
    assert "Manual control lost: switching to Disarm" in _texts(v) and not any("Hold" in t for t in _texts(v))


def test_a_shortened_delay_refills_at_a_quarter_rate(flying):
    """GIVEN a failsafe delay taken over 2 s into it (3 s of COM_FAIL_ACT_T's 5 left), then sticks for
    4 s WHEN they are lost again THEN the Hold lasts 3 s plus a quarter of the time since the takeover,
    not 5 s (PX4 updateStartDelay: a used delay refills at a quarter of the rate)."""
    v = flying()
    _in_position_mode(v)
    assert _until(v, lambda v: v.commander.mode is Mode.HOLD, 1.0) is not None
    _run(v, 2.0)
    v.manual_control(0.0, 0.0, 0.5, 0.0)
    assert v.set_mode(Mode.POSCTL) == cm.ACCEPTED          # the takeover
    taken = v.t
    _run(v, 4.0, sticks=True)
    assert _until(v, lambda v: v.commander.mode is Mode.HOLD, 1.0) is not None
    delay = 3.0 + (v.t - taken) / 4.0
    assert _texts(v)[-1] == f"Failsafe activated: entering Hold for {int(delay + 0.5)} seconds"
    assert _until(v, lambda v: v.commander.mode is Mode.RTL, 6.0) == pytest.approx(delay, abs=0.005)


def test_com_rc_in_mode_4_ignores_sticks(flying):
    """GIVEN COM_RC_IN_MODE 4 (stick input disabled) WHEN MANUAL_CONTROL arrives and stops THEN it is
    not taken (counted), POSCTL cannot be selected, and no failsafe follows."""
    v = flying(rc_in_mode=4)
    v.manual_control(1.0, 0.0, 0.5, 0.0)
    assert v.counters["sticks_ignored"] == 1
    assert v.set_mode(Mode.POSCTL) == cm.TEMPORARILY_REJECTED
    _run(v, 2.0)
    assert (v.commander.mode, v.commander.failsafe) == (Mode.HOLD, None)
