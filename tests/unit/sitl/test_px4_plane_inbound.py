"""The inbound side of PX4's Zenoh interface (sitl/zenoh/px4_plane.py Px4Plane.apply) on a real
Vehicle, no session: what arrives is queued as the Zenoh callback queues it (topic, key, payload)
and applied as the loop applies it. Bad input is counted, never raised; PX4's offboard and
vehicle_command rules hold."""
from __future__ import annotations

import math
import random

import pytest

from flightlink.px4modes import Mode
from flightlink.px4zenoh import cdr, rmw, topics
from sitl.vehicle.config import load_vehicle_config
from sitl.vehicle.vehicle import Vehicle
from sitl.zenoh.px4_plane import Px4Plane

INSTANCE = 2
NS = topics.namespace(INSTANCE)


def make():
    v = Vehicle(INSTANCE, load_vehicle_config(None), (0.0, 0.0, 0.0), 0.0, engine="python")
    return v, Px4Plane(INSTANCE, v.sysid)


def arrive(plane, base: str, msg: dict | None = None, payload: bytes | None = None, hash_=None):
    t = topics.BY_BASE[base]
    key = rmw.topic_key(0, t.path(NS), t.type)
    if hash_ is not None:
        key = key.rsplit("/", 1)[0] + "/" + hash_
    plane.inbox.append((base, key, payload if payload is not None else cdr.codec(t.type).encode(msg or {})))


def command(plane, cmd: int, *params, target=INSTANCE + 1):
    p = list(params) + [0.0] * (7 - len(params))
    arrive(plane, "vehicle_command", {"command": cmd, "target_system": target, "target_component": 1,
                                      **{f"param{i + 1}": x for i, x in enumerate(p)}})


def test_commands_for_another_vehicle_are_ignored_and_ours_arm():
    """GIVEN arm commands for system 1 (instance 0) and for us (instance 2: system 3) THEN only ours arms."""
    v, plane = make()
    command(plane, 400, 1.0, target=1)
    plane.apply(v)
    assert not v.commander.armed and plane.counters["px4_commands"] == 0
    command(plane, 400, 1.0)
    plane.apply(v)
    assert v.commander.armed and plane.last_ack == (400, 0)
    command(plane, 31000)                           # a command the vehicle does not know
    plane.apply(v)
    assert plane.last_ack == (31000, 3)             # MAV_RESULT_UNSUPPORTED


def test_offboard_needs_the_proof_of_life_and_its_setpoint():
    """GIVEN a trajectory_setpoint without offboard_control_mode THEN it is not flown (counted), Offboard
    refused; WITH the mode (position) and the setpoint THEN Offboard is accepted; WHEN the mode stops
    for more than COM_OF_LOSS_T THEN setpoints are counted unflown and the stream goes stale."""
    v, plane = make()
    sp = {"position": (1.0, 2.0, -3.0), "velocity": (math.nan,) * 3, "acceleration": (math.nan,) * 3,
          "yaw": math.nan, "yawspeed": math.nan}
    arrive(plane, "trajectory_setpoint", sp)
    plane.apply(v)
    assert plane.counters["px4_in_without_ocm"] == 1 and v.last_offboard_s is None
    assert v.set_mode(Mode.OFFBOARD) != 0
    arrive(plane, "offboard_control_mode", {"position": True})
    arrive(plane, "trajectory_setpoint", sp)
    plane.apply(v)
    assert v.offboard_is_position and v.last_offboard_s == v.t
    assert v.set_mode(Mode.OFFBOARD) == 0
    timeout = v.config.commander.offboard_loss_timeout_s
    v.t += timeout + 0.1                           # the proof of life has stopped
    arrive(plane, "trajectory_setpoint", sp)
    plane.apply(v)
    assert plane.counters["px4_in_without_ocm"] == 2 and v.t - v.last_offboard_s > timeout


def test_an_attitude_level_flies_vehicle_attitude_setpoint_not_trajectories():
    v, plane = make()
    arrive(plane, "offboard_control_mode", {"attitude": True})
    arrive(plane, "trajectory_setpoint", {"position": (0.0, 0.0, -1.0)})
    arrive(plane, "vehicle_attitude_setpoint", {"q_d": (1.0, 0.0, 0.0, 0.0), "thrust_body": (0.0, 0.0, -0.5)})
    plane.apply(v)
    assert plane.counters["px4_in_without_ocm"] == 1 and not v.offboard_is_position
    assert v.thrust_sp_n == pytest.approx(0.5 * v.config.thrust.max_thrust_n)
    arrive(plane, "vehicle_attitude_setpoint", {"q_d": (1.0, 0.0, 0.0, 0.0), "thrust_body": (0.0, 0.0, 0.5)})
    plane.apply(v)
    assert plane.counters["px4_in_rejected"] == 1 and v.counters["setpoints_rejected"] == 1


def test_random_bytes_on_every_key_are_counted_never_raised():
    """GIVEN 2000 random payloads (random lengths, and the right length with random bytes) on every
    /fmu/in topic, some on a wrong hash THEN apply never raises and every one is counted once."""
    v, plane = make()
    rng = random.Random(34)
    sent = 0
    for _ in range(2000):
        t = rng.choice(topics.IN)
        size = cdr.codec(t.type).size if rng.random() < 0.5 else rng.randrange(0, 300)
        body = bytes(rng.randrange(256) for _ in range(size))
        if rng.random() < 0.5 and size >= 2:
            body = b"\x00\x01" + body[2:]
        arrive(plane, t.base, payload=body, hash_="RIHS01_" + "ab" * 32 if rng.random() < 0.1 else None)
        sent += 1
        plane.apply(v)
    c = plane.counters
    assert c["px4_in"] + c["px4_in_bad_payload"] + c["px4_in_wrong_hash"] == sent
    assert c["px4_in_wrong_hash"] > 100 and c["px4_in_bad_payload"] > 100 and c["px4_in"] > 100


def test_manual_control_input_flies_as_manual_control_from_a_mavlink_source_only():
    """GIVEN /fmu/in/manual_control_input pitch 0.5, roll -0.25, throttle 0.5, yaw 0.1 from SOURCE_MAVLINK_1
    THEN the vehicle's sticks are MANUAL_CONTROL's x 0.5, y -0.25, z 0.75, r 0.1 and stick loss is watched
    from then; the same from SOURCE_RC (no RC receiver: COM_RC_IN_MODE 1 takes MAVLink), marked invalid,
    or with an axis beyond +-1 is refused and counted, the sticks unchanged."""
    v, plane = make()
    v.step(0.001)
    good = {"valid": True, "data_source": 3, "pitch": 0.5, "roll": -0.25, "throttle": 0.5, "yaw": 0.1}
    for bad in ({"data_source": 1}, {"data_source": 0}, {"valid": False}, {"pitch": 1.5}, {"yaw": math.nan}):
        arrive(plane, "manual_control_input", {**good, **bad})
        plane.apply(v)
        assert v.sticks.t == -math.inf, bad
    assert plane.counters["px4_in_rejected"] == 5
    arrive(plane, "manual_control_input", good)
    plane.apply(v)
    s = v.sticks
    assert (s.x, s.y, s.z) == (0.5, -0.25, 0.75) and s.r == pytest.approx(0.1, abs=1e-8)     # float32 on the wire
    assert s.t == v.t and v.stick_watch.last_s == v.t
