"""PX4's own Zenoh interface on one vehicle, as PX4's zenoh module offers it (src/modules/zenoh/):
uORB topics as px4_msgs CDR on rmw_zenoh keys, so a ROS 2 node on rmw_zenoh_cpp, or a companion
written for a real PX4, reads and commands this vehicle (docs/reference/px4-zenoh.md). The wire
formats are flightlink/px4zenoh's; the messages sitl/zenoh/px4_messages.py's; the offboard mapping
sitl/vehicle/px4_setpoints.py's.

Out (/fmu/out, flightlink/px4zenoh/topics.py): each topic is encoded and put only while a
subscriber matches it (Zenoh's matching status), at its rate in simulated time, with the rmw_zenoh
attachment (sequence number, source time in ns since the epoch, the publisher's GID). While any
matches, the vehicle is `observed`: it steps in Python (not in the C batch) so each publication
is of one physics instant; idle, the interface costs nothing.

In (/fmu/in): Zenoh threads only queue (key, payload) and name the plane; the loop decodes. A
payload of the wrong size or encoding, or on a key whose type hash is not ours, is dropped and
counted. PX4's offboard rules: OffboardControlMode is the proof of life (PX4 asks for >= 2 Hz);
the vehicle's offboard stream is fresh while the last one is younger than COM_OF_LOSS_T and the
setpoint it selects has come; setpoints that come without it are not flown. vehicle_command runs
arm / mode / takeoff / land / hold when its target_system is this vehicle's or 0 (Commander.cpp),
and each is answered on /fmu/out/vehicle_command_ack.

Liveliness: one node (namespace per PX4's rule, topics.namespace), one MP token per publisher and
one MS token per subscription, each with its real QoS."""
from __future__ import annotations

import hashlib
import math
import time
from collections import deque
from dataclasses import replace

import zenoh

from flightlink.lockstep import WAITING_S
from flightlink.px4_streams import Scheduler
from flightlink.px4zenoh import cdr, rmw, topics, typehash
from flightlink.zsession import undeclare_all
from sitl.vehicle import commander as cm
from sitl.vehicle import px4_setpoints as px4sp
from sitl.vehicle import state_snapshot as snap
from sitl.vehicle import vehicle_commands
from sitl.vehicle.setpoints import Rejected
from sitl.zenoh import px4_messages as msgs
from sitl.zenoh.setpoint_triplet import TripletState

MAX_PER_TICK = 64
DEFAULT_DOMAIN = 0
IN_BY_NAME = {t.name: t.base for t in topics.IN}     # versioned topic name -> uORB name
NODE_ID_BASE = 1000        # node id 1000*instance, its endpoints' 1000*instance + k: unique in the process's session


def guid(instance: int) -> bytes:
    """The vehicle's 16-byte identity in its node name (PX4: px4_<board GUID>)."""
    return hashlib.sha256(f"stt-fleet sitl uav{instance}".encode()).digest()[:16]


