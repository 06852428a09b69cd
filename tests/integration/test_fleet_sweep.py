"""`fleet sweep` as a user runs it: on a LocalCluster, resumed, on real `dask scheduler` + `dask worker`
processes on loopback with one worker killed mid-sweep, and with bad input."""
import json
import os
import signal
import subprocess
import time

import pyarrow.parquet as pq
import pytest

from sweep_helpers import sweep

pytestmark = pytest.mark.integration

SPEC = '''base = "paper-6pi-10s"
laws = ["stt", "saa-paper"]
seed = 3
batch = 1
[grid]
"duration" = [1.0]
"trajectory.period" = [3.3333333333333335]   # 10 s / 3 turns: the paper's turn rate, in a shorter flight
"trajectory.radius" = [2.0, 10.0]
"gains.k3" = [1.5, 2.5]
'''


def table(path):
    rows = pq.read_table(path).to_pylist()
    return sorted(rows, key=lambda r: (r["point"], r["law"]))


def test_a_local_cluster_sweep_writes_the_table_the_json_and_the_figures_and_resumes(cli_env, tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    rc, stdout, stderr = sweep([spec, "--out", out, "--workers", "2", "--json"], cli_env)
    assert rc == 0, stderr
    doc = json.loads(stdout)
    assert doc["points"] == 4 and len(doc["results"]) == 8 and doc["wall_s"] > 0
    assert doc["engines"] == {"native": 8} and doc["pairs_per_s"] > 0 and doc["flying_s"] > 0
    assert doc["dask_overhead_ms_per_task"] >= 0 and "sweep: engines native 8 point-laws" in stderr
    first = doc["results"][0]
    assert set(first) >= {"params", "law", "final_rms_m", "final_max_m", "recovery_s", "max_tilt_deg", "diverged",
                          "diverged_at_s"}
    assert first["params"] == {"duration": 1.0, "trajectory.period": 10 / 3, "trajectory.radius": 2.0, "gains.k3": 1.5}
    by = {(r["params"]["trajectory.radius"], r["params"]["gains.k3"], r["law"]): r for r in doc["results"]}
    assert by[(10.0, 1.5, "saa-paper")]["diverged"] and by[(10.0, 1.5, "saa-paper")]["diverged_at_s"] == 0.808
    assert not by[(2.0, 1.5, "stt")]["diverged"] and by[(2.0, 1.5, "stt")]["final_max_m"] > 0
    assert "2 worker(s)" in stderr and "dashboard http://127.0.0.1:" in stderr
    rows = table(out / "results.parquet")
    assert len(rows) == 8 and {"trajectory.radius", "gains.k3", "final_max_m", "diverged"} <= set(rows[0])
    assert (out / "heatmap_trajectory.radius__gains.k3.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "spec.toml").read_text() == SPEC
    assert {r["engine"] for r in rows} == {"native"}          # the C engine, each point's leader flown once
    # GIVEN a sweep interrupted after 2 of its 4 tasks (one per point, both laws; two parts gone) WHEN it
    # is run again THEN only the missing two fly, and the table is the same
    parts = sorted((out / "parts").glob("*.parquet"))
    assert len(parts) == 4
    for p in parts[:2]:
        p.unlink()
    rc, stdout, stderr = sweep([spec, "--out", out, "--workers", "1"], cli_env)
    assert rc == 0, stderr
    said = stdout                            # without --json the sweep's lines are its output
    assert "resuming" in said and "2 of 4 tasks already flown" in said and "2 tasks flown" in said, said
    assert "stt" in said and "saa-paper" in said and "diverged" in said
    assert table(out / "results.parquet") == rows
    # the same spec and seed into a fresh directory: the same table
    rc, _, stderr = sweep([spec, "--out", tmp_path / "again", "--workers", "2"], cli_env)
    assert rc == 0, stderr
    assert table(tmp_path / "again" / "results.parquet") == rows


def test_an_external_cluster_finishes_every_point_after_a_worker_is_killed(cli_env, tmp_path, spawn, ports):
    address = f"tcp://127.0.0.1:{ports.zenoh_port}"
    spawn("dask", "scheduler", "--host", "127.0.0.1", "--port", ports.zenoh_port, "--no-dashboard", name="scheduler")
    workers = [spawn("dask", "worker", address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
                     name=f"worker{i}") for i in range(2)]
    spec = tmp_path / "sweep.toml"
    spec.write_text('base = "paper-6pi-10s"\nlaws = ["stt"]\nbatch = 1\n[grid]\n"duration" = [2.0]\n'
                    '"trajectory.period" = [3.3333333333333335]\n"trajectory.radius" = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5]\n')
    out = tmp_path / "out"
    p = subprocess.Popen(["fleet", "sweep", str(spec), "--out", str(out), "--scheduler", address], env=cli_env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "parts").glob("*.parquet")) and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.1)
        assert p.poll() is None, p.communicate()[1]          # killed while the sweep is still running
        os.killpg(workers[0].p.pid, signal.SIGKILL)           # the worker and its nanny, no goodbye
        _, stderr = p.communicate(timeout=240)
        assert p.returncode == 0, stderr
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    rows = table(out / "results.parquet")
    assert [r["point"] for r in rows] == list(range(8))
    assert all(not r["diverged"] and r["final_max_m"] is not None for r in rows)
    assert workers[0].p.poll() is not None and workers[1].p.poll() is None


