"""`fleet up` end to end: real sitl processes, real MAVLink, a real embedded Zenoh router.

Every fleet flies on the test's own instance block, router and GCS port (`ports`), and only the
processes the test started are looked at or stopped. Nothing here asserts how fast the host is:
rates are counted per simulated second from the vehicles' own clocks (the `sim_s` column of each
agent CSV), and waits are for conditions, with generous timeouts.
"""
import json
import math
import os
import signal
import socket
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from faults_helpers import stop_fleet
from fleet.analysis.report import read_fly_rows
from fleet.cli.up import query_status
from fleet.live.monitor import DIVERGED_M
from flightlink.lockstep import DEFAULT_LINK_DELAY_MS
from harness import FleetProcesses, fleet_status, kill_group, run_fleet
from waiting import wait_for

ARMED = 128                                  # MAV_MODE_FLAG_SAFETY_ARMED
OFFBOARD = 6 << 16                           # PX4 custom_mode main mode


def run(args, env, timeout):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, env=env, timeout=timeout)


def finite_positive(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def sim_setpoint_rate(cols) -> float:
    """Setpoints per *simulated* second over one vehicle's fly rows (the vehicle's own clock)."""
    sim = cols["sim_s"]
    return (len(sim) - 1) / (sim.max() - sim.min())


def tlog_messages(path, types):
    log = mavutil.mavlink_connection(str(path))
    out = []
    while True:
        m = log.recv_match(type=types)
        if m is None:
            return out
        out.append(m)


def gcs_port_heartbeats(port: int, sysids: set, timeout: float = 15.0) -> set:
    """The system ids whose HEARTBEAT reaches a ground station listening on UDP `port`."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.2)
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    heard = set()
    end = time.monotonic() + timeout
    try:
        while heard != sysids and time.monotonic() < end:
            try:
                data = sock.recv(65536)
            except socket.timeout:
                continue
            heard |= {m.get_srcSystem() for m in mav.parse_buffer(data) or [] if m.get_type() == "HEARTBEAT"}
    finally:
        sock.close()
    return heard


@contextmanager
def foreground_fleet(args, env, endpoint, timeout=240.0):
    """A foreground `fleet up` run by run_fleet in a thread, so the test can act on it meanwhile.
    `.result()` waits for its end; if the test leaves first, its manager gets SIGTERM (stop_fleet)."""
    pool = ThreadPoolExecutor(1)
    future = pool.submit(run_fleet, args, env, timeout, endpoint)
    future.status = lambda: query_status(endpoint, timeout=2.0)
    try:
        yield future
    finally:
        stop_fleet(future, endpoint)
        pool.shutdown()


def wait_flying(fleet, timeout=150.0) -> dict:
    def flying():
        if fleet.done():
            r, _ = fleet.result()
            raise AssertionError(f"the fleet ended before flying (exit {r.returncode}):\n{r.stdout}\n{r.stderr}")
        doc = fleet.status()
        return doc if doc and doc.get("phase") == "fly" else None
    return wait_for("the fleet to fly", flying, timeout)


def test_fleet_up_three_drones_converges_logs_and_reports(cli_env, tmp_path, ports):
    """GIVEN `fleet up --drones 3 --duration 6 --log-dir` on the test's instances
    THEN it takes off, forms up, flies, prints a line a second, lands and exits 0 with every
    child stopped; each vehicle leaves a tlog (PX4 HEARTBEATs, system id = instance + 1) and a CSV;
    `fleet report` converges to mm and the followers sent >= 95 setpoints per simulated second."""
    logs = tmp_path / "logs"
    r, _ = run_fleet(["fleet", "up", "--drones", "3", "--duration", "6", "--log-dir", logs, *ports.fleet_args()],
                     cli_env, 180, ports.router)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.leftovers == [], f"processes of the fleet still running after it exited: {r.leftovers}"
    lines = r.stdout.splitlines()
    status = [ln for ln in lines if ln.startswith("t ")]
    assert len(status) >= 5, f"expected a status line a second over 6 s:\n{r.stdout}"
    assert "rtf" in status[-1] and ports.vid(1) in status[-1] and ports.vid(2) in status[-1], status[-1]
    assert lines[-1] == "fleet: landed, every process stopped", r.stdout
    vids = [ports.vid(k) for k in range(3)]
    for k, vid in enumerate(vids):
        assert (logs / f"{vid}.csv").stat().st_size > 10000, f"{vid}.csv is nearly empty"
        hbs = tlog_messages(logs / f"{vid}.tlog", "HEARTBEAT")
        assert hbs, f"{vid}.tlog has no HEARTBEAT"
        assert {hb.autopilot for hb in hbs} == {mavutil.mavlink.MAV_AUTOPILOT_PX4}, f"{vid}: not PX4 heartbeats"
        assert {hb.get_srcSystem() for hb in hbs} == {ports.instance(k) + 1}, f"{vid}: system id is not I+1"
        assert any(hb.base_mode & ARMED and hb.custom_mode == OFFBOARD for hb in hbs), f"{vid} never flew OFFBOARD"
        assert not hbs[-1].base_mode & ARMED, f"{vid} still armed at the end: not landed and disarmed"
    rates = {vid: round(float(sim_setpoint_rate(read_fly_rows(logs / f"{vid}.csv"))), 2) for vid in vids[1:]}
    print(f"setpoints per simulated second: {rates}")
    for vid, rate in rates.items():
        assert rate >= 95.0, f"{vid}: {rate:.1f} setpoints per simulated second, expected 100 (>= 95)"
    rep = run(["fleet", "report", logs, "--json", "--out", tmp_path / "fig"], cli_env, 60)
    assert rep.returncode == 0, rep.stderr
    doc = json.loads(rep.stdout)
    assert doc["scenario"] == "live-circle" and set(doc["laws"]["stt"]["followers"]) == set(vids[1:]), doc
    for vid, f in doc["laws"]["stt"]["followers"].items():
        assert f["final_rms_m"] < 0.01, f"{vid} did not converge: final rms {f['final_rms_m']} m"
    # the host-speed figures are reported, not asserted (they are the benchmark's business)
    assert finite_positive(doc["rtf"]) and finite_positive(doc["setpoint_rate_hz"]), doc
    assert finite_positive(doc["latency_ms"]["p50"]) and finite_positive(doc["latency_ms"]["p99"]), doc
    assert (tmp_path / "fig" / "formation_errors.png").exists()


def test_live_fast_circle_matches_the_simulation(cli_env, tmp_path, ports):
    """paper-6pi-10s across process boundaries, in lockstep with no transport delay (what the MAVLink
    and Zenoh path itself costs, whatever the host): final rms within max(2x fleet sim, 1 cm)."""
    logs = tmp_path / "logs"
    r, _ = run_fleet(["fleet", "up", "--drones", "2", "--scenario", "paper-6pi-10s", "--duration", "10",
                      "--lockstep", "--link-delay-ms", "0", "--log-dir", logs, *ports.fleet_args()],
                     cli_env, 180, ports.router)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.leftovers == [], r.leftovers
    rep = run(["fleet", "report", logs, "--json"], cli_env, 60)
    assert rep.returncode == 0, rep.stderr
    live = json.loads(rep.stdout)
    sim = json.loads(run(["fleet", "sim", "--scenario", "paper-6pi-10s", "--law", "stt", "--json"], cli_env, 60).stdout)
    live_rms = live["laws"]["stt"]["followers"][ports.vid(1)]["final_rms_m"]
    sim_rms = sim["laws"]["stt"]["followers"]["uav1"]["final_rms_m"]
    print(f"paper-6pi-10s final rms: live {live_rms * 1000:.2f} mm, sim {sim_rms * 1000:.3f} mm; "
          f"latency {live['latency_ms']}, rate {live['setpoint_rate_hz']} Hz, rtf {live['rtf']}")
    assert live_rms <= max(2 * sim_rms, 0.01), f"live {live_rms} m against fleet sim's {sim_rms} m"


def test_detached_fleet_with_agent_processes_status_and_down(cli_env, detached_fleet):
    """GIVEN `fleet up --drones 4 --detach --agent-processes` (4 drones: one sitl per vehicle, the default)
    THEN `fleet status` shows every vehicle's sysid and ports (GCS link to the fleet's --gcs-port),
    OFFBOARD and in formation, one sitl and one agent process per vehicle;
    WHEN `fleet down` THEN every process of the fleet is gone and `fleet status` finds no fleet."""
    ports = detached_fleet.ports
    ep = detached_fleet("--agent-processes", drones=4)
    vids = [ports.vid(k) for k in range(4)]
    doc = fleet_status(cli_env, ep)
    detached_fleet.processes.record(doc)
    assert doc["phase"] == "fly" and set(doc["vehicles"]) == set(vids) and doc["leader"] == vids[0], doc
    for k, vid in enumerate(vids):
        v, i = doc["vehicles"][vid], ports.instance(k)
        assert v["sysid"] == i + 1, v
        assert v["ports"] == {"gcs": [18570 + i, ports.gcs_port], "api": [14580 + i, 14540 + i],
                              "payload": [14280 + i, 14030 + i]}, v
        assert v["mode"] == "OFFBOARD" and v["armed"] is True and v["link"]["sitl_alive"], v
    errors = wait_for("every follower within 5 cm of its slot", lambda: (lambda d: d if all(
        d["vehicles"][x]["formation_error_m"] is not None and d["vehicles"][x]["formation_error_m"] < 0.05
        for x in vids[1:]) else None)(fleet_status(cli_env, ep)), 60)
    assert errors
    sitl = {p["vehicle"]: p["pid"] for p in doc["processes"] if p["role"] == "sitl"}
    agents = {p["vehicle"]: p["pid"] for p in doc["processes"] if p["role"] == "agent"}
    assert set(sitl) == set(vids) and len(set(sitl.values())) == 4, f"up to 4 drones: one sitl each: {sitl}"
    assert set(agents) == set(vids) and len(set(agents.values())) == 4, f"one process per agent: {agents}"
    assert doc["manager_pid"] not in agents.values()
    assert ("router", None) in {(p["role"], p["vehicle"]) for p in doc["processes"]}
    # the GCS links send to the fleet's --gcs-port (PX4's 14550): a ground station there hears every vehicle
    heard = gcs_port_heartbeats(ports.gcs_port, {ports.instance(k) + 1 for k in range(4)})
    assert heard == {ports.instance(k) + 1 for k in range(4)}, f"HEARTBEATs on --gcs-port {ports.gcs_port}: {heard}"
    table = run(["fleet", "status", "--zenoh", ep], cli_env, 30)
    assert table.returncode == 0 and vids[1] in table.stdout and "OFFBOARD" in table.stdout, table.stdout
    down = run(["fleet", "down", "--zenoh", ep], cli_env, 90)
    assert down.returncode == 0, down.stderr
    wait_for("every process of the fleet to stop", lambda: not detached_fleet.processes.alive(), 10, 0.1)
    again = run(["fleet", "status", "--zenoh", ep], cli_env, 30)
    assert again.returncode != 0 and "no fleet answers" in again.stderr and "fleet up" in again.stderr, again


def test_bench_live_prints_its_figures(cli_env, ports):
    """`fleet bench live` prints one document of figures; their values are the host's business, so
    only their presence, types and sanity (finite, positive) are checked, not their size."""
    r, _ = run_fleet(["fleet", "bench", "live", "--drones", "3", "--seconds", "2", *ports.fleet_args(), "--json"],
                     cli_env, 180, ports.router)
    assert r.returncode == 0, r.stderr
    assert r.leftovers == [], r.leftovers
    doc = json.loads(r.stdout)
    assert doc["drones"] == 3 and doc["sitl_processes"] == 3, doc
    for key in ("seconds", "rtf_min", "rtf_median", "setpoint_rate_hz_min", "latency_ms_p50", "latency_ms_p99",
                "probe_drone_steps_per_s"):
        assert finite_positive(doc[key]), f"{key}: {doc[key]!r}"
    assert doc["rtf_min"] <= doc["rtf_median"] and doc["latency_ms_p50"] <= doc["latency_ms_p99"], doc
    assert isinstance(doc["sitl_stalls_max"], int) and doc["sitl_stalls_max"] >= 0, doc
    assert doc["formation_error_m_max"] is not None and math.isfinite(doc["formation_error_m_max"]), doc
    assert set(doc["cpu_percent"]) == {"manager", "sitl"} and set(doc["rss_mb"]) == {"manager", "sitl"}, doc
    for role in ("manager", "sitl"):
        assert finite_positive(doc["cpu_percent"][role]) and finite_positive(doc["rss_mb"][role]), doc
    assert doc["agent_processes"] == 0 and "agent processes' zenoh threads" not in doc["cost_us_per_drone_per_sim_s"]


def test_bench_live_flies_over_px4s_zenoh_interface_when_asked(cli_env, ports):
    """GIVEN `fleet bench live --link px4-zenoh` THEN the agents fly over the vehicles' PX4 Zenoh
    interface: the vehicles' CDR publishing costs CPU and no MAVLink reaches them from the agents;
    the interface off with that link is refused in one line, exit 2."""
    r, _ = run_fleet(["fleet", "bench", "live", "--drones", "3", "--seconds", "2", "--link", "px4-zenoh",
                      *ports.fleet_args(), "--json"], cli_env, 180, ports.router)
    assert r.returncode == 0 and r.leftovers == [], r.stderr
    doc = json.loads(r.stdout)
    costs = doc["cost_us_per_drone_per_sim_s"]
    assert doc["link"] == "px4-zenoh" and doc["px4_zenoh"] is True and finite_positive(doc["setpoint_rate_hz_min"])
    assert finite_positive(costs["vehicle zenoh"]) and costs["vehicle mavlink_in"] == 0.0, costs
    r = subprocess.run(["fleet", "bench", "live", "--link", "px4-zenoh", "--px4-zenoh", "off"], capture_output=True,
                       text=True, env=cli_env, timeout=60)
    assert r.returncode == 2 and r.stderr.strip() == ("fleet: error: --link px4-zenoh: the agents fly over the "
                                                      "vehicles' PX4 Zenoh interface; not with --px4-zenoh off"), r.stderr


def test_bench_live_reads_agents_in_processes_of_their_own(cli_env, ports):
    """GIVEN `fleet bench live --drones 3 --agent-processes 2` (uav<0> and uav<1> in one `fleet agent
    --vehicle I,I` process, uav<2> in another) THEN the fleet flies, and the figures the benchmark
    asked every agent for over Zenoh (setpoints, latencies, CPU parts) are there for both followers
    in both processes; the two agent processes' CPU is counted apart; nothing is left running."""
    r, _ = run_fleet(["fleet", "bench", "live", "--drones", "3", "--seconds", "2", "--agent-processes", "2",
                      *ports.fleet_args(), "--json"], cli_env, 180, ports.router)
    assert r.returncode == 0, r.stderr
    assert r.leftovers == [], r.leftovers
    doc = json.loads(r.stdout)
    assert doc["drones"] == 3 and doc["agent_processes"] == 2, doc
    for key in ("rtf_min", "setpoint_rate_hz_min", "latency_ms_p50", "latency_ms_p99"):
        assert finite_positive(doc[key]), f"{key}: {doc[key]!r}"
    assert set(doc["cpu_percent"]) == {"manager", "sitl", "agents"}, doc
    assert finite_positive(doc["cpu_percent"]["agents"]) and finite_positive(doc["rss_mb"]["agents"]), doc
    costs = doc["cost_us_per_drone_per_sim_s"]
    assert finite_positive(costs["agent law"]) and finite_positive(costs["agent processes' zenoh threads"]), costs


