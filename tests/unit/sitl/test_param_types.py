"""The vehicle's parameters have PX4's types (sitl/vehicle/config.py parameter_table) and the PARAM
protocol carries them bytewise as PX4 does (sitl/mav/params.py); pure, no sockets: the replies are
packed into a list."""
from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightlink import param_encoding
from sitl.mav.params import ParamServer
from sitl.vehicle.config import VehicleConfig, parameter_table
from sitl.vehicle.vehicle import Vehicle

pytestmark = pytest.mark.unit

# PX4's own declarations of the names we share with it, and their types:
# src/lib/systemlib/system_params.c PARAM_DEFINE_INT32(SYS_FAILURE_EN, 0) (@boolean);
# src/lib/battery/module.yaml BAT${i}_N_CELLS type: int32, BAT${i}_CAPACITY / _V_CHARGED / _V_EMPTY /
# _R_INTERNAL type: float; src/modules/commander/commander_params.c COM_DISARM_LAND, COM_DISARM_PRFLT,
# COM_OF_LOSS_T: FLOAT; src/modules/navigator/mission_params.c MIS_TAKEOFF_ALT: FLOAT;
# src/modules/mc_pos_control/multicopter_*_params.c MPC_TKO_SPEED, MPC_LAND_SPEED, MPC_XY_VEL_MAX:
# FLOAT; src/modules/simulation/simulator_sih/sih_params.yaml SIH_MASS, SIH_IXX, SIH_IYY, SIH_IZZ,
# SIH_KDV, SIH_L_ROLL: float; src/modules/navigator/geofence_params.c PARAM_DEFINE_INT32(GF_ACTION, 2),
# GF_MAX_HOR_DIST / GF_MAX_VER_DIST FLOAT; mc_pos_control's MPC_*, navigator's NAV_ACC_RAD,
# NAV_MC_ALT_RAD, RTL_RETURN_ALT / RTL_DESCEND_ALT / RTL_LAND_DELAY, MC_ORBIT_RAD_MAX: FLOAT;
# src/modules/commander/commander_params.c PARAM_DEFINE_INT32(NAV_RCL_ACT, 2), (COM_RCL_EXCEPT, 0),
# (COM_RC_IN_MODE, 3); PARAM_DEFINE_FLOAT(COM_RC_LOSS_T, 0.5f), (COM_FAIL_ACT_T, 5.f); src/modules/ekf2's
# EKF2_HGT_REF type: enum (INT32), default 1.
PX4_TYPES = {"SYS_FAILURE_EN": "INT32", "BAT1_N_CELLS": "INT32", "GF_ACTION": "INT32", "NAV_RCL_ACT": "INT32",
             "COM_RCL_EXCEPT": "INT32", "COM_RC_IN_MODE": "INT32", "COM_RC_LOSS_T": "REAL32", "COM_FAIL_ACT_T": "REAL32",
             "EKF2_HGT_REF": "INT32",
             **{n: "REAL32" for n in ("BAT1_CAPACITY", "BAT1_V_CHARGED", "BAT1_V_EMPTY", "BAT1_R_INTERNAL",
                                      "COM_DISARM_LAND", "COM_DISARM_PRFLT", "COM_OF_LOSS_T", "MIS_TAKEOFF_ALT",
                                      "MPC_TKO_SPEED", "MPC_LAND_SPEED", "MPC_XY_VEL_MAX", "SIH_MASS", "SIH_IXX",
                                      "SIH_IYY", "SIH_IZZ", "SIH_KDV", "SIH_L_ROLL", "GF_MAX_HOR_DIST",
                                      "GF_MAX_VER_DIST", "MPC_XY_CRUISE", "MPC_ACC_HOR", "MPC_JERK_AUTO",
                                      "MPC_TILTMAX_AIR", "NAV_ACC_RAD", "RTL_RETURN_ALT", "MC_ORBIT_RAD_MAX")}}


class Replies:
    """A link for ParamServer: packs with pymavlink, keeps what it would send."""

    def __init__(self):
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.sent = []

    def send(self, msg):
        self.sent.append(self.mav.parse_char(msg.pack(self.mav)))     # through the wire format and back


def test_shared_names_have_px4s_types_and_ours_follow_their_declaration():
    rows = {name: spec for name, _, spec in parameter_table(VehicleConfig())}
    ours = {name: "INT32" if spec.integer else "REAL32" for name, spec in rows.items()}
    assert {n: ours[n] for n in PX4_TYPES} == PX4_TYPES
    # every other integer one is a boolean switch of ours, INT32 as PX4 gives its booleans
    assert {n for n, t in ours.items() if t == "INT32"} - set(PX4_TYPES) == {"SIM_MIXER_EN", "STT_ATT_FF"}
    assert all(rows[n].kind is bool for n in ("SIM_MIXER_EN", "STT_ATT_FF", "SYS_FAILURE_EN"))


def test_int32_values_are_sent_and_set_bytewise_and_a_type_mismatch_is_ignored():
    """GIVEN a vehicle's parameter server
    WHEN SYS_FAILURE_EN (PX4 SITL's default 1) is read, set to 0 as INT32 (bytes 00 00 00 00), then
         set as REAL32 1.0
    THEN it is served as INT32 with its int bytes; the INT32 set applies (the config's bool is False),
         the REAL32 one is ignored and counted, unanswered (PX4's "param types mismatch")"""
    v = Vehicle(0, VehicleConfig(), engine="python")
    server, link = ParamServer(v), Replies()
    index = [r[0] for r in server.table()].index("SYS_FAILURE_EN")
    server.request_read(link, mavlink.MAVLink_param_request_read_message(1, 1, b"", index))
    first = link.sent[-1]
    assert (first.param_id, first.param_type) == ("SYS_FAILURE_EN", mavlink.MAV_PARAM_TYPE_INT32)
    assert struct.pack("<f", first.param_value) == struct.pack("<i", 1)
    wire, kind = param_encoding.encode(0, integer=True)
    server.set(link, mavlink.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", wire, kind), lambda name: None)
    assert v.config.commander.failure_injection is False
    assert struct.pack("<f", link.sent[-1].param_value) == bytes(4)
    n = len(link.sent)
    server.set(link, mavlink.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", 1.0, mavlink.MAV_PARAM_TYPE_REAL32),
               lambda name: None)
    assert len(link.sent) == n and server.type_mismatch == 1 and v.config.commander.failure_injection is False
    # an INT32 out of range is refused as a REAL32 one is: the value in force is answered
    wire, kind = param_encoding.encode(15, integer=True)
    server.set(link, mavlink.MAVLink_param_set_message(1, 1, b"BAT1_N_CELLS", wire, kind), lambda name: None)
    assert param_encoding.decode(link.sent[-1].param_value, link.sent[-1].param_type) == 4
    assert any("BAT1_N_CELLS refused" in text for _, text in v.texts)
