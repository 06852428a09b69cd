"""`gcs` against a live fleet on loopback: status, offsets, presets, wind, trajectory, vehicle
commands, and every refusal as one line with a non-zero exit."""
import json
import os
import subprocess
import time

import pytest

from conftest import BIN, next_instance
from mavclient import MavClient


def gcs(env, ep, *args, timeout=30):
    return subprocess.run(["gcs", *map(str, args), "--zenoh", ep], capture_output=True, text=True, env=env,
                          timeout=timeout)


def ok_json(r):
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def refused(r, needle, code=None):
    assert r.returncode != 0 and (code is None or r.returncode == code)
    assert needle in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    ep = f"tcp/127.0.0.1:{17000 + next_instance()}"
    logs = tmp_path_factory.mktemp("gcs-fleet")
    r = subprocess.run(["fleet", "up", "--drones", "3", "--detach", "--router", ep, "--log-dir", str(logs)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr + (logs / "fleet.log").read_text()
    yield env, ep
    subprocess.run(["fleet", "down", "--zenoh", ep], capture_output=True, env=env, timeout=90)


def test_status_json_shape(fleet):
    env, ep = fleet
    doc = ok_json(gcs(env, ep, "status", "--json"))
    v = doc["vehicles"]
    assert set(v) == {"uav0", "uav1", "uav2"}
    assert v["uav0"]["mode"] == "OFFBOARD" and v["uav0"]["armed"] is True and v["uav0"]["offset_m"] is None
    assert v["uav0"]["formation_error_m"] is None and len(v["uav0"]["position_enu_m"]) == 3
    assert v["uav1"]["offset_m"] == pytest.approx([1.0, 1.0, 0.2], abs=1e-3)
    assert v["uav1"]["formation_error_m"] < 0.3 and v["uav1"]["link"]["healthy"]
    table = gcs(env, ep, "status").stdout
    assert "uav2" in table and "OFFBOARD" in table


def wait_converged(env, ep, limit=0.03, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = ok_json(gcs(env, ep, "status", "--json"))["vehicles"]
        errs = [x["formation_error_m"] for x in v.values() if x["formation_error_m"] is not None]
        if errs and max(errs) < limit:
            return
        time.sleep(0.5)
    raise AssertionError(f"formation did not converge below {limit} m")


def test_offset_set_moves_the_follower_smoothly(fleet):
    env, ep = fleet
    wait_converged(env, ep)                            # past the trajectory's start transient
    got = ok_json(gcs(env, ep, "offset", "get", "uav1", "--json"))
    assert got["offsets"]["uav1"] == pytest.approx([1.0, 1.0, 0.2])
    doc = ok_json(gcs(env, ep, "offset", "set", "1", "1.5", "1.5", "0.2", "--duration", "2", "--json"))
    assert doc["ok"] and doc["offset_m"] == [1.5, 1.5, 0.2] and doc["duration_s"] == 2.0
    errors = []
    for _ in range(8):                                  # during and after the 2 s transition
        st = ok_json(gcs(env, ep, "status", "--json"))["vehicles"]["uav1"]
        errors.append(st["formation_error_m"])
        time.sleep(0.4)
    assert max(errors) < 0.05                          # smooth, d' and d'' fed forward: it never jumps
    assert st["offset_m"] == pytest.approx([1.5, 1.5, 0.2], abs=1e-3)
    assert ok_json(gcs(env, ep, "offset", "get", "--json"))["offsets"]["uav1"] == [1.5, 1.5, 0.2]


def test_offset_refusals(fleet):
    env, ep = fleet
    refused(gcs(env, ep, "offset", "set", "uav0", "1", "1", "1"), "uav0 is the leader")
    refused(gcs(env, ep, "offset", "set", "7", "1", "1", "1"), "uav7: no such vehicle")
    refused(gcs(env, ep, "offset", "set", "2", "30", "0", "0"), "beyond the 20 m maximum")
    refused(gcs(env, ep, "offset", "set", "2", "0", "0", "0.1"), "comes within 0.10 m of uav0")
    cur = ok_json(gcs(env, ep, "offset", "get", "2", "--json"))["offsets"]["uav2"]
    mirror = (-cur[0], -cur[1], cur[2])                 # its straight path crosses the leader
    refused(gcs(env, ep, "offset", "set", "2", *mirror), "path comes within")
    refused(gcs(env, ep, "offset", "set", "2", "nan", "0", "0"), "finite")
    refused(gcs(env, ep, "offset", "set", "2", "x", "0", "0"), "invalid float value")
    r = gcs(env, ep, "offset", "set", "2", "0", "0", "0.1", "--json")
    assert r.returncode != 0 and json.loads(r.stdout)["ok"] is False


def test_formation_preset_and_show(fleet):
    env, ep = fleet
    doc = ok_json(gcs(env, ep, "formation", "preset", "wedge", "--spacing", "2", "--json"))
    assert doc["ok"] and set(doc["vehicles"]) == {"uav1", "uav2"}
    shown = ok_json(gcs(env, ep, "formation", "show", "--json"))
    assert sorted(map(tuple, shown["offsets"].values())) == [(2.0, -2.0, 0.0), (2.0, 2.0, 0.0)]
    assert shown["leader"] == "uav0" and shown["min_separation_m"] == 0.5
    refused(gcs(env, ep, "formation", "preset", "wedge", "--spacing", "0.2"), "minimum separation")
    refused(gcs(env, ep, "formation", "preset", "blob"), "expected one of line, wedge")
    time.sleep(4)
    st = ok_json(gcs(env, ep, "status", "--json"))["vehicles"]
    assert st["uav1"]["formation_error_m"] < 0.1 and st["uav2"]["formation_error_m"] < 0.1


def test_wind_pulse_set_clear(fleet):
    env, ep = fleet
    doc = ok_json(gcs(env, ep, "wind", "pulse", "all", "--force", "3,3,0", "--duration", "1.5", "--json"))
    assert doc["vehicles"] == ["uav0", "uav1", "uav2"]
    time.sleep(0.6)
    st = ok_json(gcs(env, ep, "status", "--json"))["vehicles"]
    assert st["uav2"]["pulse_active"] or st["uav1"]["pulse_active"]
    ok_json(gcs(env, ep, "wind", "set", "uav1", "--velocity", "2,0,0", "--gust-amplitude", "1", "--gust-period", "3",
                "--json"))
    time.sleep(1.5)
    assert ok_json(gcs(env, ep, "status", "--json"))["vehicles"]["uav1"]["wind_m_s"] == [2.0, 0.0, 0.0]
    ok_json(gcs(env, ep, "wind", "clear", "--json"))
    time.sleep(1.5)
    assert ok_json(gcs(env, ep, "status", "--json"))["vehicles"]["uav1"]["wind_m_s"] is None
    refused(gcs(env, ep, "wind", "pulse", "1", "--force", "3,3", "--duration", "1"), "--force")


def test_leader_trajectory_changes(fleet):
    env, ep = fleet
    refused(gcs(env, ep, "trajectory", "goto", "0", "0", "0.5"), "below")
    assert ok_json(gcs(env, ep, "trajectory", "hover", "--json"))["ok"]
    assert ok_json(gcs(env, ep, "trajectory", "goto", "1", "1", "3", "--json"))["ok"]
    time.sleep(6)
    st = ok_json(gcs(env, ep, "status", "--json"))["vehicles"]
    assert st["uav0"]["position_enu_m"] == pytest.approx([1, 1, 3], abs=0.1)
    assert st["uav1"]["formation_error_m"] < 0.05
    assert ok_json(gcs(env, ep, "trajectory", "circle", "--radius", "1.5", "--period", "12", "--json"))["ok"]


def test_vehicle_commands_over_mavlink_while_a_gcs_holds_14550(fleet):
    env, ep = fleet
    qgc = MavClient(14550, sysid=255, compid=190, target_sysid=3)   # a QGroundControl on 14550
    try:
        qgc.connect(5)
        r = gcs(env, ep, "hold", "2", "--json")
        doc = ok_json(r)
        assert doc["acks"] == {"uav2": "ACCEPTED"}
        time.sleep(1.2)
        st = ok_json(gcs(env, ep, "status", "--json"))["vehicles"]["uav2"]
        assert st["mode"] == "AUTO.LOITER"
        qgc.pump(0.5)
        assert qgc.counts["ATTITUDE"] > 10                       # QGC kept its telemetry
        r = gcs(env, ep, "disarm", "2")                          # in the air: refused by the vehicle
        assert r.returncode == 1 and "TEMPORARILY_REJECTED" in r.stdout
    finally:
        qgc.close()


def test_no_fleet_is_one_line_how_to_start_one(cli_env):
    ep = f"tcp/127.0.0.1:{17000 + next_instance()}"
    for args in (["status"], ["offset", "get"], ["formation", "show"], ["wind", "clear"],
                 ["trajectory", "hover"], ["arm"]):
        r = gcs(cli_env, ep, *args)
        assert r.returncode != 0 and "fleet up" in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1
