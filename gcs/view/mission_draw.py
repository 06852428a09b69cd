"""Drawing a MissionScene with viser: the waypoints as dots joined by the path, the current one as a
larger sphere, the fence's inclusion areas outlined green and its exclusion areas red, at home's
ground height. Nodes are made again only when the scene changed (a new mission, fence or current
item: a few times a flight), so an update with nothing new costs nothing."""
from __future__ import annotations

import html

import numpy as np

from gcs.view.mission_scene import MissionScene, summary
from gcs.view.model import segments

MISSION_COLOR = (240, 170, 0)      # amber: the path and its waypoints, apart from every vehicle colour
CURRENT_COLOR = (110, 0, 230)      # violet: the item flown now
INCLUSION_COLOR = (0, 150, 60)
EXCLUSION_COLOR = (200, 0, 0)
WAYPOINT_M, CURRENT_M = 0.8, 3.0   # sizes: a mission spans tens of metres
MISSION_CAMERA_DIRECTION = (-0.5, -1.1, 0.9)     # from the mission's centre, per metre of its span


def labels(ms: MissionScene) -> dict:
    """One label per point: the seqs drawn there (RTL over the takeoff: "0, 6"), the current one marked."""
    out: dict = {}
    for k, w in enumerate(ms.waypoints):
        text = f"{w.seq} (current)" if k == ms.current else str(w.seq)
        out[w.enu_m] = f"{out[w.enu_m]}, {text}" if w.enu_m in out else text
    return out


def shown_vehicle(named: str | None, frame) -> str | None:
    """Whose mission is shown: the vehicle named, else the frame's leader (None: no leader yet); a
    leader lost keeps its mission drawn, its adapter saying it does not answer."""
    if named is not None:
        return named
    return next((v for v, f in frame.vehicles.items() if f.role == "leader"), None)


class MissionNodes:
    def __init__(self, server, root: str = "/mission"):
        self.scene, self.root = server.scene, root
        self.drawn: MissionScene | None = None
        self._handles: list = []

    def _clear(self) -> None:
        for h in self._handles:
            h.remove()
        self._handles = []

    def draw(self, ms: MissionScene | None) -> None:
        ms = ms if ms is not None and not ms.empty else None
        if ms == self.drawn:
            return
        self._clear()
        self.drawn = ms
        if ms is None:
            return
        s, r, add = self.scene, self.root, self._handles.append
        if ms.waypoints:
            pts = np.array(ms.path, dtype=float)
            add(s.add_point_cloud(f"{r}/waypoints", pts.astype(np.float32), MISSION_COLOR, point_size=WAYPOINT_M,
                                  point_shape="circle", precision="float32"))
            if len(pts) >= 2:
                add(s.add_line_segments(f"{r}/path", segments(pts), MISSION_COLOR, thickness=3.0,
                                        thickness_units="screen"))
            stems = np.array([[p, (p[0], p[1], ms.ground_m)] for p in pts])     # how high each point is
            add(s.add_line_segments(f"{r}/stems", stems, MISSION_COLOR, thickness=1.0, thickness_units="screen"))
            for k, (where, text) in enumerate(labels(ms).items()):
                add(s.add_label(f"{r}/labels/{k}", text, position=where, anchor="bottom-center"))
        if ms.current is not None:
            add(s.add_icosphere(f"{r}/current", radius=CURRENT_M / 2, color=CURRENT_COLOR,
                                position=ms.waypoints[ms.current].enu_m))
        for inclusion, color in ((True, INCLUSION_COLOR), (False, EXCLUSION_COLOR)):
            rings = [np.array(f.points, dtype=float) for f in ms.fence if f.inclusion == inclusion]
            if rings:
                add(s.add_line_segments(f"{r}/fence/{'inclusion' if inclusion else 'exclusion'}",
                                        np.concatenate([segments(p) for p in rings]), color, thickness=3.0,
                                        thickness_units="screen"))


class MissionPanel:
    """The mission of the vehicle named (`gcs view --mission VEHICLE`) or of the formation's leader:
    a MissionWatcher (gcs/view/mission_watch.py) for it, its scene drawn, its line in the panel."""

    def __init__(self, server, params, named: str | None = None, watcher_of=None, fleet=None):
        from gcs.view.mission_watch import MissionWatcher
        self.nodes, self.params, self.named = MissionNodes(server), params, named
        self.watcher_of = watcher_of or (lambda vid: MissionWatcher(vid, params))
        self.watcher, self.fleet, self.looked = None, fleet, False
        self.line = server.gui.add_html('<div id="mission"></div>', order=2.5)
        self._text = None

    def update(self, frame) -> None:
        vid = shown_vehicle(self.named, frame)
        if self.watcher is not None and self.watcher.vid != vid:
            self.watcher.close()
            self.watcher = None
        if self.watcher is None and vid is not None:
            self.watcher = self.watcher_of(vid)
        ms, text = (None, "no leader yet: no mission shown") if self.watcher is None else self.watcher.snapshot()
        self.nodes.draw(ms)
        if ms is not None and ms.waypoints and not self.looked and self.fleet is not None and not self.fleet.framed:
            self.look(ms)
        line = text if self.watcher is None else summary(self.watcher.vid, ms, text)
        if line != self._text:
            self._text = line
            self.line.content = f'<div id="mission" style="font-size:0.85em">{html.escape(line)}</div>'

    def look(self, ms) -> None:
        """No fleet in view yet: the camera on the mission, far enough back to see all of it."""
        pts = np.array(ms.path, dtype=float)
        centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
        span = max(float(np.ptp(pts[:, :2], axis=0).max()), 10.0)
        self.fleet.look_at(centre, np.array(MISSION_CAMERA_DIRECTION) * span)
        self.looked = True

    def close(self) -> None:
        if self.watcher is not None:
            self.watcher.close()
