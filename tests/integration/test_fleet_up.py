"""`fleet up` end to end: real sitl processes, real MAVLink, a real embedded Zenoh router."""
import json
import subprocess

from pymavlink import mavutil

from conftest import next_instance


def router_endpoint() -> str:
    return f"tcp/127.0.0.1:{17000 + next_instance()}"


def leftover_processes() -> str:
    r = subprocess.run(["pgrep", "-af", "sitl.cli --instance|fleet.cli agent"], capture_output=True, text=True)
    return r.stdout.strip()


def run(args, env, timeout):
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)


def test_fleet_up_three_drones_converges_logs_and_reports(cli_env, tmp_path):
    logs = tmp_path / "logs"
    r = run(["fleet", "up", "--drones", "3", "--duration", "10", "--log-dir", str(logs),
             "--router", router_endpoint()], cli_env, 150)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    status = [ln for ln in lines if ln.startswith("t ")]
    assert len(status) >= 7 and "rtf" in status[-1] and "uav1" in status[-1] and "uav2" in status[-1]
    assert lines[-1] == "fleet: landed, every process stopped"
    assert leftover_processes() == ""
    for vid in ("uav0", "uav1", "uav2"):
        assert (logs / f"{vid}.csv").stat().st_size > 10000
        tlog = mavutil.mavlink_connection(str(logs / f"{vid}.tlog"))
        hb = tlog.recv_match(type="HEARTBEAT")
        assert hb is not None and hb.autopilot == 12
    rep = run(["fleet", "report", str(logs), "--json", "--out", str(tmp_path / "fig")], cli_env, 60)
    assert rep.returncode == 0, rep.stderr
    doc = json.loads(rep.stdout)
    assert doc["scenario"] == "live-circle" and set(doc["laws"]["stt"]["followers"]) == {"uav1", "uav2"}
    for f in doc["laws"]["stt"]["followers"].values():
        assert f["final_rms_m"] < 0.01                    # converged: the live circle is flown to mm
    assert doc["rtf"] > 0.95 and doc["setpoint_rate_hz"] >= 90
    assert doc["latency_ms"]["p50"] < 5.0
    assert (tmp_path / "fig" / "formation_errors.png").exists()


def test_live_fast_circle_matches_the_simulation(cli_env, tmp_path):
    """paper-6pi-10s across process boundaries: final rms within max(2x fleet sim, 1 cm)."""
    logs = tmp_path / "logs"
    r = run(["fleet", "up", "--drones", "2", "--scenario", "paper-6pi-10s", "--duration", "10", "--log-dir",
             str(logs), "--router", router_endpoint()], cli_env, 150)
    assert r.returncode == 0, r.stdout + r.stderr
    live = json.loads(run(["fleet", "report", str(logs), "--json"], cli_env, 60).stdout)
    sim = json.loads(run(["fleet", "sim", "--scenario", "paper-6pi-10s", "--law", "stt", "--json"], cli_env, 60).stdout)
    live_rms = live["laws"]["stt"]["followers"]["uav1"]["final_rms_m"]
    sim_rms = sim["laws"]["stt"]["followers"]["uav1"]["final_rms_m"]
    print(f"paper-6pi-10s final rms: live {live_rms * 1000:.2f} mm, sim {sim_rms * 1000:.3f} mm; "
          f"latency {live['latency_ms']}, rate {live['setpoint_rate_hz']} Hz, rtf {live['rtf']}")
    assert live_rms <= max(2 * sim_rms, 0.01)


def test_detached_fleet_with_agent_processes_status_and_down(cli_env, tmp_path):
    ep = router_endpoint()
    r = run(["fleet", "up", "--drones", "2", "--detach", "--agent-processes", "--router", ep,
             "--log-dir", str(tmp_path)], cli_env, 120)
    try:
        assert r.returncode == 0, r.stdout + r.stderr
        assert "fleet down" in r.stdout
        st = run(["fleet", "status", "--json", "--zenoh", ep], cli_env, 30)
        assert st.returncode == 0, st.stderr
        doc = json.loads(st.stdout)
        assert doc["phase"] == "fly" and set(doc["vehicles"]) == {"uav0", "uav1"}
        v1 = doc["vehicles"]["uav1"]
        assert v1["sysid"] == 2 and v1["ports"] == {"gcs": [18571, 14550], "api": [14581, 14541]}
        assert v1["mode"] == "OFFBOARD" and v1["armed"] is True and v1["link"]["sitl_alive"]
        assert v1["formation_error_m"] is not None and v1["formation_error_m"] < 0.2
        roles = sorted((p["role"], p["vehicle"]) for p in doc["processes"])
        assert ("agent", "uav1") in roles and ("sitl", "uav0") in roles and ("router", None) in roles
        agent_pids = {p["pid"] for p in doc["processes"] if p["role"] == "agent"}
        assert doc["manager_pid"] not in agent_pids             # one process per agent
        table = run(["fleet", "status", "--zenoh", ep], cli_env, 30).stdout
        assert "uav1" in table and "OFFBOARD" in table
    finally:
        down = run(["fleet", "down", "--zenoh", ep], cli_env, 90)
    assert down.returncode == 0, down.stderr
    assert leftover_processes() == ""
    again = run(["fleet", "status", "--zenoh", ep], cli_env, 30)
    assert again.returncode != 0 and "no fleet answers" in again.stderr and "fleet up" in again.stderr


def test_bench_live_prints_its_figures(cli_env):
    r = run(["fleet", "bench", "live", "--drones", "3", "--seconds", "2", "--router", router_endpoint(), "--json"],
            cli_env, 150)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["drones"] == 3 and doc["rtf_min"] > 0.9 and doc["setpoint_rate_hz_min"] > 50
    assert doc["latency_ms_p99"] is not None and set(doc["cpu_percent"]) == {"manager", "sitl"}
    assert doc["rss_mb"]["sitl"] > 10
    assert leftover_processes() == ""
