"""`fleet sim` and `fleet bench batch` as a user runs them: output, files, exit codes, errors."""
import json
import subprocess

import pytest

from mcap_reader import decode_all


def run(args, env, timeout=120):
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)


def test_sim_json_is_one_document_with_the_schema(cli_env):
    r = run(["fleet", "sim", "--scenario", "paper-6pi-10s", "--law", "all", "--json"], cli_env)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)          # exactly one document: json.loads rejects trailing data
    assert doc["scenario"] == "paper-6pi-10s" and doc["duration_s"] == 10.0 and doc["dt_s"] == 0.001
    assert set(doc["laws"]) == {"stt", "stt-dob", "saa", "saa-paper", "pid"}
    f = doc["laws"]["stt"]["followers"]["uav1"]
    assert set(f) >= {"rms_m", "final_rms_m", "final_max_m", "recovery_s"}
    assert f["recovery_s"] is None and f["final_max_m"] < 0.005
    assert doc["laws"]["stt"]["diverged"] is False and doc["laws"]["stt"]["max_tilt_deg"] > 30
    assert set(doc["leader"]) >= {"rms_m", "final_rms_m", "final_max_m", "recovery_s"}, doc["leader"]
    assert isinstance(doc["wall_s"], (int, float)) and doc["wall_s"] >= 0, doc["wall_s"]   # printed, not judged


def test_sim_with_noisy_sensors_prints_the_estimation_floor_beside_what_the_laws_see(cli_env, tmp_path):
    """GIVEN px4-sih sensors THEN the summary carries the floor of flightcore/estimation/floor.py and, per
    follower, the error on the estimates and the estimates' relative error; ideal sensors have no floor."""
    from fleet.planning.scenario import resolve_scenario_path
    from flightcore.estimation.floor import estimation_floor
    from flightcore.sensors import load_sensor_params
    base = resolve_scenario_path("paper-6pi-10s-px4-sih").read_text()
    base = base.replace("duration = 10.0", "duration = 3.0").replace("turns = 3\n", "turns = 0.9\n")   # same turn rate
    assert "duration = 3.0" in base and "turns = 0.9" in base
    (tmp_path / "short.toml").write_text(base)
    r = run(["fleet", "sim", "--scenario", str(tmp_path / "short.toml"), "--law", "stt", "--json"], cli_env)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    want = estimation_floor(load_sensor_params({"profile": "px4-sih"}, "t"))
    assert doc["estimation_floor"]["formation_rms_m"] == pytest.approx(want.formation_m, abs=1e-5)
    assert 0.05 < want.formation_m < 0.2
    f = doc["laws"]["stt"]["followers"]["uav1"]
    assert doc["laws"]["stt"]["diverged"] is False
    assert 0.0 < f["estimate_error_final_rms_m"] < 1.0 and 0.0 < f["seen_final_rms_m"] < 10.0
    table = run(["fleet", "sim", "--scenario", str(tmp_path / "short.toml"), "--law", "stt"], cli_env)
    assert table.returncode == 0 and "no law's true formation error rms goes below 0.091" in table.stdout, table.stdout
    ideal = run(["fleet", "sim", "--scenario", "paper-6pi-10s", "--law", "stt", "--json"], cli_env)
    assert json.loads(ideal.stdout)["estimation_floor"] is None


def test_sim_reports_the_paper_form_saa_turning_over_where_stt_holds(cli_env):
    # Figs 19-20 at the paper's turn rate on a 10 m circle (README, Results: where SAA diverges)
    r = run(["fleet", "sim", "--scenario", "paper-6pi-10s-r10", "--law", "all", "--json"], cli_env)
    assert r.returncode == 0, r.stderr
    laws = json.loads(r.stdout)["laws"]
    assert laws["saa-paper"]["diverged"] is True and 0.5 < laws["saa-paper"]["diverged_at_s"] < 1.5
    assert laws["saa-paper"]["followers"]["uav1"]["final_max_m"] is None
    assert laws["stt"]["diverged"] is False and laws["stt"]["followers"]["uav1"]["final_max_m"] < 0.02
    table = run(["fleet", "sim", "--scenario", "paper-6pi-10s-r10", "--law", "saa-paper"], cli_env)
    assert table.returncode == 0, table.stderr
    assert "saa-paper DIVERGED at t = 0.808 s: uav1: turned over (roll or pitch past 180 deg)" in table.stdout