def test_six_drones_share_sitl_processes_fly_in_formation_and_a_diverged_follower_ends_the_run(
        cli_env, tmp_path, ports):
    """GIVEN `fleet up --drones 6` (above 4 drones the default is one sitl process per core)
    THEN `fleet status` shows several vehicles per sitl pid, each with its own sysid and ports, and
    every vehicle flying OFFBOARD in formation;
    WHEN a follower is pushed more than 25 m out of its slot (a 200 N pulse through its simulator plane)
    THEN `fleet up` lands the rest and exits 1 naming it; nothing is left running."""
    n, logs = 6, tmp_path / "logs"
    vids = [ports.vid(k) for k in range(n)]
    cores = os.cpu_count() or 2
    per_sitl = math.ceil(n / cores)                    # the README's rule: one process per core
    with foreground_fleet(["fleet", "up", "--drones", n, "--log-dir", logs, *ports.fleet_args()], cli_env,
                          ports.router) as fleet:
        wait_flying(fleet)
        doc = wait_for("every follower within 5 cm of its slot", lambda: (lambda d: d if d and all(
            d["vehicles"][x]["formation_error_m"] is not None and d["vehicles"][x]["formation_error_m"] < 0.05
            for x in vids[1:]) else None)(fleet.status()), 60)
        hosted = {}
        for p in doc["processes"]:
            if p["role"] == "sitl":
                hosted.setdefault(p["pid"], []).append(p["vehicle"])
        assert sorted(v for vs in hosted.values() for v in vs) == sorted(vids), hosted
        assert len(hosted) == math.ceil(n / per_sitl) and max(map(len, hosted.values())) == per_sitl, \
            f"{n} drones on {cores} cores: expected {per_sitl} vehicles per sitl process, got {hosted}"
        if cores <= 2:
            assert all(len(vs) >= 2 for vs in hosted.values()), f"several vehicles per sitl pid: {hosted}"
        for k, vid in enumerate(vids):
            v = doc["vehicles"][vid]
            assert v["sysid"] == ports.instance(k) + 1 and v["ports"]["gcs"][0] == 18570 + ports.instance(k), v
            assert v["mode"] == "OFFBOARD" and v["armed"] and v["link"]["sitl_alive"], v
        pushed = vids[3]
        w = run(["gcs", "wind", "pulse", pushed, "--force", "200,0,0", "--duration", "1.5", "--zenoh", ports.router],
                cli_env, 30)
        assert w.returncode == 0, w.stdout + w.stderr
        try:
            r, _ = fleet.result(90)
        except TimeoutError:
            raise AssertionError(f"fleet up flew on for 90 s after {pushed} was pushed away: no divergence "
                                 f"detected; status {fleet.status()}") from None
    assert r.returncode == 1, f"expected exit 1 for a diverged follower:\n{r.stdout}\n{r.stderr}"
    assert f"{pushed} diverged: formation error" in r.stderr, r.stderr
    err = float(r.stderr.split(f"{pushed} diverged: formation error ")[1].split()[0])
    assert err >= DIVERGED_M, r.stderr
    assert r.leftovers == [], r.leftovers
    print(f"{n} drones: sitl processes {hosted}; {r.stderr.strip()}")
    for vid in vids:
        if vid == pushed:
            continue
        hb = tlog_messages(logs / f"{vid}.tlog", "HEARTBEAT")[-1]
        assert not hb.base_mode & ARMED, f"{vid} was not landed and disarmed after the divergence"


