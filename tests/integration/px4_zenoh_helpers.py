"""What the tests of PX4's Zenoh interface (test_px4_zenoh.py) do as a ROS 2 node on rmw_zenoh would,
with nothing of the vehicle's code: keys built from rosbags' hash_rihs01, payloads decoded and
encoded with rosbags (the `px4_typestore` fixture, tests/conftest.py), the attachment read with
zenoh-ext's deserializer (the one rmw_zenoh_cpp uses), liveliness tokens listed with a liveliness
query as rmw_zenoh's graph cache does at start. The PX4 rules the tests check against are written
out here again on purpose (namespace px4_I for I >= 1, `_vN` for MESSAGE_VERSION N > 0)."""
from __future__ import annotations

import threading

import numpy as np
import zenoh
from zenoh.ext import Int64, z_deserialize

VERSIONS = {"vehicle_status": 1, "vehicle_local_position": 1, "vehicle_attitude_setpoint": 1, "battery_status": 1,
            "home_position": 1}


TYPES = {"vehicle_gps_position": "SensorGps", "manual_control_input": "ManualControlSetpoint"}   # dds_topics.yaml


def ros_type(topic: str) -> str:
    return TYPES.get(topic) or "".join(p.capitalize() for p in topic.split("_"))


def key(store, domain: int, instance: int, direction: str, topic: str, hash_override: str | None = None) -> str:
    ns = "" if instance == 0 else f"px4_{instance}/"
    name = topic + (f"_v{VERSIONS[topic]}" if topic in VERSIONS else "")
    t = ros_type(topic)
    h = hash_override or store.hash_rihs01(f"px4_msgs/msg/{t}")
    return f"{domain}/{ns}fmu/{direction}/{name}/px4_msgs::msg::dds_::{t}_/{h}"


NUMPY = {"float32": np.float32, "float64": np.float64, "uint8": np.uint8, "int8": np.int8, "bool": np.bool_,
         "uint16": np.uint16, "uint32": np.uint32, "uint64": np.uint64}


def ros_msg(store, type_name: str, **values):
    """A px4_msgs message as rosbags builds it: every field zero unless given (arrays as numpy)."""
    cls = store.types[f"px4_msgs/msg/{type_name}"]
    kwargs = {}
    for name, (_node, spec) in store.fielddefs[f"px4_msgs/msg/{type_name}"][1]:
        given = values.get(name)
        if isinstance(spec[0], tuple):                 # an array: ((BASE, (type, 0)), length)
            base, n = spec[0][1][0], spec[1]
            kwargs[name] = np.array(given if given is not None else [0] * n, dtype=NUMPY[base])
        else:
            kwargs[name] = given if given is not None else (False if spec[0] == "bool" else 0)
    return cls(**kwargs)


def cdr(store, type_name: str, **values) -> bytes:
    return bytes(store.serialize_cdr(ros_msg(store, type_name, **values), f"px4_msgs/msg/{type_name}"))


class Listener:
    """Samples on the vehicle's /fmu/out keys: (message decoded by rosbags, attachment tuple, length
    of the attachment). The callback only keeps the bytes, decoded when asked for: rosbags' decoding
    of ~800 samples a second in Zenoh's callback thread held the session's reading back on a loaded
    host, and the vehicle's best-effort publishers (DROP) then lost samples to this test's own pace."""

    def __init__(self, session: zenoh.Session, store, domain: int, instance: int, topics):
        self.store, self.lock = store, threading.Lock()
        self.raw = {t: [] for t in topics}         # (payload, attachment or None), as they came
        self.got = {t: [] for t in topics}         # the first len(got[t]) of raw[t], decoded
        self.subs = [session.declare_subscriber(key(store, domain, instance, "out", t),
                                                lambda s, t=t: self._take(t, s)) for t in topics]

    def _take(self, topic: str, sample) -> None:
        att = sample.attachment
        item = (sample.payload.to_bytes(), att.to_bytes() if att is not None else None)
        with self.lock:
            self.raw[topic].append(item)

    def _decoded(self, topic: str) -> list:
        """Decoded up to the newest sample (by the test's thread, outside the callback's lock)."""
        got = self.got[topic]
        with self.lock:
            new = self.raw[topic][len(got):]
        for payload, att in new:
            msg = self.store.deserialize_cdr(payload, f"px4_msgs/msg/{ros_type(topic)}")
            parsed = None if att is None else z_deserialize(tuple[Int64, Int64, bytes], zenoh.ZBytes(att))
            got.append((msg, parsed, len(att) if att is not None else 0))
        return got

    def all(self, topic: str) -> list:
        return list(self._decoded(topic))

    def last(self, topic: str):
        got = self._decoded(topic)
        return got[-1][0] if got else None

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


def tokens(session: zenoh.Session, domain: int) -> list[str]:
    """Every rmw_zenoh liveliness token of `domain` alive now (a liveliness query)."""
    out = []
    for reply in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=5.0):
        if reply.ok is not None:
            out.append(str(reply.ok.key_expr))
    return out
