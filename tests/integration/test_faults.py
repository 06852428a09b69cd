"""Faults a fleet survives, each stated and measured: the manager killed, the leader's vehicle
killed, a follower's vehicle killed (with and without --restart-crashed)."""
import json
import math
import os
import signal
import subprocess
import time

import pytest

from conftest import next_instance
from fleet.agent.core import START_RAMP_S
from mavclient import MavClient

HOLD = (4 << 16) | (3 << 24)
LAND = (4 << 16) | (6 << 24)


def run(env, *args, timeout=120):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, env=env, timeout=timeout)


def status(env, ep):
    r = run(env, "gcs", "status", "--json", "--zenoh", ep, timeout=30)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)["vehicles"]


def fleet_status(env, ep):
    r = run(env, "fleet", "status", "--json", "--zenoh", ep, timeout=30)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def sitl_pid(doc, vid):
    return next(p["pid"] for p in doc["processes"] if p["role"] == "sitl" and p["vehicle"] == vid)


def leftovers() -> str:
    return subprocess.run(["pgrep", "-af", "sitl.cli --instance|fleet.cli"], capture_output=True, text=True).stdout.strip()


@pytest.fixture
def detached(cli_env, tmp_path):
    """Start a detached 3-drone fleet; whatever happens, nothing is left running."""
    ep = f"tcp/127.0.0.1:{17000 + next_instance()}"
    started = []

    def start(*extra):
        r = run(cli_env, "fleet", "up", "--drones", "3", "--detach", "--router", ep, "--log-dir", tmp_path, *extra)
        assert r.returncode == 0, r.stdout + r.stderr + (tmp_path / "fleet.log").read_text()
        started.append(True)
        return ep
    yield start
    run(cli_env, "fleet", "down", "--zenoh", ep, timeout=90)
    for line in leftovers().splitlines():          # a resumed or killed manager's children
        if ep.split(":")[-1] in line or "sitl.cli --instance" in line:
            try:
                os.killpg(int(line.split()[0]), signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def wait_converged(env, ep, vids, limit=0.05, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = status(env, ep)
        if all(v[x]["formation_error_m"] is not None and v[x]["formation_error_m"] < limit for x in vids):
            return v
        time.sleep(0.5)
    raise AssertionError(f"{vids} did not converge below {limit} m: {status(env, ep)}")


def test_manager_killed_vehicles_hold_then_fleet_resume_reforms(cli_env, detached):
    ep = detached()
    doc = fleet_status(cli_env, ep)
    wait_converged(cli_env, ep, ["uav1", "uav2"])
    gcs = [MavClient(0, target_sysid=i + 1) for i in range(3)]     # a GCS on each vehicle's GCS link
    try:
        for i, c in enumerate(gcs):
            c.peer = ("127.0.0.1", 18570 + i)
            c.send(c.mav.heartbeat_encode(6, 8, 0, 0, 0, 3))
            c.wait("HEARTBEAT", 3)
        # WHEN the manager (and its agents and router) is killed outright
        os.kill(doc["manager_pid"], signal.SIGKILL)
        t_kill = time.monotonic()
        held_at, where = {}, {}
        while len(held_at) < 3 and time.monotonic() - t_kill < 5:
            for i, c in enumerate(gcs):
                c.pump(0.02)
                hb = c.last.get("HEARTBEAT")
                if i not in held_at and hb is not None and hb.custom_mode == HOLD:
                    held_at[i] = time.monotonic() - t_kill
                    lp = c.last["LOCAL_POSITION_NED"]
                    where[i] = (lp.x, lp.y, lp.z)
        # THEN each vehicle is in Hold within COM_OF_LOSS_T (1 s) + 0.5 s, and holds its position
        assert len(held_at) == 3 and max(held_at.values()) <= 1.5, held_at
        for c in gcs:
            c.pump(1.5)
        for i, c in enumerate(gcs):
            lp = c.last["LOCAL_POSITION_NED"]
            assert ((lp.x - where[i][0]) ** 2 + (lp.y - where[i][1]) ** 2 + (lp.z - where[i][2]) ** 2) ** 0.5 < 0.5
            assert c.last["HEARTBEAT"].system_status == 5               # CRITICAL: failsafe
        print(f"manager killed: vehicles in Hold after {max(held_at.values()):.2f} s")
    finally:
        for c in gcs:
            c.close()
    # AND a new manager takes them back into formation
    resume = subprocess.Popen(["fleet", "resume", "--zenoh", ep, "--duration", "8"], env=cli_env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = resume.communicate(timeout=120)
    finally:
        if resume.poll() is None:
            resume.kill()
    assert resume.returncode == 0, out
    lines = [ln for ln in out.splitlines() if ln.startswith("t ")]
    assert lines and "uav1 0.00" in lines[-1] and "uav2 0.00" in lines[-1], out
    assert out.strip().endswith("fleet: landed, every process stopped")


def test_leader_lost_followers_hold_and_a_new_leader_reforms_them(cli_env, detached):
    ep = detached()
    doc = fleet_status(cli_env, ep)
    wait_converged(cli_env, ep, ["uav1", "uav2"])
    # GIVEN the leader at circle speed, past its start ramp, as the brake figures below assume (a
    # hold during the ramp, while the formation still speeds up, overshoots ~0.3 m and comes back)
    time.sleep(START_RAMP_S + 0.5)
    os.kill(sitl_pid(doc, "uav0"), signal.SIGKILL)
    t_kill = time.monotonic()
    # THEN the followers notice (liveliness or state timeout) and hold within 1 s
    while True:
        v = status(cli_env, ep)
        if v["uav1"]["formation_error_m"] is None and v["uav2"]["formation_error_m"] is None:
            break
        assert time.monotonic() - t_kill < 1.5, v
    noticed = time.monotonic() - t_kill
    p1 = v["uav1"]["position_enu_m"]
    time.sleep(1.5)                # a brake from the circle's 1.3 m/s at 2 m/s^2 takes 0.65 s and 0.42 m
    p1b = status(cli_env, ep)["uav1"]["position_enu_m"]
    time.sleep(1.0)
    p1c = status(cli_env, ep)["uav1"]["position_enu_m"]
    assert math.dist(p1, p1b) < 0.6, (p1, p1b)           # stopped near where it noticed, not flying on
    assert math.dist(p1b, p1c) < 0.1, (p1b, p1c)         # and holds still there
    assert fleet_status(cli_env, ep)["vehicles"]["uav0"]["lost"]
    # WHEN uav1 is made the leader THEN uav2 re-forms around it with the same geometry
    r = run(cli_env, "gcs", "leader", "set", "1", "--json", "--zenoh", ep)
    doc2 = json.loads(r.stdout)
    assert r.returncode == 0 and doc2["leader"] == "uav1", r.stdout + r.stderr
    assert doc2["offsets"]["uav2"] == pytest.approx([-2.0, -2.0, 0.2])      # d2 - d1
    wait_converged(cli_env, ep, ["uav2"])
    print(f"leader lost: followers holding after {noticed:.2f} s; re-formed around uav1")


def test_follower_killed_others_fly_on_and_restart_crashed_brings_it_back(cli_env, detached):
    ep = detached("--restart-crashed")
    doc = fleet_status(cli_env, ep)
    wait_converged(cli_env, ep, ["uav1", "uav2"])
    os.kill(sitl_pid(doc, "uav2"), signal.SIGKILL)
    t_kill = time.monotonic()
    saw_lost, worst_uav1 = False, 0.0
    while time.monotonic() - t_kill < 60:
        fs = fleet_status(cli_env, ep)["vehicles"]
        saw_lost = saw_lost or bool(fs["uav2"]["lost"])
        if fs["uav1"]["formation_error_m"] is not None:
            worst_uav1 = max(worst_uav1, fs["uav1"]["formation_error_m"])
        if saw_lost and not fs["uav2"]["lost"] and fs["uav2"]["formation_error_m"] is not None \
                and fs["uav2"]["formation_error_m"] < 0.05:
            break
        time.sleep(0.5)
    back = time.monotonic() - t_kill
    assert saw_lost                                      # `fleet status` showed it lost
    assert back < 60, fs
    assert worst_uav1 < 0.05                            # the others flew on undisturbed
    print(f"follower killed: back in formation after {back:.1f} s; uav1 worst error {worst_uav1 * 1000:.1f} mm")
