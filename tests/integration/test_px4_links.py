"""The vehicle's links behave like PX4 SITL's (sitl/mav/link.py has each rule and its PX4 source):
streams from boot to the default partner (PX4 `Mavlink::init_udp`, `send_finish`), the first client
that talks to a link becomes its partner (`MavlinkReceiver::run`), a quiet partner keeps its
streams, requests are answered to whoever asked without taking the link, and the mavlink modes
(`sitl --gcs-mode/--api-mode`, PX4's `mavlink start -m`) set the streams.

Real UDP on loopback; every test flies its own vehicle on its own ports (conftest `ports`). What
the vehicle does is measured on its own clock (the stamps of its telemetry, tests/mavclient.py);
wall-clock numbers are timeouts, and the one lower bound (the 5 s takeover) only grows on a slow host.
"""
import socket
import subprocess
import time
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import common as mavlink

from fleet.live.processes import sitl_link_modes
from flightlink.px4_streams import DEFAULT_MODES, MODE_RATES, default_rates, mode_rates
from mavclient import MavClient, stamp_s
from sitl.mav.link import PEER_TIMEOUT_S
from sitl.vehicle.config import VehicleConfig
from sitl_helpers import RATE_TOL, assert_rates
from waiting import WAIT_S

BOOT_S = 2.0                   # the promise: these streams within 2 s of the vehicle's boot
FIRST_STREAMS = ("ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS")
ATT = mavlink.MAVLINK_MSG_ID_ATTITUDE


def recorder(port: int, sysid: int) -> MavClient:
    """A listener that never sends a byte (a pymavlink `udpin` script that only reads, a log recorder)."""
    return MavClient(port, target_sysid=sysid, hello=False)


def api_recorder(ports) -> tuple[MavClient, int]:
    """A recorder on 14540+I for an instance I of this test's block whose port is free (from I = 40
    on, 14540+I is instance I-40's API port, which another suite's vehicle may hold)."""
    for k in range(8):
        try:
            return recorder(14540 + ports.instance(k), ports.instance(k) + 1), k
        except OSError:
            continue
    raise RuntimeError(f"UDP 14540+I is taken for every instance of {ports}")


def vehicle_time_of(c: MavClient, i: int) -> float:
    """The vehicle time of log entry i: its own stamp, else the stamp received just before it (same
    datagram: a tick's messages leave together), else just after."""
    st = stamp_s(c.log[i][1])
    if st is None:
        st = c.stamp_before(i)
    return st if st is not None else c.stamp_after(i)


def attitude_ms(c: MavClient, since: int = 0) -> list[int]:
    return [m.time_boot_ms for _, m in c.log[since:] if m.get_type() == "ATTITUDE"]


def pump_all(clients, until, timeout: float = WAIT_S) -> None:
    """Receive on every client (each answering as it is set up to) until `until()` holds."""
    end = time.monotonic() + timeout
    while not until():
        assert time.monotonic() < end, "timed out"
        for c in clients:
            c.pump(0.005)


def test_passive_listeners_on_both_default_partners_get_the_streams_from_boot(spawn, ports):
    """GIVEN a recorder on 14540+I (where the API link sends) and one on the GCS port, neither of
         which ever sends a byte
    WHEN the vehicle boots
    THEN each gets ATTITUDE, GLOBAL_POSITION_INT and SYS_STATUS stamped within the vehicle's first
         2 s, from its link's own port, at its link's mode rates (ONBOARD on the API link, NORMAL
         with SITL's 50 Hz streams on the GCS link)"""
    api, k = api_recorder(ports)
    inst = ports.instance(k)
    gcs = recorder(ports.gcs_port, inst + 1)
    try:
        spawn("sitl", *ports.sitl_args(k), "--zenoh", "none")
        for c, port in ((api, 14580 + inst), (gcs, 18570 + inst)):
            for name in FIRST_STREAMS:
                c.wait(name, WAIT_S, since=0)
                t = vehicle_time_of(c, c.found_index)
                assert t <= BOOT_S, f"the first {name} to UDP {c.port} is stamped {t:.3f} s after boot"
            assert set(c.addrs) == {("127.0.0.1", port)}
        assert_rates(api.rates_hz(("ATTITUDE", "GLOBAL_POSITION_INT", "ODOMETRY")),
                     {"ATTITUDE": 100.0, "GLOBAL_POSITION_INT": 50.0, "ODOMETRY": 30.0}, "API link, ONBOARD")
        assert_rates(gcs.rates_hz(("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED")),
                     {"ATTITUDE": 50.0, "GLOBAL_POSITION_INT": 50.0, "LOCAL_POSITION_NED": 50.0}, "GCS link, NORMAL")
        assert api.sent == 0 and gcs.sent == 0
    finally:
        api.close()
        gcs.close()


