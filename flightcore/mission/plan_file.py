"""QGroundControl `.plan` files (JSON, "fileType": "Plan") read into MissionItems: the mission's
SimpleItems, the geoFence's polygons and circles, the rallyPoints. Pure but for reading the file.

The layout is QGC's (src/MissionManager/MissionController.cpp, GeoFenceController.cpp,
RallyPointController.cpp; MAVSDK's mission_raw import reads the same): a SimpleItem has `command`,
`frame`, `autoContinue` and seven `params` (null for NaN; 5 and 6 are latitude and longitude in
degrees for global frames); DO_JUMP's param1 names the target's `doJumpId`, turned into its sequence
number as QGC does on upload. Bad files fail with one ConfigError line naming the file and key.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from flightcore.errors import ConfigError
from flightcore.mission import items as mi
from flightcore.mission.items import FENCE, MISSION, RALLY, MissionItem


@dataclass(frozen=True)
class Plan:
    mission: tuple = ()
    fence: tuple = ()
    rally: tuple = ()
    home: tuple | None = None          # plannedHomePosition (lat_deg, lon_deg, alt_m), if given
    types: tuple = (MISSION, FENCE, RALLY)    # what the file carries (a .waypoints: the mission only)

    def items(self, mission_type: int) -> tuple:
        return (self.mission, self.fence, self.rally)[mission_type]


GLOBAL = (mi.FRAME_GLOBAL, mi.FRAME_GLOBAL_RELATIVE_ALT, mi.FRAME_GLOBAL_INT, mi.FRAME_GLOBAL_RELATIVE_ALT_INT)


def read_plan(path) -> Plan:
    """The plan file at `path`; ConfigError names the file and the key that is wrong."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not JSON: {exc.msg} at line {exc.lineno}") from None
    return parse_plan(doc, str(path))


def parse_plan(doc, where: str = "plan") -> Plan:
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise ConfigError(f"{where}: fileType: not a QGroundControl plan (\"fileType\": \"Plan\")")
    mission = _object(doc.get("mission", {}), where, "mission")
    home = mission.get("plannedHomePosition")
    if home is not None:
        home = tuple(_number(v, where, f"mission.plannedHomePosition[{i}]") for i, v in enumerate(_list(
            home, where, "mission.plannedHomePosition", 3)))
    items = _mission_items(_list(mission.get("items", []), where, "mission.items"), where)
    fence = _fence_items(_object(doc.get("geoFence", {}), where, "geoFence"), where)
    rally = _rally_items(_object(doc.get("rallyPoints", {}), where, "rallyPoints"), where)
    return Plan(items, fence, rally, home)


def _mission_items(raw: list, where: str) -> tuple:
    simple = []
    for i, it in enumerate(raw):
        key = f"mission.items[{i}]"
        it = _object(it, where, key)
        kind = it.get("type")
        if kind != "SimpleItem":
            what = it.get("complexItemType", kind)
            raise ConfigError(f"{where}: {key}: {what!r} items are not supported (only SimpleItem)")
        simple.append((key, it))
    jump_ids = {}
    for seq, (key, it) in enumerate(simple):
        if "doJumpId" in it:
            jump_ids[_integer(it["doJumpId"], where, f"{key}.doJumpId")] = seq
    out = []
    for seq, (key, it) in enumerate(simple):
        for field in ("command", "frame", "params"):
            if field not in it:
                raise ConfigError(f"{where}: {key}.{field}: missing")
        command = _integer(it["command"], where, f"{key}.command")
        frame = _integer(it["frame"], where, f"{key}.frame")
        params = _params(it["params"], where, f"{key}.params")
        if command == mi.DO_JUMP:
            target = params[0]
            if not math.isfinite(target) or int(target) not in jump_ids:
                raise ConfigError(f"{where}: {key}.params[0]: DO_JUMP to doJumpId {target:g}, which no item has")
            params = (float(jump_ids[int(target)]),) + params[1:]
        auto = it.get("autoContinue", True)
        if not isinstance(auto, bool):
            raise ConfigError(f"{where}: {key}.autoContinue: expected true or false, got {auto!r}")
        out.append(mission_item(seq, frame, command, params, int(auto), MISSION, where, key))
    return tuple(out)


def mission_item(seq, frame, command, params, autocontinue, mission_type, where, key,
                 coordinate_keys: tuple | None = None) -> MissionItem:
    """The item of 7 params (lat/lon in degrees at 4, 5 for global frames); a bad coordinate is a
    ConfigError naming `coordinate_keys` (default the .plan's `key.params[4]`, `key.params[5]`)."""
    lat_key, lon_key = coordinate_keys or (f"{key}.params[4]", f"{key}.params[5]")
    if frame in GLOBAL:
        lat, lon = params[4], params[5]
        if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
            raise ConfigError(f"{where}: {lat_key}: latitude {lat:g} outside [-90, 90]")
        if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
            raise ConfigError(f"{where}: {lon_key}: longitude {lon:g} outside [-180, 180]")
        x, y = round(lat * 1e7), round(lon * 1e7)
    else:
        x, y = (0 if not math.isfinite(v) else round(v) for v in params[4:6])
    return MissionItem(seq=seq, frame=frame, command=command, param1=params[0], param2=params[1], param3=params[2],
                       param4=params[3], x=x, y=y, z=params[6], autocontinue=autocontinue, mission_type=mission_type)


