"""flightlink/mcap_log.py's encoding, checked against two others: the payloads a topic at a time
(numpy) are byte for byte cdr.Codec's one message at a time, and the formation's own type, as
its .msg text says, is decoded by rosbags (nobody's on this project) to the values written."""
from __future__ import annotations

import math

import numpy as np
import pytest

from flightlink import mcap_log
from flightlink.px4zenoh import cdr, msgdef

pytestmark = pytest.mark.unit


def pyulog_columns(rows: list[dict]) -> dict:
    """rows as pyulog's data dict: one numpy column per field, arrays as name[k]."""
    cols: dict = {}
    for r in rows:
        for k, v in r.items():
            if isinstance(v, tuple):
                for j, x in enumerate(v):
                    cols.setdefault(f"{k}[{j}]", []).append(x)
            else:
                cols.setdefault(k, []).append(v)
    return {k: np.array(v) for k, v in cols.items()}


@pytest.mark.parametrize("type_name,rows", [
    ("VehicleLocalPosition", [{"timestamp": 1_000_000 + 10_000 * k, "timestamp_sample": 999_000 + k, "xy_valid": True,
                               "z_valid": k % 2 == 0, "x": 0.5 * k, "y": -1.25, "z": -2.0 - k, "vx": 1e-3 * k,
                               "heading": 0.3} for k in range(5)]),
    ("VehicleStatus", [{"timestamp": 7, "arming_state": 2, "nav_state": 14, "failsafe": False, "system_id": 3}]),
    ("VehicleAttitudeSetpoint", [{"timestamp": 42, "q_d": (0.9, 0.1, -0.2, 0.3), "thrust_body": (0.0, 0.0, -0.41)}]),
])
def test_a_topic_at_a_time_is_byte_for_byte_one_message_at_a_time(type_name, rows):
    """GIVEN ULog-like columns (a field the log lacks is zero) WHEN encoded with numpy THEN each
    payload is what cdr.Codec encodes for that message (alignment, bools, arrays, uint64s)."""
    d = msgdef.load(type_name)
    got = mcap_log.encode_all(d, pyulog_columns(rows), len(rows))
    want = [cdr.codec(type_name).encode({k: (bool(v) if isinstance(v, (bool, np.bool_)) else v) for k, v in r.items()})
            for r in rows]
    assert got == want


def test_formation_status_decodes_with_rosbags_to_what_was_written():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    text = mcap_log.formation_status_msg()
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(text, mcap_log.OWN_TYPE))
    row = {"timestamp": 123_456, "mission_time_s": 2.5, "error_enu_m": (0.001, -0.002, 0.0005), "error_norm_m": 0.0023,
           "offset_enu_m": (-1.0, 1.0, 0.0), "reference_enu_m": (3.0, 4.0, 2.0), "leader_latency_ms": math.nan,
           "phase": 2, "role": 2}
    payload = mcap_log.encode_all(msgdef.parse("FormationStatus", text), pyulog_columns([row]), 1)[0]
    m = store.deserialize_cdr(payload, mcap_log.OWN_TYPE)
    assert m.timestamp == 123_456 and m.phase == 2 and m.role == 2 and math.isnan(m.leader_latency_ms)
    assert np.allclose(m.error_enu_m, row["error_enu_m"]) and np.allclose(m.reference_enu_m, row["reference_enu_m"])
    assert m.mission_time_s == 2.5
