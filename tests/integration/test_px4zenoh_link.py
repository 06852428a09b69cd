"""The agent's link over PX4's Zenoh interface (fleet/live/agent/px4zenoh_io.py) against a stand-in
vehicle that puts what PX4's zenoh module puts, encoded by rosbags (nobody on this project wrote
it), on a real loopback router: which estimate each sample makes, frames worked by hand, bad input
counted, commands out and their acks in."""
import math
import time

import numpy as np
import pytest

from fleet.live.agent.px4zenoh_io import AGENT_SYSID, Px4ZenohLink
from fleet.live.agent.setpoint import AttitudeTarget
from flightlink import zsession
from px4_zenoh_helpers import cdr, key
from waiting import wait_for

pytestmark = pytest.mark.integration
G = 9.80665
YAW_90 = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))     # NED<-FRD: nose East


@pytest.fixture
def wired(ports, px4_typestore):
    router = zsession.open_router(ports.router)
    vehicle = zsession.open_client(ports.router)
    agent = zsession.open_client(ports.router)
    inst = ports.instance(1)
    link = Px4ZenohLink(inst, agent, G)
    try:
        yield link, vehicle, inst, px4_typestore
    finally:
        link.close()
        for s in (agent, vehicle, router):
            s.close()


def put(session, store, inst, topic, type_name, payload=None, **values):
    session.put(key(store, 0, inst, "out", topic), payload if payload is not None else cdr(store, type_name, **values))


def odometry(store, t_us, vel_ned):
    return cdr(store, "VehicleOdometry", timestamp=t_us, timestamp_sample=t_us, pose_frame=1,
               position=[1.0, 2.0, -3.0], q=list(YAW_90), velocity_frame=1, velocity=list(vel_ned),
               angular_velocity=[0.0, 0.0, 0.0])


def combined(store, t_us, force_frd):
    return cdr(store, "SensorCombined", timestamp=t_us, accelerometer_m_s2=list(force_frd))


def poll_until(link, n, timeout=10.0):
    got, end = [], time.monotonic() + timeout
    while len(got) < n and time.monotonic() < end:
        got += link.poll()
        time.sleep(0.01)
    return got


def test_each_odometry_gets_its_own_instants_accelerometer_in_either_order(wired):
    """GIVEN the link, linked (status and home came) WHEN frame 10 ms comes odometry first and
    frame 20 ms sensor_combined first, then frame 20's odometry again (a repeat) and a payload
    that does not decode THEN two estimates, each with the specific force of its own instant (nose
    East: FRD x forward is ENU x, FRD y right is ENU -y), the NED velocity in ENU whatever the
    attitude, the repeat dropped and the bad payload counted."""
    link, vehicle, inst, store = wired
    st = cdr(store, "VehicleStatus", arming_state=2, nav_state=14)
    home = cdr(store, "HomePosition", alt=488.0, valid_alt=True)

    def linked():
        put(vehicle, store, inst, "vehicle_status", "VehicleStatus", st)
        put(vehicle, store, inst, "home_position", "HomePosition", home)
        put(vehicle, store, inst, "vehicle_odometry", "VehicleOdometry", odometry(store, 0, (0, 0, 0)))
        put(vehicle, store, inst, "sensor_combined", "SensorCombined", combined(store, 0, (0, 0, -G)))
        link.poll()
        return link.ready
    wait_for("the link to hear the vehicle", linked, 10.0, 0.1)
    assert link.armed and link.mode == "OFFBOARD" and link.home_alt_m == 488.0
    link.poll()
    time.sleep(0.2)
    link.poll()                     # the warm-up's samples gone
    put(vehicle, store, inst, "vehicle_odometry", "VehicleOdometry", odometry(store, 10_000, (1.0, 2.0, -0.5)))
    put(vehicle, store, inst, "sensor_combined", "SensorCombined", combined(store, 10_000, (1.0, 0.0, -G)))
    put(vehicle, store, inst, "sensor_combined", "SensorCombined", combined(store, 20_000, (0.0, 2.0, -G)))
    put(vehicle, store, inst, "vehicle_odometry", "VehicleOdometry", odometry(store, 20_000, (1.0, 2.0, -0.5)))
    put(vehicle, store, inst, "vehicle_odometry", "VehicleOdometry", odometry(store, 20_000, (1.0, 2.0, -0.5)))
    put(vehicle, store, inst, "vehicle_odometry", "VehicleOdometry", b"\x00\x01\x00\x00\x01\x02")
    bad_before = link.counters["bad"]
    est = poll_until(link, 2)
    time.sleep(0.3)
    est += link.poll()
    assert [e.sim_time_s for e in est] == [0.01, 0.02]
    assert np.allclose(est[0].acc, (1.0, 0.0, 0.0), atol=1e-5), est[0].acc      # forward = East
    assert np.allclose(est[1].acc, (0.0, -2.0, 0.0), atol=1e-5), est[1].acc     # right of East = South
    for e in est:
        assert np.allclose((e.chi[1], e.chi[3], e.chi[5]), (2.0, 1.0, 0.5), atol=1e-6), e.chi
        assert np.allclose((e.chi[0], e.chi[2], e.chi[4]), (2.0, 1.0, 3.0), atol=1e-6)
    assert link.counters["bad"] == bad_before + 1