def test_a_client_that_says_hello_once_keeps_every_stream(spawn, ports):
    """GIVEN a vehicle (up: a recorder on the GCS port hears it), and on each link a client on an
         ephemeral port (MAVSDK's udpout) that sends one HEARTBEAT and then only listens
    THEN the GCS link's streams leave the recorder for that client (the first sender is PX4's partner)
    AND over the next 30 s of vehicle time each client gets its link's streams without a gap: every
        100 Hz ATTITUDE on the API link and every 50 Hz one on the GCS link (PX4 never stops
        streaming to a quiet partner)"""
    inst = ports.instance(0)
    rec = recorder(ports.gcs_port, inst + 1)
    api = MavClient.calling(14580 + inst, inst + 1, hello=False)
    gcs = MavClient.calling(18570 + inst, inst + 1, hello=False)
    try:
        spawn("sitl", *ports.sitl_args(0), "--zenoh", "none")
        rec.wait("ATTITUDE", WAIT_S)
        for c in (api, gcs):
            c.send(c.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        pump_all((api, gcs), lambda: api.counts["ATTITUDE"] and gcs.counts["ATTITUDE"])
        t0 = min(api.vt, gcs.vt)
        pump_all((api, gcs), lambda: min(api.vt, gcs.vt) >= t0 + 30.0, timeout=300.0)
        rec.pump(0.3)                              # whatever was sent to it has long arrived
        assert max(attitude_ms(rec)) < min(attitude_ms(gcs)), "the recorder still got the GCS link's ATTITUDE"
        for c, period_ms in ((api, 10), (gcs, 20)):
            stamps = attitude_ms(c)
            gaps = {b - a for a, b in zip(stamps, stamps[1:])}
            assert gaps <= {period_ms - 1, period_ms, period_ms + 1}, f"ATTITUDE gaps (ms) to UDP {c.port}: {gaps}"
            assert (stamps[-1] - stamps[0]) / 1000.0 >= 30.0, stamps[-1] - stamps[0]
            assert c.sent == 1 and c.counts["HEARTBEAT"] >= 30
    finally:
        for c in (rec, api, gcs):
            c.close()


def test_who_takes_the_link(spawn, ports):
    """GIVEN a vehicle and a recorder on the GCS port (its default partner)
    WHEN a client on an ephemeral port asks (REQUEST_MESSAGE, TIMESYNC), and another vehicle's
         HEARTBEAT arrives from a third port
    THEN the client gets its answers and no telemetry, the other vehicle nothing, the recorder every stream
    WHEN a GCS on an ephemeral port says hello
    THEN every stream goes to it and none to the recorder any more
    WHEN a second GCS says hello while the first is alive, nothing moves; once the first has been
         silent for PEER_TIMEOUT_S (a client restarted on another port), the second one's HEARTBEAT
         takes the link, never sooner"""
    inst = ports.instance(0)
    rec = recorder(ports.gcs_port, inst + 1)
    asker = MavClient.calling(18570 + inst, inst + 1, hello=False)
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind(("127.0.0.1", 0))
    g1 = MavClient.calling(18570 + inst, inst + 1, hello=False)
    g2 = MavClient.calling(18570 + inst, inst + 1, hello=False)
    try:
        spawn("sitl", *ports.sitl_args(0), "--zenoh", "none")
        rec.wait("ATTITUDE", WAIT_S)
        assert asker.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME) == 0
        t_asked = asker.last["SYSTEM_TIME"].time_boot_ms / 1000.0
        vehicle = mavlink.MAVLink(None, srcSystem=inst + 41, srcComponent=1)
        hb = vehicle.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 29, 0, 3, 3)
        other.sendto(hb.pack(vehicle), ("127.0.0.1", 18570 + inst))
        rec.wait_vehicle_time(t_asked + 2.0)
        asker.sync()                              # everything the vehicle sent the asker has arrived
        assert asker.counts["ATTITUDE"] == 0, "a request took the telemetry from the default partner"
        other.setblocking(False)
        with pytest.raises(BlockingIOError):
            other.recv(65536)
        assert rec.rates_hz(("ATTITUDE",))["ATTITUDE"] == pytest.approx(50.0, rel=RATE_TOL)

        g1.hello = True                           # a GCS says hello, and keeps saying it at 1 Hz
        t_hello = g1.wait("ATTITUDE", WAIT_S).time_boot_ms / 1000.0
        g2.hello = True
        pump_all((g1, g2), lambda: g1.vt >= t_hello + 3.0)
        g2.sync()
        rec.pump(0.3)
        assert g2.counts["ATTITUDE"] == 0, "a second GCS took the link from a live first one"
        assert max(attitude_ms(rec)) < min(attitude_ms(g1)), "the recorder still got ATTITUDE after the hello"

        g1.hello = False                          # the first goes silent (it still listens)
        g1_last_sent = g1.next_heartbeat - 1.0
        pump_all((g1, g2), lambda: g2.counts["ATTITUDE"] > 0)
        took = g2.log[next(i for i, (_, m) in enumerate(g2.log) if m.get_type() == "ATTITUDE")][0]
        assert took - g1_last_sent >= PEER_TIMEOUT_S - 0.05, f"taken over {took - g1_last_sent:.2f} s after silence"
        assert g2.rate_hz("ATTITUDE", 1.0) == pytest.approx(50.0, rel=RATE_TOL)
        g1.pump(0.3)
        assert max(attitude_ms(g1)) < min(attitude_ms(g2))
    finally:
        for c in (rec, asker, g1, g2):
            c.close()
        other.close()


