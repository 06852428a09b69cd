"""A whole fleet, signed: `fleet up --signing-key` (every sitl and agent with the key) flies on
signed setpoints, and only `gcs --signing-key` with the key commands it; commands without the key
or with a wrong one are refused and counted where an operator reads them (the vehicles' simulator
status on Zenoh, `fleet/uav<I>/sim/status`), and the vehicle flies on."""
import json
import socket
import subprocess
import time

from pymavlink.dialects.v20 import common as mavlink

from flightlink import signing, zsession
from signing_helpers import SimStatus
from waiting import WAIT_S

# -- a whole fleet, signed --------------------------------------------------------------------------

def test_a_signed_fleet_flies_and_only_the_key_commands_it(detached_fleet, keys, cli_env, tmp_path):
    """GIVEN `fleet up --signing-key FILE` (every sitl and agent with the key) and a ground station
         on the fleet's GCS port
    WHEN the fleet flies, and `gcs hold` is sent to a follower without the key, with a wrong key,
         then with the key
    THEN every vehicle signs (its log says so, its HEARTBEATs verify with the key), the agents'
         setpoints are all signed (nothing refused on a payload or API link) and the formation settles; the
         unsigned and wrongly signed commands are refused and counted, the vehicle flies on in
         OFFBOARD and gcs says no vehicle answered; with the key it ACKs and holds."""
    ep = detached_fleet("--signing-key", keys[0], drones=3)
    ports = detached_fleet.ports
    vids = [ports.vid(k) for k in range(3)]
    target = vids[2]
    key = signing.load_key(keys[0])
    for k, vid in enumerate(vids):
        assert "MAVLink signed" in (tmp_path / f"{vid}-sitl.log").read_text(), vid

    def gcs(*args):
        return subprocess.run(["gcs", *map(str, args), "--zenoh", ep], capture_output=True, text=True, env=cli_env,
                              timeout=60)

    def vehicles():
        r = gcs("status", "--json")
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)["vehicles"]

    def wait_vehicles(what, cond):
        end = time.monotonic() + WAIT_S
        while not cond(v := vehicles()):
            assert time.monotonic() < end, f"{what}: not within {WAIT_S:g} s: {v}"
            time.sleep(0.3)
        return v

    station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    station.bind(("127.0.0.1", ports.gcs_port))
    station.settimeout(0.1)
    session = zsession.open_client(ep)
    try:
        # the vehicles sign their GCS links (their HEARTBEATs verify with the key)
        verifier = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        signing.enable(verifier, key, link_id=2, allow_unsigned=())
        heard, end = set(), time.monotonic() + WAIT_S
        while len(heard) < 3:
            assert time.monotonic() < end, f"signed HEARTBEATs heard only from systems {heard}"
            try:
                msgs = verifier.parse_buffer(station.recv(65536)) or []
            except socket.timeout:
                continue
            heard |= {m.get_srcSystem() for m in msgs if m.get_type() == "HEARTBEAT" and m.get_signed()}
        assert heard == {ports.instance(k) + 1 for k in range(3)}

        # the formation flies on signed setpoints: the agents' are all accepted, none refused
        status = SimStatus(session)
        for vid in vids:
            c = status.wait(vid, "signed setpoints accepted", lambda c: c["setpoints_accepted"] > 100)
            for link in ("payload", "api"):          # the agents fly the payload link
                assert c[f"{link}_rx_unsigned_refused"] == 0 and c[f"{link}_rx_badsig_refused"] == 0, (vid, c)
            assert c["payload_rx_messages"] > 100, (vid, c)
            assert c["setpoints_rejected"] == 0, (vid, c)
        wait_vehicles("every vehicle OFFBOARD, the followers settled", lambda v: all(
            x["mode"] == "OFFBOARD" for x in v.values()) and all(
            v[f]["formation_error_m"] is not None and v[f]["formation_error_m"] < 0.02 for f in vids[1:]))

        for what, extra, counter in (("without the key", (), "gcs_rx_unsigned_refused"),
                                     ("with a wrong key", ("--signing-key", keys[1]), "gcs_rx_badsig_refused")):
            before = status.after_now(target)
            r = gcs("hold", target, *extra)
            assert r.returncode == 3 and "no vehicle answered hold" in r.stderr, (what, r.stderr)
            assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
            c = status.wait(target, f"the command {what} counted", lambda c: c[counter] >= before[counter] + 1)
            assert c["gcs_rx_messages"] == before["gcs_rx_messages"], f"{what}: the vehicle read something"
            assert vehicles()[target]["mode"] == "OFFBOARD", what
        before = status.after_now(target)          # every resend of the refused commands counted
        r = gcs("hold", target, "--signing-key", keys[0])
        assert r.returncode == 0 and f"{target}: hold -> ACCEPTED" in r.stdout, r.stdout + r.stderr
        v = wait_vehicles(f"{target} in Hold", lambda v: v[target]["mode"] == "AUTO.LOITER")
        assert v[vids[0]]["mode"] == "OFFBOARD" and v[vids[1]]["mode"] == "OFFBOARD", v
        c = status.wait(target, "the signed command read", lambda c: c["gcs_rx_messages"] > before["gcs_rx_messages"])
        assert c["gcs_rx_unsigned_refused"] == before["gcs_rx_unsigned_refused"]
        assert c["gcs_rx_badsig_refused"] == before["gcs_rx_badsig_refused"]
    finally:
        session.close()
        station.close()
