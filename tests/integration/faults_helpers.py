"""Shared by the fault tests (test_faults_manager.py, test_faults_vehicles.py) and test_fleet_up.py:
running the CLI, the fleet's status as the tests read it (a vehicle's sitl pid, the followers
converged, a vehicle back in formation), a foreground fleet run in a thread whose manager gets
SIGTERM if the test leaves before it ended, a follower's error in the world from the CSV logs, and
a Freezer that stops every process of a fleet in turn (the lockstep tests). Conditions are waited
for with tests/waiting.py.

Hermetic: every fleet is on the test's own instances, router and GCS port; only processes the test
started (found by id in the fleet's run file and status) are signalled. Timing promises are
checked on the vehicles' clocks (MAVLink time_boot_ms, the agents' sim time and CSV `sim_s`);
wall-clock waits are for conditions, with generous timeouts.
"""
import csv
import os
import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

import numpy as np

from fleet.cli.up import query_status
from fleet.live.processes import read_run_file
from harness import FleetProcesses, pid_alive, run_fleet
from waiting import wait_for


def run(env, *args, timeout=120):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, env=env, timeout=timeout)


def status(ep) -> dict:
    """`fleet status`'s document, asked in-process (no CLI start-up per poll on a small machine)."""
    doc = query_status(ep, timeout=3.0)
    assert doc is not None, f"no fleet answers on {ep}"
    return doc


def sitl_pid(doc, vid):
    return next(p["pid"] for p in doc["processes"] if p["role"] == "sitl" and p["vehicle"] == vid)


def wait_converged(ep, vids, limit=0.05, timeout=60.0) -> dict:
    def converged():
        doc = query_status(ep, timeout=3.0)
        if doc and all(doc["vehicles"][x]["formation_error_m"] is not None
                       and doc["vehicles"][x]["formation_error_m"] < limit for x in vids):
            return doc
        return None
    return wait_for(f"{vids} within {limit} m of their slots", converged, timeout)


def back_in_formation(ep, vid) -> bool:
    v = status(ep)["vehicles"][vid]
    return not v["lost"] and v["formation_error_m"] is not None and v["formation_error_m"] < 0.05


def stop_fleet(future, endpoint, timeout=120.0):
    """SIGTERM the manager of the test's own foreground fleet (the pid its run file names; keyed by
    the test's router) until run_fleet has seen it end, whatever phase it is in."""
    end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < end:
        info = read_run_file(endpoint)
        if info and info.get("endpoint") == endpoint and pid_alive(info["pid"]):
            os.kill(info["pid"], signal.SIGTERM)
        try:
            future.result(3.0)
        except TimeoutError:
            pass
    future.result(timeout)


@contextmanager
def foreground(args, env, endpoint, timeout=300.0):
    """A foreground `fleet up`/`fleet resume` in a thread (run_fleet: every child recorded and none
    left over); its manager gets SIGTERM if the test leaves before it ended."""
    pool = ThreadPoolExecutor(1)
    future = pool.submit(run_fleet, args, env, timeout, endpoint)
    try:
        yield future
    finally:
        stop_fleet(future, endpoint)
        pool.shutdown()


def wait_flying(fleet, ep, timeout=150.0) -> dict:
    def flying():
        if fleet.done():
            r, _ = fleet.result()
            raise AssertionError(f"the fleet ended before flying (exit {r.returncode}):\n{r.stdout}\n{r.stderr}")
        doc = query_status(ep, timeout=2.0)
        return doc if doc and doc.get("phase") == "fly" else None
    return wait_for("the fleet to fly", flying, timeout)


def fly_rows(path):
    rows = [r for r in csv.DictReader(open(path)) if r["phase"] == "fly"]
    cols = {k: np.array([float(r[k]) for r in rows]) for k in
            ("wall_s", "sim_s", "x", "y", "z", "dx", "dy", "dz", "ex", "ey", "ez", "latency_ms")}
    # the vehicle's clock on the wall: its rows' least wall - sim, but for the lowest 1 %. A row's
    # wall_s is when the agent's round began, which a loaded host can put milliseconds before the
    # sample was read: a few rows then look early by that, and their minimum moved a whole run (a
    # leader's by 6.9 ms in one, 8.7 mm at its 1.26 m/s, against 0.2 mm as the followers saw it)
    cols["t"] = cols["sim_s"] + np.percentile(cols["wall_s"] - cols["sim_s"], 1.0)
    return cols


def world_error(leader, follower) -> tuple[np.ndarray, np.ndarray]:
    """(times, |p_leader - p_follower - d|) over the follower's fly rows inside the leader's."""
    t = follower["t"]
    inside = (t > leader["t"][0]) & (t < leader["t"][-1])
    lp = np.stack([np.interp(t[inside], leader["t"], leader[c]) for c in "xyz"], axis=1)
    fp = np.stack([follower[c][inside] for c in "xyz"], axis=1)
    d = np.stack([follower[c][inside] for c in ("dx", "dy", "dz")], axis=1)
    return t[inside], np.linalg.norm(lp - fp - d, axis=1)


def freeze_in_turn(pid: int, freezes_ms, gap_s: float) -> list[float]:
    """Freeze process `pid` (SIGSTOP, SIGCONT) for each of freezes_ms in turn, gap_s before each and
    after the last; the wall times the freezes began."""
    frozen_at = []
    time.sleep(gap_s)
    for ms in freezes_ms:
        frozen_at.append(time.time())
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(ms / 1000)
        finally:
            os.kill(pid, signal.SIGCONT)
        time.sleep(gap_s)
    return frozen_at


class Freezer:
    """Freeze every process of one fleet (its manager and each child in its run file) for
    freeze_s every period_s, as a host that stops its vCPUs would, until stopped."""

    def __init__(self, endpoint: str, freeze_s: float = 0.1, period_s: float = 0.5):
        self.fp, self.freeze_s, self.period_s = FleetProcesses(endpoint), freeze_s, period_s
        self.freezes, self.stop = 0, threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _signal(self, pids, sig) -> None:
        for pid in pids:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass

    def _run(self) -> None:
        while not self.stop.wait(self.period_s - self.freeze_s):
            pids = sorted(self.fp.record())
            if len(pids) < 2:             # the fleet has not written its run file yet
                continue
            self._signal(pids, signal.SIGSTOP)
            time.sleep(self.freeze_s)
            self._signal(pids, signal.SIGCONT)
            self.freezes += 1

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(5)
        self._signal(sorted(self.fp.pids), signal.SIGCONT)      # never leave one stopped


def rows(path) -> list[str]:
    """A CSV's rows without their first column (the wall clock, the one thing that differs)."""
    return [line.split(",", 1)[1] for line in path.read_text().splitlines()]
