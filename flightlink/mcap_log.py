"""A run's PX4 logs as one MCAP file ROS 2 tools open (Foxglove, `ros2 bag` with the mcap storage):
`fleet up --log-dir D` writes D/fleet.mcap after the flight, `fleet sim --out D` D/<law>/fleet.mcap,
both from the vehicles' ULogs (uav<I>.ulg, read with PX4's pyulog).

ROS 2 profile (mcap.dev/spec/registry: profile `ros2`): schemas `ros2msg` (the px4_msgs .msg texts
this project ships, flightlink/px4zenoh/msg/; the formation's own FormationStatus written out from
its ULog format), messages `cdr` (flightlink/px4zenoh/cdr.py's layout: XCDR1 little-endian, Fast-CDR
alignment), each vehicle under PX4's namespace (topics.namespace: none for instance 0, px4_I):

| ULog topic | MCAP topic | type |
|---|---|---|
| vehicle_local_position | /[px4_I/]fmu/out/vehicle_local_position_v1 | px4_msgs/msg/VehicleLocalPosition |
| vehicle_attitude | .../fmu/out/vehicle_attitude | px4_msgs/msg/VehicleAttitude |
| sensor_combined | .../fmu/out/sensor_combined | px4_msgs/msg/SensorCombined |
| vehicle_status | .../fmu/out/vehicle_status_v1 | px4_msgs/msg/VehicleStatus |
| vehicle_attitude_setpoint | .../fmu/in/vehicle_attitude_setpoint_v1 | px4_msgs/msg/VehicleAttitudeSetpoint |
| vehicle_rates_setpoint | .../fmu/in/vehicle_rates_setpoint | px4_msgs/msg/VehicleRatesSetpoint |
| formation_status | .../fleet/formation_status | stt_fleet_msgs/msg/FormationStatus |

A px4_msgs field the ULog does not log is zero (as a ROS 2 default-constructed message).
actuator_motors is not exported (no ActuatorMotors.msg is shipped). Log and publish times are the
samples' timestamps (us since the vehicle's boot, as PX4 stamps) in ns. Messages are encoded a topic
at a time with numpy (one structured array per topic), chunks zstd-compressed.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from flightlink.px4zenoh import cdr, msgdef, topics
from flightlink.ulog.topics import FORMATION_STATUS

FILE_NAME = "fleet.mcap"
OWN_TYPE = "stt_fleet_msgs/msg/FormationStatus"
# ULog topic -> (the px4_msgs topic it is, or None for ours)
EXPORTED = {"vehicle_local_position": "vehicle_local_position", "vehicle_attitude": "vehicle_attitude",
            "sensor_combined": "sensor_combined", "vehicle_status": "vehicle_status",
            "vehicle_attitude_setpoint": "vehicle_attitude_setpoint",
            "vehicle_rates_setpoint": "vehicle_rates_setpoint", "formation_status": None}
_ULOG_TO_MSG = {"uint64_t": "uint64", "int64_t": "int64", "uint32_t": "uint32", "int32_t": "int32",
                "uint16_t": "uint16", "int16_t": "int16", "uint8_t": "uint8", "int8_t": "int8",
                "float": "float32", "double": "float64", "bool": "bool"}
_NUMPY = {"uint64": "<u8", "int64": "<i8", "uint32": "<u4", "int32": "<i4", "uint16": "<u2", "int16": "<i2",
          "uint8": "u1", "int8": "i1", "float32": "<f4", "float64": "<f8", "bool": "u1", "char": "u1",
          "byte": "u1"}


def formation_status_msg() -> str:
    """The formation's own message, in ROS 2 .msg syntax, from its ULog format."""
    lines = ["# stt-fleet's formation status (flightlink/ulog/topics.py FORMATION_STATUS): ENU, units in the names"]
    for f in FORMATION_STATUS.fields:
        t = _ULOG_TO_MSG[f.type]
        lines.append(f"{t}[{f.count}] {f.name}" if f.count else f"{t} {f.name}")
    return "\n".join(lines) + "\n"


def _dtype(d: msgdef.MsgDef) -> np.dtype:
    """A record's layout as cdr.Codec packs it (offsets from the end of the 4-byte header)."""
    names, formats, offsets, offset = [], [], [], 0
    for f in d.fields:
        size = msgdef.PRIMITIVES[f.type][1]
        offset += -offset % size
        names.append(f.name)
        formats.append((_NUMPY[f.type], (f.length,)) if f.length else _NUMPY[f.type])
        offsets.append(offset)
        offset += (f.length or 1) * size
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": offset})


