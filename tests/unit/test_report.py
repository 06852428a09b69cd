"""`fleet report` on log directories written, in the agents' CSV format, from in-process runs.

The run's own `summary()` is the truth: the report must reproduce it up to resampling error, and
give back exactly the rates, real-time factors and latencies planted in the logs.
"""
import csv
import dataclasses
import json
import subprocess

import numpy as np
import pytest

from fleet.agent.runner import CSV_COLUMNS
from fleet.cli import main
from fleet.metrics import follower_metrics
from fleet.report import report
from fleet.scenario import load_scenario
from fleet.simulate import Run, simulate
from fleet.summary import summary

W0 = 1_797_108_422.25          # wall clock at the start of the fly phase
NAN = float("nan")
JUNK_E = 5.0                   # formation error of the rows outside the fly phase: must not count


@pytest.fixture(scope="module")
def six_pi():
    scenario = load_scenario("paper-6pi-10s")
    return scenario, simulate(scenario, "stt")


@pytest.fixture(scope="module")
def two_followers():
    scenario = dataclasses.replace(load_scenario("paper-formation"), duration_s=6.0)
    return scenario, simulate(scenario, "stt")


def agent_row(run: Run, i: int, k: int, phase: str, sim_s: float, latency: float, junk: bool = False):
    """Vehicle i's CSV row at step k, as fleet/agent/runner.py `_log` writes it (`junk`: error JUNK_E)."""
    t, log = run.t[k], run.logs[k, i]
    if i == 0:
        role, mission, ref, d = "leader", t, run.reference[k], (NAN,) * 3
        e = run.reference[k] - run.positions()[k, 0]
    else:
        role, mission, d = "follower", NAN, run.offsets[i - 1]
        ref, e = run.positions()[k, 0] - d, run.formation_errors()[k, i - 1]
    if junk:
        e = (JUNK_E, 0.0, 0.0)
    return ([f"{W0 + t:.6f}", f"{sim_s:.6f}", f"{mission:.6f}", phase, role] + [f"{v:.7g}" for v in log[:12]]
            + [f"{v:.7g}" for v in log[12:15]] + [f"{log[15]:.6g}"] + [f"{v:.7g}" for v in ref]
            + [f"{v:.6g}" for v in e] + [f"{v:.6g}" for v in d] + [f"{latency:.4f}"])


def write_agent_csv(path, run, i, stride, rtf, latency, fly=(0, None)):
    """Every `stride`-th step of `fly` (first, last) as a fly row (sim_s = rtf * t + 4), with formup
    rows before and hold rows after that carry a large error; `latency(j)`: the j-th fly row's (ms)."""
    n = len(run.t)
    first, last = fly[0], n - 1 if fly[1] is None else fly[1]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k in range(0, 50, 10):
            row = agent_row(run, i, k, "formup", 3.0, 999.0, junk=True)
            w.writerow([f"{W0 - 1 + run.t[k]:.6f}"] + row[1:])
        for j, k in enumerate(range(first, last + 1, stride)):
            w.writerow(agent_row(run, i, k, "fly", 4.0 + rtf * run.t[k], latency(j) if i else NAN))
        for k in range(n - 50, n, 10):
            row = agent_row(run, i, k, "hold", 20.0, 999.0, junk=True)
            w.writerow([f"{W0 + 1 + run.t[k]:.6f}"] + row[1:])
        fh.write(f"{W0 + 30:.6f},20.0")                 # an agent killed mid-write


def write_fleet_json(logdir, scenario):
    vids = [f"uav{i + 1}" for i in range(len(scenario.offsets))]
    doc = {"scenario": scenario.name, "scenario_source": scenario.source, "drones": 1 + len(vids), "leader": "uav0",
           "followers": {v: list(d) for v, d in zip(vids, scenario.offsets)}, "lift_m": [0.0, 0.0, 2.0],
           "rate_hz": 100.0, "started_unix_s": W0 - 20, "dt_s": scenario.dt_s}
    (logdir / "fleet.json").write_text(json.dumps(doc))


def lat_1to9(j):
    return 1.0 + (j % 100) * 0.09


@pytest.fixture(scope="module")
def six_pi_dir(six_pi, tmp_path_factory):
    """Leader at 200 Hz (rtf 0.98), follower at 100 Hz (rtf 0.96) with latencies 1..9.91 ms."""
    scenario, run = six_pi
    d = tmp_path_factory.mktemp("fleet6pi")
    write_fleet_json(d, scenario)
    write_agent_csv(d / "uav0.csv", run, 0, 5, 0.98, None)
    write_agent_csv(d / "uav1.csv", run, 1, 10, 0.96, lat_1to9)
    return d


def assert_close_metrics(got, want, rel):
    for key in ("rms_m", "final_rms_m", "final_max_m"):
        assert got[key] == pytest.approx(want[key], rel=rel), key
    assert got["recovery_s"] is None and want["recovery_s"] is None


