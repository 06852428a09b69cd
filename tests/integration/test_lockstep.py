"""Lockstep end to end (`fleet up --lockstep`): real sitl processes, real MAVLink, the clock and
the barrier over a real Zenoh router, every fleet on the test's own ports.

What is asserted is the simulation's, never the host's speed: identical logs whatever the host
does to the processes (SIGSTOP / SIGCONT every fleet process), sim-time accuracy against `fleet
sim`, and that a dead or stuck participant neither hangs the fleet nor goes unnamed. Wall times
are printed for the record.
"""
import json
import os
import signal
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from faults_helpers import Freezer, rows, sitl_pid, status, stop_fleet
from flightlink.lockstep import DEFAULT_LINK_DELAY_MS
from harness import run_fleet
from waiting import wait_for

pytestmark = pytest.mark.integration

SCENARIO = ["--scenario", "paper-6pi-10s", "--duration", "10"]


def run(args, env, timeout=120):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, env=env, timeout=timeout)


def test_two_lockstep_runs_one_under_host_freezes_log_the_same_rows_and_match_the_simulation(
        cli_env, tmp_path, ports):
    """GIVEN `fleet up --drones 3 --scenario paper-6pi-10s --duration 10 --lockstep --speed max` twice,
    WHEN every process of the second run is frozen 100 ms every 500 ms (SIGSTOP / SIGCONT)
    THEN each vehicle's uav<I>.csv is the same row for row (sim time, states, errors, latency),
    the followers' final rms is within max(2x fleet sim, 1 cm), and nothing is left running.
    AND a third run at --speed 2 with every agent in a process of its own (`--agent-processes`: the
    leader's states reach its followers through the router, as across machines) logs the same rows.
    (It never linked: each vehicle's t = 0 frame went before its agent had bound its port. Once
    linked, a follower that missed a leader state dropped on a full queue flew that frame on the
    one before, and one run in three differed.)"""
    runs, walls = [], []
    for k, frozen in enumerate((False, True, False)):
        logs = tmp_path / f"run{k}"
        # the third at --speed 2, not max: the same rows at any speed, and the real-time tests beside it
        # on the other core keep their share of the CPU
        speed = ["--speed", "2", "--agent-processes"] if k == 2 else ["--speed", "max"]
        args = ["fleet", "up", "--drones", "3", *SCENARIO, "--lockstep", *speed, "--log-dir", logs, *ports.fleet_args()]
        t0 = time.monotonic()
        if frozen:
            with Freezer(ports.router) as fz:
                r, _ = run_fleet(args, cli_env, 300, ports.router)
            freezes = fz.freezes
        else:
            r, _ = run_fleet(args, cli_env, 300, ports.router)
        walls.append(time.monotonic() - t0)
        assert r.returncode == 0, r.stdout + r.stderr
        assert r.leftovers == [], r.leftovers
        runs.append(logs)
    print(f"lockstep paper-6pi-10s: wall {walls[0]:.1f} s quiet, {walls[1]:.1f} s with {freezes} freezes, "
          f"{walls[2]:.1f} s with the agents in processes of their own")
    assert freezes >= 3, f"only {freezes} freezes landed in the run: it did not test anything"
    for other in runs[1:]:
        for k in range(3):
            a, b = rows(runs[0] / f"{ports.vid(k)}.csv"), rows(other / f"{ports.vid(k)}.csv")
            assert len(a) > 900, f"{ports.vid(k)}: {len(a)} rows, expected a 100 Hz log of >= 10 s"
            diff = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
            assert len(a) == len(b) and diff is None, \
                f"{other.name} {ports.vid(k)}: the runs differ at row {diff}: " \
                f"{a[diff] if diff is not None else len(a)} / {b[diff] if diff is not None else len(b)}"
    rep = json.loads(run(["fleet", "report", runs[1], "--json"], cli_env).stdout)
    sim = json.loads(run(["fleet", "sim", "--scenario", "paper-6pi-10s", "--law", "stt", "--json"], cli_env).stdout)
    sim_rms = sim["laws"]["stt"]["followers"]["uav1"]["final_rms_m"]
    for vid, f in rep["laws"]["stt"]["followers"].items():
        print(f"{vid}: lockstep final rms {f['final_rms_m'] * 1000:.2f} mm, fleet sim {sim_rms * 1000:.3f} mm")
        assert f["final_rms_m"] <= max(2 * sim_rms, 0.01), f"{vid}: {f['final_rms_m']} m"
    fleet_json = json.loads((runs[0] / "fleet.json").read_text())
    assert fleet_json["lockstep"] == {"speed": "max", "link_delay_ms": DEFAULT_LINK_DELAY_MS}, fleet_json