def test_a_vehicle_that_fails_to_start_ends_fleet_up_with_exit_1(cli_env, tmp_path, ports):
    """GIVEN the GCS port of the first follower's vehicle (UDP 18570+I) already taken
    WHEN `fleet up --drones 3` THEN it exits 1 at once, naming that vehicle's sitl (not a timeout),
    and every process it started is stopped."""
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        blocker.bind(("0.0.0.0", 18570 + ports.instance(1)))
        t0 = time.monotonic()
        r, fp = run_fleet(["fleet", "up", "--drones", "3", "--duration", "5", "--log-dir", tmp_path,
                           *ports.fleet_args()], cli_env, 120, ports.router)
        took = time.monotonic() - t0
    finally:
        blocker.close()
    assert r.returncode == 1, r.stdout + r.stderr
    assert f"{ports.vid(1)}: sitl exited with code" in r.stderr, r.stderr
    assert "timed out" not in r.stderr, r.stderr
    assert "in use" in (tmp_path / f"{ports.vid(1)}-sitl.log").read_text()
    assert r.leftovers == [], r.leftovers
    assert len(fp.pids) >= 4, f"the run file listed fewer processes than the three sitl + manager: {fp.pids}"
    print(f"fails to start: exit 1 after {took:.1f} s: {r.stderr.strip()}")


