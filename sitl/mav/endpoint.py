"""A vehicle's MAVLink side: its GCS, API and payload links (vehicle_links.py), telemetry streams, commands with COMMAND_ACK (navigation ones:
nav_commands.py), offboard setpoints, MANUAL_CONTROL, parameters, TIMESYNC, PING, FTP NAK, the mission
protocol (sitl/mav/mission_link.py), STATUSTEXT.

Behaves as PX4 SITL: sysid I+1 / compid 1; commands must target our sysid (0 only for 519/520);
setpoints may target 0; messages for other systems are ignored and counted. Each link streams its
mode's telemetry (flightlink/px4_streams.py, PX4's `mavlink start -m`) from boot to its partner (link.py: the
default remote, then the first client that talks to it), as PX4's links do; a request is answered
to whoever sent it. With a signing key every link signs and verifies (flightlink/signing.py); refused input never
reaches the handlers below. `agent_link` (API or payload, `sitl --agent-link`) is the one a formation agent flies
through: its setpoints and telemetry take the C paths of sitl/native, and lockstep waits on its ODOMETRY frames.
"""
from __future__ import annotations

import itertools
import math
import time

from pymavlink.dialects.v20 import common as mavlink

from flightcore.mission.items import INT32_MAX
from flightlink.ports import GCS_REMOTE_PORT
from flightlink.px4_streams import DEFAULT_MODES, Scheduler, mode_rates
from flightlink.px4modes import CUSTOM_MODE_ENABLED, mode_from_px4
from sitl.mav import nav_commands as nav
from sitl.mav import telemetry, timesync
from sitl.mav.deferral import Deferral
from sitl.mav.failure_injection import inject_failure
from sitl.mav.mission_link import MESSAGES as MISSION_MESSAGES
from sitl.mav.mission_link import MissionLinks
from sitl.mav.params import ParamServer, ftp_nak
from sitl.mav.services import VehicleServices
from sitl.mav.statustext import chunks, forward
from sitl.mav.vehicle_links import open_links
from sitl.native import link_reader as fast_link
from sitl.native import telemetry as fast_telemetry
from sitl.vehicle import commander as cm
from sitl.vehicle import setpoints, vehicle_commands
from sitl.vehicle import state_snapshot as snap

CMD = mavlink


class Reply:
    """A link as seen by one request: `send` answers the request's sender; `mav` packs."""

    __slots__ = ("link", "addr")

    def __init__(self, link, addr):
        self.link, self.addr = link, addr

    @property
    def mav(self):
        return self.link.mav

    def send(self, msg) -> None:
        self.link.send(msg, self.addr)


RETRY_WINDOW_S = 3.0            # an accepted command repeated within this window is answered, not re-run


