"""The estimator's tunables, declared once; `matched_to` tunes them to the sensors a vehicle flies with."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from flightcore.paramspec import param
from flightcore.sensors.models import MAG_FIELD_ENU_GAUSS
from flightcore.sensors.params import SensorParams


@dataclass(frozen=True)
class EstimatorParams:
    """Error-state EKF of flightcore/estimation/ekf.py. Defaults after PX4 EKF2's (src/modules/ekf2)."""

    gravity_m_s2: float = param(9.806, "m/s^2", 0.0, 30.0, "g the estimator assumes (ModelParams' Table 1 value)")
    gyro_noise_rad_s_sqrt_hz: float = param(
        1.5e-3, "rad/s/sqrt(Hz)", 1e-6, 1.0, "gyro noise of the prediction; EKF2_GYR_NOISE 0.015 rad/s at "
        "EKF2's 100 Hz = 1.5e-3", px4="EKF2_GYR_NOISE")
    accel_noise_m_s2_sqrt_hz: float = param(
        0.035, "m/s^2/sqrt(Hz)", 1e-5, 10.0, "accelerometer noise of the prediction; EKF2_ACC_NOISE 0.35 m/s^2 "
        "at 100 Hz = 0.035", px4="EKF2_ACC_NOISE")
    gyro_bias_noise_rad_s2_sqrt_hz: float = param(
        1e-3, "rad/s^2/sqrt(Hz)", 1e-8, 1.0, "gyro bias process noise; EKF2_GYR_B_NOISE 0.001", px4="EKF2_GYR_B_NOISE")
    accel_bias_noise_m_s3_sqrt_hz: float = param(
        3e-3, "m/s^3/sqrt(Hz)", 1e-8, 10.0, "accelerometer bias process noise; EKF2_ACC_B_NOISE 0.003",
        px4="EKF2_ACC_B_NOISE")
    gnss_pos_noise_m: float = param(0.5, "m", 1e-3, 100.0, "GNSS horizontal position noise; EKF2_GPS_P_NOISE 0.5",
                                    px4="EKF2_GPS_P_NOISE")
    gnss_vel_noise_m_s: float = param(0.3, "m/s", 1e-3, 100.0, "GNSS velocity noise; EKF2_GPS_V_NOISE 0.3",
                                      px4="EKF2_GPS_V_NOISE")
    baro_noise_m: float = param(3.5, "m", 1e-3, 100.0, "baro height noise; EKF2_BARO_NOISE 3.5", px4="EKF2_BARO_NOISE")
    # PX4 EKF2_HGT_REF: 0 baro, 1 GNSS (the default), 2 range finder, 3 vision; with 1 EKF2 fuses the baro
    # too (EKF2_BARO_CTRL 1), whose offset it estimates (HeightBiasEstimator; this baro has none). This
    # vehicle has no range finder nor vision.
    height_ref: int = param(1, "", 0, 1, "height reference: 0 the baro alone, 1 GNSS height fused with the baro",
                            px4="EKF2_HGT_REF")
    # PX4 fuses GNSS height with at least 1.5 EKF2_GPS_P_NOISE (ekf2 gnss_height_control.cpp: "1.5 as a
    # typical ratio of vacc/hacc")
    gnss_alt_noise_m: float = param(0.75, "m", 1e-3, 100.0, "GNSS height noise (1.5 EKF2_GPS_P_NOISE)")
    heading_noise_rad: float = param(0.3, "rad", 1e-3, 3.0, "magnetic heading noise; EKF2_HEAD_NOISE 0.3",
                                     px4="EKF2_HEAD_NOISE")
    gnss_pos_gate_sd: float = param(5.0, "SD", 1.0, 100.0, "GNSS position innovation gate; EKF2_GPS_P_GATE 5",
                                    px4="EKF2_GPS_P_GATE")
    gnss_vel_gate_sd: float = param(5.0, "SD", 1.0, 100.0, "GNSS velocity innovation gate; EKF2_GPS_V_GATE 5",
                                    px4="EKF2_GPS_V_GATE")
    baro_gate_sd: float = param(5.0, "SD", 1.0, 100.0, "baro innovation gate; EKF2_BARO_GATE 5", px4="EKF2_BARO_GATE")
    heading_gate_sd: float = param(2.6, "SD", 1.0, 100.0, "heading innovation gate; EKF2_HDG_GATE 2.6",
                                   px4="EKF2_HDG_GATE")
    fault_timeout_s: float = param(
        1.0, "s", 0.01, 60.0, "a sensor whose innovations fail the gate this long makes the estimate unhealthy "
        "(ours; PX4 reports it as an EKF fault)", px4="EST_FAULT_TOUT")
    history_s: float = param(0.5, "s", 0.0, 5.0, "how far back delayed GNSS fixes are fused (the fusion horizon)")
    rate_cutoff_hz: float = param(40.0, "Hz", 0.0, 1000.0, "low-pass of the reported body rates (0 = none); "
                                  "IMU_GYRO_CUTOFF 40 Hz", px4="IMU_GYRO_CUTOFF")
    accel_cutoff_hz: float = param(30.0, "Hz", 0.0, 1000.0, "low-pass of the reported acceleration (0 = none); "
                                   "IMU_ACCEL_CUTOFF 30 Hz", px4="IMU_ACCEL_CUTOFF")
    init_pos_sd_m: float = param(0.5, "m", 1e-4, 1e3, "initial position uncertainty")
    init_vel_sd_m_s: float = param(0.5, "m/s", 1e-4, 1e3, "initial velocity uncertainty")
    init_att_sd_rad: float = param(0.05, "rad", 1e-5, 3.0, "initial tilt uncertainty (roll, pitch axes)")
    init_yaw_sd_rad: float = param(0.3, "rad", 1e-5, 3.0, "initial heading uncertainty: large, so the first "
                                   "heading errors go to yaw, not to the tilt the field's dip couples in")
    init_gyro_bias_sd_rad_s: float = param(0.01, "rad/s", 1e-6, 1.0, "initial gyro bias uncertainty")
    init_accel_bias_sd_m_s2: float = param(0.2, "m/s^2", 1e-6, 10.0, "initial accelerometer bias uncertainty")


