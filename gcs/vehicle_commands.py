"""Vehicle commands over MAVLink to each vehicle's GCS link (UDP 18570+I), from an ephemeral port:
the vehicle answers the sender, so QGroundControl or MAVProxy can hold UDP 14550 meanwhile. They go
out as QGroundControl sends them, from system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER), by
the ground-station client gcs mission uses too (flightlink/mission_client.py).

With the vehicle's signing key (`gcs arm ... --signing-key FILE`) commands go out signed and only a
validly signed COMMAND_ACK counts; a signing vehicle ignores unsigned commands, so without the key
the answer is None (no answer), exactly as from a vehicle that is not there."""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from flightlink import mission_client as mc

NAN = float("nan")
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
    """MAV_CMD `command` with its seven params to vehicle I's GCS link until its COMMAND_ACK: the
    result, or None (flightlink/mission_client.py command; frame: as COMMAND_INT)."""
    link = mc.MissionLink(instance, host, signing_key=signing_key)
    try:
        return mc.command(link, command, params, frame=frame, timeout=timeout)
    finally:
        link.close()


def result_name(result: int | None) -> str:
    return "NO ANSWER" if result is None else RESULTS.get(result, str(result))
