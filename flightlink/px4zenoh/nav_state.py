"""VehicleStatus.nav_state of each mode this vehicle flies (VehicleStatus.msg NAVIGATION_STATE_*),
both ways: the vehicle reports its mode with it (sitl/zenoh/px4_messages.py), a companion reads
the mode back from it (fleet/live/agent/px4zenoh_io.py), as PX4's commander sets nav_state from
the user's intention (src/modules/commander/ModeUtil/)."""
from __future__ import annotations

from flightlink.px4modes import Mode
from flightlink.px4zenoh import msgdef

_STATUS = msgdef.load("VehicleStatus").constants
NAMES = {Mode.MANUAL: "MANUAL", Mode.ALTCTL: "ALTCTL", Mode.POSCTL: "POSCTL", Mode.ORBIT: "ORBIT",
         Mode.OFFBOARD: "OFFBOARD", Mode.TAKEOFF: "AUTO_TAKEOFF", Mode.HOLD: "AUTO_LOITER",
         Mode.MISSION: "AUTO_MISSION", Mode.RTL: "AUTO_RTL", Mode.LAND: "AUTO_LAND"}
IDS = {m: int(_STATUS[f"NAVIGATION_STATE_{n}"]) for m, n in NAMES.items()}
MASK = sum(1 << i for i in IDS.values())
_MODES = {i: m for m, i in IDS.items()}
ARMED = int(_STATUS["ARMING_STATE_ARMED"])
DISARMED = int(_STATUS["ARMING_STATE_DISARMED"])


def mode_of(nav_state: int) -> Mode | None:
    """The mode a VehicleStatus.nav_state says (None: one this vehicle does not fly)."""
    return _MODES.get(nav_state)