def test_minimal_mode_and_message_intervals(spawn, ports):
    """GIVEN `sitl --gcs-mode minimal --api-mode minimal`
    THEN a GCS on the GCS port gets PX4's MINIMAL streams (ATTITUDE 10 Hz, GLOBAL_POSITION_INT 5 Hz,
         no ATTITUDE_QUATERNION, LOCAL_POSITION_NED or ATTITUDE_TARGET)
    WHEN it asks for ATTITUDE every 20 ms (SET_MESSAGE_INTERVAL), then for the default (0)
    THEN it gets 50 Hz, then MINIMAL's 10 Hz again
    AND the agents' VehicleLink, which asks for the streams it reads at 100 Hz, gets ODOMETRY at
        100 Hz of vehicle time from the MINIMAL API link"""
    from fleet.live.agent.mavlink_io import VehicleLink
    inst = ports.instance(0)
    g = MavClient(ports.gcs_port, target_sysid=inst + 1)
    link = None
    try:
        spawn("sitl", *ports.sitl_args(0), "--zenoh", "none", "--gcs-mode", "minimal", "--api-mode", "minimal")
        g.wait("ATTITUDE", WAIT_S)
        names = ("ATTITUDE", "GLOBAL_POSITION_INT", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE_TARGET")
        mark = len(g.log)
        assert_rates(g.rates_hz(names[:2], 3.0), {"ATTITUDE": 10.0, "GLOBAL_POSITION_INT": 5.0}, "GCS link, MINIMAL")
        assert not {m.get_type() for _, m in g.log[mark:]} & set(names[2:])
        assert g.set_interval(ATT, 20000) == 0
        assert g.rate_hz("ATTITUDE", 2.0) == pytest.approx(50.0, rel=RATE_TOL)
        assert g.set_interval(ATT, 0) == 0
        assert g.rate_hz("ATTITUDE", 3.0) == pytest.approx(10.0, rel=RATE_TOL)

        link = VehicleLink(inst, 100.0, 9.81)
        sims, end = [], time.monotonic() + WAIT_S
        while len(sims) < 2 or sims[-1] - sims[0] < 2.0:
            assert time.monotonic() < end, f"ODOMETRY from the MINIMAL API link: {len(sims)} samples"
            sims += [e.sim_time_s for e in link.poll()]
            link.housekeeping()
            g.pump(0.002)
        sims = [t for t in sims if t > sims[0] + 0.2]     # after the first interval has certainly taken
        assert (len(sims) - 1) / (sims[-1] - sims[0]) == pytest.approx(100.0, rel=RATE_TOL)
    finally:
        g.close()
        if link is not None:
            link.close()


def test_mode_tables_fleet_choice_and_a_bad_mode(cli_env):
    """The SR parameters are PX4 SITL's defaults: ONBOARD on the API link, NORMAL plus
    px4-rc.mavlink's `mavlink stream -r 50` on the GCS link; `fleet up` keeps them for small fleets
    and runs MINIMAL on big fleets' GCS and API links (the agents fly the payload link); the payload
    link's ONBOARD is PX4's table, not SR1_*; an unknown mode is one line, exit 2."""
    rates = VehicleConfig().streams
    assert default_rates(rates, "api") == mode_rates("onboard", rates, "gcs")
    slow_api = replace(rates, api_attitude_hz=7.0)      # an SR1_ATT of 7 Hz
    assert mode_rates("onboard", slow_api, "payload")["ATTITUDE"] == 100.0       # PX4's ONBOARD table
    assert mode_rates("onboard", slow_api, "api")["ATTITUDE"] == 7.0
    normal = mode_rates("normal", rates, "api")
    overridden = {k for k, v in default_rates(rates, "gcs").items() if v != normal[k]}
    assert overridden == {"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                          "ATTITUDE_TARGET"}
    assert all(default_rates(rates, "gcs")[k] == 50.0 for k in overridden)
    assert mode_rates("minimal", rates, "gcs") == {**dict.fromkeys(normal, 0.0), "HEARTBEAT": 1.0,
                                                   **MODE_RATES["minimal"]}
    assert mode_rates("custom", rates, "api") == {**dict.fromkeys(normal, 0.0), "HEARTBEAT": 1.0}
    assert DEFAULT_MODES == {"gcs": "normal", "api": "onboard", "payload": "onboard"}
    assert sitl_link_modes(3) == ["--gcs-mode", "normal", "--api-mode", "onboard"]
    assert sitl_link_modes(30) == ["--gcs-mode", "minimal", "--api-mode", "minimal"]
    assert sitl_link_modes(30, "normal", "onboard") == ["--gcs-mode", "normal", "--api-mode", "onboard"]
    r = subprocess.run(["sitl", "--gcs-mode", "loud"], capture_output=True, text=True, env=cli_env, timeout=60)
    assert r.returncode == 2 and "--gcs-mode" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
