"""MAVSDK-Python's own example scripts (goto.py, do_orbit.py, mission.py, offboard_velocity_ned.py,
vendored unmodified in mavsdk_examples/) fly the leader of `fleet up --leader external`, each copy
changed only in its connection string; the followers fly STT on the leader's measured state.

Lockstep at --speed 1: the scripts time their steps on the wall clock (asyncio.sleep), so the sim is
paced to the wall and the steps last what the scripts mean, while every vehicle's rows stand on one sim
clock and the errors rebuilt from the CSVs are the truth (a free-running fleet on this loaded host would
give wall-time-skewed errors). Real sitl processes, real MAVLink (MAVSDK's mavsdk_server on the
leader's udpin 14540+I, a pymavlink ground station on its GCS link), real Zenoh.

The rest each run against a lone `sitl` in real time, and what the vehicle then holds or did is read
back over its GCS link. All are in this one file because every script's mavsdk_server takes gRPC
port 50051: pytest's --dist loadfile runs them one after another on one worker."""
import json
import math
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from external_leader_helpers import M_PER_DEG_LAT, GroundStation, held_speeds, true_errors
from fleet.analysis.report import read_fly_rows
from flightlink import mission_client as mc
from harness import run_fleet
from mavsdk_example_helpers import (
    GRPC_PORT,
    Script,
    download_items,
    example_copy,
    fleet_status,
    leader_mode,
    lines_in,
    mavsdk3_python,
    run_example,
    wait_quiet_port,
)
from waiting import wait_for

pytestmark = [pytest.mark.integration, pytest.mark.skipif(
    __import__("importlib").util.find_spec("mavsdk_grpc") is None, reason="mavsdk-grpc (the clients extra)")]

HOME_LAT, HOME_LON, HOME_ALT_M = 47.397742, 8.545594, 488.0   # sitl's home (SIM_HOME_* defaults)
GOTO_TARGET = (47.397606, 8.543060)                 # goto.py's goto_location, at home + 20 m
ORBIT_CENTRE = (47.398036222362471, 8.5450146439425509)
MISSION_ITEMS = [(47.398039859999997, 8.5455725400000002), (47.398036222362471, 8.5450146439425509),
                 (47.397825620791885, 8.5450092830163271)]      # mission.py's three, at 25 m


def _ne(origin, lat, lon):
    """(north, east) m of lat/lon from origin (lat, lon), flat earth (tens to hundreds of metres)."""
    return ((lat - origin[0]) * M_PER_DEG_LAT,
            (lon - origin[1]) * M_PER_DEG_LAT * math.cos(math.radians(origin[0])))


def _handed_over(fleet, env, ports) -> bool:
    if fleet.done():
        r, _ = fleet.result()
        raise AssertionError(r.stdout + r.stderr)
    doc = fleet_status(env, ports.router)
    return doc is not None and doc["phase"] == "fly" and doc["vehicles"][doc["leader"]]["mode"] == "AUTO.LOITER"


def _fly(cli_env, tmp_path, ports, flight):
    """`fleet up --drones 3 --leader external --lockstep --speed 1`; once the leader is ours,
    flight(gs, origin) with origin the leader's (lat, lon) at the handover and the leader's first
    external CSV row there too; the fleet must then land by itself, exit 0 and leave no process."""
    logs = tmp_path / "logs"
    args = ["fleet", "up", "--drones", "3", "--leader", "external", "--lockstep", "--speed", "1",
            "--duration", "900", "--log-dir", logs, *ports.fleet_args()]
    with ThreadPoolExecutor(1) as pool:
        fleet = pool.submit(run_fleet, args, cli_env, 1500, ports.router)
        gs = GroundStation(ports.instance(0))
        try:
            wait_for("the fleet to hand the leader over", lambda: _handed_over(fleet, cli_env, ports), 300,
                     poll_s=2.0)
            origin = gs.position()
            got = flight(gs, origin)
        except BaseException:
            subprocess.run(["fleet", "down", "--zenoh", ports.router], capture_output=True, env=cli_env, timeout=120)
            raise
        finally:
            gs.close()
        r, _ = fleet.result(timeout=900)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "fleet: landed, every process stopped" in out and not r.leftovers, out
    return logs, origin, got


