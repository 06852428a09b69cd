"""`gcs goto|orbit|rtl` and `gcs mission upload FILE.waypoints|start|pause` against a real `sitl`
over real UDP: each command to the vehicle's GCS link (18570+I) from the CLI's ephemeral port,
what the vehicle does seen on its API link (the `vehicle` fixture's client) in its own telemetry;
no vehicle named: the leader the fleet manager names on `fleet/formation` (a real Zenoh router and
queryable on the test's port), or one line when nobody answers. Waits are in vehicle telemetry;
wall numbers are timeouts only (a loaded 2-core host is slow)."""
import json
import math
import subprocess
import sys
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from flightcore import frames
from flightlink import keys
from flightlink.px4modes import Mode
from zenoh_helpers import cfg

WAYPOINTS = Path(__file__).resolve().parents[2] / "configs" / "missions" / "example.waypoints"
PLAN = WAYPOINTS.with_suffix(".plan")
HOME_LAT, HOME_LON, HOME_ALT = 47.397742, 8.545594, 488.0          # sitl's default home (PX4's)
GLOBAL_FRAMES = (0, 3, 5, 6)
# PX4 mavlink_mission.cpp format_mavlink_mission_item: a global item sent as MISSION_ITEM_INT in
# the *_INT frame (GLOBAL -> GLOBAL_INT, GLOBAL_RELATIVE_ALT -> GLOBAL_RELATIVE_ALT_INT)
INT_FRAME = {0: 5, 3: 6}


def gcs(cli_env, *args, timeout=90):
    return subprocess.run([sys.executable, "-m", "gcs.cli", *map(str, args)], env=cli_env,
                          capture_output=True, text=True, timeout=timeout)


def file_rows(path: Path) -> list[dict]:
    """The mission a QGC WPL 110 file holds, read here by hand: every line after home (seq 0), as
    a PX4 vehicle sends it back in MISSION_ITEM_INT."""
    rows = []
    for line in path.read_text().splitlines()[2:]:
        c = line.split("\t")
        frame = int(c[2])
        x, y = (round(float(v) * 1e7) if frame in GLOBAL_FRAMES else int(float(v)) for v in c[8:10])
        params = [None if math.isnan(float(v)) else float(v) for v in c[4:8]]
        rows.append({"seq": int(c[0]) - 1, "frame": INT_FRAME.get(frame, frame), "command": int(c[3]), "param1": params[0],
                     "param2": params[1], "param3": params[2], "param4": params[3], "x": x, "y": y,
                     "z": float(c[10]), "autocontinue": int(c[11])})
    return rows


def point(east: float, north: float, up: float) -> str:
    """LAT,LON,ALT (AMSL) of a point east/north/up of home, by the project's map projection."""
    lat, lon, alt = frames.enu_to_geodetic((east, north, up), HOME_LAT, HOME_LON, HOME_ALT)
    return f"{lat:.7f},{lon:.7f},{alt:.2f}"


def mode_is(mode: Mode):
    return lambda m: m.custom_mode == mode.custom_mode


def test_waypoints_upload_round_trip_and_one_line_errors(vehicle, cli_env, tmp_path, ports):
    """GIVEN a vehicle storing a .plan's mission, fence and rally points
    WHEN a .waypoints file is uploaded THEN only the mission is replaced, downloaded back equal to
    the file's lines after home; a bad line, no vehicle and no manager: one line each."""
    inst, _, _ = vehicle()
    vid = f"uav{inst}"
    assert gcs(cli_env, "mission", "upload", vid, PLAN).returncode == 0
    up = gcs(cli_env, "mission", "upload", vid, WAYPOINTS, "--json")
    assert up.returncode == 0, up.stderr
    assert json.loads(up.stdout) == {"ok": True, "vehicle": vid, "results": {"mission": "ACCEPTED"},
                                     "items": {"mission": 6}}
    down = gcs(cli_env, "mission", "download", inst, "--type", "all", "--json")
    items = json.loads(down.stdout)["items"]
    assert items["mission"] == file_rows(WAYPOINTS)
    assert (len(items["fence"]), len(items["rally"])) == (5, 2)      # a .waypoints carries neither

    # a command refused is printed with its ACK, exit 1: a goto on the ground (PX4: not flying)
    r = gcs(cli_env, "goto", vid, point(5.0, 0.0, 5.0))
    assert r.returncode == 1 and r.stdout.strip() == f"{vid}: goto {point(5.0, 0.0, 5.0)} -> TEMPORARILY_REJECTED"

    bad = tmp_path / "bad.waypoints"
    bad.write_text(WAYPOINTS.read_text().replace("47.397922\t8.545594", "97.397922\t8.545594"))
    r = gcs(cli_env, "mission", "upload", vid, bad)
    assert (r.returncode, r.stderr) == (2, f"gcs: error: {bad}: line 4: x: latitude 97.3979 outside [-90, 90]\n")

    nobody = ports.router                     # this test's router port: nothing listens there
    for args, prog in ((("goto", point(5.0, 0.0, 5.0)), "gcs goto"), (("mission", "upload", WAYPOINTS),
                                                                       "gcs mission upload"), (("rtl",), "gcs rtl")):
        r = gcs(cli_env, *args, "--zenoh", nobody)
        assert (r.returncode, r.stderr) == (3, f"gcs: error: {prog}: no vehicle named and no fleet manager "
                                               f"answered on {nobody} (name one: uav<I> or I)\n"), r.stderr


