"""The heading frame live (`[formation] frame = "heading"`): a lockstep `fleet up` of real sitl
processes, real MAVLink and a real Zenoh router, whose leader's yaw reference turns with its circle.
What is asserted is the simulation's (positions and yaws at equal sim times in the agents' logs),
never the host's speed."""
import csv
import json
import math
import subprocess

import numpy as np
import pytest

from gcs_helpers import SETTLED_M, gcs, ok_json
from harness import fleet_status, run_fleet
from waiting import wait_for

pytestmark = pytest.mark.integration

D_H = ((2.0, 0.0, 0.0), (0.0, -1.5, 0.0))      # heading-circle's: 2 m behind the leader, 1.5 m to its right


def fly_rows(path) -> dict:
    """sim_s (rounded to 0.1 ms) -> (mission_t_s, position, psi, logged d) of one agent's fly rows."""
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["phase"] == "fly":
                out[round(float(row["sim_s"]), 4)] = (
                    float(row["mission_t_s"]), np.array([float(row[c]) for c in ("x", "y", "z")]),
                    float(row["psi"]), np.array([float(row[c]) for c in ("dx", "dy", "dz")]))
    return out


def rz(psi: float, d) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]])


def test_heading_frame_followers_sit_at_the_slot_turned_by_the_leaders_yaw(cli_env, tmp_path, ports):
    """GIVEN a lockstep fleet of 3 on heading-circle: its leader flies a 2 m circle (10 s a turn) with its
    yaw reference turning at 36 deg/s (yaw_rate_deg_s), followers at d_h = (2, 0, 0) and (0, -1.5, 0) in the
    heading frame
    WHEN it flies 10 s
    THEN the leader's yaw turns through 360 deg +- 10, and in the last 5 s every follower sits at
         p_l - Rz(psi_l) d_h (psi_l: the leader's logged yaw at the same sim time) within 1 cm rms
         and 2 cm at every row, where reading d_h as ENU would miss by metres; the offset each logs
         is Rz(psi_l) d_h; `fleet report` agrees (rms <= max(2 x fleet sim, 1 cm)).

    The bounds: the law's own error, bounded as in the world frame by test_lockstep's 1 cm, plus
    |d_h| |psi used - psi logged|: the follower turns d_h by the leader's sample one frame old brought
    forward along psi' with psi'' = 0, exact at this steady rate, so nothing beyond the law's error."""
    scenario = "heading-circle"
    logs = tmp_path / "logs"
    args = ["fleet", "up", "--drones", "3", "--scenario", scenario, "--duration", "10", "--lockstep",
            "--speed", "max", "--log-dir", logs, *ports.fleet_args()]
    r, _ = run_fleet(args, cli_env, 300, ports.router)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.leftovers == [], r.leftovers
    leader = fly_rows(logs / f"{ports.vid(0)}.csv")
    mission = np.array([v[0] for v in leader.values()])
    psi_l = np.unwrap([v[2] for v in leader.values()])
    turned = math.degrees(psi_l[-1] - psi_l[0])
    print(f"leader: {len(leader)} fly rows over {mission.max():.2f} s, yaw turned {turned:.1f} deg")
    assert mission.max() > 9.5 and abs(turned - 36.0 * (mission.max() - mission.min())) < 10.0
    for k, d_h in enumerate(D_H, start=1):
        follower = fly_rows(logs / f"{ports.vid(k)}.csv")
        late = [t for t, v in leader.items() if v[0] >= 5.0 and t in follower]
        assert len(late) > 400, f"{ports.vid(k)}: {len(late)} rows at the leader's sim times in the last 5 s"
        err, world_reading, logged = [], [], []
        for t in late:
            _, p_l, psi, _ = leader[t]
            _, p_f, _, d_logged = follower[t]
            want = rz(psi, d_h)
            err.append(np.linalg.norm(p_l - p_f - want))
            world_reading.append(np.linalg.norm(p_l - p_f - np.array(d_h)))
            logged.append(np.linalg.norm(d_logged - want))
        err = np.array(err)
        rms = math.sqrt(float(np.mean(err ** 2)))
        print(f"{ports.vid(k)}: |p_l - p_f - Rz(psi_l) d_h| max {err.max() * 100:.2f} cm, rms {rms * 100:.2f} cm; "
              f"d_h read as ENU: up to {max(world_reading):.2f} m; logged d vs Rz(psi_l) d_h {max(logged) * 1000:.2f} mm")
        assert err.max() < 0.02 and rms < 0.01, (err.max(), rms)
        assert max(world_reading) > 2.0
        assert max(logged) < 0.01
    rep = json.loads(subprocess.run(["fleet", "report", str(logs), "--json"], capture_output=True, text=True,
                                    env=cli_env, timeout=120).stdout)
    sim = json.loads(subprocess.run(["fleet", "sim", "--scenario", scenario, "--law", "stt", "--json"],
                                    capture_output=True, text=True, env=cli_env, timeout=300).stdout)
    for vid, f in rep["laws"]["stt"]["followers"].items():
        sim_rms = sim["laws"]["stt"]["followers"][f"uav{int(vid[3:]) - ports.instance(0)}"]["final_rms_m"]
        print(f"{vid}: lockstep final rms {f['final_rms_m'] * 1000:.2f} mm, fleet sim {sim_rms * 1000:.3f} mm")
        assert f["final_rms_m"] <= max(2 * sim_rms, 0.01), f"{vid}: {f['final_rms_m']} m"