def _assert_followers_held(logs, ports, cli_env, label: str) -> None:
    """Followers' errors over the whole external flight: rms <= 1 cm, max <= 5 cm, from the CSVs on
    the one sim clock and from `fleet report --json` whole_flight."""
    leader = read_fly_rows(logs / f"{ports.vid(0)}.csv")
    for k in (1, 2):
        e = true_errors(leader, read_fly_rows(logs / f"{ports.vid(k)}.csv"))
        rms, peak = float((e ** 2).mean() ** 0.5), float(e.max())
        print(f"{label} {ports.vid(k)}: true error rms {rms * 1000:.2f} mm, max {peak * 1000:.2f} mm ({len(e)} rows)")
        assert len(e) > 500 and rms <= 0.01 and peak <= 0.05, (label, k, rms, peak)
    rep = subprocess.run(["fleet", "report", str(logs), "--json"], capture_output=True, text=True, env=cli_env,
                         timeout=120)
    assert rep.returncode == 0, rep.stderr
    whole = json.loads(rep.stdout)["whole_flight"]
    print(f"{label} fleet report whole_flight: {whole}")
    assert set(whole) == {ports.vid(1), ports.vid(2)}
    assert all(w["rows"] > 500 and w["rms_m"] <= 0.01 and w["max_m"] <= 0.05 for w in whole.values()), whole


def test_offboard_velocity_ned_flies_the_leader_and_the_followers_hold(cli_env, tmp_path, ports):
    """GIVEN the fleet's leader handed over, hovering
    WHEN offboard_velocity_ned.py arms it (accepted: already armed), starts offboard and steps its
    velocity (up 2 m/s 4 s, north, south, west, east 2 m/s 4 s each, down 1 m/s 4 s), stops offboard,
    and a ground station then lands the leader
    THEN the script exits 0 having printed every step; the leader held 2 m/s up, north, south, west and
    east (within 5 %, one axis at a time, in that order on the sim clock); the followers stay within 1 cm
    rms, 5 cm max of their slots; the fleet lands."""
    script = example_copy("offboard_velocity_ned.py", tmp_path, ports.instance(0))

    def flight(gs, origin):
        rc, out = Script(script, cli_env).wait(300)
        assert rc == 0, out
        lines_in(out, "-- Connected to drone!", "-- Arming", "-- Starting offboard", "-- Go up 2 m/s",
                  "-- Go North 2 m/s, turn to face East", "-- Go South 2 m/s, turn to face West",
                  "-- Go West 2 m/s, turn to face East", "-- Go East 2 m/s", "-- Go down 1 m/s, turn to face North",
                  "-- Stopping offboard")
        assert "failed with error code" not in out, out
        time.sleep(2.0)
        assert gs.land() == 0
        return out

    logs, _, _ = _fly(cli_env, tmp_path, ports, flight)
    leader = read_fly_rows(logs / f"{ports.vid(0)}.csv")
    speeds, order = held_speeds(leader)
    print("offboard leader held speeds (m/s): " + ", ".join(f"{k} {v:.3f}" for k, v in speeds.items())
          + "; peaks at sim " + ", ".join(f"{leader['sim_s'][i]:.1f}" for i in order) + " s")
    assert all(1.9 <= v <= 2.1 for v in speeds.values()), speeds
    assert all(a < b for a, b in zip(order, order[1:])), order       # up, north, south, west, east
    vx, vy = leader["vx"], leader["vy"]
    north, south, west, east = order[1:]
    assert max(abs(vx[north]), abs(vx[south]), abs(vy[west]), abs(vy[east])) < 0.3     # one axis at a time
    _assert_followers_held(logs, ports, cli_env, "offboard_velocity_ned.py")