def test_no_vehicle_named_flies_the_leader_the_manager_names(vehicle, cli_env, ports, opened):
    """GIVEN a Zenoh router on the test's port and a manager's `fleet/formation` queryable naming
    the vehicle as leader WHEN `gcs mission upload FILE` names no vehicle THEN the leader stores it."""
    inst, _, _ = vehicle()
    vid = f"uav{inst}"
    router = opened.open(cfg("router", None, ports.router))
    asked = []

    def answer(query):
        asked.append(str(query.key_expr))
        query.reply(keys.FORMATION, json.dumps({"ok": True, "leader": vid, "offsets": {}}).encode())
    queryable = router.declare_queryable(keys.FORMATION, answer)
    try:
        up = gcs(cli_env, "mission", "upload", WAYPOINTS, "--zenoh", ports.router, "--json")
        assert up.returncode == 0, up.stderr
        assert json.loads(up.stdout)["vehicle"] == vid and asked == [keys.FORMATION]
        down = json.loads(gcs(cli_env, "mission", "download", vid, "--json").stdout)
        assert down["items"]["mission"] == file_rows(WAYPOINTS)
    finally:
        queryable.undeclare()


def test_goto_orbit_mission_start_pause_and_rtl_fly_the_vehicle(vehicle, cli_env):
    """GIVEN a vehicle armed and taken off with `gcs arm|takeoff`
    WHEN `gcs goto` THEN AUTO.LOITER and it gets to the point (the project's map projection);
    `gcs orbit` THEN POSCTL.ORBIT, on the circle and going round; `gcs mission start` (a .waypoints
    mission stored) THEN AUTO.MISSION and its first item (takeoff to 8 m) reached; `gcs mission
    pause` THEN AUTO.LOITER, and started again it goes on from its current item; `gcs rtl` THEN AUTO.RTL."""
    inst, _, c = vehicle()
    vid = f"uav{inst}"
    assert gcs(cli_env, "mission", "upload", vid, WAYPOINTS).returncode == 0
    for cmd in ("arm", "takeoff"):
        r = gcs(cli_env, cmd, vid)
        assert r.returncode == 0 and r.stdout.strip() == f"{vid}: {cmd} -> ACCEPTED", r.stdout + r.stderr
    c.wait_text("Takeoff complete", 120)

    target = point(12.0, 4.0, 6.0)
    mark = len(c.log)
    r = gcs(cli_env, "goto", vid, target, "--json")
    doc = json.loads(r.stdout)
    assert r.returncode == 0 and (doc["ack"], doc["vehicle"], doc["altitude_amsl_m"]) == ("ACCEPTED", vid, 494.0)
    c.wait("HEARTBEAT", 30, mode_is(Mode.HOLD), since=mark)
    c.wait("LOCAL_POSITION_NED", 120, lambda m: abs(m.x - 4.0) < 0.3 and abs(m.y - 12.0) < 0.3
           and abs(m.z + 6.0) < 0.3, since=mark)          # NED: x north, y east, z down

    centre_en, radius = (6.0, 4.0), 4.0
    mark = len(c.log)
    r = gcs(cli_env, "orbit", vid, point(*centre_en, 6.0), "--radius", radius, "--velocity", 2.0)
    assert r.returncode == 0 and r.stdout.strip() == f"{vid}: orbit {point(*centre_en, 6.0)} radius 4 m -> ACCEPTED"
    c.wait("HEARTBEAT", 30, mode_is(Mode.ORBIT), since=mark)

    def on_circle(m):
        return abs(math.hypot(m.y - centre_en[0], m.x - centre_en[1]) - radius) < 0.3
    first = c.wait("LOCAL_POSITION_NED", 120, on_circle, since=mark)
    c.pump_vehicle(3.0, timeout=120)                     # 3 s at 2 m/s: 1.5 rad round a 4 m circle
    later = c.wait("LOCAL_POSITION_NED", 30)
    assert on_circle(later)
    turned = math.atan2(later.x - centre_en[1], later.y - centre_en[0]) - \
        math.atan2(first.x - centre_en[1], first.y - centre_en[0])
    assert abs(math.remainder(turned, 2 * math.pi)) > 0.5

    mark = len(c.log)
    r = gcs(cli_env, "mission", "start", vid)
    assert r.returncode == 0 and r.stdout.strip() == f"{vid}: mission start -> ACCEPTED", r.stdout + r.stderr
    c.wait("HEARTBEAT", 30, mode_is(Mode.MISSION), since=mark)
    c.wait("MISSION_ITEM_REACHED", 120, lambda m: m.seq == 0, since=mark)
    assert abs(c.wait("LOCAL_POSITION_NED", 30).z + 8.0) < 1.0       # item 0: takeoff to 8 m above home

    mark = len(c.log)
    r = gcs(cli_env, "mission", "pause", vid)
    assert r.returncode == 0 and r.stdout.strip() == f"{vid}: mission pause -> ACCEPTED", r.stdout + r.stderr
    c.wait("HEARTBEAT", 30, mode_is(Mode.HOLD), since=mark)
    paused = c.wait("MISSION_CURRENT", 30, since=mark).seq
    assert paused >= 1                                              # past the takeoff item

    mark = len(c.log)                 # started again: it goes on from where it paused (PX4), not item 0
    assert gcs(cli_env, "mission", "start", vid).returncode == 0
    c.wait("HEARTBEAT", 30, mode_is(Mode.MISSION), since=mark)
    assert c.wait("MISSION_CURRENT", 30, since=mark).seq >= paused

    mark = len(c.log)
    r = gcs(cli_env, "rtl", vid, "--json")
    assert r.returncode == 0 and json.loads(r.stdout) == {"ok": True, "vehicle": vid, "command": "rtl",
                                                          "ack": "ACCEPTED"}
    c.wait("HEARTBEAT", 30, mode_is(Mode.RTL), since=mark)
    assert c.wait("HEARTBEAT", 10).base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