def test_gcs_offsets_and_status_are_in_the_formations_heading_frame(cli_env, detached_fleet, tmp_path, ports):
    """GIVEN a detached lockstep fleet (speed 1) on heading-circle, flying
    WHEN the operator moves uav2 from 1.5 m right of the leader to 2 m ahead of it (`gcs offset set
    uav2 -2 0 0`, d_h = p_l - p in the leader's heading frame)
    THEN the manager takes the offset in that frame (gcs offset get: (-2, 0, 0), "heading frame"),
         gcs status and fleet status name the frame, and once uav2 settles (the manager's formation
         error < 2 cm) its logged rows sit at p_l - Rz(psi_l) (-2, 0, 0) within SETTLED_M."""
    ep = detached_fleet("--scenario", "heading-circle", "--duration", "300", "--lockstep", "--speed", "1")
    lead, f2 = ports.vid(0), ports.vid(2)

    def status():
        return ok_json(gcs(cli_env, ep, "status", "--json"))

    wait_for("the fleet flying", lambda: status()["phase"] == "fly", 180)
    doc = status()
    assert doc["frame"] == "heading"
    assert "offsets in the heading frame" in gcs(cli_env, ep, "status").stdout
    fleet_text = subprocess.run(["fleet", "status", "--zenoh", ep], capture_output=True, text=True, env=cli_env,
                                timeout=30).stdout
    assert "offsets in the heading frame" in fleet_text, fleet_text
    moved = ok_json(gcs(cli_env, ep, "offset", "set", f2, "-2", "0", "0", "--json"))
    assert moved["offset_m"] == [-2.0, 0.0, 0.0], moved

    def settled():
        v = status()["vehicles"][f2]
        return v["offset_m"] is not None and max(abs(a - b) for a, b in zip(v["offset_m"], (-2.0, 0.0, 0.0))) < 1e-3 \
            and v["formation_error_m"] is not None and v["formation_error_m"] < SETTLED_M
    wait_for(f"{f2} settled 2 m ahead of the leader", settled, 120)
    got = gcs(cli_env, ep, "offset", "get", f2)
    assert got.returncode == 0 and "[-2.0, 0.0, 0.0] m" in got.stdout and "heading frame" in got.stdout, got.stdout
    t_settled = fleet_status(cli_env, ep)["lockstep"]["sim_time_s"]
    wait_for("4 s more of flight in the new slot (sim time)",
             lambda: fleet_status(cli_env, ep)["lockstep"]["sim_time_s"] > t_settled + 4.0, 120)
    subprocess.run(["fleet", "down", "--zenoh", ep], capture_output=True, text=True, env=cli_env, timeout=90)
    leader, follower = fly_rows(tmp_path / f"{lead}.csv"), fly_rows(tmp_path / f"{f2}.csv")
    ahead = [t for t in sorted(follower) if t in leader and abs(np.linalg.norm(follower[t][3]) - 2.0) < 1e-4]
    assert ahead, "no row with uav2's offset at its new 2 m slot"
    late = [t for t in ahead if t >= ahead[0] + 1.0]   # the minimum-jerk move over, 1 s to settle
    assert len(late) > 250, f"{len(late)} rows in the new slot"
    err = [np.linalg.norm(leader[t][1] - follower[t][1] - rz(leader[t][2], (-2.0, 0.0, 0.0))) for t in late]
    print(f"{f2} 2 m ahead: |p_l - p - Rz(psi_l) d_h| max {max(err) * 100:.2f} cm over {len(late)} rows")
    assert max(err) < SETTLED_M