def test_bench_live_in_lockstep_counts_sim_time(cli_env, ports):
    """`fleet bench live --lockstep --seconds 3`: the window is 3 s of sim time, every follower sends
    100 setpoints per second of its own sim clock, the latency is the modelled link delay exactly,
    and the speed reached and the CPU per drone per sim second are reported (not judged)."""
    r, _ = run_fleet(["fleet", "bench", "live", "--lockstep", "--drones", "3", "--seconds", "3", *ports.fleet_args(),
                      "--json"], cli_env, 180, ports.router)
    assert r.returncode == 0, r.stderr
    assert r.leftovers == [], r.leftovers
    doc = json.loads(r.stdout)
    assert doc["lockstep_speed"] == "max" and 3.0 <= doc["sim_seconds"] <= 3.3, doc
    assert 99.5 <= doc["setpoint_rate_hz_min"] <= 100.5, doc
    assert doc["latency_ms_p50"] == doc["latency_ms_p99"] == float(DEFAULT_LINK_DELAY_MS), doc
    assert finite_positive(doc["sim_s_per_wall_s"]), doc
    assert all(finite_positive(v) for v in doc["cpu_ms_per_drone_per_sim_s"].values()), doc


def test_bench_live_stopped_by_sigterm_stops_its_fleet(cli_env, ports):
    """GIVEN `fleet bench live --lockstep` flying (its manager runs in a thread of the benchmark)
    WHEN the benchmark's own process, not its group, gets SIGTERM THEN it ends as Ctrl-C would
    ("interrupted", non-zero) and no sitl process of its fleet is left running."""
    fp = FleetProcesses(ports.router)
    p = subprocess.Popen(["fleet", "bench", "live", "--lockstep", "--drones", "2", "--seconds", "600",
                          *[str(a) for a in ports.fleet_args()], "--json"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=cli_env, start_new_session=True)
    fp.pids.add(p.pid)
    try:
        wait_for("the benchmark's sitl processes", lambda: len(fp.record()) >= 3, 90)
        os.kill(p.pid, signal.SIGTERM)
        _, err = p.communicate(timeout=60)
        assert p.returncode != 0 and "interrupted" in err, (p.returncode, err[-2000:])
        wait_for("every process of the benchmark's fleet to end", lambda: not fp.alive(), 15)
    finally:
        if p.poll() is None:
            kill_group(p.pid)
            p.wait(5)
        fp.kill()
