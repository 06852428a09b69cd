"""The vehicle's third MAVLink link, PX4 SITL's onboard payload link (px4-rc.mavlink: `mavlink start
-x -u 14280+I -r 4000 -f -m onboard -o 14030+I`), and the port it frees: the formation agents fly
that link, so MAVSDK's 14540+I (the API link's remote) is the user's while `fleet up` flies.

Real `sitl` and `fleet up` processes, real UDP on loopback, the test's own instances (`ports`);
rates are measured on the vehicle's own stamps, waits are on conditions with generous timeouts.
"""
import asyncio
import errno
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink

from harness import fleet_status
from mavclient import MavClient
from sitl_helpers import assert_rates
from waiting import WAIT_S, wait_for

OFFBOARD = 6 << 16                           # PX4 custom_mode main mode
ARMED = 128                                  # MAV_MODE_FLAG_SAFETY_ARMED


def test_the_payload_link_streams_onboard_to_14030_and_answers_commands(spawn, ports):
    """GIVEN a silent recorder on 14030+I, where the payload link sends
    WHEN the vehicle boots
    THEN HEARTBEAT (sysid I+1) and ODOMETRY arrive there from 127.0.0.1:14280+I, at PX4's ONBOARD
         rates (ODOMETRY 30 Hz, ATTITUDE 100 Hz, in vehicle time)
    WHEN a COMMAND_LONG SET_MESSAGE_INTERVAL(ODOMETRY, 100 Hz) is sent to 14280+I
    THEN its COMMAND_ACK (ACCEPTED) comes back and ODOMETRY runs at 100 Hz: about 10 kB/s of it
         alone, past PX4's `-r 4000` (bytes/s), which our links do not enforce"""
    inst = ports.instance(0)
    rec = MavClient(14030 + inst, target_sysid=inst + 1, hello=False)
    try:
        out = spawn("sitl", *ports.sitl_args(0), "--zenoh", "none")
        hb = rec.wait("HEARTBEAT", WAIT_S, since=0)
        rec.wait("ODOMETRY", WAIT_S, since=0)
        assert hb.get_srcSystem() == inst + 1 and hb.get_srcComponent() == 1
        assert set(rec.addrs) == {("127.0.0.1", 14280 + inst)}, set(rec.addrs)
        assert_rates(rec.rates_hz(("ODOMETRY", "ATTITUDE")), {"ODOMETRY": 30.0, "ATTITUDE": 100.0},
                     "payload link, ONBOARD")
        assert rec.sent == 0
        rec.peer = ("127.0.0.1", 14280 + inst)
        result = rec.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ODOMETRY, 10_000.0)
        assert result == mavlink.MAV_RESULT_ACCEPTED, result
        assert rec.addrs[rec.ack_index] == ("127.0.0.1", 14280 + inst)
        assert_rates(rec.rates_hz(("ODOMETRY",)), {"ODOMETRY": 100.0}, "payload link, ODOMETRY asked at 100 Hz")
        line = out.output().splitlines()[0]
        assert f"payload {14280 + inst}->{14030 + inst} (agent link payload)" in line, line
        assert "modes normal/onboard/onboard" in line, line
    finally:
        rec.close()


def _api_listener(inst: int) -> MavClient:
    """What a user's `udpin://0.0.0.0:14540+I` script does: bind the API link's remote port and listen."""
    return MavClient(14540 + inst, target_sysid=inst + 1, hello=False)