@pytest.mark.long
def test_goto_then_mission_fly_the_leader_and_the_followers_hold(cli_env, tmp_path, ports):
    """GIVEN the fleet's leader handed over, hovering
    WHEN goto.py arms and takes off (both accepted on a flying vehicle: sitl, as PX4, does not go down
    for a takeoff below it) and goes to 47.397606, 8.543060 at home + 20 m, and is stopped there
    (it loops forever), then mission.py uploads its three waypoints at 25 m with RTL after, starts it
    and waits until landed
    THEN goto's leader reaches its target within 2 m; the mission passes each waypoint within 3 m,
    reports 3/3 and mission.py exits 0 once landed; the followers stay within 1 cm rms, 5 cm max of
    their slots over the whole flight; the fleet lands with the leader and exits 0."""
    goto = example_copy("goto.py", tmp_path, ports.instance(0))
    mission = example_copy("mission.py", tmp_path, ports.instance(0))

    def at_target(gs):
        lat, lon, alt = gs.position()
        return math.hypot(*_ne(GOTO_TARGET, lat, lon)) < 2.0 and abs(alt - HOME_ALT_M - 20.0) < 1.0

    def flight(gs, origin):
        s = Script(goto, cli_env)
        try:
            wait_for("the leader at goto.py's target", lambda: at_target(gs), 300, poll_s=2.0)
            lat, lon, alt = gs.position()
            print(f"goto.py: the leader {math.hypot(*_ne(GOTO_TARGET, lat, lon)):.2f} m from its target, "
                  f"{alt - HOME_ALT_M:.2f} m above home")
        finally:
            out = s.stop()
        lines_in(out, "-- Connected to drone!", "-- Global position state is good enough for flying.",
                  "-- Arming", "-- Taking off", "Staying connected, press Ctrl-C to exit")
        wait_quiet_port(GRPC_PORT)
        rc, mout = Script(mission, cli_env).wait(600)
        assert rc == 0, mout
        lines_in(mout, "-- Uploading mission", "-- Arming", "-- Starting mission", "Mission progress: 1/3",
                  "Mission progress: 2/3", "Mission progress: 3/3")
        return mout

    logs, origin, _ = _fly(cli_env, tmp_path, ports, flight)
    leader = read_fly_rows(logs / f"{ports.vid(0)}.csv")
    north, east = leader["y"] - leader["y"][0], leader["x"] - leader["x"][0]
    for i, wp in enumerate(MISSION_ITEMS):
        n, e = _ne(origin, *wp)
        miss = float(min(math.hypot(a - n, b - e) for a, b in zip(north, east)))
        print(f"mission.py waypoint {i + 1}: passed within {miss:.2f} m")
        assert miss < 3.0, (i, miss)
    _assert_followers_held(logs, ports, cli_env, "goto.py + mission.py")