def test_commands_go_to_this_vehicle_and_its_ack_is_read(wired):
    """GIVEN the link WHEN it arms (MAV_CMD_COMPONENT_ARM_DISARM) THEN a vehicle_command for system
    I+1 from the companion's ids, rosbags-decoded, goes on /fmu/in; the vehicle's ack to the
    companion is read as the command's result, and one to another sender is not."""
    link, vehicle, inst, store = wired
    got = []
    vehicle.declare_subscriber(key(store, 0, inst, "in", "vehicle_command"),
                               lambda s: got.append(store.deserialize_cdr(s.payload.to_bytes(),
                                                                          "px4_msgs/msg/VehicleCommand")))
    wait_for("the command to reach the vehicle", lambda: link.command_long(400, 1.0) or got, 10.0, 0.2)
    c = got[-1]
    assert (c.command, c.target_system, c.target_component, c.source_system, c.source_component) == \
        (400, inst + 1, 1, AGENT_SYSID, 191) and c.param1 == 1.0 and c.from_external
    put(vehicle, store, inst, "vehicle_command_ack", "VehicleCommandAck", command=400, result=4, target_system=7)
    put(vehicle, store, inst, "vehicle_command_ack", "VehicleCommandAck", command=400, result=0,
        target_system=AGENT_SYSID)
    wait_for("the ack", lambda: link.poll() or 400 in link.acks, 10.0, 0.05)
    assert link.acks[400] == 0


def test_real_time_setpoints_carry_their_instant_to_the_us_and_never_step_back(wired):
    """GIVEN the link and the vehicle's subscription to /fmu/in/vehicle_attitude_setpoint WHEN real-time
    setpoints go for the vehicle's instants 10.798973 s, 10.793783 s (the agent's estimate of the
    vehicle's clock stepped back 5 ms) and 10.808651 s THEN the vehicle reads the first and the last,
    rosbags-decoded, with their stamps to the us (the vehicle differentiates q_d along them: whole ms
    were up to 10 % off a 10 ms step), and not the one that stepped back, which is counted: placed
    after the newer one it flipped the sign of the vehicle's fitted rates. A vehicle clock that
    restarted (a stamp far back) is followed."""
    link, vehicle, inst, store = wired
    got = []
    vehicle.declare_subscriber(key(store, 0, inst, "in", "vehicle_attitude_setpoint"),
                               lambda s: got.append(store.deserialize_cdr(s.payload.to_bytes(),
                                                                          "px4_msgs/msg/VehicleAttitudeSetpoint")))
    target = AttitudeTarget(YAW_90, (0.0, 0.0, 0.0), 0.6, 7)
    warm = iter(range(1_000_000, 2_000_000, 10_000))
    wait_for("a setpoint to reach the vehicle", lambda: (lambda t: link.attitude_target(target, t // 1000, t))(
        next(warm)) or got, 10.0, 0.05)
    sent = link.counters["setpoints"]
    for t_us in (10_798_973, 10_793_783, 10_808_651, 250_000):
        link.attitude_target(target, t_us // 1000, t_us)
    wait_for("the vehicle to read the restarted clock's setpoint", lambda: got[-1].timestamp == 250_000, 10.0, 0.05)
    assert [m.timestamp for m in got if not 1_000_000 <= m.timestamp < 2_000_000] == [10_798_973, 10_808_651, 250_000]
    assert link.counters["out_of_order"] == 1 and link.counters["setpoints"] == sent + 3
    assert np.allclose(got[-1].q_d, YAW_90) and np.allclose(got[-1].thrust_body, (0.0, 0.0, -0.6))