def test_a_dead_follower_does_not_hang_a_lockstep_fleet_and_a_stuck_one_is_named(cli_env, tmp_path, ports):
    """GIVEN a lockstep fleet of 3 flying live-circle at --speed 3
    WHEN uav2's sitl is stopped (SIGSTOP) for 3 s THEN `fleet status` names it as what the clock waits on,
    and once it runs again the fleet flies on;
    WHEN uav2's sitl is then killed THEN the barrier drops it: the others fly on, the fleet lands
    and exits 1 naming uav2 as lost, and nothing is left running."""
    ep = ports.router
    pool = ThreadPoolExecutor(1)
    fleet = pool.submit(run_fleet, ["fleet", "up", "--drones", "3", "--duration", "24", "--lockstep",
                                    "--speed", "3", "--log-dir", tmp_path, *ports.fleet_args()], cli_env, 300, ep)
    try:
        doc = wait_for("the fleet to fly", lambda: (d := _status_or_none(ep)) and d.get("phase") == "fly" and d,
                       150)
        assert doc["lockstep"]["speed"] == 3.0 and doc["lockstep"]["link_delay_ms"] == DEFAULT_LINK_DELAY_MS, doc["lockstep"]
        victim = ports.vid(2)
        pid = sitl_pid(doc, victim)
        os.kill(pid, signal.SIGSTOP)
        try:
            stuck = wait_for("the clock to name the stopped vehicle",
                             lambda: [s for s in status(ep)["lockstep"]["stuck"] if victim in s], 20)
        finally:
            os.kill(pid, signal.SIGCONT)
        print(f"stuck: {stuck}")
        t_before = status(ep)["lockstep"]["sim_time_s"]
        wait_for("the clock to run again", lambda: status(ep)["lockstep"]["sim_time_s"] > t_before + 1.0, 20)
        os.kill(pid, signal.SIGKILL)
        t_kill = status(ep)["lockstep"]["sim_time_s"]
        wait_for("the fleet to fly on without it", lambda: status(ep)["lockstep"]["sim_time_s"] > t_kill + 2.0, 30)
        r, _ = fleet.result(timeout=200)
    finally:
        stop_fleet(fleet, ep)
        pool.shutdown()
    assert r.returncode == 1 and victim in r.stderr and "lost" in r.stderr, r.stdout + r.stderr
    assert r.leftovers == [], r.leftovers


def _status_or_none(ep):
    from fleet.cli.up import query_status
    return query_status(ep, timeout=3.0)


def test_a_lockstep_vehicle_waiting_for_its_clock_repeats_its_first_frame_for_a_late_agent(spawn, ports):
    """GIVEN `sitl --lockstep` with no clock running (it stands at t = 0) and nobody on its payload
    link's agent port (14030+I) when it sent its t = 0 frame
    WHEN an agent binds that port a second later
    THEN the t = 0 frame reaches it (HEARTBEAT and an ODOMETRY of time_usec 0), again and again
    while the vehicle waits: the agent learns its vehicle and links up. (A `fleet agent` process
    starts later than its `sitl`: `fleet up --lockstep --agent-processes` waited for an agent that
    never heard its vehicle, and timed out.)"""
    import socket

    from pymavlink.dialects.v20 import common as mavlink

    from flightlink.ports import PAYLOAD_REMOTE_BASE
    vehicle = spawn("sitl", *ports.sitl_args(0), "--lockstep", "--zenoh", ports.router)
    wait_for("the vehicle's banner", lambda: "sitl " in vehicle.output(), 60)
    time.sleep(1.0)                              # its first frame is gone, to nobody
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", PAYLOAD_REMOTE_BASE + ports.instance(0)))
    sock.settimeout(0.5)
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    seen: dict[str, list] = {"HEARTBEAT": [], "ODOMETRY": []}
    try:
        end = time.monotonic() + 10.0
        while time.monotonic() < end and len(seen["ODOMETRY"]) < 2:
            try:
                data, _ = sock.recvfrom(65536)
            except socket.timeout:
                continue
            for m in rx.parse_buffer(data) or []:
                if m.get_type() in seen and m.get_srcSystem() == ports.instance(0) + 1:
                    seen[m.get_type()].append(m)
    finally:
        sock.close()
    assert seen["HEARTBEAT"], "no HEARTBEAT on the agent port: an agent bound late never learns its vehicle"
    assert len(seen["ODOMETRY"]) >= 2 and {m.time_usec for m in seen["ODOMETRY"]} == {0}, \
        [m.time_usec for m in seen["ODOMETRY"]]


