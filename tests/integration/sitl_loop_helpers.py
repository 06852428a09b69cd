"""Shared by the sitl loop tests over real loopback UDP (test_sitl_loop_batch.py,
test_batch_loop_udp.py): a fleet of N vehicles in one real-time loop, batched or not, each with an
agent socket that claims its API link and a ground station on the GCS links, and what a test
compares of a vehicle (`observed`)."""
import math
import select
import socket

from pymavlink.dialects.v20 import common as mavlink

from flightcore import frames
from sitl.loop.realtime import RealTimeLoop, Unit
from sitl.mav.endpoint import VehicleMavlink
from sitl.vehicle.config import load_vehicle_config
from sitl.vehicle.vehicle import Vehicle

N = 3
WALL_CLOCK = {"SYSTEM_TIME"}
GCS_MODES = ("normal", "minimal", "normal")     # PX4 SITL's 50 Hz set, a fleet's (sitl_link_modes)
THIRD_MODE = "minimal"          # the link no agent flies (here the payload link), as a big fleet runs it (sitl_link_modes)


class Fleet:
    """N vehicles in one loop (batched or not), each with an agent socket that claims its API link."""

    def __init__(self, first: int, gcs_port: int, batched: bool, rate_hz: float = 1000.0, cfg=None):
        cfg = cfg or load_vehicle_config(None)
        self.units = []
        for k in range(N):
            v = Vehicle(first + k, cfg, (2.0 * k, 0.0, 0.0), 0.2 * k, engine="c")
            ep = VehicleMavlink(v, bind_host="127.0.0.1", gcs_remote_port=gcs_port, gcs_mode=GCS_MODES[k],
                                payload_mode=THIRD_MODE, agent_link="api")   # its agents fly the API link
            self.units.append(Unit(v, ep))
        self.loop = RealTimeLoop(self.units, rate_hz)
        if not batched:
            self.loop.batch = None
        self.fds = self.loop.prepare()
        self.agents = []
        for u in self.units:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            self.agents.append((s, mavlink.MAVLink(None, 245, 191), u.mavlink.api.sock.getsockname()))
        self.received = [[] for _ in range(N)]
        self.gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)    # a ground station's requests
        self.gcs.bind(("127.0.0.1", 0))
        self.station = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # where the GCS links stream to
        self.station.bind(("127.0.0.1", gcs_port))
        self.station.setblocking(False)
        self.from_vehicle = {u.mavlink.gcs.sock.getsockname(): k for k, u in enumerate(self.units)}
        self.heard = [[] for _ in range(N)]
        self.station_mav = mavlink.MAVLink(None, 255, 190)         # QGroundControl's ids
        self.station_parsers = [mavlink.MAVLink(None) for _ in range(N)]
        self.steps = 0
        self.parsers = [mavlink.MAVLink(None) for _ in range(N)]

    def send(self, k: int, data: bytes) -> None:
        s, _, to = self.agents[k]
        s.sendto(data, to)

    def setpoint(self, k: int, thrust_factor: float = 1.2) -> bytes:
        v = self.units[k].vehicle
        _, mav, _ = self.agents[k]
        t = v.t
        phi, theta, psi = 0.05 * math.sin(4 * t + k), 0.04 * math.cos(3 * t), 0.3 + 0.8 * t
        q = frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(phi, theta, psi))
        thrust = (thrust_factor + 0.1 * math.sin(5 * t + k)) * v.hover_thrust_n / v.config.thrust.max_thrust_n
        return mav.set_attitude_target_encode(round(t * 1000), v.sysid, 1, 7, q, 0.0, 0.0, 0.0, thrust).pack(mav)

    def to_gcs_link(self, k: int, msg) -> None:
        """From the ground station to vehicle k's GCS link (its replies come back to the station)."""
        self.station.sendto(msg.pack(self.station_mav), self.units[k].mavlink.gcs.sock.getsockname())

    def command(self, k: int, command: int, *params) -> bytes:
        _, mav, _ = self.agents[k]
        p = list(params) + [0.0] * (7 - len(params))
        return mav.command_long_encode(self.units[k].vehicle.sysid, 1, command, 0, *p).pack(mav)

    def step(self) -> None:
        readable = set(select.select(self.fds, [], [], 0.0)[0])
        self.loop._step(self.loop.dt, readable)
        self.steps += 1                     # what arrived is stamped with the step it came in
        self.collect()

    def collect(self) -> None:
        """What the agents and the station received since, stamped with self.steps."""
        for k, (s, _, _) in enumerate(self.agents):
            while True:
                try:
                    data = s.recv(65536)
                except BlockingIOError:
                    break
                self.received[k].extend(self._parsed(self.parsers[k], data))
        while True:
            try:
                data, sender = self.station.recvfrom(65536)
            except BlockingIOError:
                break
            k = self.from_vehicle[sender]
            self.heard[k].extend(self._parsed(self.station_parsers[k], data))

    def _parsed(self, parser, data: bytes) -> list:
        out = []
        for m in parser.parse_buffer(data) or []:
            wall = m.get_type() in WALL_CLOCK        # the host's time: differs run to run
            out.append((self.steps, m.get_type(), m.get_seq(), None if wall else bytes(m.get_payload())))
        return out

    def retarget(self, k: int, remote) -> None:
        """The API link's partner address changed between steps, as a touch of the loop changes it
        (link.py _heard): the batch takes back what it sent first and hands over the new one after."""
        batch = self.loop.batch
        if batch is not None:
            batch.pull(k)
        self.units[k].mavlink.api.remote = remote
        if batch is not None and batch.inside[k]:
            batch.check(k)

    def close(self) -> None:
        for u in self.units:
            u.mavlink.close()
        for s, _, _ in self.agents:
            s.close()
        self.gcs.close()
        self.station.close()


def observed(u: Unit):
    v, ep = u.vehicle, u.mavlink
    api, gcs, third = ep.schedulers[ep.api], ep.schedulers[ep.gcs], ep.schedulers[ep.payload]
    return (dict(third.next_due), third.earliest, ep.payload.mav.seq, ep.payload.counters["tx_messages"],
            v.t, v.plant_state, v.reference, v.thrust_cmd_n, v.battery, v.commander.mode, v.thrust_sp_n,
            v.last_offboard_s, v.counters["setpoints_accepted"], ep.api.mav.seq, ep.api.counters["tx_messages"],
            ep.api.counters["tx_errors"], ep.gcs.mav.seq, ep.gcs.counters["tx_messages"],
            ep.gcs.counters["tx_errors"], dict(api.next_due), api.earliest, dict(gcs.next_due), gcs.earliest,
            ep.agent_frame_ms, ep.last_setpoint_ms, ep.api.counters["rx_packets"], ep.api.counters["rx_messages"])