def encode_all(d: msgdef.MsgDef, data: dict, n: int) -> list[bytes]:
    """n CDR payloads of type d from a pyulog data dict (`q[0]`.. for arrays); what it lacks is zero."""
    rec = np.zeros(n, dtype=_dtype(d))
    for f in d.fields:
        if f.length:
            cols = [data.get(f"{f.name}[{k}]") for k in range(f.length)]
            for k, col in enumerate(cols):
                if col is not None:
                    rec[f.name][:, k] = col
        elif f.name in data:
            rec[f.name] = data[f.name]
    raw, size = rec.tobytes(), rec.dtype.itemsize
    return [cdr.CDR_LE + raw[k * size:(k + 1) * size] for k in range(n)]


def _topic_name(namespace: str, ulog_name: str) -> tuple[str, str]:
    """(MCAP topic, schema name)"""
    ns = f"/{namespace}" if namespace else ""
    base = EXPORTED[ulog_name]
    if base is None:
        return f"{ns}/fleet/formation_status", OWN_TYPE
    t = topics.BY_BASE[base]
    return t.path(namespace), msgdef.load(t.type).full_name


def write(path: Path, ulogs: dict[int, Path]) -> dict:
    """ulogs: {instance: its .ulg}. Writes the MCAP; returns {topic: messages}."""
    from mcap.writer import CompressionType, Writer
    from pyulog import ULog
    own = msgdef.parse("FormationStatus", formation_status_msg())
    counts: dict = {}
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="stt-fleet")
        schemas: dict = {}
        for instance, ulg in sorted(ulogs.items()):
            namespace = topics.namespace(instance)
            for data in ULog(str(ulg), list(EXPORTED)).data_list:
                topic, schema = _topic_name(namespace, data.name)
                d = own if schema == OWN_TYPE else msgdef.load(topics.BY_BASE[EXPORTED[data.name]].type)
                if schema not in schemas:
                    text = formation_status_msg() if schema == OWN_TYPE else msgdef.msg_text(d.name)
                    schemas[schema] = w.register_schema(name=schema, encoding="ros2msg", data=text.encode())
                channel = w.register_channel(topic=topic, message_encoding="cdr", schema_id=schemas[schema])
                stamps = data.data["timestamp"]
                for seq, (t_us, payload) in enumerate(zip(stamps, encode_all(d, data.data, len(stamps)))):
                    ns = int(t_us) * 1000
                    w.add_message(channel_id=channel, log_time=ns, publish_time=ns, data=payload, sequence=seq)
                counts[topic] = counts.get(topic, 0) + len(stamps)
        w.finish()
    return counts


def write_dir(d: Path) -> Path | None:
    """d/fleet.mcap from d's uav<I>.ulg (a restarted vehicle's later files, uav<I>-<k>.ulg, are left
    out: their clock starts again); None when d has none."""
    ulogs = {int(m.group(1)): p for p in d.glob("uav*.ulg") if (m := re.fullmatch(r"uav(\d+)\.ulg", p.name))}
    if not ulogs:
        return None
    write(d / FILE_NAME, ulogs)
    return d / FILE_NAME


def export_quietly(d: Path, say) -> None:
    """write_dir for `fleet up --log-dir`: a failure is one line (say), never a failed landing."""
    try:
        write_dir(d)
    except Exception as exc:
        say(f"fleet: {d / FILE_NAME} not written: {type(exc).__name__}: {str(exc)[:100]}")


def summary(path: Path) -> list[dict]:
    """Each channel of an MCAP: topic, schema, messages, their rate over its own span (Hz)."""
    from mcap.reader import make_reader
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        s = reader.get_summary()
        if s is None or s.statistics is None:
            raise ValueError(f"{path}: no summary section (not written to the end?)")
        first, last, counts = {}, {}, s.statistics.channel_message_counts
        for _schema, channel, message in reader.iter_messages():     # each channel's first and last time
            c = channel.id
            first.setdefault(c, message.log_time)
            last[c] = message.log_time
    out = []
    for cid, ch in sorted(s.channels.items(), key=lambda kv: kv[1].topic):
        n = counts.get(cid, 0)
        span = (last.get(cid, 0) - first.get(cid, 0)) / 1e9
        out.append({"topic": ch.topic, "schema": s.schemas[ch.schema_id].name, "messages": n,
                    "rate_hz": round((n - 1) / span, 2) if n > 1 and span > 0 else None})
    return out