def _fence_items(geo: dict, where: str) -> tuple:
    out = []
    for i, poly in enumerate(_list(geo.get("polygons", []), where, "geoFence.polygons")):
        key = f"geoFence.polygons[{i}]"
        poly = _object(poly, where, key)
        vertices = _list(poly.get("polygon"), where, f"{key}.polygon")
        if len(vertices) < 3:
            raise ConfigError(f"{where}: {key}.polygon: {len(vertices)} vertices, a polygon needs 3 or more")
        cmd = (mi.NAV_FENCE_POLYGON_VERTEX_INCLUSION if _bool(poly.get("inclusion", True), where, f"{key}.inclusion")
               else mi.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        for j, v in enumerate(vertices):
            lat, lon = _latlon(v, where, f"{key}.polygon[{j}]")
            out.append(mission_item(len(out), mi.FRAME_GLOBAL, cmd,
                                    (float(len(vertices)), 0.0, 0.0, 0.0, lat, lon, 0.0), 1, FENCE, where,
                                    f"{key}.polygon[{j}]"))
    for i, c in enumerate(_list(geo.get("circles", []), where, "geoFence.circles")):
        key = f"geoFence.circles[{i}]"
        c = _object(c, where, key)
        circle = _object(c.get("circle"), where, f"{key}.circle")
        lat, lon = _latlon(circle.get("center"), where, f"{key}.circle.center")
        radius = _number(circle.get("radius"), where, f"{key}.circle.radius")
        if not radius > 0.0:
            raise ConfigError(f"{where}: {key}.circle.radius: {radius:g} m, must be positive")
        cmd = (mi.NAV_FENCE_CIRCLE_INCLUSION if _bool(c.get("inclusion", True), where, f"{key}.inclusion")
               else mi.NAV_FENCE_CIRCLE_EXCLUSION)
        out.append(mission_item(len(out), mi.FRAME_GLOBAL, cmd, (radius, 0.0, 0.0, 0.0, lat, lon, 0.0), 1, FENCE,
                                where, key))
    return tuple(out)


def _rally_items(rp: dict, where: str) -> tuple:
    out = []
    for i, p in enumerate(_list(rp.get("points", []), where, "rallyPoints.points")):
        key = f"rallyPoints.points[{i}]"
        lat, lon, alt = (_number(v, where, f"{key}[{k}]") for k, v in enumerate(_list(p, where, key, 3)))
        out.append(mission_item(i, mi.FRAME_GLOBAL_RELATIVE_ALT, mi.NAV_RALLY_POINT, (0.0, 0.0, 0.0, 0.0, lat, lon, alt),
                                1, RALLY, where, key))
    return tuple(out)


# -- JSON value checks: one line naming the key ------------------------------------------------

def _object(v, where, key) -> dict:
    if not isinstance(v, dict):
        raise ConfigError(f"{where}: {key}: expected an object, got {type(v).__name__}")
    return v


def _list(v, where, key, length: int | None = None) -> list:
    if not isinstance(v, list):
        raise ConfigError(f"{where}: {key}: expected a list, got {type(v).__name__}")
    if length is not None and len(v) != length:
        raise ConfigError(f"{where}: {key}: expected {length} values, got {len(v)}")
    return v


def _number(v, where, key) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: {key}: expected a finite number, got {v!r}")
    return float(v)


def _integer(v, where, key) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{where}: {key}: expected an integer, got {v!r}")
    return v


def _bool(v, where, key) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"{where}: {key}: expected true or false, got {v!r}")
    return v


def _params(v, where, key) -> tuple:
    raw = _list(v, where, key, 7)
    out = []
    for i, p in enumerate(raw):
        if p is None:
            out.append(math.nan)            # QGC writes NaN as null
        elif isinstance(p, bool) or not isinstance(p, (int, float)):
            raise ConfigError(f"{where}: {key}[{i}]: expected a number or null, got {p!r}")
        else:
            out.append(float(p))
    return tuple(out)


def _latlon(v, where, key) -> tuple:
    if len(_list(v, where, key)) < 2:
        raise ConfigError(f"{where}: {key}: expected [latitude, longitude]")
    return _number(v[0], where, f"{key}[0]"), _number(v[1], where, f"{key}[1]")
