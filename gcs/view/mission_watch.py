"""The adapter that keeps one vehicle's mission, fence, home and current item for the view, over
its GCS link (UDP 18570+I) from an ephemeral port, as `gcs mission download` does (gcs/
flightlink/mission_client.py), in a thread of its own: a vehicle that does not answer never stalls the view.

Every mission_poll_s it downloads the mission (the item PX4 sends with `current` set is the
current item, the seq MISSION_CURRENT carries: sitl/mav/mission_protocol.py, PX4
mavlink_mission.cpp format_mavlink_mission_item); a MISSION_CURRENT that reaches this port (when
the link's partner is this port) moves it at once. The fence is downloaded every fence_poll_s and
whenever the mission changed; home is asked with MAV_CMD_REQUEST_MESSAGE(HOME_POSITION), which the
vehicle answers to the asker. Requests answered to their sender do not take the link from a ground
station on 14550 (sitl/mav/link.py). A download that times out is counted and said in the status.
"""
from __future__ import annotations

import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from flightcore.mission import items as mi
from flightcore.mission.geofence import FenceError
from flightcore.mission.items import MissionItem
from flightlink import keys
from flightlink import mission_client as mt
from gcs.view.mission_scene import MissionScene, home_from_position, mission_scene
from gcs.view.params import ViewParams


def to_item(m, mission_type: int) -> MissionItem:
    return MissionItem(m.seq, m.frame, m.command, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z,
                       m.autocontinue, mission_type)


class MissionWatcher:
    def __init__(self, vid: str, params: ViewParams, host: str = "127.0.0.1"):
        self.vid, self.params = vid, params
        self.link = mt.MissionLink(keys.instance_of(vid), host)
        self.timeouts = 0
        self.polls = 0
        self._lock = threading.Lock()
        self._scene: MissionScene | None = None
        self._status = "asking the vehicle"
        self._home = None
        self._mission: tuple | None = None
        self._fence: tuple = ()
        self._current: int | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"view-mission-{vid}", daemon=True)
        self._thread.start()

    def snapshot(self) -> tuple[MissionScene | None, str]:
        """(what to draw, or None before the first answer; the status words)."""
        with self._lock:
            return self._scene, self._status

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=self.params.mission_timeout_s + 1.0)
        self.link.close()

    def _set(self, status: str) -> None:
        scene = None
        if self._home is not None and self._mission is not None:
            try:
                scene = mission_scene(self._mission, self._fence, self._home, self._current)
            except FenceError as exc:           # a fence this view cannot outline: the mission still shows
                scene = mission_scene(self._mission, (), self._home, self._current)
                status = f"fence not drawn ({exc})"
        with self._lock:
            if scene is not None or self._scene is None:
                self._scene = scene
            self._status = status

    def _no_answer(self, what: str) -> None:
        self.timeouts += 1
        self._set(f"no answer to {what} ({self.timeouts} timeouts)")

    def _download(self, mission_type: int):
        got = mt.download(self.link, mission_type, timeout=self.params.mission_timeout_s)
        return None if got is None else (tuple(to_item(m, mission_type) for m in got),
                                         next((m.seq for m in got if m.current), None))

    def poll(self, fence_due: bool) -> None:
        """One round: home (until known), the mission and its current item, the fence when due."""
        self.polls += 1
        if self._home is None:
            m = mt.request_message(self.link, mavlink.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION",
                                   self.params.mission_timeout_s)
            if m is None:
                return self._no_answer("HOME_POSITION")
            self._home = home_from_position(m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3, (m.x, m.y, m.z))
        got = self._download(mi.MISSION)
        if got is None:
            return self._no_answer("the mission download")
        changed = got[0] != self._mission
        self._mission, self._current = got[0], (got[1] if got[0] else None)
        if fence_due or changed:
            fence = self._download(mi.FENCE)
            if fence is None:
                return self._no_answer("the fence download")
            self._fence = fence[0]
        self._set(f"{self.timeouts} timeouts" if self.timeouts else "")
        self._listen()

    def _listen(self) -> None:
        """MISSION_CURRENT sent here (this port the link's partner) moves the current item at once."""
        for m in self.link.receive():
            if m.get_type() == "MISSION_CURRENT" and self._mission:
                self._current = m.seq
                self._set(self._status)

    def _run(self) -> None:
        p = self.params
        next_fence = 0.0
        while not self._stop.is_set():
            t0 = time.monotonic()
            due = t0 >= next_fence
            if due:
                next_fence = t0 + p.fence_poll_s
            try:
                self.poll(due)
            except OSError as exc:                  # the socket itself failing: say it, try again
                self._set(f"link error ({exc})")
            self._stop.wait(max(0.0, p.mission_poll_s - (time.monotonic() - t0)))
