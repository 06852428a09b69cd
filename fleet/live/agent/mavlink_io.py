"""The agent's MAVLink side: it listens on UDP 14030+I, where its vehicle's payload link (PX4's
onboard companion link) sends, reads its vehicle's telemetry, sends setpoints and commands back to
that link, and writes a tlog. MAVSDK keeps the API link's 14540+I; `port_base` 14540 flies the API
link instead, as MAVSDK would.

It sets the rate of every stream it reads (ODOMETRY and HIGHRES_IMU at --rate) and turns off the
ones it does not with SET_MESSAGE_INTERVAL, as PX4 companions do, so it flies the same whatever
mode the vehicle's link starts in (`sitl --payload-mode` / `--api-mode`, PX4's `mavlink start -m`).

With a signing key (the vehicle's, `sitl --signing-key`) it signs what it sends and accepts only
validly signed messages, HEARTBEAT included: it knows its vehicle, so it needs no unsigned
discovery, and an unsigned spoof with the vehicle's system id must neither move `peer` (where the
setpoints go) nor fake the armed state. Refused frames are counted in counters["refused"].
"""
from __future__ import annotations

import socket
import struct
import time

from pymavlink.dialects.v20 import common as mavlink

from fleet.live.agent.native.telemetry import MAX_DATAGRAMS as RECEIVE_BATCH
from fleet.live.agent.native.telemetry import REFUSED, SENT, TelemetryReader
from fleet.live.agent.telemetry_clock import ClockedLink
from flightlink import param_encoding, signing
from flightlink.fastframe import FastFrames
from flightlink.fastpack import FastMav
from flightlink.ports import PAYLOAD_REMOTE_BASE, agent_call_port
from flightlink.px4modes import STATE_CRITICAL, decode_custom_mode

AGENT_SYSID, AGENT_COMPID = 245, 191          # a companion computer's ids
NAN = float("nan")
ACK_TIMEOUT_S = 2.0            # a command waits this long for its ACK (sent 4 times, as MAVSDK does)
MAX_DATAGRAMS = 256
# every stream a vehicle sends that the agent does not read (HOME_POSITION stays: it backs up the
# REQUEST_MESSAGE for the home altitude on a lossy link)
UNUSED_STREAMS = (mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                  mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                  mavlink.MAVLINK_MSG_ID_VFR_HUD, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
                  mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
                  mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                  mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
                  mavlink.MAVLINK_MSG_ID_TIMESYNC)       # PX4's requests: this companion does not sync clocks

STREAM_REQUESTS = 2 + len(UNUSED_STREAMS)     # SET_MESSAGE_INTERVAL commands in one request burst
STREAM_BURSTS_MAX = 5          # then the agent takes what the vehicle has (a lossy link may never ack all)

# the 100 Hz telemetry, unpacked without pymavlink's parser when unsigned: in C, the fields flown on
# (telemetry_kernel.py), else in Python (flightlink/fastframe.py)
TELEMETRY_FRAMES = FastFrames((mavlink.MAVLink_odometry_message, mavlink.MAVLink_highres_imu_message))
TELEMETRY_READER = TelemetryReader([
    (mavlink.MAVLink_odometry_message, ["time_usec", "x", "y", "z", "q", "vx", "vy", "vz", "rollspeed", "pitchspeed",
                                        "yawspeed"]),
    (mavlink.MAVLink_highres_imu_message, ["time_usec", "xacc", "yacc", "zacc"])])


