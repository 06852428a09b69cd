"""MAVLink 2 signing over real UDP on loopback: `sitl --signing-key` signs everything and refuses
unsigned or badly signed input except PX4's allowlist (HEARTBEAT, ...); clients with the key (a
MAVSDK-like client, the agents' VehicleLink, `gcs arm --signing-key`) fly it, everyone else is
ignored and counted, and nothing crashes."""
import hashlib
import socket
import subprocess
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from conftest import next_instance
from mavclient import NAN, MavClient
from sitl.errors import ConfigError
from sitl.mav import signing
from sitl.mav.link import UdpLink

OFFBOARD = 6
ACCEPTED, TEMPORARILY_REJECTED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED
PASSPHRASE = "correct horse battery staple"


@pytest.fixture
def keys(tmp_path):
    good, wrong = tmp_path / "fleet.key", tmp_path / "wrong.key"
    good.write_text(PASSPHRASE + "\n")
    wrong.write_text("not the fleet's passphrase\n")
    return good, wrong


def signed_client(port: int, inst: int, key: bytes | None, verify: bool = True) -> MavClient:
    """A client on `port` (0: ephemeral, calling the vehicle's API link) that signs with `key`;
    verify=False accepts whatever arrives, so a missing ACK is the vehicle's refusal, not ours."""
    c = MavClient(port, target_sysid=inst + 1)
    if key is not None:
        signing.enable(c.mav, key, link_id=3, allow_unsigned=())
        if not verify:
            c.mav.signing.allow_unsigned_callback = lambda mav, msg_id: True
    if port == 0:
        c.peer = ("127.0.0.1", 14580 + inst)
    return c


def armed(hb) -> bool:
    return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


# -- key files ------------------------------------------------------------------------------------

def test_key_file_passphrase_hex_and_errors(tmp_path):
    p = tmp_path / "k"
    p.write_text(f"  {PASSPHRASE}\n")
    assert signing.load_key(p) == hashlib.sha256(PASSPHRASE.encode()).digest()
    try:                                   # the same key MAVProxy's `signing setup PASSPHRASE` derives
        from MAVProxy.modules.mavproxy_signing import SigningModule
        assert signing.load_key(p) == SigningModule.passphrase_to_key(None, PASSPHRASE)
    except ImportError:
        pass
    raw = bytes(range(32))
    p.write_text(raw.hex().upper() + "\n")
    assert signing.load_key(p) == raw
    for content in (b"", b" \n\t\n"):
        p.write_bytes(content)
        with pytest.raises(ConfigError, match="empty"):
            signing.load_key(p)
    with pytest.raises(ConfigError, match="/nonexistent.key"):
        signing.load_key("/nonexistent.key")


def test_bad_key_file_is_one_line_exit_2(cli_env, tmp_path):
    empty = tmp_path / "empty.key"
    empty.write_text("\n")
    for args, needle in ((["sitl", "--instance", str(next_instance()), "--zenoh", "none",
                           "--signing-key", "/nonexistent.key"], "/nonexistent.key"),
                         (["sitl", "--instance", str(next_instance()), "--zenoh", "none",
                           "--signing-key", str(empty)], str(empty)),
                         (["gcs", "arm", "3", "--signing-key", "/nonexistent.key"], "/nonexistent.key")):
        r = subprocess.run(args, capture_output=True, text=True, env=cli_env, timeout=30)
        assert r.returncode == 2, r.stderr
        assert needle in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr


# -- the link in-process: counters, no peer theft, forged timestamps -------------------------------

def test_link_refuses_counts_and_keeps_its_peer(keys):
    key, wrong = signing.load_key(keys[0]), signing.load_key(keys[1])
    link = UdpLink("API", ("127.0.0.1", 0), ("127.0.0.1", 9), sysid=42, signing_key=key, link_id=1)
    port = link.sock.getsockname()[1]
    socks = []

    def sender(k, sysid=245):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        socks.append(s)
        mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=190)
        if k is not None:
            signing.enable(mav, k, link_id=0)
        return s, mav

    def send(sm, msg):
        s, mav = sm
        s.sendto(msg.pack(mav), ("127.0.0.1", port))
        mav.seq = (mav.seq + 1) % 256

    def drain():
        time.sleep(0.05)
        return [m.get_type() for m, _ in link.poll()]

    try:
        rogue, bad, good = sender(None), sender(wrong), sender(key)
        hb = lambda sm: sm[1].heartbeat_encode(6, 8, 0, 0, 0, 3)
        arm = lambda sm: sm[1].command_long_encode(42, 1, 400, 0, 1, NAN, 0, 0, 0, 0, 0)
        send(rogue, hb(rogue))
        send(rogue, arm(rogue))
        send(bad, arm(bad))
        assert drain() == ["HEARTBEAT"]                       # PX4 accepts unsigned HEARTBEAT ...
        assert not link.peer_seen                              # ... but it cannot claim the link
        c = link.counters
        assert c["rx_unsigned_refused"] == 1 and c["rx_badsig_refused"] == 1 and c["rx_bad"] == 0
        m1 = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)   # MAVLink 1 cannot be signed
        rogue[0].sendto(arm(rogue).pack(m1, force_mavlink1=True), ("127.0.0.1", port))
        send(good, hb(good))
        send(good, arm(good))
        assert drain() == ["HEARTBEAT", "COMMAND_LONG"]
        assert link.peer_seen and link.remote == good[0].getsockname()
        assert c["rx_unsigned_refused"] == 2
        # a forged frame claiming the good sender's stream with a far-future timestamp must not
        # lock the good sender out (pymavlink's own check would)
        forger = sender(wrong)
        forger[1].signing.timestamp = good[1].signing.timestamp + 10 ** 9
        send(forger, arm(forger))
        send(good, arm(good))
        assert drain() == ["COMMAND_LONG"] and c["rx_badsig_refused"] == 2
        # a replayed frame is refused
        data = arm(good).pack(good[1])
        good[0].sendto(data, ("127.0.0.1", port))
        good[0].sendto(data, ("127.0.0.1", port))
        assert drain() == ["COMMAND_LONG"] and c["rx_badsig_refused"] == 3
        # everything the link sends is signed
        link.send(link.mav.heartbeat_encode(2, 12, 0, 0, 0, 3), good[0].getsockname())
        good[0].settimeout(1.0)
        frame = good[0].recv(1024)
        got = good[1].parse_buffer(frame)
        assert frame[2] & 1 and got[0].get_type() == "HEARTBEAT" and got[0].get_signed()
    finally:
        link.close()
        for s in socks:
            s.close()