class VehicleMavlink:
    def __init__(self, vehicle, bind_host: str = "0.0.0.0", remote_host: str = "127.0.0.1",
                 signing_key: bytes | None = None, gcs_remote_port: int = GCS_REMOTE_PORT,
                 gcs_mode: str = DEFAULT_MODES["gcs"], api_mode: str = DEFAULT_MODES["api"],
                 log_dir: str | None = None, payload_mode: str = DEFAULT_MODES["payload"], agent_link: str = "payload"):
        self.vehicle = vehicle
        by_name = open_links(vehicle.instance, vehicle.sysid, bind_host, remote_host, signing_key, gcs_remote_port)
        self.gcs, self.api, self.payload = by_name["gcs"], by_name["api"], by_name["payload"]
        self.agent_link = by_name[agent_link]
        self.links = (self.gcs, self.api, self.payload)
        self.batch_order = (self.agent_link, self.gcs, self.payload if self.agent_link is self.api else self.api)
        self.modes = {self.gcs: ("gcs", gcs_mode), self.api: ("api", api_mode), self.payload: ("payload", payload_mode)}
        self.schedulers = {link: Scheduler(self.mode_defaults(link)) for link in self.links}
        self.nav_target_next = {link: 0.0 for link in self.links}     # POSITION_TARGET_LOCAL_NED, sim s
        self.timesync: dict = {}        # link -> its synchroniser's state (sitl/mav/timesync.py)
        self.params = ParamServer(vehicle)
        self.services = VehicleServices(vehicle, log_dir)      # calibration, flight log, log download
        self.recent_commands: dict = {}
        self._announced = _announced(vehicle.commander)
        self._text_ids = itertools.count()
        self._commander_seen = None
        self.last_setpoint_ms = -1      # time_boot_ms of the newest SET_ATTITUDE_TARGET for us
        self.agent_setpoint_ms = -1     # ... of those that came on agent_link (lockstep: a frame's answer)
        self.deferred: Deferral | None = None   # lockstep: setpoints for a later instant (sitl/mav/deferral.py)
        self.agent_frame_ms: int | None = None   # time_boot_ms of ODOMETRY just sent on agent_link (lockstep)
        self.counters = {"other_system": 0, "ignored": 0, "commands": 0, "unsupported_commands": 0}
        self.handlers = {
            "COMMAND_LONG": self._command_long, "COMMAND_INT": self._command_int,
            "SET_ATTITUDE_TARGET": self._attitude_target, "SET_POSITION_TARGET_LOCAL_NED": self._position_target,
            "PARAM_REQUEST_LIST": self._param_list, "PARAM_REQUEST_READ": self._param_read,
            "PARAM_SET": self._param_set, "TIMESYNC": lambda link, m: timesync.handle(self, link, m), "PING": self._ping,
            "FILE_TRANSFER_PROTOCOL": self._ftp,
            "SET_MODE": self._set_mode_msg, "HEARTBEAT": lambda link, m: None,
            "STATUSTEXT": self._forward_statustext, **self.services.handlers(self._for_us),
            "MANUAL_CONTROL": lambda link, m: nav.manual_control(self, m),
        }
        self.missions = MissionLinks(vehicle, self.links)
        self.handlers.update(dict.fromkeys(MISSION_MESSAGES, self.missions.handle))

    def mode_defaults(self, link) -> dict[str, float]:
        """The link's default rates in its mode: what SET_MESSAGE_INTERVAL 0 returns a stream to
        (PX4's configure_streams_to_default for one stream; one its mode lacks is off)."""
        which, mode = self.modes[link]
        return mode_rates(mode, self.vehicle.config.streams, which)

    def fileno_list(self) -> list[int]:
        return [link.fileno() for link in self.links]

    def close(self) -> None:
        self.services.close()
        for link in self.links:
            link.close()

    # -- inbound --------------------------------------------------------------------------------

    def poll(self, readable=None, before_handlers=None) -> int:
        """Handle what arrived on the links (those whose fd is in `readable`, or all); how many messages
        came to Python (not the setpoints C took), calling before_handlers() before the first of them."""
        handled = 0
        for link in self.links:
            if readable is not None and link.fileno() not in readable:
                continue
            msgs = fast_link.read(self, link)
            if msgs and not handled and before_handlers is not None:
                before_handlers()
            handled += len(msgs)
            self.handle(link, msgs)
        return handled

    def handle(self, link, msgs) -> None:
        """(message, sender) pairs received on `link`, each to its handler, in order."""
        for msg, addr in msgs:
            if msg.get_srcSystem() == self.vehicle.sysid and msg.get_srcComponent() == 1:
                continue          # our own messages echoed back by a forwarder
            handler = self.handlers.get(msg.get_type())
            if handler is None:
                self.counters["ignored"] += 1
                continue
            try:
                handler(Reply(link, addr), msg)
            except (ValueError, TypeError, OverflowError, AttributeError, IndexError, KeyError):
                self.counters["ignored"] += 1       # a malformed field: drop it, keep flying

    def _for_us(self, msg, allow_broadcast: bool) -> bool:
        ts = getattr(msg, "target_system", 0)
        ok = ts == self.vehicle.sysid or (allow_broadcast and ts == 0)
        if ok:
            tc = getattr(msg, "target_component", 0)
            ok = tc in (0, 1)
        if not ok:
            self.counters["other_system"] += 1
        return ok

    def _attitude_target(self, link, msg) -> None:
        if not self._for_us(msg, allow_broadcast=True):
            return
        self.setpoint_read(msg.time_boot_ms, link.link)      # link: the request's Reply
        if self.deferred is not None and self.deferred.hold(msg, round(self.vehicle.t * 1000.0)):
            self.vehicle.last_offboard_s = self.vehicle.t        # its arrival keeps the offboard stream alive
            return
        self._fly_attitude_target(msg)

    def setpoint_read(self, time_boot_ms: int, link) -> None:
        """A SET_ATTITUDE_TARGET stamped time_boot_ms was read on `link` (here or by a C reader):
        the instants lockstep waits for (sitl/loop/lockstep.py), the agent link's apart."""
        self.last_setpoint_ms = max(self.last_setpoint_ms, time_boot_ms)
        if link is self.agent_link:
            self.agent_setpoint_ms = max(self.agent_setpoint_ms, time_boot_ms)

    def _fly_attitude_target(self, msg) -> None:
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        if self.vehicle.take_attitude_target(msg.q, rates, msg.thrust, msg.type_mask, msg.time_boot_ms / 1000.0):
            return                           # in steady flight: straight into the kernel's fit, the same numbers
        sp = setpoints.attitude_setpoint(tuple(msg.q), rates, msg.thrust, msg.type_mask,
                                         self.vehicle.config.thrust.max_thrust_n, getattr(msg, "thrust_body", None))
        self.vehicle.handle_attitude_setpoint(sp, msg.time_boot_ms / 1000.0)

    def fly_deferred(self, t_ms: int) -> None:
        """Lockstep: the deferred setpoints whose instant has come, in order."""
        for msg in self.deferred.due(t_ms):
            try:
                self._fly_attitude_target(msg)
            except (ValueError, TypeError, OverflowError, AttributeError, IndexError, KeyError):
                self.counters["ignored"] += 1

    def _position_target(self, link, msg) -> None:
        if not self._for_us(msg, allow_broadcast=True):
            return
        yaw_ned = math.pi / 2 - self.vehicle.chi[10]
        sp = setpoints.position_setpoint(msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z),
                                         (msg.vx, msg.vy, msg.vz), (msg.afx, msg.afy, msg.afz), msg.yaw,
                                         msg.yaw_rate, yaw_ned)
        self.vehicle.handle_position_setpoint(sp)

    # -- commands -------------------------------------------------------------------------------

    def _command_long(self, link, msg) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        self._command(link, msg, msg.command, params)

    def _command_int(self, link, msg) -> None:
        lat, lon = (math.nan if v == INT32_MAX else v / 1e7 for v in (msg.x, msg.y))
        params = (msg.param1, msg.param2, msg.param3, msg.param4, lat, lon, msg.z)
        self._command(link, msg, msg.command, params)

    def _command(self, link, msg, command: int, params: tuple) -> None:
        broadcast_ok = command in (CMD.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, CMD.MAV_CMD_REQUEST_PROTOCOL_VERSION)
        if not self._for_us(msg, allow_broadcast=broadcast_ok):
            return
        self.counters["commands"] += 1
        # a retry comes from the same socket: the same command from another (a second `gcs mission start`
        # after a pause, a new process) is a new command and runs again
        key = (getattr(link, "addr", None), msg.get_srcSystem(), msg.get_srcComponent(), command,
               tuple(None if isinstance(p, float) and math.isnan(p) else p for p in params))
        now = time.monotonic()
        cached = self.recent_commands.get(key)
        if cached is not None and now - cached[0] < RETRY_WINDOW_S and command not in _REPEATABLE:
            result = cached[1]       # a retry of an accepted command (its ACK was lost): answer, do not re-run
        else:
            result = self._execute(link, command, params)
            if result == cm.ACCEPTED:
                self.recent_commands[key] = (now, result)
            if len(self.recent_commands) > 256:
                self.recent_commands = {k: v for k, v in self.recent_commands.items() if now - v[0] < RETRY_WINDOW_S}
        link.send(link.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        if command in (CMD.MAV_CMD_DO_SET_MODE, CMD.MAV_CMD_COMPONENT_ARM_DISARM, CMD.MAV_CMD_NAV_TAKEOFF,
                       CMD.MAV_CMD_NAV_LAND, *nav.NAV_COMMANDS) and result == cm.ACCEPTED:
            self.send_heartbeat_now()        # clients see the new mode right after the ACK

    def _execute(self, link, command: int, p: tuple) -> int:
        result = vehicle_commands.execute(self.vehicle, command, p)     # arm, mode, takeoff, land, hold
        if result is not None:
            return result
        if command in nav.NAV_COMMANDS:
            return nav.nav_command(self.vehicle, command, p)
        if command == CMD.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(link, p[0], p[1])
        if command in (CMD.MAV_CMD_REQUEST_MESSAGE, CMD.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                       CMD.MAV_CMD_GET_HOME_POSITION):
            msg_id = {CMD.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: CMD.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                      CMD.MAV_CMD_GET_HOME_POSITION: CMD.MAVLINK_MSG_ID_HOME_POSITION}.get(command, p[0])
            return self._send_once(link, msg_id)
        if command == CMD.MAV_CMD_INJECT_FAILURE:
            return inject_failure(self.vehicle, p)
        if command == CMD.MAV_CMD_PREFLIGHT_CALIBRATION:
            return self.services.calibration.command(p)
        self.counters["unsupported_commands"] += 1
        return cm.UNSUPPORTED

    def _set_interval(self, link, msg_id: float, interval_us: float) -> int:
        if not (math.isfinite(msg_id) and math.isfinite(interval_us)):
            return cm.DENIED
        name = telemetry.NAMES_BY_ID.get(int(msg_id))
        if name is None or name == "HEARTBEAT":
            return cm.FAILED
        sched = self.schedulers[link.link]
        if interval_us < 0:
            hz = 0.0
        elif interval_us == 0:
            hz = self.mode_defaults(link.link)[name]
        else:
            hz = min(1e6 / interval_us, 1000.0)
        sched.set_rate(name, hz, self.vehicle.t)
        return cm.ACCEPTED

    def _send_once(self, link, msg_id: float) -> int:
        if not math.isfinite(msg_id):
            return cm.DENIED
        msg_id = int(msg_id)
        if msg_id == CMD.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            link.send(telemetry.autopilot_version(link.mav, self.vehicle.sysid))
            return cm.ACCEPTED
        name = telemetry.NAMES_BY_ID.get(msg_id)
        if name is None:
            return cm.DENIED
        link.send(telemetry.ENCODERS[name](link.mav, snap.take(self.vehicle)))
        return cm.ACCEPTED

    def _set_mode_msg(self, link, msg) -> None:
        if msg.target_system != self.vehicle.sysid:
            self.counters["other_system"] += 1
            return
        if msg.base_mode & CUSTOM_MODE_ENABLED:
            mode = mode_from_px4((msg.custom_mode >> 16) & 0xFF, (msg.custom_mode >> 24) & 0xFF)
            if mode is not None:
                self.vehicle.set_mode(mode)

    # -- parameters, time, misc -------------------------------------------------------------------

    def _param_list(self, link, msg) -> None:
        if self._for_us(msg, allow_broadcast=True):
            self.params.request_list(link)

    def _param_read(self, link, msg) -> None:
        if self._for_us(msg, allow_broadcast=True):
            self.params.request_read(link, msg)

    def _param_set(self, link, msg) -> None:
        if self._for_us(msg, allow_broadcast=False):
            self.params.set(link, msg, self._param_changed)

    def _param_changed(self, name: str) -> None:
        if name.startswith("SR"):      # the rates of a link in its default mode (others: PX4's, fixed)
            for link in self.links:
                which, mode = self.modes[link]
                if mode != DEFAULT_MODES[which] or link is self.payload:      # SR0_* / SR1_*: GCS and API only
                    continue
                for stream, hz in self.mode_defaults(link).items():
                    if hz != self.schedulers[link].rates_hz.get(stream):
                        self.schedulers[link].set_rate(stream, hz, self.vehicle.t)

    def _forward_statustext(self, link, msg) -> None:
        for other in self.links:          # to every other link (PX4 forwards on each link started with -f)
            if other is not link.link:
                forward(msg, self.vehicle.sysid, link.link is not self.gcs, other)

    def _ping(self, link, msg) -> None:
        if msg.target_system == 0 and msg.target_component == 0:
            link.send(link.mav.ping_encode(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))

    def _ftp(self, link, msg) -> None:
        if msg.target_system in (0, self.vehicle.sysid):
            reply = ftp_nak(link, msg)
            if reply is not None:
                link.send(reply)

    # -- outbound -------------------------------------------------------------------------------

    def earliest_due(self) -> float:
        s = self.schedulers
        return min(s[self.gcs].earliest, s[self.api].earliest, s[self.payload].earliest)

    def send_heartbeat_now(self) -> None:
        s = snap.take(self.vehicle)
        self._announced = _announced(self.vehicle.commander)
        for link in self.links:
            link.send(telemetry.heartbeat(link.mav, s))

    def next_send_s(self) -> float:
        """The sim time from which send_due has something to send (its first test): at once while
        STATUSTEXT or a parameter burst waits or the commander is new to it, else its earliest stream
        or service (a calibration, a log transfer, the flight log's next sample), or the mission
        protocol's next work (MISSION_CURRENT, a re-request, a timeout)."""
        if self.vehicle.texts or self.params.queue or self.vehicle.commander is not self._commander_seen:
            return -math.inf
        return min(self.earliest_due(), self.services.next_s(), nav.nav_target_due(self), self.missions.next_due())

    def send_due(self, links=None) -> None:
        """Telemetry due at the vehicle's sim time, STATUSTEXT queued, parameter burst (on `links`,
        default all)."""
        now = self.vehicle.t
        # Most physics steps have nothing to send: say so in one test (this runs at 1 kHz per vehicle).
        if now < self.next_send_s():
            return
        self.services.pump(self.vehicle.commander is not self._commander_seen)
        self._commander_seen = self.vehicle.commander
        self.missions.pump()      # before the texts below: its STATUSTEXT goes out on this tick
        s = None
        for link in links or self.links:
            due = []
            names = self.schedulers[link].due(now)
            if names and not link.signed:
                t_us = fast_telemetry.send(link, self.vehicle, names)
                if t_us is not None:              # framed in C (sitl/native/telemetry.py)
                    if link is self.agent_link and "ODOMETRY" in names:
                        self.agent_frame_ms = t_us // 1000
                    continue
            for name in names:     # to the partner, from boot (PX4's send_finish)
                if s is None:
                    s = snap.take(self.vehicle)
                due.append(telemetry.ENCODERS[name](link.tx, s))
            if due:
                link.send_frames(due)     # one datagram per tick, as PX4 fills its network buffer
                if link is self.agent_link and "ODOMETRY" in names:
                    self.agent_frame_ms = s.time_boot_ms      # a frame the agent answers (lockstep)
        nav.send_nav_target(self, now, links or self.links)
        texts, self.vehicle.texts = self.vehicle.texts, []
        for severity, text in texts:
            for text_id, seq, chunk in chunks(text, self._text_ids):
                for link in self.links:
                    link.send(link.mav.statustext_encode(severity, chunk, text_id, seq))
        if _announced(self.vehicle.commander) != self._announced:
            self.send_heartbeat_now()     # a mode change the vehicle made itself (failsafe, landed): the why, then this
        self.params.pump()


def _announced(commander) -> tuple:
    """What a HEARTBEAT tells: mode, armed, failsafe (system_status)."""
    return commander.mode, commander.armed, commander.failsafe


_REPEATABLE = {CMD.MAV_CMD_REQUEST_MESSAGE, CMD.MAV_CMD_SET_MESSAGE_INTERVAL,
               CMD.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, CMD.MAV_CMD_GET_HOME_POSITION}
