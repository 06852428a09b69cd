"""A ground station's few commands for the external-leader tests: COMMAND_INT / COMMAND_LONG to one
vehicle's GCS link (UDP 18570+I) from an ephemeral port, as QGroundControl or MAVSDK send them,
and the vehicle's answers; plus the formation errors rebuilt from the vehicles' own CSV rows."""
from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from flightlink.ports import GCS_LOCAL_BASE

MAV_CMD_DO_REPOSITION, MAV_CMD_NAV_LAND, MAV_CMD_REQUEST_MESSAGE = 192, 21, 512
GLOBAL_POSITION_INT = 33
M_PER_DEG_LAT = 111320.0


class GroundStation:
    """Each request from a fresh socket, as `gcs` sends them: the vehicle makes a sender its GCS link's
    partner and streams to it, and a socket kept open would read a backlog of old telemetry."""

    def __init__(self, instance: int):
        self.instance = instance
        self.m = None

    def _open(self):
        if self.m is not None:
            self.m.close()
        self.m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{GCS_LOCAL_BASE + self.instance}",
                                            source_system=255, source_component=190)

    def close(self) -> None:
        if self.m is not None:
            self.m.close()

    def position(self, timeout: float = 10.0):
        """GLOBAL_POSITION_INT, asked for (REQUEST_MESSAGE) every 0.5 s until one comes."""
        self._open()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.m.mav.command_long_send(self.instance + 1, 1, MAV_CMD_REQUEST_MESSAGE, 0, GLOBAL_POSITION_INT,
                                         0, 0, 0, 0, 0, 0)
            g = self.m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.5)
            if g is not None:
                return g.lat / 1e7, g.lon / 1e7, g.alt / 1e3
        raise AssertionError(f"no GLOBAL_POSITION_INT from instance {self.instance} in {timeout:g} s")

    def _command(self, send, command: int, timeout: float = 10.0) -> int | None:
        """send() every 0.5 s until its COMMAND_ACK, as MAVSDK and QGroundControl retry (this socket
        is the link's partner, its streams may crowd a datagram out on a loaded host)."""
        self._open()
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            send()
            resend = time.monotonic() + 0.5
            while time.monotonic() < resend:
                a = self.m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
                if a is not None and a.command == command:
                    return a.result
        return None

    def goto_offset(self, north_m: float, east_m: float, up_m: float) -> int | None:
        """DO_REPOSITION (COMMAND_INT, AMSL) to here + (north, east, up), as MAVSDK's goto_location."""
        lat, lon, alt = self.position()
        lat2 = lat + north_m / M_PER_DEG_LAT
        lon2 = lon + east_m / (M_PER_DEG_LAT * math.cos(math.radians(lat)))
        return self._command(lambda: self.m.mav.command_int_send(
            self.instance + 1, 1, 0, MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, math.nan,
            int(lat2 * 1e7), int(lon2 * 1e7), alt + up_m), MAV_CMD_DO_REPOSITION)

    def land(self) -> int | None:
        nan = math.nan
        return self._command(lambda: self.m.mav.command_long_send(
            self.instance + 1, 1, MAV_CMD_NAV_LAND, 0, 0, 0, 0, nan, nan, nan, nan), MAV_CMD_NAV_LAND)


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