class Px4Plane:
    def __init__(self, instance: int, sysid: int, domain: int = DEFAULT_DOMAIN, agent_frames: bool = False,
                 lockstep: bool = False):
        """agent_frames: an agent flies over this interface (`sitl --agent-link px4-zenoh`); lockstep:
        the vehicle runs on the fleet's clock (sitl/loop/lockstep.py)."""
        self.instance, self.sysid, self.domain = instance, sysid, domain
        self.namespace = topics.namespace(instance)
        self.node_name = "px4_" + guid(instance).hex()
        self.counters = {"px4_out": 0, "px4_in": 0, "px4_in_bad_payload": 0, "px4_in_wrong_hash": 0,
                         "px4_in_rejected": 0, "px4_in_without_ocm": 0, "px4_commands": 0}
        self.inbox: deque = deque(maxlen=1024)
        self.notify = None                 # set by the owning plane: names it in the loop's arrivals
        self.tokens: list[str] = []
        self._entities: list = []
        self._in_prefix = ""
        self._pubs: dict = {}              # base -> (publisher, gid, [seq])
        self._matched: dict = {}           # base -> bool (Zenoh threads write, the loop reads)
        self._sched = Scheduler({t.base: t.rate_hz for t in topics.OUT})
        self._seen: dict = {}              # base -> what an on-change topic said last (px4_messages.CHANGE_KEYS)
        self._triplet = TripletState()
        self._builders = dict(msgs.BUILDERS, position_setpoint_triplet=lambda s: msgs.position_setpoint_triplet(
            s, self._triplet))
        self._sticks_seen = -math.inf      # the stick input last published (its arrival time; none yet)
        self._sticks_source: tuple | None = None   # (arrival time, data_source) of the last one taken from Zenoh
        # offboard: the last OffboardControlMode, when it came, which setpoints have come since
        self.ocm: dict | None = None
        self.ocm_t: float | None = None
        self.setpoint_seen: set = set()
        self.last_ack: tuple | None = None   # (command, result) of the last vehicle_command
        self._timesync_seen = 0              # the vehicle's TIMESYNC answers published (count)
        self.active = False                # a subscriber matches one of our publishers (the loop reads it)
        # lockstep with an agent on this interface: its frames are our vehicle_odometry instants,
        # its setpoints wait for theirs
        self.agent_frames, self.lockstep = agent_frames, lockstep
        self.frame_ms: int | None = None   # time_boot_ms of the vehicle_odometry just put
        self.last_setpoint_ms = -1         # the newest setpoint's timestamp, ms (what lockstep waits for)
        self.deferred = None               # a sitl/mav/deferral.py Deferral in lockstep
        self._waiting_next = 0.0           # monotonic: the next puts before the lockstep clock runs

    # -- Zenoh side -------------------------------------------------------------------------------

    def attach(self, session) -> None:
        zid = str(session.zid())
        ns = "/" + self.namespace if self.namespace else "/"
        eid = NODE_ID_BASE * self.instance          # the node's id (rmw_zenoh: a node's nid is its own id)
        node = rmw.Node(self.domain, zid, eid, ns, self.node_name)
        ent, tokens = self._entities, [node.token()]
        for k, t in enumerate(topics.ALL, 1):
            path = t.path(self.namespace)
            key = rmw.topic_key(self.domain, path, t.type)
            kind = rmw.PUBLISHER if t.direction == "out" else rmw.SUBSCRIPTION
            qos = t.qos
            if t.direction == "out" and self.agent_frames and self.lockstep:
                # a lockstep agent's frames are never lost (the fleet would wait for an answer to a
                # frame its agent never had): reliable, and the token says so
                qos = replace(qos, reliability=rmw.RELIABLE)
            token = node.endpoint_token(eid + k, kind, path, t.type, qos)
            tokens.append(token)
            if t.direction == "out":
                reliable = qos.reliability == rmw.RELIABLE       # what the token says, Zenoh does
                pub = session.declare_publisher(
                    key, reliability=zenoh.Reliability.RELIABLE if reliable else zenoh.Reliability.BEST_EFFORT,
                    congestion_control=zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP,
                    express=True)
                self._pubs[t.base] = (pub, rmw.gid(token), [0])
                # the listener first, then the status: a subscriber that matched in between (read
                # unmatched, its change before the listener) left the topic unpublished for good
                ent.append(pub.declare_matching_listener(lambda st, b=t.base: self._matching(b, st)))
                self._matched[t.base] = self._matched.get(t.base) or pub.matching_status.matching
                self.active = self.active or self._matched[t.base]
                ent.append(pub)
        # /fmu/in: one subscription for every topic (any type hash: a wrong one is counted, not
        # silently unheard), so what a companion puts comes in the order it was put (one
        # subscription's callbacks run in turn; one per topic ran side by side, and a DO_SET_MODE
        # could overtake the setpoint put before it and be refused)
        self._in_prefix = f"{self.domain}/{self.namespace + '/' if self.namespace else ''}fmu/in/"
        ent.append(session.declare_subscriber(self._in_prefix + "**", self._arrived_in))
        for tok in tokens:
            ent.append(session.liveliness().declare_token(tok))
        self.tokens = tokens

    def _matching(self, base: str, status) -> None:
        self._matched[base] = status.matching
        self.active = any(self._matched.values())

    def _arrived_in(self, sample) -> None:     # a Zenoh thread: queue and name, nothing else
        key = str(sample.key_expr)
        base = IN_BY_NAME.get(key[len(self._in_prefix):].split("/", 1)[0])
        if base is None:           # a topic PX4 does not subscribe to: not ours to read
            return
        self.inbox.append((base, key, sample.payload.to_bytes()))
        if self.notify is not None:
            self.notify()

    # -- out ----------------------------------------------------------------------------------------

    def publish_due(self, vehicle) -> None:
        """After a physics step: the matched topics due at the vehicle's instant, put; a topic PX4
        publishes on change (vehicle_status, ...) goes out at the first frame after the change."""
        if not self.active:
            return
        if vehicle.timesync_status is not None and vehicle.timesync_status[0] != self._timesync_seen:
            self._publish_timesync(vehicle)
        if vehicle.sticks.t != self._sticks_seen:
            self._publish_sticks(vehicle)
        names = self._sched.due(vehicle.t)
        if not names:              # most physics steps; changes go out on the next 100 Hz frame
            return
        for base, key_of in msgs.CHANGE_KEYS.items():
            if not self._matched.get(base):       # nobody reads it: what it says is not worth working out
                continue
            key = key_of(vehicle)
            if key != self._seen.get(base):
                self._seen[base] = key
                if base not in names:
                    names.append(base)
        s = snap.take(vehicle)
        stamp_ns = int(vehicle.unix_time_s() * 1e9)
        for base in names:
            if self._matched.get(base):
                self._put(base, self._builders[base](s), stamp_ns)
                if base == "vehicle_odometry" and self.agent_frames:
                    self.frame_ms = s.time_boot_ms

    def _publish_timesync(self, vehicle) -> None:
        """A TIMESYNC answer's timesync_status (PX4 publishes one per answer), once."""
        count, time_usec, sample = vehicle.timesync_status
        self._timesync_seen = count
        if self._matched.get("timesync_status"):
            self._put("timesync_status", msgs.timesync_status(time_usec, sample), int(vehicle.unix_time_s() * 1e9))

    def _publish_sticks(self, vehicle) -> None:
        """A stick input taken: manual_control_setpoint (PX4's ManualControl publishes each), once."""
        sticks = vehicle.sticks
        self._sticks_seen = sticks.t
        if self._matched.get("manual_control_setpoint"):
            src = self._sticks_source
            source = src[1] if src is not None and src[0] == sticks.t else msgs.SOURCE_MAVLINK_0
            msg = msgs.manual_control_setpoint(snap.time_usec(vehicle), sticks, source, not vehicle.stick_watch.lost)
            self._put("manual_control_setpoint", msg, int(vehicle.unix_time_s() * 1e9))

    def publish_waiting(self, vehicle) -> None:
        """Lockstep, before the clock runs (t = 0): every matched topic, put again every WAITING_S of
        the wall clock, so an agent learns its vehicle before the clock starts (as the MAVLink
        link's first frame; a put made as the match was reported did not always arrive, and the
        fleet waited for a vehicle it had been told of). t = 0 counts as published, so the first
        steps' topics are those of the first period on. A receiver drops the repeats."""
        self._sched.due(vehicle.t)
        now = time.monotonic()
        if not self.active or now < self._waiting_next:
            return
        self._waiting_next = now + WAITING_S
        s, stamp_ns = snap.take(vehicle), int(vehicle.unix_time_s() * 1e9)
        for base, builder in self._builders.items():
            if self._matched.get(base):
                self._put(base, builder(s), stamp_ns)

    def _put(self, base: str, msg: dict, stamp_ns: int) -> None:
        pub, gid, seq = self._pubs[base]
        seq[0] += 1
        payload = cdr.codec(topics.BY_BASE[base].type).encode(msg)
        try:
            pub.put(payload, attachment=rmw.attachment(seq[0], stamp_ns, gid))
        except Exception:          # the session closing under us: nothing to do, the next frame tries
            return
        self.counters["px4_out"] += 1

    # -- in -----------------------------------------------------------------------------------------

    def apply(self, vehicle) -> bool:
        """Decode and apply what arrived (bounded); True if something was applied."""
        applied = False
        for _ in range(min(len(self.inbox), MAX_PER_TICK)):
            base, key, payload = self.inbox.popleft()
            t = topics.BY_BASE[base]
            if key.rsplit("/", 1)[-1] != typehash.of(t.type):
                self.counters["px4_in_wrong_hash"] += 1
                continue
            try:
                msg = cdr.codec(t.type).decode(payload)
            except cdr.CdrError:
                self.counters["px4_in_bad_payload"] += 1
                continue
            self.counters["px4_in"] += 1
            applied = self._apply(vehicle, base, msg) or applied
        return applied

    def _fresh(self, vehicle) -> bool:
        timeout = vehicle.config.commander.offboard_loss_timeout_s     # COM_OF_LOSS_T
        return self.ocm_t is not None and vehicle.t - self.ocm_t <= timeout

    def _apply(self, vehicle, base: str, msg: dict) -> bool:
        if base == "vehicle_command":
            return self._command(vehicle, msg)
        if base == "manual_control_input":
            return self._sticks(vehicle, msg)
        if base == "offboard_control_mode":
            self.ocm, self.ocm_t = msg, vehicle.t
            level = px4sp.control_level(msg)
            if level in px4sp.FLOWN and px4sp.needs(level) in self.setpoint_seen:
                vehicle.last_offboard_s = vehicle.t        # the proof of life keeps the stream fresh
            return True
        level = px4sp.control_level(self.ocm) if self.ocm is not None else None
        if not self._fresh(vehicle) or px4sp.needs(level) != base:
            self.counters["px4_in_without_ocm"] += 1       # PX4 flies no setpoint its mode does not select
            return False
        t_ms, at_ms = round(vehicle.t * 1000.0), msg["timestamp"] // 1000
        if at_ms <= t_ms + 1000:             # on our clock (a ROS 2 node's own is far past it)
            self.last_setpoint_ms = max(self.last_setpoint_ms, at_ms)
        if self.deferred is not None and self.deferred.hold((base, msg), t_ms, at_ms):
            vehicle.last_offboard_s = self.ocm_t   # lockstep: flown at its instant (fly_deferred)
            return True
        return self._fly(vehicle, base, level, msg)

    def fly_deferred(self, vehicle, t_ms: int) -> None:
        """Lockstep: the setpoints held for an instant that has come, in order."""
        for base, msg in self.deferred.due(t_ms):
            level = px4sp.control_level(self.ocm) if self.ocm is not None else None
            if px4sp.needs(level) == base:
                self._fly(vehicle, base, level, msg)

    def _fly(self, vehicle, base: str, level, msg: dict) -> bool:
        if base == "trajectory_setpoint":
            sp = px4sp.trajectory(level, msg, snap.take(vehicle).euler_ned_rad[2])
            ok = not isinstance(sp, Rejected) and vehicle.handle_position_setpoint(sp)
        else:
            max_n = vehicle.config.thrust.max_thrust_n
            sp = px4sp.attitude(msg, max_n) if base == "vehicle_attitude_setpoint" else px4sp.rates(msg, max_n)
            # its timestamp (us since boot) is the instant it is for when the sender runs on our clock
            # (an agent fills it from our telemetry): applied then, as MAVLink's time_boot_ms
            # (Vehicle.setpoint_time; a ROS 2 node's own clock falls outside and applies on arrival)
            ok = not isinstance(sp, Rejected) and vehicle.handle_attitude_setpoint(sp, msg["timestamp"] * 1e-6)
        if not ok:
            if isinstance(sp, Rejected):
                vehicle.reject(sp)
            self.counters["px4_in_rejected"] += 1
            return False
        self.setpoint_seen.add(base)
        vehicle.last_offboard_s = self.ocm_t                # fresh as long as the proof of life is
        return True

    def _command(self, vehicle, msg: dict) -> bool:
        if msg["target_system"] not in (0, self.sysid):
            return False                                   # another vehicle's (PX4 Commander.cpp)
        params = tuple(float(msg[f"param{i}"]) for i in range(1, 8))
        result = vehicle_commands.execute(vehicle, int(msg["command"]), params)
        self.counters["px4_commands"] += 1
        if result is None:
            result = cm.UNSUPPORTED
        self.last_ack = (int(msg["command"]), result)
        if self._matched.get("vehicle_command_ack"):          # answered as PX4's commander does
            ack = msgs.vehicle_command_ack(snap.time_usec(vehicle), int(msg["command"]), result,
                                           msg["source_system"], msg["source_component"])
            self._put("vehicle_command_ack", ack, int(vehicle.unix_time_s() * 1e9))
        return True

    def _sticks(self, vehicle, msg: dict) -> bool:
        """/fmu/in/manual_control_input: a valid input from a source COM_RC_IN_MODE takes (PX4
        ManualControlSelector::isInputValid: MAVLink sources here, the vehicle has no RC receiver)
        flies as MANUAL_CONTROL does (roll = y, pitch = x, yaw = r, throttle = 2 z - 1)."""
        axes = (msg["pitch"], msg["roll"], msg["throttle"], msg["yaw"])
        if (not msg["valid"] or not msgs.is_mavlink_source(msg["data_source"])
                or not all(math.isfinite(a) and abs(a) <= 1.0 for a in axes)):
            self.counters["px4_in_rejected"] += 1
            return False
        before = vehicle.sticks
        vehicle.manual_control(axes[0], axes[1], 0.5 * (axes[2] + 1.0), axes[3])
        if vehicle.sticks is before:          # COM_RC_IN_MODE takes no sticks (counted by the vehicle)
            return False
        self._sticks_source = (vehicle.sticks.t, int(msg["data_source"]))
        return True

    def close(self) -> None:
        undeclare_all(self._entities)
        self._entities.clear()
        self._pubs.clear()
        self._matched.clear()
        self.active = False


def observe(units, indices) -> list[int]:
    """Each vehicle whose PX4 topics a subscriber matches is `observed` (it leaves the C batch and
    steps in Python, publishing frames of one instant each), and no longer when none does; the
    indices whose flag changed (the loop checks their batch membership)."""
    changed = []
    for i in indices:
        u = units[i]
        active = u.px4.active
        if active != u.vehicle.observed:
            u.vehicle.observed = active
            changed.append(i)
    return changed


MAX_DOMAIN = 232     # ROS 2 domain ids are 0..232 (ROS_DOMAIN_ID); rmw_zenoh puts the number in every key
