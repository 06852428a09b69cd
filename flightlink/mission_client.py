"""The client side of the MAVLink mission protocol, as a ground station runs it against PX4: upload
(MISSION_COUNT, each requested item as MISSION_ITEM_INT, the final MISSION_ACK), download
(MISSION_REQUEST_LIST, MISSION_REQUEST_INT per item, MISSION_ACK) and MISSION_CLEAR_ALL, to one
vehicle's GCS link (UDP 18570+I) from an ephemeral port; and the commands a ground station flies
with (COMMAND_LONG / COMMAND_INT until their COMMAND_ACK, MISSION_SET_CURRENT, a mode). `gcs
mission` and `gcs arm|goto|orbit|...` (gcs/vehicle_commands.py) run it, and the fleet manager,
which keeps an external leader's mission for its successor (fleet/live/mission_keeper.py).

A lost message is sent again, as QGroundControl does: the COUNT (or REQUEST_LIST, CLEAR_ALL)
until the vehicle answers, each item request of a download after REQUEST_RETRY_S; the vehicle
itself asks again for an upload's items that do not arrive (PX4's 250 ms).
"""
from __future__ import annotations

import math
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from flightcore.mission.items import INT32_MAX, MISSION, MissionItem
from flightlink import signing
from flightlink.ports import GCS_LOCAL_BASE

GCS_SYSID, GCS_COMPID = 255, 190          # MAV_COMP_ID_MISSIONPLANNER, as QGroundControl's planner
REQUEST_RETRY_S = 0.5
RESULTS = {getattr(mavlink, n): n[len("MAV_MISSION_"):] for n in dir(mavlink)
           if n.startswith("MAV_MISSION_") and not n.startswith("MAV_MISSION_TYPE")}


class MissionLink:
    """One vehicle's GCS link, seen from an ephemeral UDP port."""

    def __init__(self, instance: int, host: str = "127.0.0.1", signing_key: bytes | None = None,
                 local_base: int = GCS_LOCAL_BASE):
        """local_base: the link's base port (the GCS link's; PAYLOAD_LOCAL_BASE: the onboard payload
        link, whose partner, the vehicle's agent, such requests never displace)."""
        self.sysid, self.addr = instance + 1, (host, local_base + instance)
        self.mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        if signing_key is not None:
            signing.enable(self.mav, signing_key, link_id=0, allow_unsigned=())
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(0.05)

    def close(self) -> None:
        self.sock.close()

    def send(self, msg) -> None:
        signing.refresh(self.mav)
        try:
            self.sock.sendto(msg.pack(self.mav), self.addr)
        except OSError:
            pass                                   # the vehicle not (yet) there: the retry sends again
        self.mav.seq = (self.mav.seq + 1) % 256

    def receive(self) -> list:
        """The vehicle's messages to arrive within one short wait."""
        try:
            data, _ = self.sock.recvfrom(65536)
        except (socket.timeout, ConnectionRefusedError, OSError):
            return []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:          # garbage robust parsing still raises on: nothing for us
            self.mav.buf, self.mav.buf_index = bytearray(), 0
            return []
        return [m for m in msgs if m.get_srcSystem() == self.sysid and m.get_type() != "BAD_DATA"]


def _item_msg(link: MissionLink, it: MissionItem, mission_type: int):
    return link.mav.mission_item_int_encode(link.sysid, 1, it.seq, it.frame, it.command, 0, it.autocontinue,
                                            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z,
                                            mission_type)


def upload(link: MissionLink, items, mission_type: int, timeout: float = 10.0) -> int | None:
    """Upload `items` as `mission_type`: the vehicle's MAV_MISSION_RESULT, or None (no answer)."""
    items = tuple(items)
    end, resend, asked = time.monotonic() + timeout, 0.0, False
    while time.monotonic() < end:
        if not asked and time.monotonic() >= resend:
            link.send(link.mav.mission_count_encode(link.sysid, 1, len(items), mission_type))
            resend = time.monotonic() + REQUEST_RETRY_S * 2
        for m in link.receive():
            kind = m.get_type()
            if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and m.mission_type == mission_type \
                    and 0 <= m.seq < len(items):
                asked = True                       # answered with ITEM_INT either way: PX4 then asks in INT
                link.send(_item_msg(link, items[m.seq], mission_type))
                end = time.monotonic() + timeout
            elif kind == "MISSION_ACK" and m.mission_type == mission_type:
                return m.type
    return None


def _answer(link: MissionLink, first, kind: str, cond, timeout: float):
    """Send `first()` every REQUEST_RETRY_S until a `kind` message satisfying cond comes, or None."""
    end, resend = time.monotonic() + timeout, 0.0
    while time.monotonic() < end:
        if time.monotonic() >= resend:
            link.send(first())
            resend = time.monotonic() + REQUEST_RETRY_S
        for m in link.receive():
            if m.get_type() == kind and cond(m):
                return m
    return None


