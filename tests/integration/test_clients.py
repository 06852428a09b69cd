"""Clients written for PX4 SITL fly `sitl` unchanged: MAVSDK (API link) and MAVProxy (GCS link).

Each runs twice: on the wall clock, and in lockstep (`sitl --lockstep` paced by `fleet clock --speed 1`):
a client written for PX4 SITL cannot tell them apart. Each test its own vehicle and ports: MAVSDK listens on 14540+I of the test's own instance, MAVProxy
on the test's GCS port (`sitl --gcs-port`), never 14550. Waits are on conditions; the wall-clock
figures (discovery time, parameter download time) are printed, not asserted: they belong in a
benchmark. Needs the `clients` extra (`pip install -e '.[clients]'`); skipped without it.
"""
import asyncio
import re
import shutil
import socket
import time

import pytest

from harness import Proc
from mavsdk_helpers import api_instance, poll_until


def start_vehicle(spawn, ports, k: int, clock: str, wait_heartbeat: bool = False):
    """sitl on the wall clock (no Zenoh), or in lockstep with `fleet clock --speed 1` on the test's router.
    wait_heartbeat: return once its streams (ATTITUDE) reach the GCS port. A lockstep vehicle streams
    nothing before the clock runs (as PX4 in lockstep, whose clock is the simulator's), about a second after
    its start here (its Zenoh session); MAVProxy started before that sends its first FTP request
    to nobody and retries after 1 s."""
    started = []
    if clock == "wall":
        proc = spawn("sitl", *ports.sitl_args(k), "--zenoh", "none")
    else:
        started.append(spawn("fleet", "clock", "--router", ports.router, "--speed", "1", "--quiet", name="clock"))
        proc = spawn("sitl", *ports.sitl_args(k), "--lockstep", "--zenoh", ports.router)
    started.append(proc)
    if wait_heartbeat:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", ports.gcs_port))
        sock.settimeout(30.0)
        try:           # its streams, not a HEARTBEAT alone: a lockstep vehicle announces itself before
            while True:    # its clock runs, then is silent until it does
                data = sock.recv(65536)
                if len(data) > 10 and data[0] == 0xFD and int.from_bytes(data[7:10], "little") == 30:
                    break  # ATTITUDE (msgid 30, MAVLink 2)
        except TimeoutError:           # what the clock and the vehicle said, and whether they still run
            raise AssertionError("no ATTITUDE at the GCS port in 30 s:\n" + "\n".join(
                f"{p.args[0]} ({'running' if p.p.poll() is None else f'exit {p.p.returncode}'}): {p.output()[-1500:]}"
                for p in started)) from None
        finally:
            sock.close()
    return proc


CLOCKS = pytest.mark.parametrize("clock", ["wall", "lockstep"])


@CLOCKS
def test_mavsdk_discovers_arms_and_flies_offboard(spawn, ports, clock):
    """GIVEN a vehicle and MAVSDK listening where PX4's API link sends (udpin 14540+I)
    THEN MAVSDK discovers it, finds every health check ok, arms it, flies it OFFBOARD on attitude
         and then position setpoints to (1, 2, -3) NED, holds when offboard stops, lands it and
         sees it disarm by itself"""
    pytest.importorskip("mavsdk")
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.offboard import Attitude, PositionNedYaw
    from mavsdk.plugins.telemetry.telemetry import FlightMode

    k = api_instance(ports)
    inst = ports.instance(k)
    start_vehicle(spawn, ports, k, clock)

    def healthy(h):
        return (h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok and
                h.is_magnetometer_calibration_ok and h.is_local_position_ok and h.is_global_position_ok and
                h.is_home_position_ok and h.is_armable)

    def near(p, target=(1.0, 2.0, -3.0), tol=0.15):
        return all(abs(a - b) <= tol for a, b in zip((p.position.north_m, p.position.east_m, p.position.down_m),
                                                      target))

    async def fly():
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(cfg) as m:
            t0 = time.monotonic()
            await m.add_any_connection(f"udpin://127.0.0.1:{14540 + inst}")
            system = await m.first_autopilot(timeout_s=60)
            print(f"MAVSDK discovery {time.monotonic() - t0:.2f} s (wall, for information)")
            tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
            await poll_until("health all ok", tel.health, healthy)
            await act.arm()
            await poll_until("armed", tel.armed, bool)             # MAVSDK learns it from a HEARTBEAT
            await off.set_attitude(Attitude(0.0, 0.0, 0.0, 0.45))
            await off.start()
            await poll_until("OFFBOARD", tel.flight_mode, lambda mode: mode == FlightMode.OFFBOARD)
            await poll_until("in the air", tel.in_air, bool)
            await off.set_position_ned(PositionNedYaw(1.0, 2.0, -3.0, 90.0))
            await poll_until("at (1, 2, -3) NED", tel.position_velocity_ned, near)
            await off.stop()
            await poll_until("HOLD after offboard stops", tel.flight_mode, lambda mode: mode == FlightMode.HOLD)
            await act.land()
            await poll_until("disarmed after landing", tel.armed, lambda armed: not armed)

    asyncio.run(fly())


@CLOCKS
def test_mavproxy_detects_the_vehicle_and_downloads_parameters_after_one_ftp_nak(ports, tmp_path, cli_env, spawn,
                                                                                  clock):
    """GIVEN a vehicle whose GCS link sends to this test's GCS port, and MAVProxy listening there
    THEN MAVProxy detects it (system id I+1) in LOITER, asks once for the parameter file over
         MAVLink FTP, gets a NAK FileNotFound, and falls back to the parameter protocol at once
         (no FTP retry, which it would make after a timeout): every parameter received"""
    exe = shutil.which("mavproxy.py", path=cli_env["PATH"])
    if exe is None:
        pytest.skip("MAVProxy not installed (pip install -e '.[clients]')")
    from sitl.vehicle.config import VehicleConfig, parameter_table
    count = len(parameter_table(VehicleConfig()))
    inst = ports.instance(0)
    env = dict(cli_env, HOME=str(tmp_path))          # no user's ~/.mavinit.scr or ~/.mavproxy
    start_vehicle(spawn, ports, 0, clock, wait_heartbeat=True)
    mp = Proc([exe, f"--master=udpin:127.0.0.1:{ports.gcs_port}", "--non-interactive",
               f"--target-system={inst + 1}", f"--state-basedir={tmp_path}", "--cmd=ftp set debug 2"],
              env, tmp_path / "mavproxy.log")
    t0 = time.monotonic()
    try:
        end = time.monotonic() + 120
        got = None
        while got is None and time.monotonic() < end:
            assert mp.p.poll() is None, mp.output()
            got = re.search(r"Received (\d+) parameters(.*)", mp.output())
            time.sleep(0.1)
        out = mp.output()
        assert got is not None, out
        print(f"MAVProxy: {got[1]} parameters {time.monotonic() - t0:.1f} s after its start (wall, for information)")
        assert f"Detected vehicle {inst + 1}:1" in out and "LOITER" in out, out
        before = out[:got.start()]
        opens = re.findall(r"^> OP .*opcode:4 ", before, re.M)               # OpenFileRO requests sent
        naks = re.findall(r"^< OP .*opcode:129 req_opcode:4 .*\[10\]", before, re.M)   # NAK FileNotFound
        assert len(opens) == 1 and len(naks) == 1, f"FTP requests {opens}, NAKs {naks}:\n{before}"
        assert "ftp open failed" in before
        assert int(got[1]) == count and "(ftp)" not in got[2], got[0]
    finally:
        mp.stop(10)
