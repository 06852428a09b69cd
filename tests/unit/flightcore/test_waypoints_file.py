"""flightcore/mission/waypoints_file.py: QGC WPL 110 `.waypoints` files into MissionItems (the line
of seq 0 the planned home, as QGroundControl reads a 110 file), which reader a mission file needs,
and one-line errors naming the file, the line and the field for bad ones."""
import math
from pathlib import Path

import pytest

from flightcore.errors import ConfigError
from flightcore.mission import items as mi
from flightcore.mission.waypoints_file import parse_waypoints, read_mission_file

MISSIONS = Path(__file__).resolve().parents[3] / "configs" / "missions"
HOME = "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.000000\t1"


def wpl(*rows: str) -> str:
    return "\n".join(["QGC WPL 110", HOME, *rows]) + "\n"


def test_the_shipped_example_reads_home_and_the_mission_after_it():
    p = read_mission_file(MISSIONS / "example.waypoints")
    assert p.home == (47.397742, 8.545594, 488.0) and p.types == (mi.MISSION,)
    assert [i.command for i in p.mission] == [mi.NAV_TAKEOFF, mi.NAV_WAYPOINT, mi.NAV_WAYPOINT, mi.DO_CHANGE_SPEED,
                                              mi.NAV_WAYPOINT, mi.NAV_RETURN_TO_LAUNCH]
    assert [i.seq for i in p.mission] == list(range(6))          # the file's seq 1.. from 0: home is not sent
    wp = p.mission[2]                                             # line 5: 47.397922, 8.545859 degrees
    assert (wp.frame, wp.x, wp.y, wp.z, wp.autocontinue) == (mi.FRAME_GLOBAL_RELATIVE_ALT, 473979220, 85458590, 8.0, 1)
    assert math.isnan(wp.param4)                                  # "nan": keep the yaw
    assert (p.mission[3].frame, p.mission[3].param2, p.mission[3].x) == (mi.FRAME_MISSION, 3.0, 0)
    assert p.mission[4].param1 == 5.0 and not p.fence and not p.rally


def test_a_plan_is_still_read_as_a_plan():
    p = read_mission_file(MISSIONS / "example.plan")
    assert len(p.mission) == 7 and len(p.fence) == 5 and p.types == (mi.MISSION, mi.FENCE, mi.RALLY)


def test_spaces_and_a_blank_last_line_are_read_as_mavproxy_reads_them():
    p = parse_waypoints(wpl("1 0 3 16 0 0 0 0 -33.8568 151.2153 20 1", ""))
    assert (p.mission[0].x, p.mission[0].y) == (-338568000, 1512153000)


@pytest.mark.parametrize("text,message", [
    ("QGC WPL 120\n" + HOME, r"^w: line 1: expected 'QGC WPL 110', got 'QGC WPL 120'$"),
    (wpl("1\t0\t3\t16\t0\t0\t0\t0\t47.39\t8.54\t10"),
     r"^w: line 3: expected 12 tab-separated fields \(seq current frame .* autocontinue\), got 11$"),
    (wpl("1\t0\t3\t16\t0\t0\t0\t0\t97.0\t8.54\t10\t1"), r"^w: line 3: x: latitude 97 outside \[-90, 90\]$"),
    (wpl("1\t0\t3\t16\t0\t0\t0\t0\t47.0\t-181\t10\t1"), r"^w: line 3: y: longitude -181 outside \[-180, 180\]$"),
    (wpl("1\t0\t3\t16\t0\t0\t0\t0\t47.0\tnan\t10\t1"), r"^w: line 3: y: longitude nan outside"),
    (wpl("1\t0\t3\t16.5\t0\t0\t0\t0\t47.0\t8.5\t10\t1"), r"^w: line 3: command: expected a whole number, got '16.5'$"),
    (wpl("1\t0\t3\t16\tfast\t0\t0\t0\t47.0\t8.5\t10\t1"), r"^w: line 3: param1: expected a number, got 'fast'$"),
    (wpl("1\t0\t3\t16\t0\t0\t0\t0\t47.0\t8.5\tinf\t1"), r"^w: line 3: z: expected a number, got 'inf'$"),
    (wpl("1\t0\t3\t16\t0\t0\t0\t0\t47.0\t8.5\t10\t1", "3\t0\t3\t16\t0\t0\t0\t0\t47.0\t8.5\t10\t1"),
     r"^w: line 4: seq: expected 2 \(items in order from 0\), got 3$"),
    (wpl("1\t0\t3\t16\t0\t0\t0\t0\t47.0\t8.5\t10\t2"), r"^w: line 3: autocontinue: expected 0 or 1, got 2$"),
])
def test_a_bad_line_is_one_line_naming_the_line_and_field(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_waypoints(text, "w")


def test_a_file_neither_plan_nor_waypoints_is_named(tmp_path):
    f = tmp_path / "m.txt"
    f.write_text("hello\n")
    with pytest.raises(ConfigError, match=rf"^{f}: neither a .plan \(not JSON: .*\) nor a .waypoints file"):
        read_mission_file(f)
    with pytest.raises(ConfigError, match=r"missing.waypoints: cannot read"):
        read_mission_file(tmp_path / "missing.waypoints")