def request_message(link: MissionLink, msg_id: int, kind: str, timeout: float = 5.0):
    """MAV_CMD_REQUEST_MESSAGE(msg_id): the `kind` message, answered to this port, or None."""
    return _answer(link, lambda: link.mav.command_long_encode(link.sysid, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                              msg_id, 0, 0, 0, 0, 0, 0),
                   kind, lambda m: True, timeout)


def download(link: MissionLink, mission_type: int, timeout: float = 10.0) -> list | None:
    """The vehicle's stored items of `mission_type` as MISSION_ITEM_INT messages, or None."""
    mav, sysid = link.mav, link.sysid
    count = _answer(link, lambda: mav.mission_request_list_encode(sysid, 1, mission_type), "MISSION_COUNT",
                    lambda m: m.mission_type == mission_type, timeout)
    if count is None:
        return None
    got = []
    for seq in range(count.count):
        item = _answer(link, lambda: mav.mission_request_int_encode(sysid, 1, seq, mission_type), "MISSION_ITEM_INT",
                       lambda m: m.seq == seq and m.mission_type == mission_type, timeout)
        if item is None:
            return None
        got.append(item)
    link.send(mav.mission_ack_encode(sysid, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type))
    return got


def clear(link: MissionLink, mission_type: int, timeout: float = 5.0) -> int | None:
    """MISSION_CLEAR_ALL of `mission_type` (MAV_MISSION_TYPE_ALL: every type): the result, or None."""
    ack = _answer(link, lambda: link.mav.mission_clear_all_encode(link.sysid, 1, mission_type), "MISSION_ACK",
                  lambda m: m.mission_type == mission_type, timeout)
    return None if ack is None else ack.type


def as_items(msgs) -> list[MissionItem]:
    """Downloaded MISSION_ITEM_INTs as the MissionItems an upload sends."""
    return [MissionItem(m.seq, m.frame, m.command, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z,
                        m.autocontinue, m.mission_type) for m in msgs]


def current_seq(msgs) -> int | None:
    """The item a download marks current (PX4 sets `current` on the active mission's current item)."""
    return next((m.seq for m in msgs if m.current), None)


def set_current(link: MissionLink, seq: int, timeout: float = 5.0) -> bool:
    """MISSION_SET_CURRENT, until a download marks seq current. PX4 answers it with a MISSION_CURRENT
    to its link's partner only (mavlink_mission.cpp send()), so the sender reads the mission back."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        link.send(link.mav.mission_set_current_encode(link.sysid, 1, seq))
        got = download(link, MISSION, timeout=max(0.5, end - time.monotonic()))
        if got is not None and current_seq(got) == seq:
            return True
    return False


def command(link: MissionLink, cmd: int, params, frame: int | None = None, timeout: float = 2.0) -> int | None:
    """MAV_CMD `cmd` with its seven params, resent every REQUEST_RETRY_S (COMMAND_LONG with a rising
    confirmation; COMMAND_INT, which has none, the same each time) until its COMMAND_ACK: the result,
    or None when none came within `timeout`. frame: send COMMAND_INT in that MAV_FRAME, params 5
    and 6 (latitude, longitude in degrees) as degE7 x and y, as MAVSDK's action_impl.cpp does."""
    p = [float(v) for v in params] + [0.0] * (7 - len(params))
    sent = [0]

    def message():
        confirmation, sent[0] = sent[0], min(sent[0] + 1, 255)
        if frame is None:
            return link.mav.command_long_encode(link.sysid, 1, cmd, confirmation, *p)
        # x, y: degE7 (INT32_MAX when not given: PX4 mavlink_receiver reads it as NaN)
        x, y = (INT32_MAX if not math.isfinite(v) else round(v * 1e7) for v in p[4:6])
        return link.mav.command_int_encode(link.sysid, 1, frame, cmd, 0, 0, *p[:4], x, y, p[6])

    ack = _answer(link, message, "COMMAND_ACK", lambda m: m.command == cmd, timeout)
    return None if ack is None else ack.result


def set_mode(link: MissionLink, main: int, sub: int = 0, timeout: float = 5.0) -> int | None:
    """DO_SET_MODE to PX4's custom mode (main, sub) (flightlink/px4modes.py Mode.value) until its
    COMMAND_ACK: the result, or None."""
    return command(link, mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub),
                   timeout=timeout)


def result_name(result: int | None) -> str:
    return "NO ANSWER" if result is None else RESULTS.get(result, str(result))
