"""Our CDR and type hashes (flightlink/px4zenoh) against rosbags, an implementation nobody on this
project wrote (serialize_cdr / deserialize_cdr / hash_rihs01), for every px4_msgs type we ship."""
import math
import random

import numpy as np
import pytest

from flightlink.px4zenoh import cdr, msgdef, typehash
from flightlink.px4zenoh.topics import ALL

TYPES = sorted({t.type for t in ALL} | {"VehicleCommandAck"} | {"PositionSetpoint"})
NUMPY = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
         "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
         "uint64": np.uint64, "float32": np.float32, "float64": np.float64}


def _value(rng: random.Random, type_name: str):
    """A value of the type that survives its own width exactly (floats: float32-representable)."""
    if type_name == "bool":
        return rng.random() < 0.5
    if type_name.startswith("float"):
        x = rng.uniform(-1e4, 1e4)
        return float(np.float32(x)) if type_name == "float32" else x
    bits = int(type_name.lstrip("uint").lstrip("int") or 8) if type_name not in ("byte", "char") else 8
    if type_name.startswith("u") or type_name in ("byte", "char"):
        return rng.randrange(0, 2 ** bits)
    return rng.randrange(-2 ** (bits - 1), 2 ** (bits - 1))


def sample(name: str, seed: int) -> dict:
    rng = random.Random(f"{name}/{seed}")
    out = {}
    for f in msgdef.load(name).fields:
        if f.nested:
            out[f.name] = sample(f.type, rng.randrange(1 << 30))
            continue
        out[f.name] = (_value(rng, f.type) if f.length is None
                       else tuple(_value(rng, f.type) for _ in range(f.length)))
    return out


def as_rosbags(store, name: str, msg: dict):
    types = {f.name: f for f in msgdef.load(name).fields}
    kwargs = {}
    for k, v in msg.items():
        f = types[k]
        kwargs[k] = as_rosbags(store, f.type, v) if f.nested else (np.array(v, dtype=NUMPY[f.type]) if f.length else v)
    return store.types[f"px4_msgs/msg/{name}"](**kwargs)


def from_rosbags(obj, name: str) -> dict:
    out = {}
    for f in msgdef.load(name).fields:
        v = getattr(obj, f.name)
        if f.nested:
            out[f.name] = from_rosbags(v, f.type)
            continue
        out[f.name] = tuple(x.item() for x in v) if f.length else (v.item() if hasattr(v, "item") else v)
    return out


@pytest.mark.parametrize("name", TYPES)
def test_our_type_hash_is_the_one_rosbags_computes(px4_typestore, name):
    """GIVEN the shipped .msg text WHEN hashed as REP 2011 says THEN rosbags' hash_rihs01 agrees."""
    ours = typehash.of(name)
    assert ours.startswith("RIHS01_") and len(ours) == 7 + 64
    assert ours == px4_typestore.hash_rihs01(f"px4_msgs/msg/{name}")


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("name", TYPES)
def test_our_bytes_are_rosbags_bytes_and_both_decode_each_other(px4_typestore, name, seed):
    """GIVEN a message with a value in every field WHEN we and rosbags serialize it THEN the bytes are
    equal (header, field order, alignment, no trailing padding), and each side decodes the other's."""
    msg = sample(name, seed)
    codec = cdr.codec(name)
    ours = codec.encode(msg)
    theirs = bytes(px4_typestore.serialize_cdr(as_rosbags(px4_typestore, name, msg), f"px4_msgs/msg/{name}"))
    assert ours[:4] == b"\x00\x01\x00\x00"
    assert ours == theirs
    assert len(ours) == codec.size
    assert codec.decode(theirs) == msg
    assert from_rosbags(px4_typestore.deserialize_cdr(ours, f"px4_msgs/msg/{name}"), name) == msg


def test_vehicle_odometry_layout_by_hand():
    """GIVEN VehicleOdometry (u64, u64, u8, f32[3], ...) THEN pose_frame is at byte 4+16, position
    aligned to 4 after it (3 pad bytes), the i8 quality is the last byte: 4 + 114 bytes."""
    c = cdr.codec("VehicleOdometry")
    b = c.encode({"timestamp": 1, "pose_frame": 7, "position": (1.0, 2.0, 3.0), "quality": -1})
    assert len(b) == 118
    assert b[4:12] == (1).to_bytes(8, "little") and b[20] == 7 and b[21:24] == b"\0\0\0"
    assert b[24:28] == np.float32(1.0).tobytes() and b[-1] == 0xFF


