"""One stored mission, fence or rally item, as MISSION_ITEM_INT carries it (common.xml).

The mission protocol (sitl/mav/mission_protocol.py) stores these; the navigator (sitl) and
`fleet sim` fly them. Units as on the wire: x/y are degE7 for global frames (MAV_FRAME_GLOBAL*)
and 1e-4 m for local ones, z is metres (relative to home for *_RELATIVE_ALT frames).
"""
from __future__ import annotations

from dataclasses import dataclass

# x and y are int32 on the wire; in COMMAND_INT, INT32_MAX says "not given" (PX4 mavlink_receiver
# reads it as NaN)
INT32_MAX = 2 ** 31 - 1

# MAV_MISSION_TYPE (common.xml)
MISSION, FENCE, RALLY = 0, 1, 2

# MAV_FRAME values the navigator accepts (PX4 mavlink_mission.cpp parse_mavlink_mission_item)
FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT = 0, 2, 3
FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT = 5, 6

# MAV_CMD values of the items this project flies (common.xml)
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH = 16, 17, 19, 20
NAV_LAND, NAV_TAKEOFF = 21, 22
DO_JUMP, DO_CHANGE_SPEED, DO_SET_ROI_LOCATION = 177, 178, 195
NAV_FENCE_POLYGON_VERTEX_INCLUSION, NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5001, 5002
NAV_FENCE_CIRCLE_INCLUSION, NAV_FENCE_CIRCLE_EXCLUSION = 5003, 5004
NAV_RALLY_POINT = 5100


@dataclass(frozen=True)
class MissionItem:
    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0            # degE7 latitude (global frames) or 1e-4 m
    y: int = 0            # degE7 longitude (global frames) or 1e-4 m
    z: float = 0.0        # m
    autocontinue: int = 1
    mission_type: int = MISSION
