"""The ROS 2 type hash (REP 2011, "RIHS01"): sha256 of the type description as rosidl writes it
(rosidl_generator_type_description: the TypeDescription message as JSON, default values removed,
json.dumps(..., separators=(', ', ': ')) in declaration order), for the px4_msgs types of msgdef.py:
a nested message is a field of FIELD_TYPE_NESTED_TYPE naming its type, and its description (and
theirs, at any depth) goes in referenced_type_descriptions, sorted by type name. rmw_zenoh puts it
in every key: `RIHS01_<64 hex digits>`."""
from __future__ import annotations

import hashlib
import json
from functools import cache

from flightlink.px4zenoh import msgdef

# type_description_interfaces/msg/FieldType.msg
FIELD_TYPE_ID = {
    "int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7, "int64": 8, "uint64": 9,
    "float32": 10, "float64": 11, "char": 13, "bool": 15, "byte": 16,
}
FIELD_TYPE_NESTED_TYPE = 1
ARRAY_OFFSET = 48          # FIELD_TYPE_*_ARRAY = the primitive's id + 48 (fixed-size arrays)


def _individual(d: msgdef.MsgDef) -> dict:
    """One type's IndividualTypeDescription: its name and its fields."""
    fields = []
    for f in d.fields:
        nested = msgdef.load(f.type).full_name if f.nested else ""
        type_id = FIELD_TYPE_NESTED_TYPE if f.nested else FIELD_TYPE_ID[f.type]
        type_id += ARRAY_OFFSET if f.length is not None else 0
        fields.append({"name": f.name, "type": {"type_id": type_id, "capacity": f.length or 0,
                                                "string_capacity": 0, "nested_type_name": nested}})
    return {"type_name": d.full_name, "fields": fields}


def type_description(d: msgdef.MsgDef) -> dict:
    """The hashable type description (TypeDescription without default_value)."""
    return {"type_description": _individual(d),
            "referenced_type_descriptions": [_individual(msgdef.load(n)) for n in d.nested]}


def rihs01(d: msgdef.MsgDef) -> str:
    """`RIHS01_<sha256 hex>` of the type."""
    text = json.dumps(type_description(d), skipkeys=False, ensure_ascii=True, check_circular=True,
                      allow_nan=False, indent=None, separators=(", ", ": "), sort_keys=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


@cache
def of(name: str) -> str:
    return rihs01(msgdef.load(name))
