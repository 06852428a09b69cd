"""`fleet sim --mission`: the leader flies a QGroundControl mission through PX4's chain (navigator ->
trajectory -> position controller -> attitude law) and the followers fly STT on its measured state.
The mission files are written to tmp_path; the flights are judged in sim time."""
import json
import math
import subprocess

import numpy as np
import pytest

from fleet.planning.scenario import load_scenario
from fleet.sim.mission_leader import load_mission
from fleet.sim.simulate import simulate
from flightcore import frames

pytestmark = pytest.mark.integration

ORIGIN = (47.397742, 8.545594, 488.0)        # the plan's planned home: the local frame's geodetic origin
RADIUS_M = 1.0                                 # each waypoint's own acceptance radius (param2)
ALT_M = 4.0                                    # above home
CORNERS = ((0.0, 9.0), (8.0, 9.0), (8.0, 1.0))  # ENU east, north of the origin


def lat_lon(east: float, north: float) -> tuple:
    lat, lon, _ = frames.enu_to_geodetic((east, north, 0.0), *ORIGIN)
    return lat, lon


def item(jump_id: int, command: int, params: list) -> dict:
    return {"type": "SimpleItem", "autoContinue": True, "command": command, "doJumpId": jump_id,
            "frame": 3, "params": params}          # MAV_FRAME_GLOBAL_RELATIVE_ALT


def write_plan(path, items, home=ORIGIN) -> None:
    mission = {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 5, "hoverSpeed": 5, "items": items}
    if home is not None:
        mission["plannedHomePosition"] = list(home)
    path.write_text(json.dumps({"fileType": "Plan", "version": 1, "groundStation": "test", "mission": mission,
                                "geoFence": {"version": 2, "circles": [], "polygons": []},
                                "rallyPoints": {"version": 2, "points": []}}))


@pytest.fixture
def short_mission(tmp_path):
    """Takeoff to 4 m, then three waypoints 8 m apart, each to be reached within 1 m."""
    items = [item(1, 22, [0, 0, 0, None, 0, 0, ALT_M])]
    for k, (e, n) in enumerate(CORNERS):
        items.append(item(k + 2, 16, [0, RADIUS_M, 0, None, *lat_lon(e, n), ALT_M]))
    path = tmp_path / "short.plan"
    write_plan(path, items)
    return path


def test_a_short_mission_is_flown_to_its_end_and_the_followers_hold_the_formation(short_mission):
    """GIVEN a takeoff and three waypoints with a 1 m acceptance radius, fleet up's default formation
    WHEN `fleet sim --mission` flies it (STT followers, ideal sensors)
    THEN the navigator reaches every item in order, at each waypoint's reach the leader is within
    1 m (and NAV_MC_ALT_RAD 0.8 m up) of the waypoint's ENU point worked out from its lat/lon, the run
    ends 2 s after the last one, and the followers' whole-flight error is rms <= 1 cm, max <= 5 cm."""
    scenario = load_scenario("live-circle")
    mission = load_mission(short_mission)
    run = simulate(scenario, "stt", mission=mission)
    flight = run.mission
    assert flight["ended"] == "the last item was reached (2 s hold)", flight
    seqs = [seq for seq, _ in flight["reached"]]
    assert seqs == [0, 1, 2, 3], flight["reached"]
    times = [t for _, t in flight["reached"]]
    assert times == sorted(times) and times[-1] < 30.0
    assert flight["ended_at_s"] == pytest.approx(times[-1] + 2.0, abs=0.01)
    assert run.t[-1] == pytest.approx(flight["ended_at_s"], abs=1e-9)
    p = run.positions()[:, 0, :]
    for (seq, t), wp in zip(flight["reached"][1:], mission.items[1:]):
        k = int(np.searchsorted(run.t, t))
        # the point as stored (degE7, MISSION_ITEM_INT's 1.1 cm steps), about the origin
        east, north, _ = frames.geodetic_to_enu(wp.x / 1e7, wp.y / 1e7, 0.0, ORIGIN[0], ORIGIN[1], 0.0)
        assert math.hypot(p[k, 0] - east, p[k, 1] - north) <= RADIUS_M, (seq, p[k])
        assert abs(p[k, 2] - ALT_M) <= 0.8, (seq, p[k])      # home on the ground: 4 m above it
        # and it flew there: far from the previous corner's neighbourhood at the start
        assert math.hypot(p[0, 0] - east, p[0, 1] - north) > 3.0 * RADIUS_M or seq == 1
    assert p[:, 2].max() == pytest.approx(ALT_M, abs=0.8)    # the takeoff item climbed to 4 m
    assert not run.diverged
    err = np.linalg.norm(run.formation_errors(), axis=2)
    for i in range(err.shape[1]):
        rms, worst = float(np.sqrt(np.mean(err[:, i] ** 2))), float(err[:, i].max())
        assert rms <= 0.01 and worst <= 0.05, (i, rms, worst)
        assert worst > 1e-5          # a leader flown by PX4's chain is not the followers' reference: not zero


