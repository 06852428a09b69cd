"""The PX4 topics this vehicle puts on Zenoh, and PX4's naming rules for them.

- Namespace (PX4 multi-vehicle SITL, ROMFS/px4fmu_common/init.d-posix/rcS and docs/en/ros2/
  multi_vehicle.md): instance 0 has none (as a real vehicle's client), instance I >= 1 is
  `px4_I` (`uxrce_dds_ns="-n px4_$px4_instance"`).
- Versioned topics (PX4 message versioning, src/modules/uxrce_dds_client/utilities.hpp
  getVersionedTopicName, followed by the zenoh module's generated topic list): a message whose
  MESSAGE_VERSION is N > 0 goes on `<topic>_vN`; version 0 keeps the plain name.
- QoS: what each side really does. /fmu/out: best-effort, volatile, keep-last 1 (Zenoh DROP
  congestion control, express; nothing kept for late joiners), as px4-ros2-interface-lib
  subscribes to it; PX4's own module advertises the default RELIABLE (PX4-Autopilot #28288).
  /fmu/in: best-effort subscriptions (we take what arrives, ask for nothing again), so they match
  a publisher of any reliability.
- Rates (per simulated second): the vehicle's 100 Hz telemetry frame for the estimator outputs
  (PX4's EKF2 publishes vehicle_odometry / vehicle_attitude / vehicle_local_position per filter
  update, ~100 Hz in SITL, and the zenoh module forwards every update); sensor_combined at the
  same frame (PX4's is its IMU rate, 200-250 Hz, which this vehicle has no samples for);
  vehicle_status, vehicle_control_mode, failsafe_flags at 2 Hz and at once on a change (PX4
  commander publishes them on change and at least every 500 ms, Commander.cpp);
  vehicle_land_detected on change and at 1 Hz (land_detector); battery_status at 1 Hz;
  home_position at 0.5 Hz (its MAVLink stream's rate); vehicle_gps_position at the simulated
  receiver's fix rate (PX4 SensorGpsSim publishes each fix); estimator_status_flags on change and at
  1 Hz (EKF2::PublishStatusFlags); position_setpoint_triplet on change (the navigator publishes it
  when it updates it) and at 1 Hz, so a late subscriber of this volatile topic learns it too;
  manual_control_setpoint once per stick input taken (PX4's ManualControl publishes the selected
  input as it comes), at the physics step after it;
  vehicle_command_ack once per vehicle_command, reliable (PX4's dds_topics.yaml: rel reliable);
  timesync_status once per TIMESYNC answer a MAVLink companion gives to the vehicle's 10 Hz requests
  (PX4's mavlink Timesync publishes it, source MAVLINK: flightlink/timesync.py); none without one.
"""
from __future__ import annotations

from dataclasses import dataclass

from flightlink.px4_streams import GPS_HZ  # the simulated receiver's fix rate
from flightlink.px4zenoh import msgdef
from flightlink.px4zenoh.rmw import BEST_EFFORT, KEEP_LAST, RELIABLE, VOLATILE, Qos


@dataclass(frozen=True)
class Topic:
    base: str            # the uORB/dds_topics.yaml name, e.g. vehicle_odometry
    type: str            # the px4_msgs type, e.g. VehicleOdometry
    direction: str       # "out" (vehicle -> Zenoh) or "in"
    rate_hz: float       # out: publications per simulated second (0 for in; for an event topic)
    qos: Qos
    on_change: bool = False   # out: also at once when what it says changes (PX4 publishes on change)

    @property
    def name(self) -> str:
        """The versioned topic name (PX4's rule above)."""
        v = msgdef.load(self.type).version
        return self.base if v == 0 else f"{self.base}_v{v}"

    def path(self, namespace: str) -> str:
        """The ROS 2 topic name, e.g. /px4_1/fmu/out/vehicle_odometry."""
        ns = f"/{namespace}" if namespace else ""
        return f"{ns}/fmu/{self.direction}/{self.name}"