@pytest.mark.long
def test_do_orbit_flies_the_leader_round_and_home_and_the_followers_hold(cli_env, tmp_path, ports):
    """GIVEN the fleet's leader handed over, hovering
    WHEN do_orbit.py arms, takes off (accepted, no descent), orbits 47.398036, 8.545015 at 10 m
    radius, 2 m/s for 60 s, then returns to launch
    THEN the script exits 0; in POSCTL.ORBIT, once on the circle, the leader stays 10 +- 0.5 m from the
    centre (the circle flown, fitted, is printed: before sitl converted lat/lon about SIM_HOME as it
    reports them, the leader, spawned 1 m north, circled a centre 0.93 m north: 9.03..11.03 m);
    RTL lands it and the fleet with it; the followers stay within 1 cm rms, 5 cm max."""
    script = example_copy("do_orbit.py", tmp_path, ports.instance(0))

    def flight(gs, origin):
        modes, stop = [], threading.Event()          # `fleet status` polled beside the position samples

        def poll():
            while not stop.is_set():
                modes.append((time.monotonic(), leader_mode(cli_env, ports.router)))
                stop.wait(1.0)
        poller = threading.Thread(target=poll)
        s = Script(script, cli_env)
        samples = []
        poller.start()
        try:
            while s.running():
                lat, lon, _ = gs.position()
                samples.append((time.monotonic(), _ne(ORBIT_CENTRE, lat, lon)))
                time.sleep(0.5)
        finally:
            stop.set()
            poller.join()
        rc, out = s.wait(10)
        assert rc == 0, out
        lines_in(out, "Drone discovered!", "-- Global position estimate OK", "-- Arming", "--- Taking Off",
                  "Do orbit at 10m height from the ground", "--- Landing")
        orbit = [t for t, m in modes if m == "POSCTL.ORBIT"]
        assert orbit, sorted({m for _, m in modes}, key=str)
        return [r for t, r in samples if orbit[0] <= t <= orbit[-1]]     # between ORBIT's first and last status

    logs, _, track = _fly(cli_env, tmp_path, ports, flight)
    radii = [math.hypot(*ne) for ne in track]
    on = [r for r in radii if abs(r - 10.0) < 0.5]
    first = radii.index(on[0]) if on else len(radii)
    circle = np.array(track[first:])
    # the circle flown, least squares (Kasa): n^2 + e^2 = 2 a n + 2 b e + c
    (a, b, c), *_ = np.linalg.lstsq(np.c_[2 * circle, np.ones(len(circle))], (circle ** 2).sum(axis=1), rcond=None)
    print(f"do_orbit.py: {len(radii)} samples in POSCTL.ORBIT, on the circle from #{first}: "
          f"{min(radii[first:], default=0):.2f}..{max(radii[first:], default=0):.2f} m from the centre; "
          f"the circle flown: centre {a:+.2f} m north, {b:+.2f} m east of it, radius {math.sqrt(c + a * a + b * b):.2f} m")
    _assert_followers_held(logs, ports, cli_env, "do_orbit.py")
    assert len(radii) - first > 40 and all(abs(r - 10.0) < 0.5 for r in radii[first:]), radii


# -- on a lone vehicle (issue 32): each script against its own `sitl`, on the test's instance ---------

def test_mission_raw_uploads_its_two_waypoints(lone, tmp_path, cli_env):
    """GIVEN a vehicle WHEN mission_raw.py uploads its two MISSION_ITEM_INTs THEN it exits 0 and the
    vehicle's stored mission, downloaded by a ground station, is those two: NAV_WAYPOINT, the first
    current, acceptance radius 10 m, their lat/lon ints and 30 m, in frame 6 (sent in frame 3,
    GLOBAL_RELATIVE_ALT: PX4 answers MISSION_REQUEST_INT in its _INT twin, mavlink_mission.cpp)."""
    inst = lone()
    lines_in(run_example("mission_raw.py", tmp_path, inst, cli_env, 120), "-- Uploading mission", "-- Done")
    items = download_items(inst, mavlink.MAV_MISSION_TYPE_MISSION)
    assert [(m.seq, m.frame, m.command, m.current, m.param2, m.x, m.y, m.z) for m in items] == [
        (0, 6, 16, 1, 10.0, int(47.40271757 * 10**7), int(8.54285027 * 10**7), 30.0),
        (1, 6, 16, 0, 10.0, int(47.40271757 * 10**7), int(8.54361892 * 10**7), 30.0)]


def test_mission_import_uploads_the_plans_mission_and_rally_points(lone, tmp_path, cli_env):
    """GIVEN a vehicle and MAVSDK's example-mission.plan beside the script WHEN mission_import.py
    imports it (QGroundControl's format) and uploads mission and rally points THEN it exits 0 and
    the vehicle holds as many mission items as the plan's items and as many rally points as its
    rallyPoints, at the plan's rally coordinates."""
    text = (Path(__file__).parent / "mavsdk_examples" / "example-mission.plan").read_text()
    plan, _ = json.loads(text), (tmp_path / "example-mission.plan").write_text(text)
    inst = lone()
    run_example("mission_import.py", tmp_path, inst, cli_env, 120)
    mission = download_items(inst, mavlink.MAV_MISSION_TYPE_MISSION)
    rally = download_items(inst, mavlink.MAV_MISSION_TYPE_RALLY)
    assert len(mission) == len(plan["mission"]["items"]) > 0, (len(mission), len(plan["mission"]["items"]))
    points = plan["rallyPoints"]["points"]
    assert len(rally) == len(points) == 2, rally
    assert all(abs(m.x - p[0] * 1e7) <= 1 and abs(m.y - p[1] * 1e7) <= 1 for m, p in zip(rally, points)), rally


