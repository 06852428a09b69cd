"""Clients written for PX4 SITL fly `sitl` unchanged: MAVSDK (API link) and MAVProxy (GCS link).

Needs the `clients` extra (`pip install -e '.[clients]'`); skipped without it.
"""
import asyncio
import re
import shutil
import signal
import subprocess
import time

import pytest

from conftest import next_instance


def test_mavsdk_discovers_arms_and_flies_offboard(spawn):
    pytest.importorskip("mavsdk")
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.offboard import Attitude, PositionNedYaw

    inst = next_instance()
    spawn("sitl", "--instance", inst, "--zenoh", "none")

    async def fly():
        out = {}
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as m:
            t0 = time.monotonic()
            await m.add_any_connection(f"udpin://0.0.0.0:{14540 + inst}")
            system = await m.first_autopilot(timeout_s=10)
            out["discovery_s"] = time.monotonic() - t0
            tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
            await asyncio.sleep(1.5)
            out["health"] = await tel.health()
            await act.arm()
            await asyncio.sleep(0.3)              # MAVSDK learns armed from the next HEARTBEAT
            out["armed"] = await tel.armed()
            await off.set_attitude(Attitude(0.0, 0.0, 0.0, 0.45))
            await off.start()
            await asyncio.sleep(1.0)
            out["mode_offboard"] = str(await tel.flight_mode())
            out["in_air"] = await tel.in_air()
            await off.set_position_ned(PositionNedYaw(1.0, 2.0, -3.0, 90.0))
            await asyncio.sleep(8.0)
            out["position"] = (await tel.position_velocity_ned()).position
            await off.stop()
            await asyncio.sleep(0.3)
            out["mode_after_stop"] = str(await tel.flight_mode())
            await act.land()
            for _ in range(100):
                await asyncio.sleep(0.2)
                if not await tel.armed():
                    break
            out["disarmed_after_land"] = not await tel.armed()
        return out

    out = asyncio.run(fly())
    h = out["health"]
    assert out["discovery_s"] < 3.0
    assert h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok and h.is_magnetometer_calibration_ok
    assert h.is_local_position_ok and h.is_global_position_ok and h.is_home_position_ok and h.is_armable
    assert out["armed"], out
    assert out["in_air"], out
    assert "OFFBOARD" in out["mode_offboard"].upper() or out["mode_offboard"].endswith("7")
    p = out["position"]
    assert (p.north_m, p.east_m, p.down_m) == pytest.approx((1.0, 2.0, -3.0), abs=0.15)
    assert "HOLD" in out["mode_after_stop"].upper() or out["mode_after_stop"].endswith("3")
    assert out["disarmed_after_land"]


def test_mavproxy_connects_and_downloads_parameters_at_once(spawn, tmp_path, cli_env):
    exe = shutil.which("mavproxy.py", path=cli_env["PATH"])
    if exe is None:
        pytest.skip("MAVProxy not installed (pip install -e '.[clients]')")
    inst = next_instance()
    spawn("sitl", "--instance", inst, "--zenoh", "none")
    t0 = time.monotonic()
    mp = subprocess.Popen([exe, "--master=udpin:127.0.0.1:14550", "--non-interactive",
                           f"--target-system={inst + 1}", f"--state-basedir={tmp_path}"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
                          env=cli_env)
    lines = []
    try:
        got = None
        while time.monotonic() - t0 < 20:
            line = mp.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"Received (\d+) parameters", line)
            if m:
                got = (int(m.group(1)), time.monotonic() - t0)
                break
        # the FTP NAK makes MAVProxy fall back to PARAM_REQUEST_LIST at once (no 10 s FTP timeout)
        assert got is not None, "".join(lines)
        assert got[0] > 40 and got[1] < 6.0
        assert any("Detected vehicle" in ln for ln in lines)
    finally:
        mp.send_signal(signal.SIGINT)
        try:
            mp.wait(10)
        except subprocess.TimeoutExpired:
            mp.kill()
            mp.wait()
