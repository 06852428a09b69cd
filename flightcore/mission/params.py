"""The navigator's and the stick modes' tunables, PX4's names and defaults (navigator_params.c,
rtl_params.c, multicopter_position_mode_params.yaml, flight_task Orbit)."""
from __future__ import annotations

from dataclasses import dataclass

from flightcore.paramspec import param


@dataclass(frozen=True)
class NavigatorParams:
    acceptance_radius_m: float = param(10.0, "m", 0.05, 200.0, "horizontal waypoint acceptance radius",
                                       px4="NAV_ACC_RAD")
    alt_acceptance_m: float = param(0.8, "m", 0.05, 200.0, "vertical acceptance radius (multicopter)",
                                    px4="NAV_MC_ALT_RAD")
    rtl_return_alt_m: float = param(60.0, "m", 0.0, 150.0, "RTL climbs to this height above home, then returns",
                                    px4="RTL_RETURN_ALT")
    rtl_descend_alt_m: float = param(30.0, "m", 0.0, 100.0, "RTL descends to this height above home, then lands",
                                     px4="RTL_DESCEND_ALT")
    rtl_land_delay_s: float = param(0.0, "s", -1.0, 300.0, "RTL hovers this long over home before landing "
                                    "(-1: hover for ever)", px4="RTL_LAND_DELAY")
    orbit_radius_max_m: float = param(1000.0, "m", 1.0, 10000.0, "largest orbit radius", px4="MC_ORBIT_RAD_MAX")


@dataclass(frozen=True)
class ManualParams:
    vel_manual_m_s: float = param(10.0, "m/s", 3.0, 20.0, "horizontal speed at full stick (POSCTL)",
                                  px4="MPC_VEL_MANUAL")
    acc_hor_max_m_s2: float = param(5.0, "m/s^2", 2.0, 15.0, "horizontal acceleration of stick modes",
                                    px4="MPC_ACC_HOR_MAX")
    jerk_max_m_s3: float = param(8.0, "m/s^3", 0.5, 500.0, "jerk limit of stick modes", px4="MPC_JERK_MAX")
    tilt_max_deg: float = param(35.0, "deg", 1.0, 90.0, "tilt at full stick (ALTCTL)", px4="MPC_MAN_TILT_MAX")
    yaw_rate_max_deg_s: float = param(150.0, "deg/s", 0.0, 400.0, "yaw rate at full stick", px4="MPC_MAN_Y_MAX")
    hold_deadzone: float = param(0.1, "", 0.0, 1.0, "stick deadzone around centre", px4="MPC_HOLD_DZ")


@dataclass(frozen=True)
class SpeedLimits:
    """The two position-controller speeds the navigation modes' control path reads (PX4
    mc_pos_control multicopter_position_control_params.c / multicopter_autonomous_params.c). sitl
    carries them in its [commander] table (sitl/vehicle/params.py declares its fields as these)."""

    land_speed_m_s: float = param(0.7, "m/s", 0.1, 5.0, "descent speed in land", px4="MPC_LAND_SPEED")
    max_speed_m_s: float = param(5.0, "m/s", 0.1, 30.0, "fastest horizontal move of hold/goto references",
                                 px4="MPC_XY_VEL_MAX")