class VehicleLink(ClockedLink):
    kind = "mavlink"
    home_wait_s = ACK_TIMEOUT_S      # REQUEST_MESSAGE(HOME_POSITION) is answered at once, as a command is

    def __init__(self, instance: int, rate_hz: float, gravity: float, bind_host: str = "127.0.0.1",
                 tlog_path=None, signing_key: bytes | None = None, port_base: int = PAYLOAD_REMOTE_BASE):
        self.instance, self.sysid, self.rate_hz, self.gravity = instance, instance + 1, rate_hz, gravity
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        # PX4's scheme: listen where the link sends, 14030+I (payload) or 14540+I (API). Where that is
        # another instance's own port of the link (API from I = 40 on, payload from I = 250 on:
        # flightlink/ports.py agent_call_port), the agent calls the vehicle instead (from an ephemeral
        # port): MAVSDK's udpout mode. The vehicle takes the first client that talks to it as its partner
        # (PX4's rule), and another one's HEARTBEAT once that one has been silent 5 s (sitl/mav/link.py).
        # Another port base (a fault proxy in between) listens on port_base+I and waits for the vehicle.
        call_port = agent_call_port(port_base, instance)
        port = 0 if call_port is not None else port_base + instance
        try:
            self.sock.bind((bind_host, port))
        except OSError as exc:
            self.sock.close()
            raise OSError(exc.errno, f"uav{instance} agent: cannot bind UDP {bind_host}:{port}: "
                                     f"{exc.strerror}") from None
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, srcSystem=AGENT_SYSID, srcComponent=AGENT_COMPID)
        self.mav.robust_parsing = True
        self.signed = signing_key is not None
        if self.signed:
            signing.enable(self.mav, signing_key, link_id=0, allow_unsigned=())
        self.tx = FastMav(self.mav)     # the 100 Hz setpoints without pymavlink's objects (fastpack.py)
        self.peer = (bind_host, call_port) if call_port is not None else None
        self.heartbeat = None
        self._mode_of = (None, "UNKNOWN")             # (heartbeat, its mode name)
        self.acks: dict[int, int] = {}
        self.params: dict[str, int | float] = {}
        self.home_alt_m: float | None = None
        self.texts: list[str] = []
        self.interval_acks = 0          # SET_MESSAGE_INTERVAL accepted since the last request burst
        self.stream_bursts = 0          # request bursts sent (streams, parameters, home)
        self.counters = {"rx": 0, "bad": 0, "refused": 0, "setpoints": 0}
        self.tlog = open(tlog_path, "wb") if tlog_path else None
        self._next_heartbeat = 0.0
        # the samples' wall stamps and the IMU samples (telemetry_clock.py), in C where it builds
        self.telemetry_clock = TELEMETRY_READER.clock(self.sysid, gravity)
        # a tick's telemetry handled whole in C (TelemetryReader.poll): not with a tlog, which
        # writes each frame, nor signed, where pymavlink checks every signature
        self._poll_in_c = TELEMETRY_READER.available and not self.signed and self.tlog is None
        self.wall_clock = time.time                   # when a datagram is read (a test's own clock)
        # the 100 Hz setpoints framed and sent in C (fastpack.py's bytes), unsigned links only
        self._setpoints = None if self.signed else TELEMETRY_READER.setpoint_sender(
            self.sock.fileno(), mavlink.MAVLink_set_attitude_target_message, AGENT_SYSID, AGENT_COMPID, self.sysid, 1)

    def fileno(self) -> int:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()
        if self.tlog:
            self.tlog.close()

    # -- receive --------------------------------------------------------------------------------

    def poll(self) -> list:
        """Read what is waiting; returns the own-state estimates (one per ODOMETRY), oldest first."""
        if self._poll_in_c:
            return self._poll_c()
        estimates, received = [], 0
        while received < MAX_DATAGRAMS:
            batch = TELEMETRY_READER.receive(self.sock.fileno())     # one recvmmsg, each datagram read in C
            if batch is None:                                         # no C reader here
                return self._poll_python(estimates)
            now = self.wall_clock()
            for data, addr, frames in batch:
                self._datagram(data, addr, None if self.signed else frames, now, estimates)
            received += len(batch)
            if len(batch) < RECEIVE_BATCH:
                break
        return estimates

    def _poll_c(self) -> list:
        """poll, the ticks' telemetry handled whole in C (TelemetryReader.poll), the rest here in order."""
        estimates, received, fd = [], 0, self.sock.fileno()
        while received < MAX_DATAGRAMS:
            now = self.wall_clock()
            n, got, rx, peer, rest = TELEMETRY_READER.poll(fd, self.telemetry_clock, now)
            estimates += got
            if peer is not None:
                self.peer = peer
                self.counters["rx"] += rx
            for data, addr, frames in rest:
                self._datagram(data, addr, frames, now, estimates)
            received += n
            if n < RECEIVE_BATCH:
                break
        return estimates

    def _poll_python(self, estimates: list) -> list:
        for _ in range(MAX_DATAGRAMS):
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            self._datagram(data, addr, None if self.signed else TELEMETRY_READER.read(data), self.wall_clock(),
                           estimates)
        return estimates

    def _datagram(self, data: bytes, addr, frames, now: float, estimates: list) -> None:
        """One datagram: frames, the C reader's reading of it (None: pymavlink's path)."""
        if frames is not None:           # a tick's ODOMETRY + HIGHRES_IMU, read in C
            for name, sysid, _, start, end, v in frames:
                if sysid != self.sysid:
                    continue
                self._accept(addr, now, data[start:end] if self.tlog else None)
                if name == "ODOMETRY":
                    estimates.append(self._odometry(v[0], v[1:4], v[4:8], v[8:11], v[11:14], now))
                else:
                    self._imu(v[0], v[1:4])
            return
        try:
            msgs = TELEMETRY_FRAMES.parse(self.mav, data, self.signed)
        except Exception:     # pymavlink raises on some malformed frames even when robust
            self.counters["bad"] += 1
            self.mav.buf, self.mav.buf_index = bytearray(), 0
            return
        for m, refused in msgs:
            if refused is not None:
                self.counters["refused"] += 1
                continue
            if m.get_type() == "BAD_DATA":
                self.counters["bad"] += 1
                continue
            if m.get_srcSystem() != self.sysid:
                continue
            self._accept(addr, now, m.get_msgbuf() if self.tlog else None)
            est = self._handle(m, now)
            if est is not None:
                estimates.append(est)

    def _accept(self, addr, now: float, frame: bytes | None) -> None:
        """A frame from our vehicle: where it came from is where setpoints go; counted; in the tlog."""
        self.peer = addr
        self.counters["rx"] += 1
        if frame is not None:
            self.tlog.write(struct.pack(">Q", int(now * 1e6)) + frame)

    def _odometry(self, time_usec, pos_ned, q, vel_frd, rates_frd, now: float):
        return self.telemetry_clock.odometry(time_usec, pos_ned, q, vel_frd, rates_frd, now)

    def _imu(self, time_usec, specific_force_frd) -> None:
        self.telemetry_clock.imu(time_usec, specific_force_frd)

    def _handle(self, m, now: float):
        t = m.get_type()
        if t == "ODOMETRY":
            return self._odometry(m.time_usec, (m.x, m.y, m.z), tuple(m.q), (m.vx, m.vy, m.vz),
                                  (m.rollspeed, m.pitchspeed, m.yawspeed), now)
        if t == "HIGHRES_IMU":
            self._imu(m.time_usec, (m.xacc, m.yacc, m.zacc))
        elif t == "HEARTBEAT" and m.get_srcComponent() == 1:
            self.heartbeat = m
        elif t == "COMMAND_ACK":
            self.acks[m.command] = m.result
            if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and m.result == mavlink.MAV_RESULT_ACCEPTED:
                self.interval_acks += 1
        elif t == "PARAM_VALUE":
            self.params[m.param_id] = param_encoding.decode(m.param_value, m.param_type)   # PX4's bytewise INT32
        elif t == "HOME_POSITION":
            self.home_alt_m = m.altitude / 1000.0
        elif t == "STATUSTEXT":
            self.texts = (self.texts + [m.text])[-20:]
        return None

    # -- vehicle facts --------------------------------------------------------------------------

    @property
    def armed(self) -> bool:
        return bool(self.heartbeat and self.heartbeat.base_mode & 128)

    @property
    def mode(self) -> str:
        hb = self.heartbeat
        if hb is None:
            return "UNKNOWN"
        if self._mode_of[0] is not hb:           # read at 100 Hz (the state), changes at 1 Hz at most
            m = decode_custom_mode(hb.custom_mode)
            self._mode_of = (hb, m.px4_name if m is not None else "UNKNOWN")
        return self._mode_of[1]

    @property
    def failsafe(self) -> bool:
        """The vehicle says it is in a failsafe (HEARTBEAT system_status CRITICAL, as PX4's)."""
        return self.heartbeat is not None and self.heartbeat.system_status == STATE_CRITICAL

    @property
    def ready(self) -> bool:
        """Linked: the vehicle answers, its streams are set and its parameters read (the lockstep
        clock waits for it)."""
        return self.peer is not None and "SIM_THR_MAX_N" in self.params and self.streams_set

    # -- send -----------------------------------------------------------------------------------

    def status_text(self, severity: int, text: str) -> bool:
        """A STATUSTEXT to the vehicle, which forwards it to its ground station."""
        self.send(self.mav.statustext_encode(severity, text[:50].encode(), 0, 0))
        return True

    def send(self, msg) -> None:
        if self.peer is None:
            return
        if self.signed:
            signing.refresh(self.mav)
        try:
            self.sock.sendto(msg.pack(self.mav), self.peer)
        except OSError:
            return
        self.mav.seq = (self.mav.seq + 1) % 256

    def housekeeping(self, now: float | None = None) -> None:
        """1 Hz companion HEARTBEAT; once connected, ask for the streams and parameters it needs.
        now: the agent's clock (lockstep: sim time), default the monotonic clock."""
        now = time.monotonic() if now is None else now
        if not self.heartbeat_due(now):
            return
        self._next_heartbeat = now + (1.0 if self.heartbeat is not None else 0.2)
        self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, mavlink.MAV_STATE_ACTIVE, 3))
        interval = int(1e6 / self.rate_hz)
        if not self.streams_set or "SIM_THR_MAX_N" not in self.params:
            self.interval_acks = 0
            self.stream_bursts += 1
            for msg_id in (mavlink.MAVLINK_MSG_ID_ODOMETRY, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU):
                self.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval)
            for msg_id in UNUSED_STREAMS:     # a companion asks only for what it reads
                self.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, -1)
            for name in ("SIM_THR_MAX_N", "SIH_MASS", "SIM_GRAVITY"):
                self.send(self.mav.param_request_read_encode(self.sysid, 1, name.encode(), -1))
            self.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)

    def heartbeat_due(self, now: float | None = None) -> bool:
        """housekeeping(now) would send (the monotonic clock by default)."""
        return self.peer is not None and (time.monotonic() if now is None else now) >= self._next_heartbeat

    @property
    def streams_set(self) -> bool:
        """Every stream rate asked for is acknowledged, or STREAM_BURSTS_MAX requests went out. Until
        then each heartbeat asks again: a request lost on the way (a vehicle frozen at start-up lost
        12 of 13 once) would leave the vehicle's default rates (ODOMETRY at 30 Hz in ONBOARD mode)
        for the whole flight."""
        return self.stream_bursts > 0 and (self.interval_acks >= STREAM_REQUESTS or
                                           self.stream_bursts >= STREAM_BURSTS_MAX)

    def next_heartbeat_at(self, now: float) -> None:
        """Housekeeping's schedule moves to another clock (lockstep's): next heartbeat at now."""
        self._next_heartbeat = now

    def command_long(self, command: int, *params) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.acks.pop(command, None)
        self.send(self.mav.command_long_encode(self.sysid, 1, command, 0, *p))

    def attitude_target(self, target, time_boot_ms: int, time_usec: int | None = None) -> None:
        """SET_ATTITUDE_TARGET for the vehicle's instant time_boot_ms (the wire has no finer field:
        time_usec is not sent)."""
        fast = self._setpoints
        if fast is not None and self.peer is not None:
            sent = fast.send(self.peer, time_boot_ms, self.mav.seq, target.type_mask, target.q_ned_frd,
                             target.body_rates_frd, target.thrust)
            if sent != REFUSED:                      # sent, or sendto failed as send() would have
                if sent == SENT:
                    self.mav.seq = (self.mav.seq + 1) % 256
                self.counters["setpoints"] += 1
                return
        self.send(self.tx.set_attitude_target_encode(time_boot_ms, self.sysid, 1, target.type_mask,
                                                      list(target.q_ned_frd), *target.body_rates_frd,
                                                      target.thrust))
        self.counters["setpoints"] += 1
