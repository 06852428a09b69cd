"""vehicle_status and vehicle_control_mode on PX4's Zenoh interface in every mode the vehicle flies
(sitl/zenoh/px4_messages.py), and a companion reading the mode back (flightlink/px4zenoh/nav_state.py).
The nav_state numbers are VehicleStatus.msg's, written out here by hand."""
from __future__ import annotations

from dataclasses import replace

import pytest

from flightlink.px4modes import Mode
from flightlink.px4zenoh import nav_state
from sitl.vehicle import state_snapshot as snap
from sitl.vehicle.config import load_vehicle_config
from sitl.vehicle.vehicle import Vehicle
from sitl.zenoh import px4_messages as msgs

NAV = {Mode.MANUAL: 0, Mode.ALTCTL: 1, Mode.POSCTL: 2, Mode.MISSION: 3, Mode.HOLD: 4, Mode.RTL: 5,
       Mode.OFFBOARD: 14, Mode.TAKEOFF: 17, Mode.LAND: 18, Mode.ORBIT: 21}


@pytest.mark.parametrize("mode", list(Mode), ids=lambda m: m.name)
def test_every_mode_has_its_px4_nav_state_and_reads_back(mode):
    """GIVEN a vehicle in `mode` (a mission, an orbit, RTL: a ROS 2 node watching a PX4 tool fly it)
    WHEN its vehicle_status is built THEN nav_state is PX4's number for it, and a companion reads
    the same mode back from it."""
    v = Vehicle(3, load_vehicle_config(None), (0.0, 0.0, 0.0), 0.0, engine="python")
    v.commander = replace(v.commander, mode=mode)     # the state only: what a report reads
    status = msgs.vehicle_status(snap.take(v))
    assert status["nav_state"] == status["nav_state_user_intention"] == NAV[mode]
    assert status["valid_nav_states_mask"] >> NAV[mode] & 1
    assert nav_state.mode_of(status["nav_state"]) is mode
    flags = msgs.vehicle_control_mode(snap.take(v))
    assert flags["flag_control_auto_enabled"] == (mode in (Mode.TAKEOFF, Mode.HOLD, Mode.MISSION, Mode.RTL, Mode.LAND))
    assert flags["flag_control_altitude_enabled"] == (mode not in (Mode.MANUAL, Mode.OFFBOARD))


def test_a_nav_state_the_vehicle_does_not_fly_reads_as_none():
    assert nav_state.mode_of(15) is None and nav_state.mode_of(255) is None     # STAB, out of range