def test_geofence_uploads_its_polygon_and_its_empty_circle(lone, tmp_path, cli_env):
    """GIVEN a vehicle WHEN geofence.py, run by MAVSDK-Python 3.17.4 (mavsdk_server v3.17.4: the
    4.0.5 server of mavsdk-grpc refuses the script's radius-0 circle before sending anything),
    uploads its inclusion polygon 0.0001 deg around home and the circle of radius 0 at (0, 0) it
    says must be sent THEN it exits 0 and the vehicle's fence, downloaded by a ground station, is
    those five items: four NAV_FENCE_POLYGON_VERTEX_INCLUSION of param1 4 at the square's corners
    about SIM_HOME, then one NAV_FENCE_CIRCLE_INCLUSION of radius 0 at (0, 0)."""
    from flightcore.mission import items as mi
    python = mavsdk3_python()
    inst = lone()
    rc, out = Script(example_copy("geofence.py", tmp_path, inst), cli_env, python).wait(120)
    assert rc == 0, f"geofence.py exited {rc}:\n{out}"
    lines_in(out, "Uploading geofence...", "Geofence uploaded!")
    fence = download_items(inst, mavlink.MAV_MISSION_TYPE_FENCE)
    lat0, lon0 = round(HOME_LAT * 1e7), round(HOME_LON * 1e7)
    corners = [(-1000, -1000), (1000, -1000), (1000, 1000), (-1000, 1000)]     # 0.0001 deg in degE7
    assert [(m.seq, m.command, m.param1) for m in fence] == \
        [(k, mi.NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4.0) for k in range(4)] + [(4, mi.NAV_FENCE_CIRCLE_INCLUSION, 0.0)]
    assert all(abs(m.x - (lat0 + dn)) <= 1 and abs(m.y - (lon0 + de)) <= 1
               for m, (dn, de) in zip(fence, corners)), [(m.x, m.y) for m in fence]
    assert (fence[4].x, fence[4].y) == (0, 0)


def test_calibration_runs_every_calibration_to_its_end(lone, tmp_path, cli_env):
    """GIVEN a vehicle on the ground WHEN calibration.py calibrates the gyro, the accelerometer, the
    magnetometer and the level horizon THEN it exits 0 having printed each one's progress and its
    end (MAVSDK parses PX4's [cal] STATUSTEXTs: a failed one raises)."""
    inst = lone()
    out = run_example("calibration.py", tmp_path, inst, cli_env, 180)
    lines_in(out, "-- Gyroscope calibration finished", "-- Accelerometer calibration finished",
              "-- Magnetometer calibration finished", "-- Board level calibration finished")
    assert out.count("has_progress: true") >= 4 or out.count("progress:") >= 4, out


def test_logfile_download_gets_the_vehicles_ulog_byte_for_byte(lone, tmp_path, cli_env):
    """GIVEN a vehicle with --log-dir, armed and disarmed once by a ground station (one ULog)
    WHEN logfile_download.py lists and downloads the logs into its folder THEN it exits 0 and the one
    file it wrote equals the vehicle's ULog byte for byte."""
    logs = tmp_path / "vehicle-logs"
    inst = lone("--log-dir", logs)
    link = mc.MissionLink(inst)
    try:
        wait_for("the vehicle to arm", lambda: mc.command(link, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
                 == mavlink.MAV_RESULT_ACCEPTED, 60, poll_s=0.5)
        time.sleep(1.0)
        assert mc.command(link, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0,)) == mavlink.MAV_RESULT_ACCEPTED
    finally:
        link.close()
    wait_for("the vehicle's ULog", lambda: len(list(logs.glob("*.ulg"))) == 1, 30)
    time.sleep(0.5)
    run_example("logfile_download.py", tmp_path, inst, cli_env, 180)
    got = list(tmp_path.glob("log-*.ulog"))
    assert len(got) == 1, list(tmp_path.iterdir())
    assert got[0].read_bytes() == next(logs.glob("*.ulg")).read_bytes()


