"""The shipped secure Zenoh config (configs/zenoh/router-secure.json5) over PX4's interface of a real
vehicle (sitl/zenoh/px4_plane.py): a TLS router with the fleet's CA and credentials on loopback,
the vehicle a `fleet` client. /fmu/in moves a vehicle: only the fleet's credentials may put there;
everyone authenticated reads /fmu/out and the ROS 2 graph (the config says so); no credential, no
session. Certificates made with openssl (zenoh_helpers.make_certs)."""
from __future__ import annotations

import json
import math
import time

import pytest
import zenoh

from flightlink import keys
from px4_zenoh_helpers import Listener, cdr, key, tokens
from waiting import wait_for
from zenoh_helpers import cfg, make_certs, needs_openssl

SILENCE_S = 1.5       # how long a refused command gets to show up anyway (the vehicle's status is 1 Hz)


@needs_openssl
def test_only_the_fleets_credentials_command_a_vehicle_on_fmu_in(zdir, opened, ports, spawn, px4_typestore):
    """GIVEN the secure router on TLS and a vehicle joined as `fleet`
    THEN the operator reads its /fmu/out and lists its rmw_zenoh tokens
    WHEN the operator puts arm commands on /fmu/in (the exact key and a wildcard)
    THEN the vehicle never sees them: disarmed, no command counted
    WHEN a session without credentials tries to join THEN it is refused
    WHEN a `fleet` session puts the same arm command THEN the vehicle arms"""
    make_certs(zdir / "certs")
    ep = f"tls/127.0.0.1:{ports.zenoh_port}"
    opened.open(cfg("router", zdir / "router-secure.json5", ep))
    inst, store = ports.instance(0), px4_typestore
    spawn("sitl", *ports.sitl_args(0), "--zenoh", ep, "--zenoh-config", str(zdir / "client-fleet.json5"))
    operator = opened.open(cfg("client", zdir / "client-operator.json5", ep))
    status = []
    operator.declare_subscriber(keys.sim_status(ports.vid(0)), lambda s: status.append(json.loads(s.payload.to_bytes())))
    listener = Listener(operator, store, 0, inst, ("vehicle_status",))
    try:
        wait_for("the operator reads vehicle_status", lambda: listener.last("vehicle_status") is not None, 60)
        assert len([t for t in tokens(operator, 0) if f"/%px4_{inst}/" in t]) == 24
        arm = cdr(store, "VehicleCommand", command=400, param1=1.0, target_system=inst + 1, target_component=1,
                  from_external=True)
        cmd_key = key(store, 0, inst, "in", "vehicle_command")
        for k in (cmd_key, cmd_key.rsplit("/", 1)[0] + "/*", f"0/px4_{inst}/fmu/in/**"):
            operator.put(k, arm)
        wait_for("two statuses after the operator's commands", lambda: len(status) >= 2, 30)
        time.sleep(SILENCE_S)
        assert status[-1]["counters"]["px4_commands"] == 0
        assert listener.last("vehicle_status").arming_state == 1
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            opened.open(cfg("client", None, ep, transport__link__tls__root_ca_certificate=str(zdir / "certs" / "ca.pem")))
        fleet = opened.open(cfg("client", zdir / "client-fleet.json5", ep))
        fleet.put(cmd_key, arm)
        wait_for("armed by the fleet's command", lambda: listener.last("vehicle_status").arming_state == 2, 30)
        assert math.isfinite(listener.last("vehicle_status").timestamp)
    finally:
        listener.close()