def test_points_the_fast_engines_cannot_fly_are_named_with_why(cli_env, tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text('base = "paper-6pi-10s"\nlaws = ["stt", "stt-dob"]\n[grid]\n"duration" = [0.3]\n'
                    '"trajectory.period" = [3.3333333333333335]\n"world.ground" = [false, true]\n'
                    '"trajectory.radius" = [1.0, 2.0]\n')
    rc, stdout, stderr = sweep([spec, "--workers", "1", "--json"], cli_env)
    assert rc == 0, stderr
    assert "sweep: 2 of 4 points fly one by one in `simulate`: 2 for ground contact" in stderr, stderr
    assert json.loads(stdout)["engines"] == {"native": 4, "scalar": 4}
    by = {(r["point"], r["law"]) for r in json.loads(stdout)["results"]}
    assert len(by) == 8


@pytest.mark.parametrize("text,args,needle", [
    ('base = "paper-6pi-10s"\n[grid]\n"trajectory.radiuss" = [1.0]\n', [], 'trajectory.radiuss: unknown key'),
    ('base = "paper-6pi-10s"\n[grid]\n"trajectory.radius" = [1.0]\n', ["--workers", "0"], "--workers: expected at least 1"),
    ('base = "paper-6pi-10s"\n[grid]\n"trajectory.radius" = [1.0]\n', ["--scheduler", "localhost:1"],
     "--scheduler: expected an address like tcp://host:8786"),
])
def test_bad_input_is_one_line_and_exit_2(cli_env, tmp_path, text, args, needle):
    spec = tmp_path / "sweep.toml"
    spec.write_text(text)
    rc, stdout, stderr = sweep([spec, *args], cli_env, timeout=60)
    assert rc == 2 and needle in stderr and "Traceback" not in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1, stderr


def test_an_unreachable_scheduler_is_one_line(cli_env, tmp_path, ports):
    spec = tmp_path / "sweep.toml"
    spec.write_text('base = "paper-6pi-10s"\n[grid]\n"duration" = [1.0]\n')
    rc, _, stderr = sweep([spec, "--scheduler", f"tcp://127.0.0.1:{ports.zenoh_port}"], cli_env, timeout=60)
    assert rc == 2 and f"--scheduler tcp://127.0.0.1:{ports.zenoh_port}: cannot connect" in stderr, stderr
    assert "Traceback" not in stderr