def test_fleet_sim_mission_prints_the_whole_flight_figures(short_mission, cli_env):
    r = subprocess.run(["fleet", "sim", "--mission", str(short_mission), "--law", "stt", "--json"],
                       capture_output=True, text=True, env=cli_env, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["scenario"] == "live-circle" and doc["leader"]["law"] == "px4-mission"
    assert [s for s, _ in doc["mission"]["reached"]] == [0, 1, 2, 3]
    assert doc["duration_s"] == pytest.approx(doc["mission"]["ended_at_s"])
    started = doc["mission"]["started_at_s"]
    assert started == 1.0          # fleet sim --mission's hover before the mission (fleet/sim/live_path.py HOLD_S)
    for vid in ("uav1", "uav2"):
        wf = doc["whole_flight"]["stt"][vid]
        assert wf["rows"] == round((doc["duration_s"] - started) / doc["dt_s"]) + 1     # from the mission's start
        assert 0.0 < wf["rms_m"] <= 0.01 and wf["rms_m"] <= wf["max_m"] <= 0.05, wf


@pytest.mark.parametrize("broken, said", [
    (lambda items: items[2].pop("command"), "mission.items[2].command: missing"),
    (lambda items: items.clear(), "mission.items: no mission items to fly"),
])
def test_a_bad_mission_file_is_one_line_naming_file_and_item(tmp_path, cli_env, broken, said):
    items = [item(1, 22, [0, 0, 0, None, 0, 0, ALT_M]), item(2, 16, [0, 0, 0, None, *lat_lon(0, 5), ALT_M]),
             item(3, 16, [0, 0, 0, None, *lat_lon(5, 5), ALT_M])]
    broken(items)
    path = tmp_path / "bad.plan"
    write_plan(path, items)
    r = subprocess.run(["fleet", "sim", "--mission", str(path)], capture_output=True, text=True, env=cli_env,
                       timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip() == f"fleet: error: {path}: {said}", r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_a_mission_without_a_planned_home_is_refused(tmp_path, cli_env):
    path = tmp_path / "nohome.plan"
    write_plan(path, [item(1, 22, [0, 0, 0, None, 0, 0, ALT_M])], home=None)
    r = subprocess.run(["fleet", "sim", "--mission", str(path)], capture_output=True, text=True, env=cli_env,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip() == f"fleet: error: {path}: mission.plannedHomePosition: missing (the mission is placed " \
                               "about it)", r.stderr


@pytest.mark.parametrize("w", [None, 4.0])
def test_heading_frame_slots_turn_with_the_mission_leaders_tracked_yaw(tmp_path, w):
    """GIVEN fleet up's formation in the heading frame (w: the default [formation]
    heading_bandwidth_rad_s, or 4 rad/s) and a mission whose waypoint faces north
    (param4 0 deg NED: ENU yaw 90 deg), which PX4 turns at a stepped rate (MPC_YAWRAUTO_MAX)
    WHEN flown
    THEN the leader turns to 90 deg; every step's error is against d = Rz(psi_f) d_h, psi_f the
    leader's logged (psi, psi') tracked by flightcore/heading_track.py (by hand here), which lags
    the leader's yaw in the turn and meets it after; the followers hold those slots within 1 cm rms
    and 5 cm max over the whole flight, turn included (the leader's raw yaw: 0.28 m rms, 0.55 m max)."""
    import dataclasses

    from flightcore import heading_track as ht
    scenario = dataclasses.replace(load_scenario("live-circle"), frame="heading")
    if w is not None:
        scenario = dataclasses.replace(scenario, heading=ht.HeadingParams(w))
    w = scenario.heading.heading_bandwidth_rad_s
    path = tmp_path / "north.plan"
    write_plan(path, [item(1, 22, [0, 0, 0, None, 0, 0, ALT_M]),
                      item(2, 16, [0, RADIUS_M, 0, 0.0, *lat_lon(0.0, 6.0), ALT_M])])
    run = simulate(scenario, "stt", mission=load_mission(path))
    assert run.mission["ended"] == "the last item was reached (2 s hold)", run.mission
    yaw, rate = run.logs[:, 0, 10], run.logs[:, 0, 11]
    assert yaw[-1] == pytest.approx(math.pi / 2, abs=0.02)
    track, tracked = None, []
    for k, t in enumerate(run.t):
        track = ht.start(yaw[k], rate[k], t) if track is None else track
        track = ht.advance(track, yaw[k], rate[k], t, w)
        tracked.append(track.psi[0])
    tracked = np.array(tracked)
    lag = np.abs(np.angle(np.exp(1j * (tracked - yaw))))
    assert 0.1 < lag.max() < math.radians(20.0) and lag[-1] < 1e-3, (lag.max(), lag[-1])
    pos = run.positions()
    for i, d in enumerate(scenario.offsets):
        d_world = np.stack([np.cos(tracked) * d[0] - np.sin(tracked) * d[1],
                            np.sin(tracked) * d[0] + np.cos(tracked) * d[1], np.full_like(yaw, d[2])], axis=1)
        np.testing.assert_allclose(run.formation_errors()[:, i], pos[:, 0] - pos[:, i + 1] - d_world, atol=1e-9)
    e = np.linalg.norm(run.formation_errors(), axis=2)
    print(f"heading frame at w = {w:g} rad/s, one 90-degree PX4 turn: rms {np.sqrt((e ** 2).mean(axis=0)) * 1000} mm, "
          f"max {e.max(axis=0) * 1000} mm, heading lag max {math.degrees(lag.max()):.1f} deg")
    assert e.max() <= 0.05 and np.sqrt((e ** 2).mean(axis=0)).max() <= 0.01, (e.max(), np.sqrt((e ** 2).mean(axis=0)))
