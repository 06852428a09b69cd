"""QGC WPL 110 `.waypoints` files (Mission Planner, MAVProxy `wp save`, QGroundControl's text
format) read into MissionItems, and which reader a mission file needs. Pure but for reading the file.

The layout is QGroundControl's (src/MissionManager/MissionController.cpp _loadTextMissionFile,
SimpleMissionItem::load(QTextStream&)) and MAVProxy's (pymavlink mavwp.py, MAVWPLoader): a first
line `QGC WPL 110`, then one item a line, twelve tab-separated fields

    seq  current  frame  command  param1  param2  param3  param4  x/lat  y/lon  z/alt  autocontinue

with latitude and longitude in degrees for the global frames. In a 110 file the line of seq 0 is
the planned home (ArduPilot's mission item 0), so QGroundControl does not upload it to PX4 and
neither do we: it becomes Plan.home, the next lines the mission from seq 0. A bad file fails with
one ConfigError line naming the file and the line (and the field) that is wrong, as plan_file.py.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from flightcore.errors import ConfigError
from flightcore.mission.items import MISSION
from flightcore.mission.plan_file import Plan, mission_item, parse_plan

HEADER = "QGC WPL 110"
FIELDS = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z",
          "autocontinue")


def read_mission_file(path) -> Plan:
    """A QGroundControl .plan (JSON) or a QGC WPL 110 .waypoints file, told apart by its content."""
    path = Path(path)
    text = _text(path)
    if text.lstrip().startswith("QGC WPL"):
        return parse_waypoints(text, str(path))
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: neither a .plan (not JSON: {exc.msg} at line {exc.lineno}) "
                          f"nor a .waypoints file (first line {HEADER!r})") from None
    return parse_plan(doc, str(path))


def read_waypoints(path) -> Plan:
    path = Path(path)
    return parse_waypoints(_text(path), str(path))


def parse_waypoints(text: str, where: str = "waypoints") -> Plan:
    """The mission of a QGC WPL 110 text; ConfigError names `where` and the line."""
    lines = text.splitlines()
    first = lines[0].strip() if lines else ""
    if first != HEADER:
        raise ConfigError(f"{where}: line 1: expected {HEADER!r}, got {first[:40]!r}")
    home, items = None, []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue                          # a blank (last) line: MAVProxy and QGC skip it too
        row = _row(line, where, number, expected_seq=len(items) + (home is not None))
        params = tuple(row[4:11])
        if home is None:                      # seq 0: the planned home (QGC: "already in position 0")
            home = tuple(params[4:7])
            continue
        items.append(mission_item(len(items), row[2], row[3], params, row[11], MISSION, where, f"line {number}",
                                  (f"line {number}: x", f"line {number}: y")))
    return Plan(mission=tuple(items), home=home, types=(MISSION,))


def _row(line: str, where: str, number: int, expected_seq: int) -> list:
    cells = line.split()                      # tabs in the files; MAVProxy also reads spaces
    if len(cells) != len(FIELDS):
        raise ConfigError(f"{where}: line {number}: expected {len(FIELDS)} tab-separated fields "
                          f"({' '.join(FIELDS)}), got {len(cells)}")
    row = []
    for name, cell in zip(FIELDS, cells):
        if name in ("seq", "current", "frame", "command", "autocontinue"):
            if not cell.isdigit():
                raise ConfigError(f"{where}: line {number}: {name}: expected a whole number, got {cell!r}")
            row.append(int(cell))
            continue
        try:
            value = float(cell)
        except ValueError:
            value = math.inf
        if math.isinf(value):                 # NaN is a value here (QGC writes an unset yaw as nan)
            raise ConfigError(f"{where}: line {number}: {name}: expected a number, got {cell!r}")
        row.append(value)
    if row[0] != expected_seq:
        raise ConfigError(f"{where}: line {number}: seq: expected {expected_seq} (items in order from 0), "
                          f"got {row[0]}")
    for name, value in (("current", row[1]), ("autocontinue", row[11])):
        if value not in (0, 1):
            raise ConfigError(f"{where}: line {number}: {name}: expected 0 or 1, got {value}")
    return row


def _text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (not UTF-8)") from None
