"""A small real MAVLink client for the tests: a UDP socket on the port a PX4 SITL link sends to,
pymavlink for the bytes, and helpers to wait for messages and acknowledge commands."""
from __future__ import annotations

import socket
import time
from collections import defaultdict

from pymavlink.dialects.v20 import common as mavlink

NAN = float("nan")


class MavClient:
    def __init__(self, port: int, sysid: int = 245, compid: int = 190, target_sysid: int = 1):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.02)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.target = target_sysid
        self.peer = None
        self.last = {}
        self.log = []                 # (wall time, message) of everything received
        self.counts = defaultdict(int)
        self.texts = []
        self.next_heartbeat = 0.0

    def close(self):
        self.sock.close()

    def pump(self, seconds: float = 0.05) -> None:
        """Receive for `seconds`; like a real GCS, send a 1 Hz HEARTBEAT once the vehicle is known."""
        end = time.monotonic() + seconds
        while True:
            if self.peer is not None and time.monotonic() >= self.next_heartbeat:
                self.next_heartbeat = time.monotonic() + 1.0
                self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
            try:
                data, addr = self.sock.recvfrom(65536)
            except socket.timeout:
                data = None
            if data:
                now = time.monotonic()
                for m in self.mav.parse_buffer(data) or []:
                    if m.get_srcSystem() != self.target:
                        continue              # another vehicle talking to the same port (14550)
                    self.peer = addr
                    t = m.get_type()
                    self.last[t] = m
                    self.counts[t] += 1
                    self.log.append((now, m))
                    if t == "STATUSTEXT":
                        self.texts.append(m.text)
            if time.monotonic() >= end:
                return

    def wait(self, msg_type: str, timeout: float = 5.0, cond=lambda m: True):
        end = time.monotonic() + timeout
        start = len(self.log)
        while time.monotonic() < end:
            self.pump(0.02)
            for _, m in self.log[start:]:
                if m.get_type() == msg_type and cond(m):
                    return m
            start = len(self.log)
        raise TimeoutError(f"no {msg_type} within {timeout} s")

    def wait_text(self, needle: str, timeout: float = 5.0) -> str:
        """A STATUSTEXT containing `needle`, received already or within `timeout`."""
        end = time.monotonic() + timeout
        while True:
            for t in self.texts:
                if needle in t:
                    return t
            if time.monotonic() >= end:
                raise TimeoutError(f"no STATUSTEXT with {needle!r} within {timeout} s; got {self.texts}")
            self.pump(0.02)

    def connect(self, timeout: float = 10.0):
        return self.wait("HEARTBEAT", timeout)

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.peer)
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.peer)

    def command(self, command: int, *params, timeout: float = 2.0, target=None):
        """Send a COMMAND_LONG, resending every 0.5 s as MAVSDK does; the ACK's result or None."""
        p = list(params) + [0.0] * (7 - len(params))
        mark = len(self.log)
        end = time.monotonic() + timeout
        resend = 0.0
        confirmation = 0
        while time.monotonic() < end:
            if time.monotonic() >= resend:
                self.send(self.mav.command_long_encode(self.target if target is None else target, 1, command,
                                                       confirmation, *p))
                confirmation, resend = confirmation + 1, time.monotonic() + 0.5
            self.pump(0.02)
            for i, (_, m) in enumerate(self.log[mark:]):
                if m.get_type() == "COMMAND_ACK" and m.command == command:
                    self.ack_index = mark + i
                    return m.result
        return None

    def after_ack(self, msg_type: str, within_s: float, cond=lambda m: True):
        """The first msg_type received within `within_s` after the last COMMAND_ACK."""
        t_ack = self.log[self.ack_index][0]
        self.pump(within_s)
        for t, m in self.log[self.ack_index:]:
            if m.get_type() == msg_type and cond(m) and t - t_ack <= within_s:
                return m
        raise TimeoutError(f"no {msg_type} within {within_s} s of the ACK")

    def arm(self, force=False):
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else NAN)

    def set_mode(self, main: int, sub: int = 0):
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, 1, main, sub)

    def takeoff(self, alt_amsl=NAN):
        return self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, alt_amsl)

    def land(self):
        return self.command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN)

    def attitude_target(self, q=(1.0, 0.0, 0.0, 0.0), thrust=0.5, rates=(0.0, 0.0, 0.0), type_mask=7, target=None):
        self.send(self.mav.set_attitude_target_encode(0, self.target if target is None else target, 1, type_mask,
                                                      list(q), *rates, thrust))

    def position_target(self, n, e, d, yaw=NAN, type_mask=0b1001_1111_1000):
        self.send(self.mav.set_position_target_local_ned_encode(0, self.target, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                                type_mask, n, e, d, 0, 0, 0, 0, 0, 0, yaw, 0))

    def set_param(self, name: str, value: float):
        self.send(self.mav.param_set_encode(self.target, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
        return self.wait("PARAM_VALUE", 3.0, lambda m: m.param_id == name)

    def rate_hz(self, msg_type: str, seconds: float = 2.0) -> float:
        self.pump(0.1)
        mark = len(self.log)
        t0 = time.monotonic()
        self.pump(seconds)
        n = sum(1 for _, m in self.log[mark:] if m.get_type() == msg_type)
        return n / (time.monotonic() - t0)