def matched_to(sensors: SensorParams, gravity_m_s2: float, base: EstimatorParams | None = None) -> EstimatorParams:
    """The estimator tuned to `sensors` (as one tunes EKF2 to a vehicle's sensors): its noises are theirs
    (floored, so a noise-free sensor still has a finite weight), the rest are `base`'s."""
    base = base or EstimatorParams()
    horizontal_field = math.hypot(MAG_FIELD_ENU_GAUSS[0], MAG_FIELD_ENU_GAUSS[1])
    return dataclasses.replace(
        base, gravity_m_s2=gravity_m_s2,
        gyro_noise_rad_s_sqrt_hz=max(sensors.gyro_noise_density_rad_s_sqrt_hz, 1e-4),
        accel_noise_m_s2_sqrt_hz=max(sensors.accel_noise_density_m_s2_sqrt_hz, 1e-3),
        gyro_bias_noise_rad_s2_sqrt_hz=max(sensors.gyro_bias_random_walk_rad_s2_sqrt_hz, 1e-5),
        accel_bias_noise_m_s3_sqrt_hz=max(sensors.accel_bias_random_walk_m_s3_sqrt_hz, 1e-4),
        gnss_pos_noise_m=max(math.hypot(sensors.gnss_pos_noise_m, sensors.gnss_pos_bias_m), 0.01),
        gnss_vel_noise_m_s=max(math.hypot(sensors.gnss_vel_noise_m_s, sensors.gnss_vvel_noise_m_s) / math.sqrt(2.0),
                               0.01),
        gnss_alt_noise_m=max(math.hypot(sensors.gnss_alt_noise_m, sensors.gnss_alt_bias_m), 0.01),
        baro_noise_m=max(sensors.baro_noise_m, 0.01),
        heading_noise_rad=max(sensors.mag_noise_gauss / horizontal_field, 0.01))
