"""A lat/lon target (DO_REPOSITION, DO_ORBIT's centre: sitl/mav/nav_commands.py; a mission item:
flightcore/mission/navigator.py item_position) lands where the vehicle's own GLOBAL_POSITION_INT
says that lat/lon is, also for a vehicle spawned away from SIM_HOME (a fleet's leader spawns at the
scenario's start, e.g. 1 m north): the local frame's geodetic origin is SIM_HOME, not the spawn."""
import math
from dataclasses import replace

import pytest

from flightcore import frames
from flightcore.mission import items as mi
from flightcore.mission import navigator as mn
from sitl.mav.nav_commands import _target_enu
from sitl.vehicle.config import VehicleConfig
from sitl.vehicle.vehicle import Vehicle

pytestmark = pytest.mark.unit


def test_a_lat_lon_target_is_where_the_vehicle_reports_that_lat_lon():
    """GIVEN a vehicle spawned 1 m north, 3 m east of SIM_HOME
    WHEN a command's or a mission item's lat/lon/AMSL is the point the vehicle would report at
    ENU (20, 31, 7) (enu_to_geodetic about SIM_HOME, as its GLOBAL_POSITION_INT)
    THEN both convert it back to (20, 31, 7), not shifted by the spawn point (the old conversion put
    the orbit centre of do_orbit.py 0.93 m north of where it was asked)."""
    cfg = VehicleConfig()
    v = Vehicle(0, cfg, spawn_enu=(3.0, 1.0, 0.0))
    h = cfg.home
    lat, lon, alt = frames.enu_to_geodetic((20.0, 31.0, 7.0), h.lat_deg, h.lon_deg, h.alt_m)
    assert _target_enu(v, lat, lon, alt) == pytest.approx((20.0, 31.0, 7.0), abs=1e-6)
    home = v._mission_task().home                       # the navigator's home, as the vehicle builds it
    amsl = mi.MissionItem(0, mi.FRAME_GLOBAL_INT, mi.NAV_WAYPOINT, x=round(lat * 1e7), y=round(lon * 1e7), z=alt)
    rel = replace(amsl, frame=mi.FRAME_GLOBAL_RELATIVE_ALT_INT, z=7.0)
    for item in (amsl, rel):
        assert mn.item_position(item, home, v.pos) == pytest.approx((20.0, 31.0, 7.0), abs=0.01)   # 1e-7 deg
    assert math.isnan(_target_enu(v, math.nan, math.nan, math.nan)[0])