OUT_QOS = Qos(reliability=BEST_EFFORT, durability=VOLATILE, history=KEEP_LAST, depth=1)
IN_QOS = Qos(reliability=BEST_EFFORT, durability=VOLATILE, history=KEEP_LAST, depth=1)
COMMAND_QOS = Qos(reliability=BEST_EFFORT, durability=VOLATILE, history=KEEP_LAST, depth=10)
# vehicle_command_ack: PX4's dds_topics.yaml publishes it reliable (cc block); so do we, and say so
ACK_QOS = Qos(reliability=RELIABLE, durability=VOLATILE, history=KEEP_LAST, depth=10)

FRAME_HZ = 100.0
STATUS_HZ = 2.0
LAND_HZ = 1.0          # PX4 land_detector: on change and at least once a second
BATTERY_HZ = 1.0       # the MAVLink BATTERY_STATUS-like slow stream; PX4's battery module is faster
HOME_HZ = 0.5          # as the vehicle's HOME_POSITION stream (PX4 publishes home when it is set)
FLAGS_HZ = 1.0         # EKF2 estimator_status_flags: on change and at ~1 Hz
TRIPLET_HZ = 1.0

OUT = (
    Topic("vehicle_odometry", "VehicleOdometry", "out", FRAME_HZ, OUT_QOS),
    Topic("vehicle_attitude", "VehicleAttitude", "out", FRAME_HZ, OUT_QOS),
    Topic("vehicle_local_position", "VehicleLocalPosition", "out", FRAME_HZ, OUT_QOS),
    Topic("vehicle_global_position", "VehicleGlobalPosition", "out", FRAME_HZ, OUT_QOS),
    Topic("sensor_combined", "SensorCombined", "out", FRAME_HZ, OUT_QOS),
    Topic("vehicle_status", "VehicleStatus", "out", STATUS_HZ, OUT_QOS, on_change=True),
    Topic("vehicle_control_mode", "VehicleControlMode", "out", STATUS_HZ, OUT_QOS, on_change=True),
    Topic("failsafe_flags", "FailsafeFlags", "out", STATUS_HZ, OUT_QOS, on_change=True),
    Topic("vehicle_land_detected", "VehicleLandDetected", "out", LAND_HZ, OUT_QOS, on_change=True),
    Topic("battery_status", "BatteryStatus", "out", BATTERY_HZ, OUT_QOS),
    Topic("home_position", "HomePosition", "out", HOME_HZ, OUT_QOS),
    Topic("vehicle_gps_position", "SensorGps", "out", GPS_HZ, OUT_QOS),
    Topic("estimator_status_flags", "EstimatorStatusFlags", "out", FLAGS_HZ, OUT_QOS, on_change=True),
    Topic("position_setpoint_triplet", "PositionSetpointTriplet", "out", TRIPLET_HZ, OUT_QOS, on_change=True),
    Topic("manual_control_setpoint", "ManualControlSetpoint", "out", 0.0, OUT_QOS),
    Topic("vehicle_command_ack", "VehicleCommandAck", "out", 0.0, ACK_QOS),
    Topic("timesync_status", "TimesyncStatus", "out", 0.0, OUT_QOS),
)
IN = (
    Topic("offboard_control_mode", "OffboardControlMode", "in", 0.0, IN_QOS),
    Topic("trajectory_setpoint", "TrajectorySetpoint", "in", 0.0, IN_QOS),
    Topic("vehicle_attitude_setpoint", "VehicleAttitudeSetpoint", "in", 0.0, IN_QOS),
    Topic("vehicle_rates_setpoint", "VehicleRatesSetpoint", "in", 0.0, IN_QOS),
    Topic("vehicle_command", "VehicleCommand", "in", 0.0, COMMAND_QOS),
    Topic("manual_control_input", "ManualControlSetpoint", "in", 0.0, IN_QOS),
)
ALL = OUT + IN
BY_BASE = {t.base: t for t in ALL}


def namespace(instance: int) -> str:
    """PX4 SITL's namespace of vehicle `instance`: '' for 0, px4_I for I >= 1."""
    if instance < 0:
        raise ValueError(f"instance {instance} < 0")
    return "" if instance == 0 else f"px4_{instance}"