def test_a_lockstep_vehicle_reports_the_simulation_clock_in_system_time_and_timesync(spawn, ports):
    """GIVEN `sitl --lockstep` paced by `fleet clock --speed 2`, and a ground station on its GCS port
    WHEN it asks for SYSTEM_TIME twice, seconds apart, and sends a TIMESYNC request
    THEN time_unix_usec - time_boot_ms is the same both times (Unix time = the clock's epoch + sim
    time, not the wall clock, which runs at half the speed), and TIMESYNC answers with the sim
    clock in ns (within 10 ms of the time_boot_ms around it)."""
    import socket

    from pymavlink.dialects.v20 import common as mavlink
    spawn("fleet", "clock", "--router", ports.router, "--speed", "2", "--quiet", name="clock")
    spawn("sitl", *ports.sitl_args(0), "--lockstep", "--zenoh", ports.router)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", ports.gcs_port))
    sock.settimeout(0.5)
    rx, tx = mavlink.MAVLink(None), mavlink.MAVLink(None, 255, 190)
    rx.robust_parsing = True
    sysid = ports.instance(0) + 1

    def exchange(msg, want: str, timeout=30.0):
        """Send msg to the vehicle (once its first datagram tells where) until `want` comes back."""
        end, addr, last_sent = time.monotonic() + timeout, None, 0.0
        while time.monotonic() < end:
            if addr is not None and time.monotonic() - last_sent > 0.5:
                sock.sendto(msg.pack(tx), addr)
                last_sent = time.monotonic()
            try:
                data, addr = sock.recvfrom(65536)
            except socket.timeout:
                continue
            for m in rx.parse_buffer(data) or []:
                if m.get_type() == want and m.get_srcSystem() == sysid:
                    return m
        raise AssertionError(f"no {want} within {timeout} s")

    try:
        ask = tx.command_long_encode(sysid, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
                                     0, 0, 0, 0, 0, 0)
        hb = tx.heartbeat_encode(6, 8, 0, 0, 4, 3)
        while exchange(hb, "ATTITUDE").time_boot_ms < 500:     # stepping on the clock (its epoch known)
            pass
        a = exchange(ask, "SYSTEM_TIME")
        time.sleep(2.0)
        b = exchange(ask, "SYSTEM_TIME")
        before = exchange(hb, "ATTITUDE")
        ts = exchange(tx.timesync_encode(0, 4242), "TIMESYNC")
        after = exchange(hb, "ATTITUDE")
    finally:
        sock.close()
    epoch_a = a.time_unix_usec - a.time_boot_ms * 1000
    epoch_b = b.time_unix_usec - b.time_boot_ms * 1000
    print(f"SYSTEM_TIME at boot {a.time_boot_ms} and {b.time_boot_ms} ms: epoch {epoch_a} / {epoch_b} us")
    assert b.time_boot_ms - a.time_boot_ms > 1000, (a, b)
    assert abs(epoch_a - epoch_b) <= 1000, f"Unix time does not follow the sim clock: {epoch_a} vs {epoch_b}"
    assert ts.ts1 == 4242 and before.time_boot_ms - 10 <= ts.tc1 / 1e6 <= after.time_boot_ms + 10, (before, ts, after)


def test_fleet_clock_without_vehicles_waits_and_stops_on_sigterm(spawn, ports):
    """GIVEN `fleet clock` with no vehicle yet (its time has not started: it waits for the first)
    WHEN it gets SIGTERM THEN it exits 0 within a few seconds, router and all (no orphan)."""
    clock = spawn("fleet", "clock", "--router", ports.router, "--speed", "1", name="clock")
    wait_for("the clock to start", lambda: "fleet clock:" in clock.output(), 60)
    time.sleep(1.0)                   # it waits, with no vehicle
    assert clock.p.poll() is None, clock.output()
    clock.p.send_signal(signal.SIGTERM)
    try:
        code = clock.p.wait(5.0)
    except subprocess.TimeoutExpired:
        raise AssertionError("fleet clock ignored SIGTERM while waiting for its first vehicle") from None
    assert code == 0, clock.output()
    assert "t " not in clock.output().split("\n", 1)[1], f"time ran with no vehicle:\n{clock.output()}"
