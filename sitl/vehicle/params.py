"""The onboard autopilot's tunables (commander, home, battery), PX4 names where PX4 has them. The
thrust mapping, which the agents share, is flightcore/thrust.py; physical constants stay in
flightcore/vehicle_params.py."""
from __future__ import annotations

from dataclasses import dataclass

from flightcore.estimation.params import EstimatorParams
from flightcore.mission.params import SpeedLimits
from flightcore.paramspec import declared_in, param


@dataclass(frozen=True)
class CommanderParams:
    offboard_loss_timeout_s: float = param(1.0, "s", 0.1, 60.0,
                                           "no offboard setpoint for this long -> Hold (failsafe)", px4="COM_OF_LOSS_T")
    offboard_loss_land_after_s: float = param(10.0, "s", 0.0, 3600.0,
                                              "after an offboard loss, hold this long, then land", px4="COM_OBL_LAND_T")
    disarm_after_land_s: float = param(2.0, "s", 0.0, 60.0, "auto-disarm this long after landing (0: never)",
                                       px4="COM_DISARM_LAND")
    disarm_preflight_s: float = param(10.0, "s", 0.0, 600.0,
                                      "auto-disarm if armed on the ground this long without taking off (0: never)",
                                      px4="COM_DISARM_PRFLT")
    takeoff_altitude_m: float = param(2.5, "m", 0.5, 100.0, "takeoff altitude above home", px4="MIS_TAKEOFF_ALT")
    takeoff_speed_m_s: float = param(1.5, "m/s", 0.1, 10.0, "climb speed in takeoff", px4="MPC_TKO_SPEED")
    # the navigation modes' control path reads these two too (flightcore/mission/nav_control.py)
    land_speed_m_s: float = declared_in(SpeedLimits, "land_speed_m_s")       # MPC_LAND_SPEED
    max_speed_m_s: float = declared_in(SpeedLimits, "max_speed_m_s")         # MPC_XY_VEL_MAX
    # PX4 declares 0 (src/lib/systemlib/system_params.c); its SITL sets 1 (ROMFS/px4fmu_common/init.d-posix/rcS
    # `param set-default SYS_FAILURE_EN 1`), which MAVSDK's failure plugin reads once when it starts
    failure_injection: bool = param(True, "", 0, 1, "accept MAV_CMD_INJECT_FAILURE (GNSS off / wrong / garbage)",
                                    px4="SYS_FAILURE_EN")
    # PX4 src/modules/navigator/geofence_params.c: 0 none, 1 warning, 2 Hold, 3 Return, 4 terminate, 5 Land
    geofence_action: int = param(2, "", 0, 5, "on a geofence breach: 0 none, 1 warn, 2 Hold, 3 Return, "
                                 "4 terminate, 5 Land", px4="GF_ACTION")
    # manual control (stick) loss, sitl/vehicle/manual_control_loss.py (PX4 commander_params.c, navigator_params.c)
    rc_loss_timeout_s: float = param(0.5, "s", 0.0, 35.0, "no valid MANUAL_CONTROL for this long: sticks lost",
                                     px4="COM_RC_LOSS_T")
    rc_loss_action: int = param(2, "", 1, 6, "on stick loss: 1 Hold, 2 Return, 3 Land, 5 terminate, 6 disarm "
                                "(4: none)", px4="NAV_RCL_ACT")
    rc_loss_exceptions: int = param(0, "", 0, 7, "modes that ignore a stick loss (bits): 1 Mission, 2 Hold and "
                                    "takeoff, 4 Offboard", px4="COM_RCL_EXCEPT")
    # PX4 declares 3; its SITL sets 1 (ROMFS/px4fmu_common/init.d-posix/rcS `param set-default COM_RC_IN_MODE 1`)
    rc_in_mode: int = param(1, "", 0, 4, "stick input: 0 RC receiver only (none here), 1-3 MAVLink "
                            "MANUAL_CONTROL, 4 none (no stick modes, no loss failsafe)", px4="COM_RC_IN_MODE")
    failsafe_delay_s: float = param(5.0, "s", 0.0, 25.0, "a failsafe holds this long before its action "
                                    "(a mode change takes over meanwhile)", px4="COM_FAIL_ACT_T")
    geofence_max_hor_dist_m: float = param(0.0, "m", 0.0, 10000.0,
                                           "geofence: farthest horizontal distance from home (0: no limit)",
                                           px4="GF_MAX_HOR_DIST")
    geofence_max_ver_dist_m: float = param(0.0, "m", 0.0, 10000.0,
                                           "geofence: highest altitude above home (0: no limit)", px4="GF_MAX_VER_DIST")


@dataclass(frozen=True)
class HomeParams:
    lat_deg: float = param(47.397742, "deg", -90.0, 90.0, "home latitude (PX4 SITL default)", px4="SIM_HOME_LAT")
    lon_deg: float = param(8.545594, "deg", -180.0, 180.0, "home longitude", px4="SIM_HOME_LON")
    alt_m: float = param(488.0, "m", -500.0, 9000.0, "home altitude AMSL", px4="SIM_HOME_ALT")


@dataclass(frozen=True)
class BatteryParams:
    cells: int = param(4, "", 1, 14, "cells in series", px4="BAT1_N_CELLS")
    capacity_mah: float = param(5000.0, "mAh", 100.0, 100000.0, "capacity", px4="BAT1_CAPACITY")
    cell_full_v: float = param(4.2, "V", 3.0, 4.5, "cell voltage when full", px4="BAT1_V_CHARGED")
    cell_empty_v: float = param(3.5, "V", 2.5, 4.0, "cell voltage when empty", px4="BAT1_V_EMPTY")
    internal_resistance_ohm: float = param(0.02, "ohm", 0.0, 1.0, "pack internal resistance", px4="BAT1_R_INTERNAL")
    hover_current_a: float = param(12.0, "A", 0.0, 500.0, "current drawn at hover thrust", px4="SIM_BAT_HOVER_A")
    idle_current_a: float = param(0.5, "A", 0.0, 50.0, "current drawn disarmed", px4="SIM_BAT_IDLE_A")


@dataclass(frozen=True)
class EkfParams:
    """The onboard estimator's tunables a vehicle serves as parameters; the rest are matched to its
    sensors (flightcore/estimation/params.py matched_to). Only a vehicle with non-ideal sensors runs it."""

    height_ref: int = declared_in(EstimatorParams, "height_ref")        # EKF2_HGT_REF
