"""Scenario files: the shipped ones load; every kind of bad input is one line naming file and key."""
import pytest

from fleet.planning.scenario import list_scenarios, load_scenario, parse_scenario
from flightcore.errors import ConfigError

GOOD = """
duration = 10.0
[trajectory]
kind = "ascending_circle"
radius = 2.0
turns = 3
climb_rate = 0.1
start = [0.0, 1.0, 0.0]
[formation]
offsets = [[1.0, 1.0, 0.2], [-1.0, -1.0, 0.4]]
[[disturbance]]
at = 3.0
duration = 0.5
force = [5.0, 5.0, 0.0]
vehicles = "followers"
"""


def write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


def test_shipped_paper_scenarios_load():
    names = list_scenarios()
    for name in ("paper-4pi-30s", "paper-8pi-30s", "paper-4pi-10s", "paper-6pi-10s", "paper-disturbance"):
        assert name in names
        s = load_scenario(name)
        assert s.start == (0.0, 1.0, 0.0) and s.dt_s == 0.001
    d = load_scenario("paper-disturbance")
    assert d.offsets == ((1.0, 1.0, 0.2), (-1.0, -1.0, 0.4))
    assert d.disturbances[0].force_n == (5.0, 5.0, 0.0) and d.disturbances[0].at_s == 3.0
    assert load_scenario("paper-6pi-10s").trajectory.period_s == pytest.approx(10.0 / 3)


def test_good_file_parses(tmp_path):
    s = load_scenario(write(tmp_path, GOOD))
    assert s.trajectory.radius_m == 2.0 and len(s.offsets) == 2
    assert s.disturbances[0].applies_to(1) and not s.disturbances[0].applies_to(0)


@pytest.mark.parametrize("old,new,where", [
    ("radius = 2.0", "radius = -2.0", "trajectory.radius: must be positive"),
    ("radius = 2.0", "radius = nan", "trajectory.radius: must be finite"),
    ("radius = 2.0", 'radius = "two"', "trajectory.radius: expected a number"),
    ("duration = 10.0", "duration = -1.0", "duration: must be positive"),
    ("duration = 10.0", "duration = 10.0\nspeed = 3", "speed: unknown key"),
    ("turns = 3", "turns = 3\nwobble = 1", "trajectory.wobble: unknown key"),
    ("start = [0.0, 1.0, 0.0]", "start = [0.0, 1.0]", "trajectory.start: expected [x, y, z]"),
    ("[-1.0, -1.0, 0.4]", "[-1.0, inf, 0.4]", "formation.offsets[1][1]: expected a finite number"),
    ('kind = "ascending_circle"', 'kind = "spiral"', "trajectory.kind: expected one of"),
    ('vehicles = "followers"', "vehicles = [7]", "disturbance[0].vehicles: uav7 is not in this scenario"),
    ("duration = 0.5\nforce", "duration = 0.0\nforce", "disturbance[0].duration: must be positive"),
    ("[formation]", '[formation]\nframe = "body"', 'formation.frame: expected "world" or "heading", got \'body\''),
    ("[formation]", "[formation]\nframe = 1", 'formation.frame: expected "world" or "heading", got 1'),
    ("duration = 10.0", "duration = 10.0\nyaw_rate_deg_s = 400.0", "yaw_rate_deg_s: 400.0 is outside [-360, 360]"),
    ("duration = 10.0", 'duration = 10.0\nyaw_rate_deg_s = "fast"', "yaw_rate_deg_s: expected a number"),
    ("[formation]", "[formation]\nheading_bandwidth_rad_s = 0.5", "formation.heading_bandwidth_rad_s: 0.5 is outside"),
    ("[formation]", "[formation]\nheading_bandwith_rad_s = 4.0",
     "formation.heading_bandwith_rad_s: unknown key (known: heading_bandwidth_rad_s, max_offset_m, min_separation_m)"),
])
def test_bad_values_name_file_and_key(tmp_path, old, new, where):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    msg = str(exc.value)
    assert msg.startswith(path) and where in msg and "\n" not in msg


def test_the_formation_frame_is_world_by_default_and_heading_turns_the_offsets_by_the_yaw(tmp_path):
    """GIVEN yaw_deg = 90 WHEN frame = "heading" THEN a forward slot (1, 1, 0.2) (1 m ahead, 1 m left)
    flies at Rz(90 deg) d_h = (-1, 1, 0.2) in ENU; in the world frame the offsets are as written."""
    world = load_scenario(write(tmp_path, "yaw_deg = 90.0\n" + GOOD))
    assert world.frame == "world" and world.world_offsets == world.offsets
    heading = load_scenario(write(tmp_path, "yaw_deg = 90.0\n" + GOOD.replace("[formation]", '[formation]\nframe = "heading"')))
    assert heading.frame == "heading" and heading.offsets == world.offsets
    assert heading.world_offsets[0] == pytest.approx((-1.0, 1.0, 0.2), abs=1e-12)
    assert heading.world_offsets[1] == pytest.approx((1.0, -1.0, 0.4), abs=1e-12)


def test_the_heading_frames_bandwidth_is_a_formation_key_with_its_declared_default(tmp_path):
    """GIVEN [formation] without and with heading_bandwidth_rad_s THEN the default w is the one
    flightcore/heading_track.py declares (6 rad/s), and a written one is the scenario's and its
    follower requests' (what the agents track the leader's yaw with)."""
    assert load_scenario(write(tmp_path, GOOD)).heading.heading_bandwidth_rad_s == 6.0
    sc = load_scenario(write(tmp_path, GOOD.replace("[formation]", '[formation]\nframe = "heading"\n'
                                                                   "heading_bandwidth_rad_s = 4.0")))
    assert sc.heading.heading_bandwidth_rad_s == 4.0 and sc.limits.min_separation_m == 0.5
    req = sc.follower_request("uav0", sc.offsets[0])
    assert (req.frame, req.heading_bandwidth_rad_s, req.yaw_rad) == ("heading", 4.0, sc.yaw_rad)


def test_parameter_overrides_are_range_checked(tmp_path):
    path = write(tmp_path, GOOD + "\n[vehicle.model]\nmass_kg = -1.0\n")
    with pytest.raises(ConfigError, match=r"vehicle\.model\.mass_kg: -1\.0 is outside"):
        load_scenario(path)
    path = write(tmp_path, GOOD + "\n[gains]\nk1 = 2.5\n")
    assert load_scenario(path).gains.k1 == 2.5


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario(str(tmp_path / "nope.toml"))
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_scenario(write(tmp_path, "duration = = 3"))
    with pytest.raises(ConfigError, match="no scenario named 'paper-9pi'"):
        load_scenario("paper-9pi")


def test_parse_requires_trajectory():
    with pytest.raises(ConfigError, match=r"x\.trajectory: missing table"):
        parse_scenario({"duration": 1.0}, "x", "x")