def assert_matches_summary(doc, truth, vids, rel):
    """The report's metrics against `summary()` of the 1 kHz run, within `rel` (resampling error)."""
    assert set(doc["laws"]) == {"stt"}
    assert set(doc["laws"]["stt"]["followers"]) == set(vids)
    for vid in vids:
        assert_close_metrics(doc["laws"]["stt"]["followers"][vid], truth["laws"]["stt"]["followers"][vid], rel)
    assert_close_metrics(doc["leader"], truth["leader"], rel)
    assert doc["laws"]["stt"]["max_tilt_deg"] == pytest.approx(truth["laws"]["stt"]["max_tilt_deg"], abs=0.05)


def sampled_metrics(run, i, stride):
    """follower_metrics of the run's own error at every `stride`-th step (i = 0: the leader's)."""
    e = run.reference - run.positions()[:, 0] if i == 0 else run.formation_errors()[:, i - 1]
    return follower_metrics(run.t[::stride], np.linalg.norm(e, axis=1)[::stride], None, False)


def test_report_reproduces_the_runs_summary(six_pi, six_pi_dir):
    scenario, run = six_pi
    doc, _ = report(six_pi_dir)
    truth = summary(scenario, {"stt": run})
    assert list(doc)[:5] == list(truth)[:5] == ["scenario", "duration_s", "dt_s", "leader", "laws"]
    assert set(doc["laws"]["stt"]) == set(truth["laws"]["stt"])
    assert doc["scenario"] == "paper-6pi-10s" and doc["dt_s"] == 0.001
    assert doc["duration_s"] == pytest.approx(10.0, abs=1e-3)
    assert doc["laws"]["stt"]["diverged"] is False and doc["laws"]["stt"]["diverged_at_s"] is None
    # the 100 Hz grid misses the 1 kHz run's samples, and so the first 9 ms of its final 2 s window
    assert_matches_summary(doc, truth, ["uav1"], rel=3e-3)
    # on the grid's own samples the numbers are the run's, to the CSV's 6-7 digits
    assert_close_metrics(doc["laws"]["stt"]["followers"]["uav1"], sampled_metrics(run, 1, 10), rel=1e-5)
    assert_close_metrics(doc["leader"], sampled_metrics(run, 0, 10), rel=1e-5)
    assert doc["laws"]["stt"]["followers"]["uav1"]["final_max_m"] < 0.005      # no junk row counted


def test_report_gives_back_the_planted_rates_and_latencies(six_pi_dir):
    doc, _ = report(six_pi_dir)
    assert doc["rtf"] == pytest.approx(0.96, abs=1e-4)                 # the follower's, the lower
    assert doc["setpoint_rate_hz"] == pytest.approx(100.0, abs=1e-3)   # the follower's, not the leader's 200
    planted = np.array([lat_1to9(j) for j in range(1001)])
    assert doc["latency_ms"]["p50"] == pytest.approx(np.percentile(planted, 50), abs=1e-3)
    assert doc["latency_ms"]["p99"] == pytest.approx(np.percentile(planted, 99), abs=1e-3)
    assert 5.0 < doc["latency_ms"]["p50"] < 5.6 and 9.8 < doc["latency_ms"]["p99"] < 9.92   # 999 not counted


def test_two_followers_lowest_rate_pooled_latency_and_logged_errors(two_followers, tmp_path):
    scenario, run = two_followers
    write_fleet_json(tmp_path, scenario)
    write_agent_csv(tmp_path / "uav0.csv", run, 0, 10, 0.99, None)
    write_agent_csv(tmp_path / "uav1.csv", run, 1, 10, 0.97, lambda j: 2.0)    # 100 Hz, 601 rows
    write_agent_csv(tmp_path / "uav2.csv", run, 2, 20, 1.01, lambda j: 6.0)    # 50 Hz, 301 rows
    doc, fleet_run = report(tmp_path)
    assert doc["setpoint_rate_hz"] == pytest.approx(50.0, abs=1e-3)
    assert doc["rtf"] == pytest.approx(0.97, abs=1e-4)
    assert doc["latency_ms"] == {"p50": 2.0, "p99": 6.0}
    assert_matches_summary(doc, summary(scenario, {"stt": run}), ["uav1", "uav2"], rel=2e-2)   # uav2: 50 Hz
    assert_close_metrics(doc["laws"]["stt"]["followers"]["uav1"], sampled_metrics(run, 1, 10), rel=1e-5)
    # the figures' run carries the logged errors, on a 100 Hz grid over the fly interval
    assert fleet_run.logs.shape == (601, 3, 19) and fleet_run.formation_errors().shape == (601, 2, 3)
    np.testing.assert_allclose(fleet_run.formation_errors()[::2], run.formation_errors()[::20], atol=1e-5)
    np.testing.assert_allclose(fleet_run.offsets, run.offsets)
    assert np.isnan(fleet_run.logs[:, :, 16:]).all() and np.isfinite(fleet_run.logs[:, :, :16]).all()


