"""Vehicle commands over MAVLink to each vehicle's GCS link (UDP 18570+I), from an ephemeral port:
the vehicle answers the sender, so QGroundControl or MAVProxy can hold UDP 14550 meanwhile.

With the vehicle's signing key (`gcs arm ... --signing-key FILE`) commands go out signed and only a
validly signed COMMAND_ACK counts; a signing vehicle ignores unsigned commands, so without the key
the answer is None (no answer), exactly as from a vehicle that is not there."""
from __future__ import annotations

import math
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from flightlink import signing
from flightlink.ports import GCS_LOCAL_BASE

NAN = float("nan")
INT32_MAX = 2 ** 31 - 1
GCS_SYSID, GCS_COMPID = 255, 191
RESULTS = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED", 5: "IN_PROGRESS",
           6: "CANCELLED"}

COMMANDS = {
    "arm": (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1, NAN)),
    "disarm": (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, NAN)),
    "takeoff": (mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, NAN, NAN, NAN, NAN)),
    "land": (mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, NAN, NAN, NAN, NAN)),
    "hold": (mavlink.MAV_CMD_DO_SET_MODE, (1, 4, 3)),          # AUTO.LOITER
}


def send_command(instance: int, name: str, host: str = "127.0.0.1", timeout: float = 2.0,
                 force: bool = False, signing_key: bytes | None = None) -> int | None:
    """COMMAND_LONG `name` to vehicle I, resent every 0.5 s; its COMMAND_ACK result, or None.
    signing_key: sign the command and accept only a signed ACK (sitl.mav.signing.load_key)."""
    command, params = COMMANDS[name]
    params = list(params) + [0.0] * (7 - len(params))
    if force and name in ("arm", "disarm"):
        params[1] = 21196
    return command_ack(instance, command, params, host=host, timeout=timeout, signing_key=signing_key)


def command_ack(instance: int, command: int, params, *, frame: int | None = None, host: str = "127.0.0.1",
                timeout: float = 2.0, signing_key: bytes | None = None) -> int | None:
    """MAV_CMD `command` with its seven params to vehicle I's GCS link, resent every 0.5 s (COMMAND_LONG
    with a rising confirmation; COMMAND_INT, which has none, the same each time); the COMMAND_ACK's
    result, or None when none came within `timeout`. frame: send COMMAND_INT in that MAV_FRAME, params
    5 and 6 (latitude, longitude in degrees) as degE7 x and y, as MAVSDK's action_impl.cpp does."""
    params = [float(p) for p in params]
    mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
    mav.robust_parsing = True
    if signing_key is not None:
        signing.enable(mav, signing_key, link_id=0, allow_unsigned=())
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.05)
    try:
        end, resend, confirmation = time.monotonic() + timeout, 0.0, 0
        while time.monotonic() < end:
            if time.monotonic() >= resend:
                if frame is None:
                    msg = mav.command_long_encode(instance + 1, 1, command, confirmation, *params)
                else:       # x, y: degE7 (INT32_MAX when not given: PX4 mavlink_receiver reads it as NaN)
                    x, y = (INT32_MAX if not math.isfinite(v) else round(v * 1e7) for v in params[4:6])
                    msg = mav.command_int_encode(instance + 1, 1, frame, command, 0, 0, *params[:4], x, y, params[6])
                signing.refresh(mav)
                try:
                    sock.sendto(msg.pack(mav), (host, GCS_LOCAL_BASE + instance))
                except OSError:
                    pass                         # nobody there (yet): the next resend tries again
                mav.seq = (mav.seq + 1) % 256
                confirmation, resend = min(confirmation + 1, 255), time.monotonic() + 0.5
            try:
                data, _ = sock.recvfrom(65536)
            except (socket.timeout, ConnectionRefusedError, OSError):
                continue
            try:
                msgs = mav.parse_buffer(data) or []
            except Exception:     # garbage that even robust parsing raises on: not an ACK
                mav.buf, mav.buf_index = bytearray(), 0
                continue
            for m in msgs:
                if m.get_type() == "COMMAND_ACK" and m.command == command and m.get_srcSystem() == instance + 1:
                    return m.result
        return None
    finally:
        sock.close()


def result_name(result: int | None) -> str:
    return "NO ANSWER" if result is None else RESULTS.get(result, str(result))
