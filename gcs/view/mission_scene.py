"""A vehicle's stored mission and geofence as the view draws them, in the scene's ENU frame. Pure:
MISSION_ITEM_INT items, the fence's items, the vehicle's home and its current item in, a frozen
MissionScene out (waypoints, the path joining them, the current one, the fence outlined).

Positions are where the vehicle's navigator flies them: flightcore/mission/navigator.py
item_position, with its Home (the geodetic origin of the vehicle's local frame and home in that
frame). A ground station learns home from HOME_POSITION (lat/lon/alt of home and home in the local
frame, NED): `home_from_position` turns that into the navigator's Home.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from flightcore import frames
from flightcore.mission import items as mi
from flightcore.mission.geofence import fence_from_items
from flightcore.mission.navigator import Home, item_position

# items with a point the vehicle flies to (RTL: home, drawn at the altitude it left from)
POINT_ITEMS = (mi.NAV_TAKEOFF, mi.NAV_WAYPOINT, mi.NAV_LOITER_UNLIM, mi.NAV_LOITER_TIME, mi.NAV_LAND)
CIRCLE_POINTS = 48                    # a fence circle as a 48-gon: its sides 0.2 % inside the circle


class Waypoint(NamedTuple):
    """A mission item's point: its seq and command, where it is (ENU m)."""
    seq: int
    command: int
    enu_m: tuple


@dataclass(frozen=True)
class FenceOutline:
    points: tuple                     # closed ring ((e, n, u), ...), first point repeated last
    inclusion: bool
    kind: str                         # "polygon" | "circle"


@dataclass(frozen=True)
class MissionScene:
    waypoints: tuple = ()             # Waypoint, in seq order
    current: int | None = None        # index into waypoints of the item flown now (MISSION_CURRENT)
    fence: tuple = ()                 # FenceOutline
    ground_m: float = 0.0             # home's height: where the fence and each point's stem are drawn

    @property
    def path(self) -> tuple:
        return tuple(w.enu_m for w in self.waypoints)

    @property
    def empty(self) -> bool:
        return not self.waypoints and not self.fence


def home_from_position(lat_deg: float, lon_deg: float, alt_m: float, home_ned_m) -> Home:
    """HOME_POSITION (home's lat/lon/alt AMSL and its position x, y, z NED in the local frame) ->
    the navigator's Home: the home point's geodetic position and the home point in ENU, as
    sitl/vehicle/nav_modes.py builds it."""
    home_enu = frames.ned_to_enu(home_ned_m)
    return Home(lat_deg, lon_deg, alt_m, tuple(float(v) for v in home_enu))


def _point(item: mi.MissionItem, home: Home, last: tuple) -> tuple | None:
    if item.command == mi.NAV_RETURN_TO_LAUNCH:
        return (home.enu[0], home.enu[1], last[2])
    if item.command not in POINT_ITEMS:
        return None                   # DO_* items: no point of their own
    return tuple(float(v) for v in item_position(item, home, last))   # lat/lon 0: where it is then


def waypoints_of(items, home: Home) -> tuple:
    """The mission's points in seq order; a lat/lon 0 item (takeoff here) or a NaN altitude takes
    the point before it (home first), as the navigator takes the vehicle's own position."""
    out, last = [], home.enu
    for it in sorted(items, key=lambda i: i.seq):
        p = _point(it, home, last)
        if p is not None and all(math.isfinite(v) for v in p):
            out.append(Waypoint(it.seq, it.command, p))
            last = p
    return tuple(out)


def current_index(waypoints, current_seq: int | None) -> int | None:
    """The waypoint flown now: the one of seq current_seq, or (a DO item is current) the next one;
    None without a current item or past the last point."""
    if current_seq is None or current_seq < 0:
        return None
    return next((k for k, w in enumerate(waypoints) if w.seq >= current_seq), None)


def _horizontal(lat_deg: float, lon_deg: float, home: Home) -> tuple:
    e, n, _ = frames.geodetic_to_enu(lat_deg, lon_deg, 0.0, home.lat_deg, home.lon_deg, 0.0)
    return (e + home.enu[0], n + home.enu[1], home.enu[2])        # as item_position; on home's ground


def _ring(points) -> tuple:
    return tuple(points) + (points[0],)


def fence_outlines(fence_items, home: Home) -> tuple:
    """Every fence polygon and circle (flightcore/mission/geofence.py) as a closed ring at home's height."""
    fence = fence_from_items(fence_items)
    out = [FenceOutline(_ring([_horizontal(lat, lon, home) for lat, lon in p.vertices]), p.inclusion, "polygon")
           for p in fence.polygons]
    for c in fence.circles:
        cx, cy, cz = _horizontal(*c.center, home)
        ring = [(cx + c.radius_m * math.cos(2 * math.pi * k / CIRCLE_POINTS),
                 cy + c.radius_m * math.sin(2 * math.pi * k / CIRCLE_POINTS), cz) for k in range(CIRCLE_POINTS)]
        out.append(FenceOutline(_ring(ring), c.inclusion, "circle"))
    return tuple(out)


def mission_scene(mission_items, fence_items, home: Home, current_seq: int | None) -> MissionScene:
    waypoints = waypoints_of(mission_items, home)
    return MissionScene(waypoints, current_index(waypoints, current_seq), fence_outlines(fence_items, home),
                        home.enu[2])


def summary(vid: str, scene: MissionScene | None, status: str) -> str:
    """The panel's mission line: what is drawn, or why nothing is."""
    if scene is None:
        return f"{vid} mission: {status}"
    if scene.empty:
        return f"{vid} mission: none stored" + (f" ({status})" if status else "")
    k = scene.current
    cur = "-" if k is None else f"{k + 1} of {len(scene.waypoints)} (item {scene.waypoints[k].seq})"
    polys = sum(f.kind == "polygon" for f in scene.fence)
    text = (f"{vid} mission: {len(scene.waypoints)} waypoints, current {cur}; fence: {polys} polygons, "
            f"{len(scene.fence) - polys} circles")
    return text + (f" ({status})" if status else "")
