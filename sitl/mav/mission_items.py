"""Mission items between the wire and the store, as PX4 converts them (mavlink_mission.cpp
parse_mavlink_mission_item, format_mavlink_mission_item, crc32_for_mission_item). Pure; used by
sitl/mav/mission_protocol.py."""
from __future__ import annotations

import math
import struct
import zlib

from flightcore.mission import items as mi
from flightcore.mission.items import MissionItem

# MAV_MISSION_RESULT (common.xml)
ACCEPTED, ERROR, UNSUPPORTED_FRAME, UNSUPPORTED, NO_SPACE, INVALID = 0, 1, 2, 3, 4, 5
INVALID_PARAM5_X, INVALID_PARAM6_Y = 7, 8

GLOBAL_FRAMES = (mi.FRAME_GLOBAL, mi.FRAME_GLOBAL_RELATIVE_ALT)
INT_FRAMES = (mi.FRAME_GLOBAL_INT, mi.FRAME_GLOBAL_RELATIVE_ALT_INT)
RELATIVE_FRAMES = (mi.FRAME_GLOBAL_RELATIVE_ALT, mi.FRAME_GLOBAL_RELATIVE_ALT_INT)
FENCE_RETURN_POINT = 5000
POLYGON_VERTICES = (mi.NAV_FENCE_POLYGON_VERTEX_INCLUSION, mi.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
CIRCLES = (mi.NAV_FENCE_CIRCLE_INCLUSION, mi.NAV_FENCE_CIRCLE_EXCLUSION)
FENCE_AND_RALLY = (*POLYGON_VERTICES, *CIRCLES, mi.NAV_RALLY_POINT)
# the commands stored with a position (parse_mavlink_mission_item's global-frame switch) and without
# (its MAV_FRAME_MISSION switch), restricted to what this vehicle flies
GLOBAL_COMMANDS = frozenset((mi.NAV_WAYPOINT, mi.NAV_LOITER_UNLIM, mi.NAV_LOITER_TIME, mi.NAV_LAND, mi.NAV_TAKEOFF,
                             mi.DO_SET_ROI_LOCATION, FENCE_RETURN_POINT, *FENCE_AND_RALLY))
MISSION_FRAME_COMMANDS = frozenset((mi.DO_JUMP, mi.DO_CHANGE_SPEED, mi.NAV_RETURN_TO_LAUNCH))


def crc32_for_item(item: MissionItem, prev: int) -> int:
    """PX4 crc32_for_mission_item: a CRC32 of frame, command, autocontinue and the seven params."""
    raw = struct.pack("<BHB7f", item.frame & 0xFF, item.command & 0xFFFF, item.autocontinue & 0xFF,
                      item.param1, item.param2, item.param3, item.param4, float(item.x), float(item.y), item.z)
    return zlib.crc32(raw, prev)


def parse_item(msg, int_mode: bool, mission_type: int) -> tuple[int, MissionItem | None, bool]:
    """PX4 parse_mavlink_mission_item: (MAV_MISSION_RESULT, the stored item, the link's int mode after it).
    Global items keep x/y as degE7 whichever message carried them (MISSION_ITEM's degrees converted)."""
    frame, command = msg.frame, msg.command
    params = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
    if frame in GLOBAL_FRAMES or (int_mode and frame in INT_FRAMES):
        int_mode = int_mode or frame in INT_FRAMES
        if command not in GLOBAL_COMMANDS:
            return UNSUPPORTED, None, int_mode
        scale = 1.0 if int_mode else 1e7
    elif frame == mi.FRAME_MISSION:
        if command not in MISSION_FRAME_COMMANDS:
            return UNSUPPORTED, None, int_mode
        scale = 1.0
    else:
        return UNSUPPORTED_FRAME, None, int_mode
    # a legacy MISSION_ITEM's float x/y must fit MISSION_ITEM_INT's int32 to be sent back (not PX4's
    # check: PX4 keeps a double; here bad input is refused rather than stored)
    x, y = float(msg.x) * scale, float(msg.y) * scale
    if not (math.isfinite(x) and abs(x) <= mi.INT32_MAX):
        return INVALID_PARAM5_X, None, int_mode
    if not (math.isfinite(y) and abs(y) <= mi.INT32_MAX):
        return INVALID_PARAM6_Y, None, int_mode
    x, y = int(round(x)), int(round(y))
    item = MissionItem(seq=msg.seq, frame=frame, command=command, param1=params[0], param2=params[1],
                       param3=params[2], param4=params[3], x=x, y=y, z=float(msg.z),
                       autocontinue=msg.autocontinue, mission_type=mission_type)
    return ACCEPTED, item, int_mode


def _yaw_deg(deg: float) -> float:
    """PX4 stores yaw as wrap_2pi(radians(param4)) and sends degrees(yaw) back: [0, 360)."""
    if not math.isfinite(deg):
        return deg
    return math.degrees(math.radians(deg) % (2 * math.pi))


def download_params(item: MissionItem) -> tuple:
    """param1..4 as PX4 sends a stored item back (format_mavlink_mission_item): what it keeps of each."""
    c, p = item.command, (item.param1, item.param2, item.param3, item.param4)
    if item.frame == mi.FRAME_MISSION:
        return p
    if c == mi.NAV_WAYPOINT:
        return (p[0], p[1], 0.0, _yaw_deg(p[3]))
    if c == mi.NAV_LOITER_UNLIM:
        return (0.0, 0.0, p[2], _yaw_deg(p[3]))
    if c == mi.NAV_LOITER_TIME:
        return (p[0], float(p[1] > 0), p[2], float(p[3] > 0))
    if c == mi.NAV_LAND:
        return (0.0, p[1], 0.0, _yaw_deg(p[3]))
    if c == mi.NAV_TAKEOFF:
        return (0.0, 0.0, 0.0, _yaw_deg(p[3]))
    if c in POLYGON_VERTICES:
        return (float(int(p[0] + 0.5)), 0.0, 0.0, 0.0)
    if c in CIRCLES:
        return (p[0], 0.0, 0.0, 0.0)
    return (0.0, 0.0, 0.0, 0.0)                  # rally, return point, ROI location: the position only


def download_position(item: MissionItem, int_mode: bool) -> tuple:
    """(frame, x, y) as PX4 sends a stored item: global frames from altitude_is_relative in the
    link's encoding (degE7 for MISSION_ITEM_INT, degrees for MISSION_ITEM); MISSION-frame params 5
    and 6 as stored (integers for MISSION_ITEM_INT)."""
    if item.frame == mi.FRAME_MISSION:
        return item.frame, (item.x if int_mode else float(item.x)), (item.y if int_mode else float(item.y))
    relative = item.frame in RELATIVE_FRAMES
    if int_mode:
        return (mi.FRAME_GLOBAL_RELATIVE_ALT_INT if relative else mi.FRAME_GLOBAL_INT), item.x, item.y
    return (mi.FRAME_GLOBAL_RELATIVE_ALT if relative else mi.FRAME_GLOBAL), item.x * 1e-7, item.y * 1e-7