@pytest.mark.parametrize("mutate, error", [
    (lambda b: b[:-1], "bytes, expected"),
    (lambda b: b + b"\0" * 4, "bytes, expected"),
    (lambda b: b"\x01\x00" + b[2:], "not CDR_LE"),          # big-endian CDR
    (lambda b: b"", "bytes, expected"),
])
def test_a_bad_payload_is_a_cdr_error(mutate, error):
    c = cdr.codec("TrajectorySetpoint")
    good = c.encode({"position": (0.0, 0.0, -5.0)})
    with pytest.raises(cdr.CdrError, match=error):
        c.decode(mutate(good))


def test_a_bool_that_is_not_0_or_1_is_rejected_and_nan_is_a_value():
    c = cdr.codec("OffboardControlMode")
    b = bytearray(c.encode({"position": True}))
    assert c.decode(bytes(b))["position"] is True
    b[12] = 2                                   # timestamp (8 bytes) after the header, then `position`
    with pytest.raises(cdr.CdrError, match="position: bool"):
        c.decode(bytes(b))
    t = cdr.codec("TrajectorySetpoint")
    assert math.isnan(t.decode(t.encode({"yaw": float("nan")}))["yaw"])


def test_cyclone_padding_to_4_bytes_is_accepted_on_reading():
    """GIVEN a 19-byte OffboardControlMode padded to 20, as CycloneDDS (PX4's serializer) pads THEN it decodes."""
    c = cdr.codec("OffboardControlMode")
    b = c.encode({"position": True})
    assert len(b) == 19 and c.decode(b + b"\0")["position"] is True


@pytest.mark.parametrize("msg, error", [
    ({"positon": (0, 0, 0)}, "unknown field"),
    ({"position": (0.0, 0.0)}, "expected 3 values"),
    ({"timestamp": -1}, "TrajectorySetpoint"),
])
def test_encoding_a_bad_message_names_the_field(msg, error):
    with pytest.raises(cdr.CdrError, match=error):
        cdr.codec("TrajectorySetpoint").encode(msg)


def test_a_msg_with_a_sequence_or_another_packages_type_is_refused_naming_the_line():
    with pytest.raises(msgdef.MsgDefError, match=r"X.msg:2: .*sequences"):
        msgdef.parse("X", "uint64 timestamp\nfloat32[] values\n")
    with pytest.raises(msgdef.MsgDefError, match=r"X.msg:1: type 'geometry_msgs/Point'"):
        msgdef.parse("X", "geometry_msgs/Point p\n")
    with pytest.raises(msgdef.MsgDefError, match=r"X.msg:1: s: arrays of messages"):
        msgdef.parse("X", "PositionSetpoint[3] s\n")


def test_a_nested_message_is_its_fields_in_place_aligned_from_the_header():
    """GIVEN PositionSetpointTriplet (u64 timestamp, then 3 PositionSetpoint, each u64 timestamp, bool,
    u8, 3 f32, 2 f64, ...) THEN `current` starts where `previous` ends, its timestamp aligned to 8
    from the end of the header, and each decodes back to its own dict; the hash names the nested
    type (FIELD_TYPE_NESTED_TYPE) and describes it among the referenced types."""
    c, sp = cdr.codec("PositionSetpointTriplet"), cdr.codec("PositionSetpoint")
    assert msgdef.load("PositionSetpointTriplet").nested == ("PositionSetpoint",)
    one = sp.size - 4                        # PositionSetpoint's own bytes, past its header
    assert one == 88                         # 8 +1+1 +2pad +3*4 +2*8 +4*4 +1 +3pad +4 +1 +3pad +3*4 +1 +3pad +4
    second = 8 + one                         # previous ends here, on an 8-byte boundary: current's timestamp
    b = c.encode({"timestamp": 1, "current": {"timestamp": 7, "lat": 47.5}})
    assert b[4 + second:4 + second + 8] == (7).to_bytes(8, "little")
    assert c.decode(b)["current"]["lat"] == 47.5 and c.decode(b)["previous"] == sp.zero()
    desc = typehash.type_description(msgdef.load("PositionSetpointTriplet"))
    current = desc["type_description"]["fields"][2]
    assert current["type"]["type_id"] == 1 and current["type"]["nested_type_name"] == "px4_msgs/msg/PositionSetpoint"
    assert [d["type_name"] for d in desc["referenced_type_descriptions"]] == ["px4_msgs/msg/PositionSetpoint"]
    with pytest.raises(cdr.CdrError, match=r"PositionSetpointTriplet.current: unknown field"):
        c.encode({"current": {"latitude": 1.0}})
