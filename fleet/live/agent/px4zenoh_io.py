"""The agent's link over PX4's own Zenoh interface (`fleet up --link px4-zenoh`): no MAVLink at
all. It reads its vehicle as a ROS 2 companion of a real PX4 with the zenoh module would
(src/modules/zenoh/, px4_ros_com's offboard_control): vehicle_odometry and sensor_combined (the
accelerometer the law's acceleration comes from), vehicle_status (armed, nav_state),
home_position and vehicle_command_ack on /fmu/out, and sends offboard_control_mode +
vehicle_attitude_setpoint (q_d, thrust_body) and vehicle_command on /fmu/in, CDR on rmw_zenoh
keys with their attachments (flightlink/px4zenoh). It offers VehicleLink's surface
(mavlink_io.py), so the agent, its hub and the law do not know which link flies.

What differs from the MAVLink link, as on a real PX4:
- vehicle_odometry's velocity is NED (MAVLink ODOMETRY's is FRD): rotated into FRD with its q.
- VehicleAttitudeSetpoint has no body-rate feed-forward (SET_ATTITUDE_TARGET's body rates): PX4
  flies q_d alone, so the law's rate feed-forward is not sent.
- There are no parameters: the thrust is normalised with the fleet's MAX_THRUST_N (the vehicles
  `fleet up` starts), as a companion of a real PX4 normalises with what it knows of the airframe.
- offboard_control_mode, the proof of life, goes with the first setpoint and then every
  OCM_PERIOD_MS of the setpoints' clock (PX4 asks for >= 2 Hz).
- vehicle_odometry and sensor_combined of one instant come as two samples, in either order (two
  subscriptions' callbacks run side by side): an odometry waits for the accelerometer of its
  instant (microseconds; up to PENDING_MAX odometries wait, as in a burst after a stall), then
  takes the specific force interpolated to its instant (telemetry_clock.py imu_at), as over MAVLink.

Zenoh threads only queue the payloads and signal a WakePipe (the hub's wait reads it,
AgentHub.add); the hub's thread decodes. A payload that does not decode is dropped and counted.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import replace

import zenoh

from fleet.live.agent.telemetry_clock import ClockedLink, TelemetryClock
from flightcore import frames
from flightlink.px4zenoh import cdr, nav_state, rmw, topics
from flightlink.ready_sockets import WakePipe
from flightlink.zsession import undeclare_all

AGENT_SYSID, AGENT_COMPID = 245, 191          # as the MAVLink link's: a companion computer's ids
OCM_PERIOD_MS = 100
# A real-time setpoint stamped this little (or less) before the last one sent is not sent: the
# agent's estimate of the vehicle's clock stepped back (a faster sample came), and the vehicle, which
# differentiates the q_d stream along the stamps, would place it after the newer one (its fit's
# rates flipped sign for 50 ms). Further back is a vehicle that restarted: its clock is new.
STAMP_BACK_MAX_US = 200_000
INBOX_MAX = 4096
PENDING_MAX = 2            # odometries that wait for their accelerometer (a burst after a stall)
READ = ("vehicle_odometry", "sensor_combined", "vehicle_status", "home_position", "vehicle_command_ack")
WRITE = ("offboard_control_mode", "vehicle_attitude_setpoint", "vehicle_command")
NODE_ID_BASE = 1000                  # node id 1000*instance + 500, its endpoints' the next ones
NODE_ID_OFFSET = 500


class Px4ZenohLink(ClockedLink):
    kind = "px4-zenoh"
    # home_position is put at HOME_HZ, not on request (PX4's commander publishes it when home is
    # set; no uORB topic answers MAV_CMD_REQUEST_MESSAGE): two periods, so one put lost is waited out
    home_wait_s = 2.0 / topics.HOME_HZ

    def __init__(self, instance: int, session, gravity: float, domain: int = 0, lockstep: bool = False):
        """lockstep: its setpoints and commands are reliable (a lost one is a frame the vehicle waits
        for in vain, and the run no longer the same); else best-effort, as PX4's /fmu/in QoS."""
        self.instance, self.sysid, self.domain = instance, instance + 1, domain
        self.lockstep = lockstep
        self.namespace = topics.namespace(instance)
        self.telemetry_clock = TelemetryClock(gravity)
        self.wall_clock = time.time
        self.acks: dict[int, int] = {}
        self.params: dict[str, int | float] = {}          # PX4's zenoh module offers none
        self.home_alt_m: float | None = None
        self.counters = {"rx": 0, "bad": 0, "refused": 0, "setpoints": 0, "dropped": 0, "out_of_order": 0}
        self._poll_in_c, self._setpoints = False, None      # no C path: FastFollower stays off
        self._armed, self._mode, self._status_seen, self._odometry_seen = False, "UNKNOWN", False, False
        self._failsafe = False
        self._pending: deque = deque()       # odometries waiting for their instants' accelerometer
        self._last_sample_us: int | None = None
        self._ocm_ms: int | None = None
        self._last_stamp_us: int | None = None     # the last real-time setpoint's timestamp
        self._seq = 0
        self.inbox: deque = deque()
        self._wake = WakePipe()             # the hub waits on its read end (AgentHub.add)
        self._entities: list = []
        self._pubs: dict = {}
        self._attach(session)

    def _attach(self, session) -> None:
        """Subscriptions, publishers and rmw_zenoh liveliness tokens (a ROS 2 graph sees the agent
        as a node beside its vehicle's, `ros2 node list`)."""
        nid = NODE_ID_BASE * self.instance + NODE_ID_OFFSET
        node = rmw.Node(self.domain, str(session.zid()), nid, "/" + self.namespace if self.namespace else "/",
                        f"fleet_agent_{self.instance}")
        tokens = [node.token()]
        for k, base in enumerate(READ + WRITE, 1):
            t = topics.BY_BASE[base]
            path = t.path(self.namespace)
            key = rmw.topic_key(self.domain, path, t.type)
            kind = rmw.SUBSCRIPTION if base in READ else rmw.PUBLISHER
            qos = replace(t.qos, reliability=rmw.RELIABLE) if self.lockstep and base in WRITE else t.qos
            token = node.endpoint_token(nid + k, kind, path, t.type, qos)
            tokens.append(token)
            if base in READ:
                self._entities.append(session.declare_subscriber(key, lambda s, b=base: self._arrived(b, s)))
            else:
                reliable = qos.reliability == rmw.RELIABLE       # what the token says, Zenoh does
                pub = session.declare_publisher(
                    key, reliability=zenoh.Reliability.RELIABLE if reliable else zenoh.Reliability.BEST_EFFORT,
                    congestion_control=zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP,
                    express=True)
                self._pubs[base] = (pub, rmw.gid(token), cdr.codec(t.type))
                self._entities.append(pub)
        for tok in tokens:
            self._entities.append(session.liveliness().declare_token(tok))

    def _arrived(self, base: str, sample) -> None:     # a Zenoh thread: queue, then wake the hub once
        if len(self.inbox) >= INBOX_MAX:
            self.counters["dropped"] += 1
            return
        self.inbox.append((base, sample.payload.to_bytes()))
        self._wake.signal()

    def fileno(self) -> int:
        return self._wake.r

    def close(self) -> None:
        undeclare_all(self._entities)
        self._entities.clear()
        self._pubs.clear()
        self._wake.close()

    def reset_clock(self) -> None:
        self.telemetry_clock.reset()
        self._pending.clear()
        self._last_sample_us = None
        self._last_stamp_us = None

    # -- receive ------------------------------------------------------------------------------------

    def poll(self) -> list:
        """Decode what is queued; the own-state estimates (one per vehicle_odometry), oldest first."""
        self._wake.drain()                   # before the inbox is read: what comes after wakes again
        estimates, now = [], self.wall_clock()
        for _ in range(len(self.inbox)):
            base, payload = self.inbox.popleft()
            try:
                msg = cdr.codec(topics.BY_BASE[base].type).decode(payload)
            except cdr.CdrError:
                self.counters["bad"] += 1
                continue
            self.counters["rx"] += 1
            self._handle(base, msg, now, estimates)
        return estimates

    def _handle(self, base: str, msg: dict, now: float, estimates: list) -> None:
        if base == "vehicle_odometry":
            self._odometry_seen = True
            t_us = msg["timestamp_sample"]
            if t_us == self._last_sample_us:      # a repeat (a lockstep vehicle's, at t = 0)
                return
            self._last_sample_us = t_us
            imu = self.telemetry_clock.imu_last
            if imu is not None and imu[0] >= t_us * 1e-6:     # its accelerometer came first
                while self._pending:                          # (and so did the older ones')
                    estimates.append(self._estimate(*self._pending.popleft()))
                estimates.append(self._estimate(msg, now))
                return
            self._pending.append((msg, now))
            if len(self._pending) > PENDING_MAX:              # that accelerometer is not coming
                estimates.append(self._estimate(*self._pending.popleft()))
        elif base == "sensor_combined":
            t_us = msg["timestamp"] + msg["accelerometer_timestamp_relative"]
            self.telemetry_clock.imu(t_us, msg["accelerometer_m_s2"])
            while self._pending and t_us >= self._pending[0][0]["timestamp_sample"]:
                estimates.append(self._estimate(*self._pending.popleft()))
        elif base == "vehicle_status":
            self._status_seen = True
            self._armed, self._failsafe = msg["arming_state"] == nav_state.ARMED, bool(msg["failsafe"])
            mode = nav_state.mode_of(msg["nav_state"])
            self._mode = mode.px4_name if mode is not None else "UNKNOWN"
        elif base == "home_position":
            if msg["valid_alt"]:
                self.home_alt_m = float(msg["alt"])
        elif base == "vehicle_command_ack":
            if msg["target_system"] in (0, AGENT_SYSID):
                self.acks[msg["command"]] = msg["result"]

    def _estimate(self, odom: dict, now: float):
        q = odom["q"]
        vel_frd = frames.quat_rotate_inverse(q, odom["velocity"])     # VELOCITY_FRAME_NED -> body FRD
        return self.telemetry_clock.odometry(odom["timestamp_sample"], odom["position"], q, vel_frd,
                                             odom["angular_velocity"], now)

    # -- vehicle facts ------------------------------------------------------------------------------

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def failsafe(self) -> bool:
        return self._failsafe

    @property
    def peer(self):
        """As VehicleLink's: something is known of the vehicle (its telemetry came)."""
        return self.namespace if self._odometry_seen else None

    @property
    def ready(self) -> bool:
        """Linked: telemetry, status and home came (the lockstep clock and takeoff wait for it)."""
        return self._odometry_seen and self._status_seen and self.home_alt_m is not None

    # -- housekeeping: nothing periodic is owed over Zenoh (no heartbeat, no stream rates) -----------

    def housekeeping(self, now: float | None = None) -> None:
        return None

    def heartbeat_due(self, now: float | None = None) -> bool:
        return False

    def next_heartbeat_at(self, now: float) -> None:
        return None

    # -- send ---------------------------------------------------------------------------------------

    def _put(self, base: str, msg: dict) -> None:
        pub, gid, codec = self._pubs[base]
        self._seq += 1
        try:
            pub.put(codec.encode(msg), attachment=rmw.attachment(self._seq, time.time_ns(), gid))
        except Exception:        # the session closing under us: the next one tries again
            pass

    def command_long(self, command: int, *params) -> None:
        """As MAVLink's COMMAND_LONG, on /fmu/in/vehicle_command (px4_ros_com's publish_vehicle_command)."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self.acks.pop(command, None)
        msg = {f"param{i}": p[i - 1] for i in range(1, 8)}
        msg.update(timestamp=0, command=command, target_system=self.sysid, target_component=1,
                   source_system=AGENT_SYSID, source_component=AGENT_COMPID, confirmation=0, from_external=True)
        self._put("vehicle_command", msg)

    def attitude_target(self, target, time_boot_ms: int, time_usec: int | None = None) -> None:
        """setpoint.AttitudeTarget as vehicle_attitude_setpoint (q_d NED<-FRD, thrust_body FRD z up
        = negative), stamped for the vehicle's instant it is for: time_usec where the agent knows it
        (real time), else time_boot_ms. The vehicle differentiates the q_d stream along these stamps
        (VehicleAttitudeSetpoint has no rates): a stamp cut to the ms, up to 1 ms off in the 10 ms
        between setpoints, was a rate error of up to 10 %; one placed after a newer one flips it."""
        t_us = max(0, int(time_usec if time_usec is not None else int(time_boot_ms) * 1000))
        if time_usec is not None:
            if self._last_stamp_us is not None and 0 <= self._last_stamp_us - t_us < STAMP_BACK_MAX_US:
                self.counters["out_of_order"] += 1
                return
            self._last_stamp_us = t_us
        if self._ocm_ms is None or not 0 <= time_boot_ms - self._ocm_ms < OCM_PERIOD_MS:
            self._ocm_ms = time_boot_ms
            self._put("offboard_control_mode", {"timestamp": t_us, "attitude": True})
        self._put("vehicle_attitude_setpoint", {"timestamp": t_us, "yaw_sp_move_rate": float("nan"),
                                                "q_d": tuple(target.q_ned_frd),
                                                "thrust_body": (0.0, 0.0, -float(target.thrust))})
        self.counters["setpoints"] += 1

    def status_text(self, severity: int, text: str) -> bool:
        """PX4's Zenoh interface has no STATUSTEXT to send: False (VehicleLink's sends it)."""
        return False
