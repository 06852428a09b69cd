"""`sitl` over real UDP MAVLink on loopback, as PX4 SITL clients use it: commands, takeoff and land,
offboard control and its failsafe, parameters, and commands addressed to system 0.

Every test flies its own vehicle on its own instance numbers and ports (the `ports` fixture); the
GCS link sends to the test's `ports.gcs_port`, never to 14550. What the vehicle does is measured
in its own time, the stamps its telemetry carries (tests/mavclient.py): a slow or frozen host
changes how long a test takes, never what it sees. Wall-clock numbers below are timeouts only.
"""
import math
import struct
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from mavclient import NAN
from sitl_helpers import (
    COM_OF_LOSS_T,
    HOLD_MODE,
    HOVER,
    LAND_MODE,
    MS,
    OFFBOARD,
    POSCTL,
    RATE_TOL,
    STEP_S,
    TAKEOFF_MODE,
    fetch_params,
)


def test_takeoff_hold_land_with_telemetry_consistent_in_ned(vehicle):
    # GIVEN a vehicle spawned at ENU (3, 4, 0) facing 30 deg (ENU) from East
    inst, _, c = vehicle("--spawn", "3,4,0,30")
    lp = c.wait("LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.z) == pytest.approx((4.0, 3.0, 0.0), abs=1e-4)     # N = y, E = x
    assert math.degrees(c.wait("ATTITUDE").yaw) == pytest.approx(60.0, abs=0.01)  # 90 - 30
    home = c.wait("HOME_POSITION")
    assert (home.x, home.y) == pytest.approx((4.0, 3.0))
    assert c.wait("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    # WHEN armed and told to take off (default MIS_TAKEOFF_ALT 2.5 m)
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED
    assert c.wait("HEARTBEAT", 10, lambda m: m.base_mode & 128).system_status == mavlink.MAV_STATE_ACTIVE
    assert c.takeoff() == mavlink.MAV_RESULT_ACCEPTED
    assert c.wait("HEARTBEAT", 10, lambda m: m.custom_mode == TAKEOFF_MODE)
    c.wait_text("Takeoff complete", 30)
    c.pump_vehicle(1.0)
    # THEN every stream tells the same story, in NED/FRD
    lp, gp = c.last["LOCAL_POSITION_NED"], c.last["GLOBAL_POSITION_INT"]
    assert (lp.x, lp.y, lp.z) == pytest.approx((4.0, 3.0, -2.5), abs=0.02)
    assert gp.relative_alt == pytest.approx(2500, abs=20) and gp.alt == pytest.approx(488000 + 2500, abs=20)
    assert gp.lat == pytest.approx(473977420 + 4.0 / 6371000 * 180 / math.pi * 1e7, abs=2)
    imu = c.last["HIGHRES_IMU"]
    assert (imu.xacc, imu.yacc, imu.zacc) == pytest.approx((0.0, 0.0, -9.806), abs=0.02)   # hover, FRD
    odo = c.last["ODOMETRY"]
    assert (odo.x, odo.y, odo.z) == pytest.approx((lp.x, lp.y, lp.z), abs=0.05)
    att, q = c.last["ATTITUDE"], c.last["ATTITUDE_QUATERNION"]
    assert 2 * math.atan2(q.q4, q.q1) == pytest.approx(att.yaw, abs=1e-3)
    assert c.last["EXTENDED_SYS_STATE"].landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    assert c.last["HEARTBEAT"].custom_mode == HOLD_MODE
    # AND lands and disarms by itself COM_DISARM_LAND (2 s) after touching down, in vehicle time
    # (landed state and position at 1 kHz: each instant to the step)
    assert c.land() == mavlink.MAV_RESULT_ACCEPTED
    assert c.set_interval(mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1000) == 0
    assert c.set_interval(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1000) == 0
    mark = len(c.log)
    c.wait("HEARTBEAT", 60, lambda m: not m.base_mode & 128, since=mark)
    t_disarmed = c.bracket(c.found_index)
    c.wait("EXTENDED_SYS_STATE", 1, lambda m: m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND, since=mark)
    t_landed = c.bracket(c.found_index)
    assert any("Landing detected, disarmed" in t for t in c.texts)
    assert 2.0 - MS <= t_disarmed[0] - t_landed[1] and t_disarmed[1] - t_landed[0] <= 2.0 + 5 * STEP_S, \
        f"disarmed {t_disarmed} s after landing {t_landed} s (vehicle time), expected COM_DISARM_LAND 2 s"
    lp = c.wait("LOCAL_POSITION_NED")
    assert lp.z == pytest.approx(0.0, abs=1e-6)


def test_offboard_attitude_roll_right_moves_east_when_facing_north(vehicle):
    # GIVEN a vehicle facing North (ENU yaw 90 deg), disarmed on the ground
    inst, _, c = vehicle("--spawn", "0,0,0,90")
    # OFFBOARD needs a fresh setpoint first (PX4's rule)
    assert c.set_mode(OFFBOARD) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    # WHEN, just after a 1 Hz HEARTBEAT, a setpoint and then OFFBOARD arrive
    c.wait("HEARTBEAT")
    t_beat = c.stamp_before(c.found_index)        # that beat was sent at or after this vehicle time
    c.attitude_target(thrust=HOVER + 0.1)
    assert c.set_mode(OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    # THEN the next HEARTBEAT shows OFFBOARD, and it is not the next 1 Hz beat (due 1 s after the last)
    hb, i = c.next_after_ack("HEARTBEAT")
    assert hb.custom_mode == OFFBOARD << 16 and hb.base_mode == 17
    t_hb = c.stamp_after(i)
    assert t_hb < t_beat + 1.0 - MS, f"the OFFBOARD heartbeat came at {t_hb:.3f} s, the 1 Hz beat at {t_beat:.3f} s"
    # AND armed on offboard attitude setpoints it climbs clear of the ground (0.5 m)
    assert c.arm() == mavlink.MAV_RESULT_ACCEPTED
    end = time.monotonic() + 60.0
    while time.monotonic() < end:
        c.attitude_target(thrust=HOVER + 0.1)
        c.pump(0.02)
        if c.last.get("LOCAL_POSITION_NED") is not None and c.last["LOCAL_POSITION_NED"].z < -0.5:
            break
    assert c.last["LOCAL_POSITION_NED"].z < -0.5
    # WHEN rolled 10 deg right (FRD), yaw north (NED yaw 0): q = (cos 5deg, sin 5deg, 0, 0), for 1.5 s
    # of vehicle time
    r = math.radians(10) / 2
    t0 = c.vt
    end = time.monotonic() + 60.0
    while time.monotonic() < end and c.vt - t0 < 1.5:
        c.attitude_target(q=(math.cos(r), math.sin(r), 0, 0), thrust=HOVER / math.cos(2 * r))
        c.pump(0.02)
    assert c.vt - t0 >= 1.5
    # THEN it rolled right and accelerates East (+y in NED) without moving North
    att, lp = c.last["ATTITUDE"], c.last["LOCAL_POSITION_NED"]
    assert math.degrees(att.roll) == pytest.approx(10.0, abs=0.5)
    assert lp.vy > 1.0 and abs(lp.vx) < 0.1
    tgt = c.last["ATTITUDE_TARGET"]
    assert tgt.q[1] == pytest.approx(math.sin(r), abs=1e-3)


def test_offboard_loss_failsafe_holds_then_lands(vehicle):
    """GIVEN a vehicle flying OFFBOARD on position setpoints at 3 m, COM_OBL_LAND_T = 2 s
    WHEN the setpoints stop (the vehicle time of the last one is known exactly: a TIMESYNC
         request rides in its datagram)
    THEN COM_OF_LOSS_T (1 s) of vehicle time later it holds where it is, says why in a STATUSTEXT
         and announces Hold with a CRITICAL HEARTBEAT at once (not at the next 1 Hz beat)
    AND COM_OBL_LAND_T (2 s) after that it lands"""
    inst, _, c = vehicle()
    assert c.set_param("COM_OBL_LAND_T", 2.0).param_value == 2.0
    assert c.arm() == 0 and c.takeoff() == 0
    c.wait_text("Takeoff complete", 30)
    # HIGHRES_IMU at 1 kHz: a stamp every physics step, so each event's instant is known to the step
    assert c.set_interval(mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 1000) == 0
    c.position_target(0.0, 0.0, -3.0)
    assert c.set_mode(OFFBOARD) == 0
    t_end = c.vt + 3.0
    end = time.monotonic() + 60.0
    while c.vt < t_end and time.monotonic() < end:
        c.position_target(0.0, 0.0, -3.0)
        c.pump(0.02)
    assert c.last["HEARTBEAT"].custom_mode == OFFBOARD << 16
    assert c.last["LOCAL_POSITION_NED"].z == pytest.approx(-3.0, abs=0.05)
    # WHEN the setpoints stop
    t_sp = c.send_with_clock(c.position_target_msg(0.0, 0.0, -3.0))
    hb = c.wait("HEARTBEAT", 30, lambda m: m.custom_mode == HOLD_MODE)
    i_hold = c.found_index
    lo, hi = c.bracket(i_hold)
    # THEN Hold COM_OF_LOSS_T after the last setpoint, in vehicle time, to the step
    print(f"hold at {lo - t_sp:.4f}..{hi - t_sp:.4f} s of vehicle time after the last setpoint")
    assert COM_OF_LOSS_T - MS <= lo - t_sp and hi - t_sp <= COM_OF_LOSS_T + 5 * STEP_S, \
        f"Hold between {lo - t_sp:.4f} and {hi - t_sp:.4f} s after the last setpoint, expected {COM_OF_LOSS_T} s"
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL
    texts = [(i, m.text) for i, (_, m) in enumerate(c.log) if m.get_type() == "STATUSTEXT"]
    lost = [i for i, t in texts if "offboard control lost" in t]
    assert lost and lost[0] < i_hold, "the STATUSTEXT saying why comes with (before) the Hold heartbeat"
    # AND it holds where it was
    z_hold = c.wait("LOCAL_POSITION_NED", since=i_hold).z
    assert z_hold == pytest.approx(-3.0, abs=0.05)
    # AND after COM_OBL_LAND_T (2 s) it lands
    c.wait("HEARTBEAT", 30, lambda m: m.custom_mode == LAND_MODE, since=i_hold)
    land_lo, land_hi = c.bracket(c.found_index)
    assert 2.0 - 3 * STEP_S <= land_lo - hi and land_hi - lo <= 2.0 + 5 * STEP_S, \
        f"Land {land_lo - hi:.4f}..{land_hi - lo:.4f} s after Hold, expected COM_OBL_LAND_T 2 s"
    assert c.last["LOCAL_POSITION_NED"].z == pytest.approx(z_hold, abs=0.05)     # held there until then
    c.wait_text("Failsafe: landing", 5)


def test_parameters_list_read_set_and_refuse(vehicle):
    inst, _, c = vehicle()
    values = fetch_params(c, inst + 1)
    count = len(values)
    assert count > 40
    names = {m.param_id: m.param_value for m in values.values()}
    assert names["SIH_MASS"] == 1.0 and names["SIH_IXX"] == pytest.approx(2.3e-3)
    assert names["COM_OF_LOSS_T"] == 1.0 and names["STT_K7"] == 5.0 and names["SR1_ATT"] == 100.0
    # PX4's types: INT32 for its integer and boolean parameters, bytewise in the float field
    ints = {m.param_id for m in values.values() if m.param_type == mavlink.MAV_PARAM_TYPE_INT32}
    assert ints == {"SYS_FAILURE_EN", "BAT1_N_CELLS", "GF_ACTION", "SIM_MIXER_EN", "STT_ATT_FF", "NAV_RCL_ACT",
                    "COM_RCL_EXCEPT", "COM_RC_IN_MODE", "EKF2_HGT_REF"}
    assert {m.param_type for m in values.values() if m.param_id not in ints} == {mavlink.MAV_PARAM_TYPE_REAL32}
    assert struct.pack("<f", names["BAT1_N_CELLS"]) == struct.pack("<i", 4)
    assert struct.pack("<f", names["COM_RC_IN_MODE"]) == struct.pack("<i", 1)       # PX4 SITL's rcS default
    c.send(c.mav.param_request_read_encode(inst + 1, 1, b"SIH_IZZ", -1))
    assert c.wait("PARAM_VALUE", 10, lambda m: m.param_id == "SIH_IZZ").param_value == pytest.approx(5.09e-3)
    c.send(c.mav.param_request_read_encode(inst + 1, 1, b"", 3))
    assert c.wait("PARAM_VALUE", 10, lambda m: m.param_index == 3).param_id == values[3].param_id
    # out of range: refused, old value kept, STATUSTEXT says why
    assert c.set_param("SIH_MASS", -3.0).param_value == 1.0
    c.wait_text("SIH_MASS refused", 10)
    # in range: applied, and it changes what the vehicle does
    assert c.set_param("MIS_TAKEOFF_ALT", 4.0).param_value == 4.0
    assert c.set_param("SR1_ATT", 20.0).param_value == 20.0
    assert c.rate_hz("ATTITUDE", 2.0) == pytest.approx(20.0, rel=RATE_TOL)
    assert c.arm() == 0 and c.takeoff() == 0
    c.wait_text("Takeoff complete", 30)
    assert c.wait("LOCAL_POSITION_NED").z == pytest.approx(-4.0, abs=0.05)


def test_commands_addressed_to_system_0_are_ignored(vehicle):
    """GIVEN a vehicle on the ground, disarmed, in Hold
    WHEN commands addressed to system 0 (broadcast) arrive: arm, arm forced, take off, set mode,
         as COMMAND_LONG and COMMAND_INT, and a PARAM_SET
    THEN none is answered or executed (PX4 ignores them): no ACK (or PARAM_VALUE) before the ACK
         of a later command to our system id, still disarmed in Hold, the parameter unchanged
    AND the two PX4 lets target 0 (REQUEST_AUTOPILOT_CAPABILITIES, REQUEST_PROTOCOL_VERSION) are
        answered, and offboard setpoints addressed to 0 are taken"""
    inst, _, c = vehicle()
    m = c.mav
    ignored = [
        m.command_long_encode(0, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, NAN, 0, 0, 0, 0, 0),
        m.command_long_encode(0, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0),
        m.command_long_encode(0, 0, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, NAN, NAN, NAN, NAN),
        m.command_long_encode(0, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, POSCTL, 0, 0, 0, 0, 0),
        m.command_int_encode(0, 1, 0, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 1, 21196, 0, 0, 0, 0, 0),
        m.command_int_encode(0, 1, 0, mavlink.MAV_CMD_DO_SET_MODE, 0, 0, 1, POSCTL, 0, 0, 0, 0, 0),
    ]
    param_to_0 = m.param_set_encode(0, 1, b"MIS_TAKEOFF_ALT", 7.0, mavlink.MAV_PARAM_TYPE_REAL32)
    mark = len(c.log)
    answered = c.unanswered(*ignored, param_to_0)
    assert answered == [], f"commands to system 0 were answered: {[(a.command, a.result) for a in answered]}"
    assert c.count_between("PARAM_VALUE", mark) == 0, "a PARAM_SET to system 0 was answered"
    hb = c.wait("HEARTBEAT", since=c.ack_index)
    assert not hb.base_mode & 128 and hb.custom_mode == HOLD_MODE, "a command to system 0 was executed"
    assert not any("Armed" in t or "Takeoff" in t for t in c.texts), c.texts
    # the exceptions PX4 makes
    for cmd in (mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION):
        assert c.command(cmd, 1, target=0) is not None, f"command {cmd} to system 0 got no answer"
    assert c.last["AUTOPILOT_VERSION"].capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    c.send(c.mav.param_request_read_encode(inst + 1, 1, b"MIS_TAKEOFF_ALT", -1))
    assert c.wait("PARAM_VALUE", 10, lambda v: v.param_id == "MIS_TAKEOFF_ALT").param_value == 2.5
    c.attitude_target(thrust=HOVER, target=0)
    assert c.set_mode(OFFBOARD) == 0, "a setpoint addressed to system 0 did not count as fresh"
