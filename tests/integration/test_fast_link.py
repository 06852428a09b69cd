"""A vehicle's links read in C (sitl/native/link_reader.py, sitl/native/link_reader.c) against the
Python reader (UdpLink.poll), over real loopback UDP: the same datagrams, the same outcome."""
import math
import random
import select
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink

from flightcore import frames
from flightlink.native import build as native_build
from flightlink.px4modes import Mode
from sitl.mav.endpoint import VehicleMavlink
from sitl.native import link_reader as fast_link
from sitl.vehicle.config import load_vehicle_config
from sitl.vehicle.vehicle import Vehicle

pytestmark = pytest.mark.native
KINDS = ["one"] * 12 + ["two", "heartbeat too", "kernel refuses", "second refused", "other system",
                        "other component", "other sender", "bad crc", "mavlink 1", "queued", "nothing",
                        "from ourselves", "garbage", "angles only", "stale stamp", "system 1", "broadcast",
                        "newer first", "refused then queued", "gcs from its default partner"]


class Side:
    """A vehicle, its endpoint, and the agent that feeds it (its partner) plus a stranger."""

    def __init__(self, instance: int, cfg, reader, gcs_port: int):
        self.v = Vehicle(instance, cfg, (0.0, 0.0, 0.0), 0.4, engine="c")
        self.ep = VehicleMavlink(self.v, bind_host="127.0.0.1", gcs_remote_port=gcs_port, agent_link="api")
        self.reader = reader
        self.agent, self.stranger = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
        for s in (self.agent, self.stranger):
            s.bind(("127.0.0.1", 0))
        self.api = self.ep.api.sock.getsockname()
        self.gcs_agent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # where the GCS link streams to
        self.gcs_agent.bind(self.ep.gcs.remote)
        self.gcs = self.ep.gcs.sock.getsockname()
        self.mav = mavlink.MAVLink(None, 245, 191)
        self.own = mavlink.MAVLink(None, self.v.sysid, 1)
        self.v1 = mavlink.MAVLink(None, 245, 191)
        self.v1.WIRE_PROTOCOL_VERSION = "1.0"

    def setpoint(self, t: float, mask: int = 0, thrust=None, target=None, component=1, mav=None, stamp_ms=None):
        phi, theta, psi = 0.05 * math.sin(4 * t), 0.04 * math.cos(3 * t), math.pi - 0.3 + 0.8 * t
        q = frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(phi, theta, psi))
        rates = frames.flu_to_frd(frames.body_rates_from_euler_rates(phi, theta, 0.2, -0.1, 0.8))
        if thrust is None:
            thrust = (1.2 + 0.1 * math.sin(5 * t)) * self.v.hover_thrust_n / self.v.config.thrust.max_thrust_n
        ms = round(self.v.t * 1000) if stamp_ms is None else stamp_ms
        mav = mav or self.mav
        return mav.set_attitude_target_encode(ms, self.v.sysid if target is None else target, component, mask, q,
                                              *rates, thrust).pack(mav)

    def close(self):
        self.ep.close()
        self.agent.close()
        self.stranger.close()
        self.gcs_agent.close()

    def poll(self, monkeypatch):
        monkeypatch.setattr(fast_link, "_reader", [self.reader])
        select.select(self.ep.fileno_list(), [], [], 0.05)
        before = self.ep.api.peer_heard
        self.ep.poll()
        self.heard = self.ep.api.peer_heard != before       # the partner's time refreshed