def _held(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return False
    except OSError as exc:
        return exc.errno == errno.EADDRINUSE
    finally:
        s.close()


def test_fleet_up_leaves_14540_to_the_user_and_its_agents_hold_14030(cli_env, detached_fleet):
    """GIVEN a pymavlink client bound to the leader's 14540+I before the fleet starts (the bind succeeds)
    WHEN `fleet up --drones 2` (default agent ports) flies in formation
    THEN the client hears the leader's HEARTBEAT (sysid I+1, OFFBOARD, armed) and telemetry from its
         API link, 127.0.0.1:14580+I, and the API link answers its command there;
    AND each agent holds 14030+I (the payload link's remote), `fleet status` lists the payload ports"""
    ports = detached_fleet.ports
    inst = ports.instance(0)
    user = _api_listener(inst)
    try:
        ep = detached_fleet(drones=2)
        doc = fleet_status(cli_env, ep)
        assert doc["phase"] == "fly", doc["phase"]
        for k in range(2):
            i = ports.instance(k)
            v = doc["vehicles"][ports.vid(k)]
            assert v["ports"]["payload"] == [14280 + i, 14030 + i] and v["ports"]["api"] == [14580 + i, 14540 + i], v
            assert _held(14030 + i), f"no agent listens on UDP {14030 + i}"
        hb = user.wait("HEARTBEAT", WAIT_S, cond=lambda m: m.custom_mode & 0xFF0000 == OFFBOARD, since=0)
        assert hb.get_srcSystem() == inst + 1 and hb.base_mode & ARMED, hb
        user.wait("GLOBAL_POSITION_INT", WAIT_S, since=0)
        assert set(user.addrs) == {("127.0.0.1", 14580 + inst)}, set(user.addrs)
        assert not {m.get_srcSystem() for _, m in user.foreign}, "another vehicle streams to the leader's 14540+I"
        user.peer = ("127.0.0.1", 14580 + inst)
        result = user.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert result == mavlink.MAV_RESULT_ACCEPTED, result
    finally:
        user.close()


def test_an_unmodified_mavsdk_script_watches_the_leader_while_the_fleet_flies(cli_env, detached_fleet):
    """GIVEN `fleet up --drones 2` flying in formation (default agent ports)
    WHEN MAVSDK connects as its examples do, `udpin://...:14540+I` on the leader's instance
    THEN it discovers the leader and reads it armed, OFFBOARD, in the air, at a position
         that moves (the fleet flies it: MAVSDK only listens and asks)."""
    pytest.importorskip("mavsdk")
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.telemetry.telemetry import FlightMode

    from mavsdk_helpers import autopilot, poll_until

    ports = detached_fleet.ports
    inst = ports.instance(0)
    assert not _held(14540 + inst), f"UDP {14540 + inst} is taken before the fleet starts"
    detached_fleet(drones=2)

    async def watch():
        async with autopilot(inst) as system:
            tel = TelemetryAsync(system)
            await poll_until("armed", tel.armed, bool)
            await poll_until("OFFBOARD", tel.flight_mode, lambda mode: mode == FlightMode.OFFBOARD)
            await poll_until("in the air", tel.in_air, bool)
            first = await tel.position()
            moved = await poll_until("the leader moving", tel.position, lambda p: abs(
                p.latitude_deg - first.latitude_deg) + abs(p.longitude_deg - first.longitude_deg) > 2e-6)
            return first, moved
    first, moved = asyncio.run(asyncio.wait_for(watch(), 120))
    assert first.relative_altitude_m > 0.5 and moved.relative_altitude_m > 0.5, (first, moved)


@pytest.mark.parametrize("clock", [(), ("--lockstep",)], ids=["real time", "lockstep"])
def test_fleet_up_on_the_api_link_as_before(cli_env, detached_fleet, clock):
    """GIVEN `fleet up --drones 2 --agent-port-base 14540` (the agents on the API link, as before the
         payload link; the test's instances are >= 40, so they call 14580+I: MAVSDK's udpout), in real
         time and in lockstep (whose clock waits on the API link's frames: `sitl --agent-link api`)
    THEN the fleet flies in formation, and the payload link's remote 14030+I is nobody's"""
    ports = detached_fleet.ports
    ep = detached_fleet("--agent-port-base", 14540, *clock, drones=2)
    follower = ports.vid(1)

    def error_m():
        e = fleet_status(cli_env, ep)["vehicles"][follower]["formation_error_m"]
        return e if e is not None and e < 0.05 else None
    assert wait_for("the follower within 5 cm of its slot", error_m, 60) < 0.05
    assert not any(_held(14030 + ports.instance(k)) for k in range(2)), "an agent listens on the payload port"
