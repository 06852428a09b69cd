"""A ground station's few commands for the external-leader tests: COMMAND_INT / COMMAND_LONG to one
vehicle's GCS link (UDP 18570+I) from an ephemeral port, as QGroundControl or MAVSDK send them,
and the vehicle's answers; plus the formation errors rebuilt from the vehicles' own CSV rows."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from flightlink.ports import GCS_LOCAL_BASE

MAV_CMD_DO_REPOSITION, MAV_CMD_NAV_LAND, MAV_CMD_REQUEST_MESSAGE = 192, 21, 512
GLOBAL_POSITION_INT = 33
M_PER_DEG_LAT = 111320.0


class GroundStation:
    def __init__(self, instance: int):
        self.instance = instance
        self.m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{GCS_LOCAL_BASE + instance}", source_system=255,
                                            source_component=190)
        self.m.mav.heartbeat_send(6, 8, 0, 0, 0)

    def close(self) -> None:
        self.m.close()

    def position(self, timeout: float = 10.0):
        self.m.mav.command_long_send(self.instance + 1, 1, MAV_CMD_REQUEST_MESSAGE, 0, GLOBAL_POSITION_INT,
                                     0, 0, 0, 0, 0, 0)
        g = self.m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=timeout)
        assert g is not None, f"no GLOBAL_POSITION_INT from instance {self.instance}"
        return g.lat / 1e7, g.lon / 1e7, g.alt / 1e3

    def _ack(self, command: int, timeout: float = 5.0) -> int | None:
        while True:
            a = self.m.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout)
            if a is None or a.command == command:
                return None if a is None else a.result

    def goto_offset(self, north_m: float, east_m: float, up_m: float) -> int | None:
        """DO_REPOSITION (COMMAND_INT, AMSL) to here + (north, east, up), as MAVSDK's goto_location."""
        lat, lon, alt = self.position()
        lat2 = lat + north_m / M_PER_DEG_LAT
        lon2 = lon + east_m / (M_PER_DEG_LAT * math.cos(math.radians(lat)))
        self.m.mav.command_int_send(self.instance + 1, 1, 0, MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, math.nan,
                                    int(lat2 * 1e7), int(lon2 * 1e7), alt + up_m)
        return self._ack(MAV_CMD_DO_REPOSITION)

    def land(self) -> int | None:
        nan = math.nan
        self.m.mav.command_long_send(self.instance + 1, 1, MAV_CMD_NAV_LAND, 0, 0, 0, 0, nan, nan, nan, nan)
        return self._ack(MAV_CMD_NAV_LAND)


def rows(path: Path, phases=("fly", "external")) -> dict:
    with path.open(newline="") as fh:
        r = [x for x in csv.DictReader(fh) if x["phase"] in phases]
    return {k: np.array([float(x[k]) for x in r]) for k in ("sim_s", "x", "y", "z", "dx", "dy", "dz")}


def true_errors(leader: dict, follower: dict) -> np.ndarray:
    """|p_l - p_f - d| at each follower row, the leader's position interpolated on one sim clock (lockstep)."""
    t = follower["sim_s"]
    m = (t >= leader["sim_s"][0]) & (t <= leader["sim_s"][-1])
    e = np.stack([np.interp(t[m], leader["sim_s"], leader[a]) - follower[a][m] - follower["d" + a][m]
                  for a in "xyz"], axis=1)
    return np.linalg.norm(e, axis=1)