def datagrams(side: Side, kind: str, rnd):
    """(socket, bytes) to send for one kind of input."""
    t, sp = side.v.t, side.setpoint
    one = [(side.agent, sp(t))]
    return {
        "one": one,
        "two": [(side.agent, sp(t - 0.004) + sp(t))],
        "heartbeat too": [(side.agent, sp(t) + side.mav.heartbeat_encode(6, 8, 0, 0, 0).pack(side.mav))],
        "kernel refuses": [(side.agent, sp(t, mask=1))],
        "second refused": [(side.agent, sp(t) + sp(t, thrust=1.5) + sp(t))],
        "other system": [(side.agent, sp(t, target=side.v.sysid + 7))],
        "other component": [(side.agent, sp(t, component=190))],
        "other sender": [(side.stranger, sp(t))],
        "bad crc": [(side.agent, (lambda d: d[:-1] + bytes((d[-1] ^ 0x5A,)))(sp(t)))],
        "mavlink 1": [(side.agent, sp(t, mav=side.v1))],
        "queued": [(side.agent, sp(t - 0.002)), (side.agent, sp(t - 0.001)), (side.stranger, sp(t)),
                   (side.agent, sp(t))],
        "nothing": [],
        "from ourselves": [(side.agent, sp(t, mav=side.own))],
        "garbage": [(side.agent, bytes(rnd.randrange(256) for _ in range(40)))],
        "angles only": [(side.agent, sp(t, mask=7))],
        "stale stamp": [(side.agent, sp(t, stamp_ms=max(0, round(t * 1000) - 500)))],
        "system 1": [(side.agent, sp(t, target=1))],
        "broadcast": [(side.agent, sp(t, target=0))],
        "newer first": [(side.agent, sp(t, stamp_ms=round(t * 1000) + 1) + sp(t))],
        "refused then queued": [(side.agent, sp(t) + sp(t, thrust=1.5) + sp(t)), (side.agent, sp(t)),
                                (side.agent, sp(t))],
        "gcs from its default partner": [(side.gcs_agent, sp(t), side.gcs)],
    }[kind]


def observed(side: Side):
    v, ep = side.v, side.ep
    links = [{k: x for k, x in link.counters.items() if k != "rx_setpoint_datagrams_in_c"} for link in ep.links]
    return (v.t, v.plant_state, v.reference, v.thrust_sp_n, v.last_offboard_s, v.commander.mode, v.counters,
            ep.counters, ep.last_setpoint_ms, links, ep.api.peer_seen, ep.gcs.peer_seen, side.heard)


@pytest.mark.parametrize("seed", [3, 4])
def test_the_c_reader_handles_every_datagram_as_the_python_reader(monkeypatch, seed):
    """GIVEN two vehicles in offboard flight, one read by the C reader, one by UdpLink.poll, fed the
    same datagrams from their partner (single and paired setpoints, one the kernel refuses, a pair
    whose second frame is refused, other systems and components, a stranger, bad CRCs, MAVLink 1,
    garbage, several queued, their own echo) WHEN each is polled and stepped THEN states, fits,
    thrust, offboard time, mode, every counter, the last setpoint instant and whether the
    partner's time was refreshed agree after every round, and the C reader took most setpoint datagrams itself."""
    if not native_build.available(fast_link.SOURCE):
        pytest.skip("no C compiler here")
    rnd = random.Random(seed)
    cfg = load_vehicle_config(None)
    sides = [Side(150, cfg, fast_link.LinkReader(), 27650), Side(152, cfg, None, 27651)]
    try:
        for s in sides:
            s.v.arm(True, force=True)
            s.agent.sendto(s.setpoint(0.0), s.api)         # the agent claims the API link
        for k in range(600):
            kind = KINDS[rnd.randrange(len(KINDS))] if k > 20 else "one"
            for s in sides:
                for sock, data, *to in datagrams(s, kind, random.Random(k)):
                    sock.sendto(data, to[0] if to else s.api)
                s.poll(monkeypatch)
                if k == 5:
                    s.v.set_mode(Mode.OFFBOARD)
                for _ in range(10):
                    s.v.step(0.001)
            c, py = (observed(s) for s in sides)
            assert c[1:] == py[1:] and c[0] == py[0], (k, kind)
        in_c = sides[0].ep.api.counters["rx_setpoint_datagrams_in_c"]
        assert in_c > 250 and sides[1].ep.api.counters["rx_setpoint_datagrams_in_c"] == 0
        assert sides[0].v.commander.mode is Mode.OFFBOARD and sides[0].ep.counters["other_system"] > 5
    finally:
        for s in sides:
            s.close()
