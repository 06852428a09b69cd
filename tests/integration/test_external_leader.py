"""`fleet up --leader external`: the fleet forms up around the hovering leader, hands it over, and
the followers hold the formation on whatever a ground station makes the leader do; landing the
leader lands the fleet. Real sitl processes, real MAVLink from a ground station's socket, real
Zenoh; in lockstep, so every vehicle's rows stand on one sim clock and the errors are the truth."""
import json
import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from external_leader_helpers import GroundStation, true_errors
from fleet.analysis.report import read_fly_rows
from harness import run_fleet
from waiting import wait_for

pytestmark = pytest.mark.integration


def test_followers_hold_the_formation_on_a_leader_flown_by_a_ground_station(cli_env, tmp_path, ports):
    """GIVEN `fleet up --drones 3 --leader external --lockstep` on the test's instances
    WHEN the fleet says the leader is ours, a ground station repositions it 20 m north, 10 m east and
    3 m up (DO_REPOSITION: PX4's position controller flies it, jerk-limited, at up to MPC_XY_CRUISE),
    then lands it (NAV_LAND)
    THEN the followers, flying STT on the leader's measured state and derived jerk and snap, stay
    within 1 cm rms and 5 cm max of their slots over the whole flight (rebuilt from the CSVs on
    the one sim clock, and as `fleet report --json` whole_flight says); the fleet lands by itself
    when the leader lands, exits 0 and leaves no process."""
    from concurrent.futures import ThreadPoolExecutor
    logs = tmp_path / "logs"
    args = ["fleet", "up", "--drones", "3", "--leader", "external", "--lockstep", "--speed", "max",
            "--duration", "200", "--log-dir", logs, *ports.fleet_args()]
    with ThreadPoolExecutor(1) as pool:
        fleet = pool.submit(run_fleet, args, cli_env, 400, ports.router)
        wait_for("the fleet to hand the leader over", lambda: _handed_over(fleet, cli_env, ports), 240, poll_s=1.0)
        gs = GroundStation(ports.instance(0))
        try:
            start = gs.position()
            assert gs.goto_offset(20.0, 10.0, 3.0) == 0
            wait_for("the leader at the goto's target", lambda: _moved(gs, start) > 21.0, 120)
            time.sleep(2.0)
            landed = gs.land()
        finally:
            gs.close()
        r, _ = fleet.result(timeout=300)
    assert landed == 0, r.stdout + r.stderr
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "the leader is landing (AUTO.LAND); the followers land beside it" in out, out
    assert "fleet: landed, every process stopped" in out and not r.leftovers, out
    leader = read_fly_rows(logs / f"{ports.vid(0)}.csv")
    assert math.dist((leader["x"][0], leader["y"][0]), (leader["x"][-1], leader["y"][-1])) > 20.0
    for k in (1, 2):
        e = true_errors(leader, read_fly_rows(logs / f"{ports.vid(k)}.csv"))
        rms, peak = float((e ** 2).mean() ** 0.5), float(e.max())
        print(f"{ports.vid(k)}: true error over the external flight rms {rms * 1000:.2f} mm, max {peak * 1000:.2f} mm")
        assert len(e) > 500 and rms <= 0.01 and peak <= 0.05
    rep = subprocess.run(["fleet", "report", str(logs), "--json"], capture_output=True, text=True, env=cli_env,
                         timeout=120)
    assert rep.returncode == 0, rep.stderr
    whole = json.loads(rep.stdout)["whole_flight"]
    assert set(whole) == {ports.vid(1), ports.vid(2)}
    assert all(w["rows"] > 500 and w["rms_m"] <= 0.01 and w["max_m"] <= 0.05 for w in whole.values()), whole


def _handed_over(fleet, env, ports) -> bool:
    if fleet.done():                # it ended before the handover: let the result say why
        r, _ = fleet.result()
        raise AssertionError(r.stdout + r.stderr)
    r = subprocess.run(["fleet", "status", "--json", "--zenoh", ports.router], capture_output=True, text=True,
                       env=env, timeout=30)
    if r.returncode != 0:           # not up yet
        return False
    doc = json.loads(r.stdout)
    assert doc["leader_mode"] == "external"
    return doc["phase"] == "fly" and doc["vehicles"][doc["leader"]]["mode"] == "AUTO.LOITER"


def _moved(gs, start) -> float:
    lat, lon, _ = gs.position()
    return math.hypot((lat - start[0]) * 111320.0, (lon - start[1]) * 111320.0 * math.cos(math.radians(lat)))


def _plan(path, home_lat: float, home_lon: float, points_en, up_m: float, yaws_ned_deg=None) -> None:
    """A QGroundControl .plan of waypoints (east, north) m from home at up_m above it, each facing
    its yaw (NED degrees, param4) if given, else keeping the heading."""
    items = []
    yaws = yaws_ned_deg or [None] * len(points_en)
    for k, ((e, n), yaw) in enumerate(zip(points_en, yaws)):
        lat = home_lat + n / 111320.0
        lon = home_lon + e / (111320.0 * math.cos(math.radians(home_lat)))
        items.append({"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": k + 1, "frame": 3,
                      "params": [0, 0, 0, yaw, lat, lon, up_m]})
    path.write_text(json.dumps({"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
                                "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15,
                                            "hoverSpeed": 5, "plannedHomePosition": [home_lat, home_lon, 488],
                                            "items": items},
                                "geoFence": {"version": 2, "polygons": [], "circles": []},
                                "rallyPoints": {"version": 2, "points": []}}))