def test_sim_table_and_out_dir(cli_env, tmp_path):
    out = tmp_path / "out"
    r = run(["fleet", "sim", "--scenario", "paper-disturbance", "--law", "stt", "--out", str(out)], cli_env)
    assert r.returncode == 0, r.stderr
    assert "stt" in r.stdout and "uav2" in r.stdout and "recovery" in r.stdout
    names = {p.name for p in out.iterdir()}
    assert {"trajectories_3d.png", "formation_errors.png", "attitude_stt.png", "inputs_stt.png",
            "summary.json", "timeseries.csv"} <= names
    assert (out / "trajectories_3d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = (out / "timeseries.csv").read_text().splitlines()
    assert lines[0].startswith("law,t_s,uav0_x") and len(lines) == 1 + 1001    # 100 Hz over 10 s
    assert json.loads((out / "summary.json").read_text())["laws"]["stt"]["followers"]["uav1"]["recovery_s"] <= 2.5
    mcap = decode_all(out / "stt" / "fleet.mcap")          # the run as ROS 2 tools open it
    assert {"/fmu/out/vehicle_local_position_v1", "/px4_1/fleet/formation_status",
            "/px4_2/fmu/in/vehicle_attitude_setpoint_v1"} <= set(mcap), sorted(mcap)
    assert all(len(msgs) > (10 if topic.endswith("vehicle_status_v1") else 1000)       # 2 Hz / 250 Hz over 10 s
               for topic, (_schema, msgs) in mcap.items()), {t: len(m) for t, (_s, m) in mcap.items()}


@pytest.mark.parametrize("args,needle", [
    (["--scenario", "nope"], "no scenario named 'nope'"),
    (["--scenario", "paper-6pi-10s", "--law", "lqr"],
     "--law: unknown law 'lqr' (known: stt, stt-dob, saa, saa-paper, pid, all)"),
    (["--scenario", "paper-6pi-10s", "--law", "stt,lqr"], "--law: unknown law 'lqr'"),
    (["--law", "stt"], "--scenario"),
])
def test_sim_bad_arguments_are_one_line_without_traceback(cli_env, args, needle):
    r = run(["fleet", "sim"] + args, cli_env)
    assert r.returncode != 0
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_scenario_file_names_file_and_key(cli_env, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('duration = 5.0\n[trajectory]\nkind = "ascending_circle"\nradius = -1.0\nturns = 1\nstart = [0, 0, 0]\n')
    r = run(["fleet", "sim", "--scenario", str(p)], cli_env)
    assert r.returncode == 2
    assert r.stderr.strip() == f"fleet: error: {p}.trajectory.radius: must be positive, got -1.0"
    r = run(["fleet", "--debug", "sim", "--scenario", str(p)], cli_env)
    assert r.returncode != 0 and "Traceback" in r.stderr


@pytest.mark.parametrize("key,value,why", [
    ("max_offset_m", "-1.0", "-1.0 is outside [0.5, 1000.0] m"),
    ("max_offset_m", '"20"', "expected a number (m), got '20'"),
    ("min_separation_m", "-0.5", "-0.5 is outside [0.1, 50.0] m"),
    ("min_separation_m", "[0.5]", "expected a number (m), got [0.5]"),
    ("min_separation_m", "nan", "must be finite, got nan"),
])
def test_formation_limits_are_checked_when_the_scenario_loads(cli_env, tmp_path, key, value, why):
    """GIVEN a scenario whose [formation] sets the operator limit `key` (gcs offset / preset) to a
    negative or non-numeric value WHEN `fleet sim --scenario FILE` loads it THEN exit 2 before any
    simulation, with exactly one line naming the file and the key, and no traceback."""
    p = tmp_path / "limits.toml"
    p.write_text('duration = 5.0\n[trajectory]\nkind = "ascending_circle"\nradius = 2.0\nturns = 1\n'
                 f'start = [0, 0, 0]\n[formation]\noffsets = [[1.0, 1.0, 0.4]]\n{key} = {value}\n')
    r = run(["fleet", "sim", "--scenario", str(p), "--json"], cli_env)
    assert (r.returncode, r.stdout) == (2, ""), f"exit {r.returncode}, stdout {r.stdout[:300]!r}, stderr {r.stderr!r}"
    assert r.stderr.strip() == f"fleet: error: {p}.formation.{key}: {why}", r.stderr
    assert "Traceback" not in r.stderr


# `fleet bench batch --json`: each figure and its type. A benchmark prints figures; how fast this host
# runs is not the test's business, so the figures are checked for presence, type and sign only.
BENCH_FIGURES = ("closed_loop_drone_steps_per_s", "plant_only_drone_steps_per_s", "closed_loop_real_time_factor",
                 "peak_rss_mb")


def assert_bench_run(doc, drones, threads=1):
    shown = json.dumps(doc)
    extra = {"probe_drone_steps_per_s"} if threads > 1 or doc.get("engine") == "simd" else set()
    assert set(doc) - {"note"} == {"drones", "engine", "threads", "dt_s", *BENCH_FIGURES, *extra}, shown
    assert doc["threads"] == (threads if doc["engine"] in ("kernel", "simd") else 1), shown
    assert doc["drones"] == drones and isinstance(doc["drones"], int), shown
    assert isinstance(doc["engine"], str) and doc["engine"], shown
    assert doc["dt_s"] == 0.001, shown
    for key in BENCH_FIGURES:
        v = doc[key]
        assert isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0, f"{key}: {v!r} in {shown}"


def test_bench_batch_prints_figures(cli_env):
    """GIVEN `fleet bench batch --drones 100 --json` WHEN it runs THEN exactly one JSON document with
    every figure, each a positive number (no speed is asserted: the host's speed varies)."""
    r = run(["fleet", "bench", "batch", "--drones", "100", "--seconds", "0.3", "--json"], cli_env)
    assert r.returncode == 0, r.stderr
    assert_bench_run(json.loads(r.stdout), 100)


def test_bench_batch_list_gives_one_run_per_size_in_order(cli_env):
    """GIVEN --drones 20,1 WHEN it runs THEN {"runs": [...]}: one document per size, in the order given."""
    r = run(["fleet", "bench", "batch", "--drones", "20,1", "--seconds", "0.2", "--json"], cli_env)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert set(doc) == {"runs"} and [x.get("drones") for x in doc["runs"]] == [20, 1], r.stdout
    for x, n in zip(doc["runs"], (20, 1)):
        assert_bench_run(x, n)


def test_bench_batch_in_two_threads_says_so_and_prints_the_one_thread_probe(cli_env):
    """GIVEN --threads 2 WHEN it runs THEN its document says 2 threads (the C kernel) and carries the
    host-speed probe, which stays the 1-thread N = 1000 figure."""
    r = run(["fleet", "bench", "batch", "--drones", "100", "--seconds", "0.3", "--threads", "2", "--json"], cli_env)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert_bench_run(doc, 100, threads=2)
    assert doc["probe_drone_steps_per_s"] > 0


def test_console_scripts_have_help(cli_env):
    for prog in (["fleet", "--help"], ["gcs", "--help"], ["sitl", "--help"], ["fleet", "sim", "--help"]):
        r = run(prog, cli_env)
        assert r.returncode == 0 and "usage" in r.stdout.lower()


def test_bench_batch_simd_in_two_threads_names_its_engine_beside_the_scalar_probe(cli_env):
    """GIVEN --engine simd --threads 2 WHEN it runs THEN its document names the SIMD engine in 2
    threads and carries the probe, still the scalar kernel's 1-thread N = 1000 figure."""
    r = run(["fleet", "bench", "batch", "--drones", "100", "--seconds", "0.3", "--engine", "simd", "--threads", "2",
             "--json"], cli_env)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["engine"] == "simd", r.stdout
    assert_bench_run(doc, 100, threads=2)
    assert doc["probe_drone_steps_per_s"] > 0