def test_failure_injection_turns_the_gps_off_in_flight(lone, tmp_path, cli_env):
    """GIVEN a vehicle with PX4 SIH's sensors (it flies on its estimator, as PX4 SITL does; with
    ideal sensors there is no GNSS to fail and the injection is UNSUPPORTED) WHEN failure_injection.py
    enables SYS_FAILURE_EN (INT32), takes off, climbs with goto_location, injects SENSOR_GPS OFF and
    waits 20 s THEN every step is accepted (MAVSDK raises on a refused one) and it exits 0."""
    inst = lone("--sensors", "px4-sih")
    lines_in(run_example("failure_injection.py", tmp_path, inst, cli_env, 240), "-- Global position estimate OK",
              "-- Enabling failure injection", "-- Taking off", "-- Flying up", "-- Injecting GPS failure",
              "-- Disabling failure injection")


def test_send_status_message_reaches_the_ground_station(lone, tmp_path, cli_env, ports):
    """GIVEN a vehicle streaming to its ground station WHEN send_status_message.py sends "Hello
    world!" as STATUSTEXT (system id 1, a companion beside it) THEN the ground station gets it through
    the vehicle's GCS link, as PX4 forwards what is not its own. The script exits the moment its send
    returns, and its mavsdk_server dies with it, at times before the datagram has left (against PX4
    too): so it runs up to five times, each exiting 0, and one message must arrive."""
    from mavclient import MavClient
    inst = lone()
    station = MavClient(ports.gcs_port, sysid=255, target_sysid=inst + 1, hello=False)   # where the GCS link streams
    try:
        station.wait("HEARTBEAT", 60)
        for run in range(1, 6):
            run_example("send_status_message.py", tmp_path, inst, cli_env, 120)
            end = time.monotonic() + 5.0
            while not (got := [m for _, m in station.log + station.foreign if m.get_type() == "STATUSTEXT"
                               and m.text == "Hello world!"]) and time.monotonic() < end:
                station.pump(0.1)
            if got:
                break
        print(f"send_status_message.py: the text at the ground station after {run} run(s)")
        assert got and got[0].severity == 6, "no Hello world! at the ground station in five runs"   # MAV_SEVERITY_INFO
    finally:
        station.close()


def test_manual_control_moves_the_vehicle_under_its_sticks(lone, tmp_path, cli_env):
    """GIVEN a vehicle WHEN manual_control.py takes off and, in Position mode, sends its random stick
    inputs every 0.1 s (until Ctrl-C, as it asks) THEN the vehicle flies POSCTL and moves under
    them: its path over 12 s of sticks is metres long, and it stays airborne. Its one input before
    arming is lost 0.5 s later, which PX4 answers by holding the takeoff (test_manual_control_loss.py):
    COM_RCL_EXCEPT bit 1 lets takeoff fly on without sticks, as a PX4 user of this script sets."""
    (config := tmp_path / "takeoff_without_sticks.toml").write_text("[commander]\nrc_loss_exceptions = 2\n")
    inst = lone("--config", str(config))
    script = Script(example_copy("manual_control.py", tmp_path, inst), cli_env)
    try:
        wait_for("the sticks", lambda: "-- Starting manual control" in script.output() or not script.running(), 120)
        assert script.running(), script.output()
        link = mc.MissionLink(inst)
        try:
            path, last, alt, end = 0.0, None, 0.0, time.monotonic() + 12.0
            while time.monotonic() < end:
                g = mc.request_message(link, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "GLOBAL_POSITION_INT", 5)
                if g is not None:
                    here = ((g.lat / 1e7) * M_PER_DEG_LAT, (g.lon / 1e7) * M_PER_DEG_LAT * math.cos(math.radians(47.4)))
                    path += math.dist(here, last) if last else 0.0
                    last, alt = here, g.relative_alt / 1000.0
                time.sleep(0.5)
        finally:
            link.close()
        assert script.running(), script.output()
    finally:
        out = script.stop()
    lines_in(out, "-- Taking off", "-- Starting manual control")
    assert path > 2.0 and alt > 0.5, (path, alt)