# -- a signing vehicle over UDP --------------------------------------------------------------------

def test_only_the_key_flies_a_signing_vehicle(spawn, keys):
    inst = next_instance()
    proc = spawn("sitl", "--instance", inst, "--zenoh", "none", "--signing-key", keys[0])
    key, wrong = signing.load_key(keys[0]), signing.load_key(keys[1])
    rogue = signed_client(14540 + inst, inst, None)
    clients = [rogue]
    try:
        hb = rogue.connect(10.0)                   # an unsigned client still discovers the vehicle
        assert hb.get_signed() is False and hb.get_msgbuf()[2] & 1      # (it cannot check the signature)
        assert "MAVLink signed" in proc.output()
        assert rogue.arm() is None                  # no ACK ...
        assert not armed(rogue.wait("HEARTBEAT", 3.0))   # ... and still disarmed
        assert rogue.set_mode(OFFBOARD) is None
        assert rogue.counts["COMMAND_ACK"] == 0 and "ATTITUDE" not in rogue.counts  # no telemetry either

        bad = signed_client(0, inst, wrong, verify=False)
        clients.append(bad)
        bad.pump(0.1)                               # its (wrongly) signed HEARTBEAT
        assert bad.arm() is None and bad.set_mode(OFFBOARD) is None
        assert bad.counts["COMMAND_ACK"] == 0

        good = signed_client(0, inst, key)
        clients.append(good)
        for _ in range(10):                         # the rogue's setpoints, fresh, but refused
            rogue.attitude_target(thrust=0.5)
            time.sleep(0.02)
        assert good.set_mode(OFFBOARD) == TEMPORARILY_REJECTED      # no valid setpoint arrived
        hb = good.wait("HEARTBEAT", 3.0)
        assert hb.get_signed() and not armed(hb)
        assert good.arm() == ACCEPTED
        assert armed(good.wait("HEARTBEAT", 2.0, armed))
        good.attitude_target(thrust=0.3)
        assert good.set_mode(OFFBOARD) == ACCEPTED
        hb = good.wait("HEARTBEAT", 2.0, lambda m: m.custom_mode == OFFBOARD << 16)
        assert hb.get_signed() and armed(hb)
        assert 80 <= good.rate_hz("ATTITUDE", 1.0) <= 120          # the signed client holds the link
        assert all(m.get_signed() for _, m in good.log)
        assert proc.p.poll() is None                                # refusals never crash anything
    finally:
        for c in clients:
            c.close()


def test_agent_link_flies_with_the_key_only(spawn, keys):
    from fleet.agent.mavlink_io import VehicleLink
    inst = next_instance()
    spawn("sitl", "--instance", inst, "--zenoh", "none", "--signing-key", keys[0])

    def run(key, seconds):
        link = VehicleLink(inst, 50.0, 9.81, signing_key=key)
        estimates = []
        try:
            end = time.monotonic() + seconds
            while time.monotonic() < end and not (estimates and "SIM_THR_MAX_N" in link.params):
                estimates += link.poll()
                link.housekeeping()
                time.sleep(0.01)
            return link, estimates
        finally:
            link.close()

    link, estimates = run(signing.load_key(keys[1]), 2.0)        # wrong key: hears nothing valid
    assert link.heartbeat is None and not estimates and link.counters["refused"] > 0
    link, estimates = run(signing.load_key(keys[0]), 10.0)
    assert link.heartbeat is not None and link.heartbeat.get_signed()
    assert estimates and link.params["SIM_THR_MAX_N"] > 0         # its signed requests were served
    assert link.counters["refused"] == 0


def test_gcs_arm_needs_the_key(spawn, keys, cli_env):
    inst = next_instance()
    spawn("sitl", "--instance", inst, "--zenoh", "none", "--signing-key", keys[0])
    watcher = signed_client(14540 + inst, inst, None)
    try:
        watcher.connect(10.0)
        gcs = lambda *a: subprocess.run(["gcs", *map(str, a)], capture_output=True, text=True, env=cli_env,
                                        timeout=30)
        r = gcs("arm", inst)
        assert r.returncode != 0 and "no vehicle answered arm" in r.stderr and "--signing-key" in r.stderr
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not armed(watcher.wait("HEARTBEAT", 3.0))
        r = gcs("arm", f"uav{inst}", "--signing-key", keys[1])          # the wrong key: no answer either
        assert r.returncode != 0 and "no vehicle answered" in r.stderr
        r = gcs("arm", inst, "--signing-key", keys[0])
        assert r.returncode == 0 and f"uav{inst}: arm -> ACCEPTED" in r.stdout, r.stdout + r.stderr
        assert armed(watcher.wait("HEARTBEAT", 3.0, armed))
        r = gcs("disarm", inst, "--signing-key", keys[0], "--json")
        assert r.returncode == 0 and '"ACCEPTED"' in r.stdout, r.stdout + r.stderr
    finally:
        watcher.close()
