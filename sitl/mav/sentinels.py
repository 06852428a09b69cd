"""MAVLink's values for a field its sender does not fill (common.xml): UINT16_MAX "unknown" (a battery
cell not present, a GPS accuracy not known, MISSION_CURRENT's total of a mission not known), INT16_MAX
"not given" (a MANUAL_CONTROL axis). COMMAND_INT's INT32_MAX lives beside the mission items
(flightcore/mission/items.py), where the companion side reads it too."""
from __future__ import annotations

UINT16_MAX = 65535
INT16_MAX = 32767