def _status(env, ports) -> dict | None:
    r = subprocess.run(["fleet", "status", "--json", "--zenoh", ports.router], capture_output=True, text=True,
                       env=env, timeout=30)
    return json.loads(r.stdout) if r.returncode == 0 else None


def test_a_new_leader_carries_on_the_external_leaders_mission_from_its_item(cli_env, tmp_path, ports):
    """GIVEN `fleet up --drones 3 --leader external --lockstep`, the leader flying a QGroundControl .plan
    of four waypoints (uploaded and started with `gcs mission`), past its second item
    WHEN `gcs leader set` makes a follower the leader mid-mission
    THEN the manager gives the new leader the mission it kept (read from the old one over its payload
    link) from the item the old one was flying, in AUTO.MISSION: the new leader flies on to the
    last waypoint, the old one and the other follower form up around it; landing it lands the fleet."""
    from concurrent.futures import ThreadPoolExecutor
    logs, plan = tmp_path / "logs", tmp_path / "square.plan"
    lead, nxt = ports.vid(0), ports.vid(1)
    args = ["fleet", "up", "--drones", "3", "--leader", "external", "--lockstep", "--speed", "max",
            "--duration", "300", "--log-dir", logs, *ports.fleet_args()]
    with ThreadPoolExecutor(1) as pool:
        fleet = pool.submit(run_fleet, args, cli_env, 500, ports.router)
        wait_for("the fleet to hand the leader over", lambda: _handed_over(fleet, cli_env, ports), 240, poll_s=1.0)
        gs = GroundStation(ports.instance(0))
        lat, lon, _ = gs.position()
        gs.close()
        p0 = _status(cli_env, ports)["vehicles"][lead]["position_enu_m"]     # hovering: where (lat, lon) is
        corners = [(0.0, 15.0), (15.0, 15.0), (15.0, 0.0), (25.0, -10.0)]  # (east, north) from there
        _plan(plan, lat, lon, corners, 6.0)
        for cmd in (["mission", "upload", lead, str(plan)], ["mission", "start", lead]):
            r = subprocess.run(["gcs", *cmd], capture_output=True, text=True, env=cli_env, timeout=60)
            assert r.returncode == 0, r.stdout + r.stderr
        kept = wait_for("the manager to keep the mission past its second item", lambda: (
            (d := _status(cli_env, ports)) and (k := d["kept_mission"]) and k["mode"] == "AUTO.MISSION"
            and k["current"] is not None and k["current"] >= 2 and k), 180, poll_s=0.5)
        assert kept["items"] == 4 and kept["leader"] == lead
        r = subprocess.run(["gcs", "leader", "set", nxt, "--zenoh", ports.router], capture_output=True, text=True,
                           env=cli_env, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        wait_for(f"{nxt} in AUTO.MISSION", lambda: (d := _status(cli_env, ports)) and
                 d["vehicles"][nxt]["mode"] == "AUTO.MISSION", 60)
        last = (p0[0] + corners[-1][0], p0[1] + corners[-1][1])
        # it holds on the last point (PX4: loiter after the last item), the point the plan names: a
        # navigator that counted its own spawn offset (1.4 m from the old leader's) would hold off it
        wait_for(f"{nxt} holding on the last waypoint", lambda: (d := _status(cli_env, ports)) and math.dist(
            d["vehicles"][nxt]["position_enu_m"][:2], last) < 0.3, 180, poll_s=0.5)
        followers = _status(cli_env, ports)["vehicles"]
        gs = GroundStation(ports.instance(1))
        try:
            assert gs.land() == 0
        finally:
            gs.close()
        r, _ = fleet.result(timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode == 0 and not r.leftovers, out
    assert f"fleet: {nxt} leads now" in out and f"fleet: {nxt} carries on {lead}'s flight: the mission from item" \
        in out and "AUTO.MISSION ACCEPTED" in out, out
    for vid in (lead, ports.vid(2)):             # both followers formed up around the new leader
        assert followers[vid]["role"] == "follower" and followers[vid]["formation_error_m"] is not None
        assert followers[vid]["formation_error_m"] < 0.05, followers[vid]


def test_heading_frame_followers_hold_their_slots_through_the_missions_corners(cli_env, tmp_path, ports):
    """GIVEN `fleet up --drones 3 --leader external --lockstep` with fleet up's formation in the
    heading frame, the leader flying a QGroundControl .plan of four waypoints, each facing along
    its leg (PX4 turns the yaw 90 deg or more at each corner at MPC_YAWRAUTO_MAX, its rate stepped)
    WHEN the leader has flown it and lands
    THEN its heading has turned through the corners, and the followers held the slots turned by the
    formation's heading (the leader's yaw tracked, flightcore/heading_track.py) within 1 cm rms
    and 5 cm max over the whole flight, corners included, rebuilt from the CSVs on one sim clock;
    the fleet lands and exits 0."""
    from concurrent.futures import ThreadPoolExecutor
    logs, plan, scenario = tmp_path / "logs", tmp_path / "square.plan", tmp_path / "heading.toml"
    text = (Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "live-circle.toml").read_text()
    scenario.write_text(text.replace("[formation]\n", '[formation]\nframe = "heading"\n'))
    lead = ports.vid(0)
    args = ["fleet", "up", "--drones", "3", "--leader", "external", "--lockstep", "--speed", "max",
            "--scenario", scenario, "--duration", "300", "--log-dir", logs, *ports.fleet_args()]
    with ThreadPoolExecutor(1) as pool:
        fleet = pool.submit(run_fleet, args, cli_env, 500, ports.router)
        wait_for("the fleet to hand the leader over", lambda: _handed_over(fleet, cli_env, ports), 240, poll_s=1.0)
        gs = GroundStation(ports.instance(0))
        try:
            lat, lon, _ = gs.position()
            p0 = _status(cli_env, ports)["vehicles"][lead]["position_enu_m"]
            corners = [(0.0, 12.0), (12.0, 12.0), (12.0, 0.0), (20.0, -8.0)]     # (east, north) from there
            _plan(plan, lat, lon, corners, 6.0, yaws_ned_deg=[0.0, 90.0, 180.0, 135.0])
            for cmd in (["mission", "upload", lead, str(plan)], ["mission", "start", lead]):
                r = subprocess.run(["gcs", *cmd], capture_output=True, text=True, env=cli_env, timeout=60)
                assert r.returncode == 0, r.stdout + r.stderr
            last = (p0[0] + corners[-1][0], p0[1] + corners[-1][1])
            wait_for("the leader holding on the last waypoint", lambda: (d := _status(cli_env, ports)) and math.dist(
                d["vehicles"][lead]["position_enu_m"][:2], last) < 0.3, 240, poll_s=0.5)
            time.sleep(2.0)
            landed = gs.land()
        finally:
            gs.close()
        r, _ = fleet.result(timeout=300)
    out = r.stdout + r.stderr
    assert landed == 0 and r.returncode == 0 and not r.leftovers, out
    leader = read_fly_rows(logs / f"{lead}.csv")
    turned = np.unwrap(leader["psi"])
    assert turned.max() - turned.min() > math.radians(120.0), (turned.min(), turned.max())
    for k in (1, 2):
        e = true_errors(leader, read_fly_rows(logs / f"{ports.vid(k)}.csv"))
        rms, peak = float((e ** 2).mean() ** 0.5), float(e.max())
        print(f"{ports.vid(k)}: heading frame, mission corners: rms {rms * 1000:.2f} mm, max {peak * 1000:.2f} mm")
        assert len(e) > 500 and rms <= 0.01 and peak <= 0.05
    _fleet_sim_within_1_5x_of_live(scenario, plan, leader, [read_fly_rows(logs / f"{ports.vid(k)}.csv") for k in (1, 2)])


def _fleet_sim_within_1_5x_of_live(scenario_path, plan, leader: dict, followers: list) -> None:
    """`fleet sim --mission` on the same scenario and plan (its live path, fleet/sim/live_path.py):
    each follower's error over the mission, from its start for as long as the simulated one lasts,
    within 1.5x of the live flight's, either way."""
    from fleet.planning.scenario import load_scenario
    from fleet.sim.live_path import live_path
    from fleet.sim.mission_leader import load_mission
    from fleet.sim.simulate import simulate
    sc = load_scenario(str(scenario_path))
    run = simulate(sc, "stt", mission=load_mission(str(plan)), live=live_path(sc.dt_s))
    started = run.mission["started_at_s"]
    sim_e = np.linalg.norm(run.formation_errors(), axis=2)[run.t >= started - 1e-9]
    t = leader["sim_s"]        # the live mission starts where the leader first turns or moves (a frame before)
    live_t0 = t[np.nonzero((np.abs(leader["psi_rate"]) > 0.05) | (np.hypot(leader["vx"], leader["vy"]) > 0.05))[0][0]]
    live_t0 -= 0.02
    for i, f in enumerate(followers):
        e = true_errors(leader, f)
        tf = f["sim_s"][(f["sim_s"] >= t[0]) & (f["sim_s"] <= t[-1])]
        window = e[(tf >= live_t0) & (tf <= live_t0 + run.t[-1] - started)]
        live_rms, sim_rms = float(np.sqrt((window ** 2).mean())), float(np.sqrt((sim_e[:, i] ** 2).mean()))
        print(f"follower {i + 1}: the mission's error, live rms {live_rms * 1000:.2f} mm (max "
              f"{window.max() * 1000:.2f}), fleet sim --mission rms {sim_rms * 1000:.2f} mm (max "
              f"{sim_e[:, i].max() * 1000:.2f})")
        assert len(window) > 500 and 1 / 1.5 <= sim_rms / live_rms <= 1.5, (live_rms, sim_rms)
