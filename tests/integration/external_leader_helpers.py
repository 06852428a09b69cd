"""A ground station's few commands for the external-leader tests: COMMAND_INT / COMMAND_LONG to one
vehicle's GCS link (UDP 18570+I) from an ephemeral port, as QGroundControl or MAVSDK send them,
and the vehicle's answers; plus the formation errors rebuilt from the vehicles' own CSV rows
(fleet/analysis/report.py read_fly_rows: the fly and external phases) and the speeds a velocity-step
script's leader held."""
from __future__ import annotations

import math

import numpy as np

from flightlink import mission_client as mc
from gcs.vehicle_commands import command_ack

MAV_CMD_DO_REPOSITION, MAV_CMD_NAV_LAND, MAV_FRAME_GLOBAL = 192, 21, 0
GLOBAL_POSITION_INT = 33
M_PER_DEG_LAT = 111320.0


class GroundStation:
    """A ground station's requests to one vehicle's GCS link, each from a fresh socket as `gcs` sends
    them (flightlink/mission_client.py, gcs/vehicle_commands.py): the vehicle makes a sender its GCS
    link's partner and streams to it, and a socket kept open would read a backlog of old telemetry."""

    def __init__(self, instance: int):
        self.instance = instance

    def close(self) -> None:
        pass                      # nothing held between requests

    def position(self, timeout: float = 10.0):
        """GLOBAL_POSITION_INT, asked for (REQUEST_MESSAGE) every 0.5 s until one comes."""
        link = mc.MissionLink(self.instance)
        try:
            g = mc.request_message(link, GLOBAL_POSITION_INT, "GLOBAL_POSITION_INT", timeout)
        finally:
            link.close()
        assert g is not None, f"no GLOBAL_POSITION_INT from instance {self.instance} in {timeout:g} s"
        return g.lat / 1e7, g.lon / 1e7, g.alt / 1e3

    def goto_offset(self, north_m: float, east_m: float, up_m: float) -> int | None:
        """DO_REPOSITION (COMMAND_INT, AMSL) to here + (north, east, up), as MAVSDK's goto_location."""
        lat, lon, alt = self.position()
        lat2 = lat + north_m / M_PER_DEG_LAT
        lon2 = lon + east_m / (M_PER_DEG_LAT * math.cos(math.radians(lat)))
        return command_ack(self.instance, MAV_CMD_DO_REPOSITION, (-1, 1, 0, math.nan, lat2, lon2, alt + up_m),
                           frame=MAV_FRAME_GLOBAL, timeout=10.0)

    def land(self) -> int | None:
        nan = math.nan
        return command_ack(self.instance, MAV_CMD_NAV_LAND, (0, 0, 0, nan, nan, nan, nan), timeout=10.0)


def true_errors(leader: dict, follower: dict) -> np.ndarray:
    """|p_l - p_f - d| at each follower row, the leader's position interpolated on one sim clock (lockstep)."""
    t = follower["sim_s"]
    m = (t >= leader["sim_s"][0]) & (t <= leader["sim_s"][-1])
    e = np.stack([np.interp(t[m], leader["sim_s"], leader[a]) - follower[a][m] - follower["d" + a][m]
                  for a in "xyz"], axis=1)
    return np.linalg.norm(e, axis=1)


def held_speeds(leader: dict) -> tuple[dict, tuple]:
    """offboard_velocity_ned.py's steps (up, north, south, west, east at 2 m/s) in the leader's rows:
    the speed held through each (its median where past 1.5 m/s: a reversal's peak overshoots, as
    PX4's velocity loop does) and the row of each step's peak, in the script's order.

    The script times its steps on the wall clock; lockstep at --speed 1 paces the sim to it, but a
    host freeze inside a step shortens that step in sim time (the script wakes late and sends the
    next one while the sim catches up), so the distances flown depend on the host. The velocities
    held do not: each step's commanded NED velocity, seen in ENU."""
    vx, vy, vz = leader["vx"], leader["vy"], leader["vz"]
    up, north = int(vz.argmax()), int(vy.argmax())
    south = north + int(vy[north:].argmin())
    west = south + int(vx[south:].argmin())
    east = west + int(vx[west:].argmax())

    def held(v, peak):
        seg = v[max(peak - 600, 0):peak + 600] * np.sign(v[peak])
        return float(np.median(seg[seg > 1.5])) if (seg > 1.5).any() else float("nan")   # nan: never reached

    speeds = {"up": held(vz, up), "north": held(vy, north), "south": held(vy, south), "west": held(vx, west),
              "east": held(vx, east)}
    return speeds, (up, north, south, west, east)
