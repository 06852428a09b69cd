"""The navigation modes' control path reads a NavConfig (flightcore/mission/nav_control.py); sitl's
VehicleConfig.nav builds it from its tables, MPC_LAND_SPEED and MPC_XY_VEL_MAX declared once."""
import pytest

from flightcore.mission.params import SpeedLimits
from flightcore.paramspec import specs
from sitl.vehicle.config import VehicleConfig
from sitl.vehicle.params import CommanderParams

pytestmark = pytest.mark.unit


def test_the_commanders_two_speeds_are_the_declarations_of_speed_limits():
    """GIVEN the one declaration in SpeedLimits THEN [commander] carries it unchanged (unit, range,
    default, MAVLink name), in its place among the commander's parameters (PARAM indices unchanged)."""
    theirs = {s.name: s for s in specs(SpeedLimits)}
    ours = {s.name: s for s in specs(CommanderParams)}
    for name in ("land_speed_m_s", "max_speed_m_s"):
        assert ours[name] == theirs[name]
    assert theirs["land_speed_m_s"].px4 == "MPC_LAND_SPEED" and theirs["max_speed_m_s"].px4 == "MPC_XY_VEL_MAX"
    names = [s.name for s in specs(CommanderParams)]
    assert names.index("land_speed_m_s") == names.index("takeoff_speed_m_s") + 1
    assert names.index("max_speed_m_s") == names.index("land_speed_m_s") + 1


def test_a_param_set_reaches_the_control_paths_config():
    """GIVEN a vehicle config whose nav was read WHEN MPC_LAND_SPEED, MPC_XY_VEL_MAX, MPC_XY_CRUISE and
    NAV_ACC_RAD are set THEN the new config's nav carries the new values (no stale cache) and the
    old one keeps its own."""
    cfg = VehicleConfig()
    before = cfg.nav
    assert before.speeds == SpeedLimits() and before.trajectory is cfg.trajectory and before.mpc is cfg.mpc
    new = cfg.with_param("MPC_LAND_SPEED", 1.2).with_param("MPC_XY_VEL_MAX", 8.0)
    new = new.with_param("MPC_XY_CRUISE", 3.0).with_param("NAV_ACC_RAD", 2.0)
    assert new.nav.speeds == SpeedLimits(land_speed_m_s=1.2, max_speed_m_s=8.0)
    assert new.nav.trajectory.cruise_m_s == 3.0 and new.nav.navigator.acceptance_radius_m == 2.0
    assert cfg.nav is before and cfg.nav.speeds.land_speed_m_s == 0.7
    assert new == VehicleConfig().with_param("MPC_LAND_SPEED", 1.2).with_param("MPC_XY_VEL_MAX", 8.0) \
        .with_param("MPC_XY_CRUISE", 3.0).with_param("NAV_ACC_RAD", 2.0)      # the cache is no field
