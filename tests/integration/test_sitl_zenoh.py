"""The simulator plane: a real Zenoh router on loopback (scouting off), the vehicle's liveliness
token, wind pulses that really push it, and malformed payloads dropped and counted."""
import json
import math
import time

import pytest

from conftest import next_instance
from fleet import keys
from fleet.zsession import open_client, open_router, wait_until
from mavclient import MavClient


@pytest.fixture
def router():
    port = 17400 + next_instance()
    endpoint = f"tcp/127.0.0.1:{port}"
    r = open_router(endpoint)
    yield endpoint
    r.close()


def test_wind_pulse_pushes_a_hovering_vehicle_and_bad_payloads_are_counted(spawn, router):
    inst = next_instance()
    vid = keys.vid(inst)
    session = open_client(router)
    alive, status = [], []
    session.liveliness().declare_subscriber(keys.ALIVE_ALL, lambda s: alive.append(str(s.key_expr)), history=True)
    session.declare_subscriber(keys.sim_status(vid), lambda s: status.append(json.loads(s.payload.to_bytes())))
    spawn("sitl", "--instance", inst, "--zenoh", router)
    c = MavClient(14540 + inst, target_sysid=inst + 1)
    try:
        c.connect(10)
        assert wait_until(lambda: keys.alive("sitl", vid) in alive, 5.0)
        assert c.arm() == 0 and c.takeoff() == 0
        c.wait_text("Takeoff complete", 8)
        c.pump(0.5)
        x0 = c.last["LOCAL_POSITION_NED"]
        # malformed payloads on the key the vehicle reads: dropped, counted, harmless
        for bad in (b"", b"not json", b"[1,2]", b'{"schema": 9, "kind": "pulse"}',
                    b'{"schema": 1, "kind": "pulse", "force_n": [1e9, 0, 0], "duration_s": 1}',
                    b'{"schema": 1, "kind": "pulse", "force_n": [NaN, 0, 0], "duration_s": 1}',
                    b'{"schema": 1, "kind": "storm"}'):
            session.put(keys.wind(vid), bad)
        # WHEN a 5 N pulse East for 0.5 s arrives
        session.put(keys.wind(vid), json.dumps({"schema": 1, "kind": "pulse", "force_n": [5.0, 0.0, 0.0],
                                                "duration_s": 0.5}))
        east = []
        t_end = time.monotonic() + 1.2
        while time.monotonic() < t_end:
            c.pump(0.05)
            east.append(c.last["LOCAL_POSITION_NED"].y - x0.y)
        # THEN the vehicle is pushed East (NED y), tens of centimetres, and the hold brings it back
        assert max(east) > 0.15
        c.pump(4.0)
        x1 = c.last["LOCAL_POSITION_NED"]
        assert math.dist((x0.x, x0.y, x0.z), (x1.x, x1.y, x1.z)) < 0.05
        assert wait_until(lambda: status and status[-1]["counters"].get("wind_rejected") == 7, 3.0)
        assert status[-1]["counters"]["wind_accepted"] == 1
        assert status[-1]["rtf"] == pytest.approx(1.0, abs=0.05)
        # steady wind through the drag model, then clear
        session.put(keys.wind(vid), json.dumps({"schema": 1, "kind": "wind", "velocity_m_s": [0.0, 6.0, 0.0]}))
        assert wait_until(lambda: status[-1]["wind_m_s"] == [0.0, 6.0, 0.0], 3.0)
        session.put(keys.wind(vid), json.dumps({"schema": 1, "kind": "clear"}))
        assert wait_until(lambda: status[-1]["wind_m_s"] is None, 3.0)
    finally:
        c.close()
        session.close()


def test_a_lone_vehicle_flies_without_a_router(spawn):
    inst = next_instance()
    spawn("sitl", "--instance", inst, "--zenoh", "tcp/127.0.0.1:1")   # nothing listens there
    c = MavClient(14540 + inst, target_sysid=inst + 1)
    try:
        c.connect(10)
        assert c.arm() == 0 and c.takeoff() == 0
        c.wait_text("Takeoff complete", 8)
    finally:
        c.close()
