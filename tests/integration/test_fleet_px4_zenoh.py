"""`fleet up --link px4-zenoh`: the formation flown over PX4's own Zenoh interface alone (the agents
read vehicle_odometry / sensor_combined / vehicle_status and send offboard_control_mode +
vehicle_attitude_setpoint + vehicle_command as CDR on rmw_zenoh keys), real sitl processes and a
real router on loopback. Rates are counted per simulated second, errors from the vehicles' rows."""
import json
import socket
import subprocess
import time

import numpy as np
import pytest
import zenoh
from pyulog import ULog

from faults_helpers import Freezer, foreground, rows, wait_flying
from fleet.analysis.report import read_fly_rows
from fleet.live.agent_calls import call_each
from flightlink import requests as rq
from flightlink import zsession
from flightlink.ports import PAYLOAD_REMOTE_BASE
from flightlink.px4zenoh import rmw, topics
from harness import run_fleet
from mcap_reader import decode_all
from waiting import wait_for

pytestmark = pytest.mark.integration
GARBAGE = 40


def hold_udp(ports_: list[int]) -> list[socket.socket]:
    """Bind the ports a MAVLink agent would bind: an agent that tried would fail to start."""
    out = []
    for p in ports_:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", p))
        out.append(s)
    return out


def check_fleet_mcap(logs, ports, vids, env) -> None:
    """LOGDIR/fleet.mcap: every message decoded by mcap-ros2-support, each vehicle's topics under
    PX4's namespace, its local position the ULog's to float32, and `fleet report --mcap` lists
    them at their rates."""
    topics_ = decode_all(logs / "fleet.mcap")
    for k, vid in enumerate(vids):
        ns = f"/px4_{ports.instance(k)}"
        for topic, schema in ((f"{ns}/fmu/out/vehicle_local_position_v1", "px4_msgs/msg/VehicleLocalPosition"),
                              (f"{ns}/fmu/out/sensor_combined", "px4_msgs/msg/SensorCombined"),
                              (f"{ns}/fmu/in/vehicle_attitude_setpoint_v1", "px4_msgs/msg/VehicleAttitudeSetpoint"),
                              (f"{ns}/fleet/formation_status", "stt_fleet_msgs/msg/FormationStatus")):
            assert topics_[topic][0] == schema and len(topics_[topic][1]) > 500, (topic, topics_.get(topic, [0])[0])
        ulog = next(d for d in ULog(str(logs / f"{vid}.ulg")).data_list if d.name == "vehicle_local_position")
        last = topics_[f"{ns}/fmu/out/vehicle_local_position_v1"][1][-1]
        assert last.timestamp == int(ulog.data["timestamp"][-1]) and last.x == float(ulog.data["x"][-1]), last
    r = subprocess.run(["fleet", "report", str(logs), "--mcap", "--json"], capture_output=True, text=True, env=env,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    listed = {t["topic"]: t for t in json.loads(r.stdout)["topics"]}
    assert set(listed) == set(topics_)
    rate = listed[f"/px4_{ports.instance(1)}/fmu/out/vehicle_local_position_v1"]["rate_hz"]
    assert 90 <= rate <= 110, rate


def test_fleet_up_over_px4_zenoh_flies_the_formation_without_mavlink(cli_env, tmp_path, ports):
    """GIVEN the UDP ports where every vehicle's payload link sends (14030+I, a MAVLink agent's)
    held by the test WHEN `fleet up --drones 3 --duration 8 --link px4-zenoh --log-dir` flies, and
    40 undecodable payloads come on a follower's vehicle_odometry key mid-flight THEN the fleet
    flies and lands (exit 0, nothing left running) with no agent on MAVLink (no tlog), each
    agent's ULog whole and the fleet's MCAP read back by a ROS 2 decoder; each agent says link
    px4-zenoh, the follower counted the 40 and flew on; the followers formed up (every error under
    the 5 cm form-up tolerance before `fly`). Their accuracy and their rate, which real time leaves
    to the host (an agent behind its samples flies the newest one only: 81.8 setpoints per
    simulated second in a loaded CI run), are asserted in lockstep (the test below)."""
    logs = tmp_path / "logs"
    held = hold_udp([PAYLOAD_REMOTE_BASE + ports.instance(k) for k in range(3)])
    vids = [ports.vid(k) for k in range(3)]
    try:
        with foreground(["fleet", "up", "--drones", "3", "--duration", "8", "--link", "px4-zenoh",
                         "--log-dir", logs, *ports.fleet_args()], cli_env, ports.router) as fleet:
            wait_flying(fleet, ports.router)
            session = zsession.open_client(ports.router)
            try:
                odom = topics.BY_BASE["vehicle_odometry"]
                key = rmw.topic_key(0, odom.path(topics.namespace(ports.instance(1))), odom.type)
                pub = session.declare_publisher(key, reliability=zenoh.Reliability.RELIABLE)
                # a put made before this new session knows the key's subscribers goes nowhere (one
                # CI run counted 0 of the 40): first the match, as the vehicle's own publishers wait
                wait_for("the garbage publisher's match", lambda: pub.matching_status.matching, 10)
                for k in range(GARBAGE):
                    pub.put(b"\x00\x01\x00\x00" + bytes(k % 7))           # a CDR header, then too short
                time.sleep(0.5)
                statuses = call_each(session, {v: rq.Status() for v in vids})
            finally:
                session.close()
            r, _ = fleet.result()
    finally:
        for s in held:
            s.close()
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.leftovers == [], r.leftovers
    assert r.stdout.splitlines()[-1] == "fleet: landed, every process stopped", r.stdout
    for vid in vids:
        st = statuses[vid]
        assert st["link"] == "px4-zenoh" and st["failures"] == 0, st
        assert st["link_counters"]["rx"] > 100, st
        assert not (logs / f"{vid}.tlog").exists(), f"{vid}: a MAVLink tlog, so MAVLink was flown"
        assert not any("ulog stopped" in e for e in st["events"]), st["events"]
        names = {d.name for d in ULog(str(logs / f"{vid}.ulg")).data_list}     # its PX4 log, read by PX4's reader
        assert {"vehicle_local_position", "sensor_combined", "vehicle_status", "formation_status"} <= names, names
    assert statuses[vids[1]]["link_counters"]["bad"] == GARBAGE, statuses[vids[1]]
    assert statuses[vids[2]]["link_counters"]["bad"] == 0, statuses[vids[2]]
    check_fleet_mcap(logs, ports, vids, cli_env)
    rep = subprocess.run(["fleet", "report", str(logs), "--json"], capture_output=True, text=True, env=cli_env,
                         timeout=60)
    assert rep.returncode == 0, rep.stderr
    doc = json.loads(rep.stdout)
    finals = {v: f["final_rms_m"] for v, f in doc["laws"]["stt"]["followers"].items()}
    # the real-time error is the host's business (0.1-5 mm quiet, 18-43 mm beside the suite on 2
    # cores: these agents have no C path); the accuracy bound is the lockstep test's below
    print(f"px4-zenoh final rms (mm): { {v: round(x * 1000, 2) for v, x in finals.items()} }; "
          f"latency {doc['latency_ms']}, rate {doc['setpoint_rate_hz']} Hz")
    assert set(finals) == set(vids[1:]), finals


def test_lockstep_over_px4_zenoh_is_the_same_run_under_host_freezes_and_within_the_bound(cli_env, tmp_path, ports):
    """GIVEN `fleet up --drones 3 --scenario paper-6pi-10s --duration 10 --lockstep --speed 2 --link px4-zenoh`
    twice WHEN every process of the second run is frozen 100 ms every 500 ms THEN each vehicle's CSV
    is the same row for row (the frames are vehicle_odometry's, the setpoints fly at their stamped
    instants), each follower flew every sample (a setpoint per 10 ms frame of its fly phase), and
    the followers' final rms is within the MAVLink lockstep bound, max(2x fleet sim, 1 cm).
    AND a third run with each agent in a process of its own (`--agent-processes`: a `fleet agent`
    that reaches its vehicle through the router alone, as on another machine) logs the same rows
    too. (It was held only within 1e-6, as its flight could start 0.1 s later: an agent linked but
    not yet holding its t = 0 state missed the manager's first check. One CI run in several then
    read a float32 position a bit apart: 1.2e-7 m in ex.)"""
    runs = []
    for k, frozen in enumerate((False, True)):
        logs = tmp_path / f"run{k}"
        # --speed 2, not max: the same rows at any speed, and the tests beside it on the other core
        # (the real-time latency ones) keep their share of the CPU
        args = ["fleet", "up", "--drones", "3", "--scenario", "paper-6pi-10s", "--duration", "10", "--lockstep",
                "--speed", "2", "--link", "px4-zenoh", "--log-dir", logs, *ports.fleet_args()]
        if frozen:
            with Freezer(ports.router) as fz:
                r, _ = run_fleet(args, cli_env, 300, ports.router)
        else:
            r, _ = run_fleet(args, cli_env, 300, ports.router)
        assert r.returncode == 0, r.stdout + r.stderr
        assert r.leftovers == [], r.leftovers
        runs.append(logs)
    assert fz.freezes >= 3, f"only {fz.freezes} freezes landed in the run: it did not test anything"
    for k in range(3):
        a, b = rows(runs[0] / f"{ports.vid(k)}.csv"), rows(runs[1] / f"{ports.vid(k)}.csv")
        assert len(a) > 900, f"{ports.vid(k)}: {len(a)} rows"
        diff = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
        assert len(a) == len(b) and diff is None, f"{ports.vid(k)}: the runs differ at row {diff}"
    for vid in (ports.vid(1), ports.vid(2)):
        t = read_fly_rows(runs[1] / f"{vid}.csv")["sim_s"]
        assert len(t) > 500 and np.allclose(np.diff(t), 0.01, atol=1e-6), \
            f"{vid}: fly rows {len(t)}, steps {sorted(set(np.round(np.diff(t), 4)))} s: not one setpoint a frame"
    apart = tmp_path / "agent-processes"
    r, _ = run_fleet(["fleet", "up", "--drones", "3", "--scenario", "paper-6pi-10s", "--duration", "10", "--lockstep",
                      "--speed", "2", "--link", "px4-zenoh", "--agent-processes", "--log-dir", apart,
                      *ports.fleet_args()], cli_env, 300, ports.router)
    assert r.returncode == 0 and r.leftovers == [], r.stdout + r.stderr
    for k in range(3):
        a, b = rows(runs[0] / f"{ports.vid(k)}.csv"), rows(apart / f"{ports.vid(k)}.csv")
        diff = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
        assert len(a) == len(b) and diff is None, \
            f"{ports.vid(k)}: the agent processes' run differs at row {diff}: " \
            f"{a[diff] if diff is not None else len(a)} / {b[diff] if diff is not None else len(b)}"
    rep = json.loads(subprocess.run(["fleet", "report", str(runs[1]), "--json"], capture_output=True, text=True,
                                    env=cli_env, timeout=60).stdout)
    sim = json.loads(subprocess.run(["fleet", "sim", "--scenario", "paper-6pi-10s", "--law", "stt", "--json"],
                                    capture_output=True, text=True, env=cli_env, timeout=60).stdout)
    sim_rms = sim["laws"]["stt"]["followers"]["uav1"]["final_rms_m"]
    for vid, f in rep["laws"]["stt"]["followers"].items():
        print(f"{vid}: px4-zenoh lockstep final rms {f['final_rms_m'] * 1000:.3f} mm, fleet sim {sim_rms * 1000:.3f} mm")
        assert f["final_rms_m"] <= max(2 * sim_rms, 0.01), f"{vid}: {f['final_rms_m']} m"


def test_a_rate_other_than_the_vehicles_is_refused_over_px4_zenoh(cli_env, ports):
    """GIVEN --link px4-zenoh, whose vehicles publish vehicle_odometry at PX4's 100 Hz (the agents
    cannot set it, as a companion of a real PX4 cannot) WHEN `fleet up` or `fleet agent` is given
    --rate 50 THEN each refuses in one line naming --rate and the vehicle's rate, exit 2, no
    traceback, nothing started."""
    for args in (["fleet", "up", "--drones", "2", "--duration", "1", *ports.fleet_args()],
                 ["fleet", "agent", "--vehicle", str(ports.instance(0)), "--zenoh", ports.router]):
        r = subprocess.run([str(a) for a in args] + ["--link", "px4-zenoh", "--rate", "50"], capture_output=True,
                           text=True, env=cli_env, timeout=60)
        assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr, (args, r.stderr)
        assert r.stderr.strip() == ("fleet: error: --rate: over --link px4-zenoh the vehicle publishes "
                                    "vehicle_odometry at 100 Hz and the agents fly on each sample; --rate sets the "
                                    "MAVLink link's rates (got 50)"), r.stderr