def test_fly_interval_is_where_every_vehicle_flies(two_followers, tmp_path):
    scenario, run = two_followers
    write_fleet_json(tmp_path, scenario)
    write_agent_csv(tmp_path / "uav0.csv", run, 0, 10, 1.0, None)
    write_agent_csv(tmp_path / "uav1.csv", run, 1, 10, 1.0, lambda j: 1.0, fly=(0, 5500))
    write_agent_csv(tmp_path / "uav2.csv", run, 2, 10, 1.0, lambda j: 1.0, fly=(1000, None))
    doc, fleet_run = report(tmp_path)
    assert doc["duration_s"] == pytest.approx(4.5, abs=1e-3) and len(fleet_run.t) == 451
    for i, vid in enumerate(("uav1", "uav2")):
        e = np.linalg.norm(run.formation_errors()[1000:5501:10, i], axis=1)
        assert_close_metrics(doc["laws"]["stt"]["followers"][vid],
                             follower_metrics(run.t[1000:5501:10] - 1.0, e, None, False), rel=1e-5)


def test_run_errors_field_overrides_and_defaults():
    t, logs = np.zeros(2), np.zeros((2, 2, 19))
    logs[:, 1, 0] = 1.0
    base = Run("stt", t, logs, np.array([[0.5, 0.0, 0.0]]), False, None, np.zeros((2, 3)))
    np.testing.assert_allclose(base.formation_errors()[:, 0, 0], [-1.5, -1.5])
    logged = np.full((2, 1, 3), 7.0)
    assert dataclasses.replace(base, errors=logged).formation_errors() is logged


def test_cli_json_and_out(six_pi_dir, cli_env, tmp_path):
    out = tmp_path / "figs"
    r = subprocess.run(["fleet", "report", str(six_pi_dir), "--json", "--out", str(out)],
                       capture_output=True, text=True, env=cli_env, timeout=60)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)                      # exactly one document
    assert doc == json.loads(json.dumps(report(six_pi_dir)[0]))
    assert json.loads((out / "report.json").read_text()) == doc
    for name in ("trajectories_3d.png", "formation_errors.png", "attitude_stt.png", "inputs_stt.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_cli_table(six_pi_dir, capsys):
    assert main(["report", str(six_pi_dir)]) == 0
    text = capsys.readouterr().out
    assert "uav1" in text and "stt" in text and "paper-6pi-10s" in text
    assert "real-time factor (lowest vehicle) 0.9600" in text and "100.000 Hz" in text and "p99" in text


def one_line_error(cli_env, logdir):
    r = subprocess.run(["fleet", "report", str(logdir)], capture_output=True, text=True, env=cli_env, timeout=60)
    assert r.returncode == 2 and r.stdout == "" and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    return r.stderr.strip()


def test_missing_fleet_json_is_one_line(cli_env, tmp_path):
    (tmp_path / "uav0.csv").write_text(",".join(CSV_COLUMNS) + "\n")
    msg = one_line_error(cli_env, tmp_path)
    assert msg.startswith("fleet: error: ") and str(tmp_path / "fleet.json") in msg


def test_no_fly_rows_is_one_line(six_pi, six_pi_dir, cli_env, tmp_path):
    for f in ("fleet.json", "uav0.csv"):
        (tmp_path / f).write_bytes((six_pi_dir / f).read_bytes())
    lines = (six_pi_dir / "uav1.csv").read_text().splitlines()
    (tmp_path / "uav1.csv").write_text("\n".join(l for l in lines if ",fly," not in l) + "\n")
    msg = one_line_error(cli_env, tmp_path)
    assert msg == "fleet: error: uav1.csv has no rows in the fly phase: did the fleet reach formation?"


@pytest.mark.parametrize("case,needle", [
    ("missing_dir", "no such directory"),
    ("file_not_dir", "not a directory"),
    ("bad_json", "fleet.json: invalid JSON"),
    ("no_leader_key", "fleet.json: missing key 'leader'"),
    ("missing_csv", "uav1.csv: no such file"),
    ("bad_row", "uav1.csv:3: bad row"),
])
def test_bad_log_dirs_are_one_line(six_pi_dir, tmp_path, capsys, case, needle):
    d = tmp_path / "logs"
    if case == "file_not_dir":
        d.write_text("")
    elif case != "missing_dir":
        d.mkdir()
        for f in ("fleet.json", "uav0.csv", "uav1.csv"):
            (d / f).write_bytes((six_pi_dir / f).read_bytes())
        if case == "bad_json":
            (d / "fleet.json").write_text("{not json")
        elif case == "no_leader_key":
            doc = json.loads((d / "fleet.json").read_text())
            del doc["leader"]
            (d / "fleet.json").write_text(json.dumps(doc))
        elif case == "missing_csv":
            (d / "uav1.csv").unlink()
        elif case == "bad_row":
            lines = (d / "uav1.csv").read_text().splitlines()
            lines[2] = lines[2].replace(",formup,", ",formup,x,")
            (d / "uav1.csv").write_text("\n".join(lines) + "\n")
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
