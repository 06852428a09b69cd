"""Drawing a FleetFrame with viser: a quadrotor per vehicle (body axes, arms, rotors: its attitude),
its label and trail, a follower's slot with its error vector, the leader's reference, wind and
force-pulse arrows, separation alarms; and the side panel (banner, vehicle table, clock).

Scene nodes are made once per vehicle and then only moved or shown/hidden (assigning a handle's
props sends one small update), so an update costs the same every time."""
from __future__ import annotations

import math

import numpy as np

from gcs.view.model import FleetFrame, VehicleFrame, banner_html, clock_html, segments, table_html
from gcs.view.params import ViewParams

LEADER_COLOR = (230, 120, 20)
FOLLOWER_COLORS = ((30, 110, 220), (40, 160, 70), (150, 60, 190), (200, 40, 110), (0, 150, 160), (120, 120, 20))
LOST_COLOR = (150, 150, 150)
ALARM_COLOR = (220, 20, 20)
WIND_COLOR = (0, 200, 230)       # cyan: apart from every vehicle colour
PULSE_COLOR = (220, 0, 160)
ARM_M, ROTOR_R_M = 0.225, 0.127     # to scale: arm l = 0.225 m (flightcore/vehicle_params.py), 10" props
LABEL_ABOVE_M = 0.35
CAMERA_OFFSET_M = (-4.0, -6.0, 4.6)  # from the fleet's centre, looking at it


def _yaw(deg: float) -> tuple:
    return (math.cos(math.radians(deg) / 2), 0.0, 0.0, math.sin(math.radians(deg) / 2))


class VehicleNodes:
    def __init__(self, scene, vid: str, color: tuple):
        self.color = color
        # body FLU axes: x (red) is the nose, so heading and tilt read at a glance
        self.frame = scene.add_frame(f"/fleet/{vid}", axes_length=0.3, axes_radius=0.012, origin_radius=0.02)
        self.body = scene.add_box(f"/fleet/{vid}/body", color=color, dimensions=(0.16, 0.16, 0.07))
        self.arms = [scene.add_box(f"/fleet/{vid}/arm{k}", color=(60, 60, 60), dimensions=(2.0 * ARM_M, 0.03, 0.02),
                                   wxyz=_yaw(yaw)) for k, yaw in enumerate((0.0, 90.0))]    # plus layout, (6)
        self.rotors = [scene.add_cylinder(f"/fleet/{vid}/rotor{k}", radius=ROTOR_R_M, height=0.008, color=color,
                                          opacity=0.6, position=(sx * ARM_M, sy * ARM_M, 0.02))
                       for k, (sx, sy) in enumerate(((1, 0), (0, 1), (-1, 0), (0, -1)))]
        self.label = scene.add_label(f"/labels/{vid}", vid, anchor="bottom-center")
        self.trail = scene.add_line_segments(f"/trails/{vid}", np.zeros((1, 2, 3)), color, thickness=2.0,
                                             thickness_units="screen", visible=False)
        self.slot = scene.add_icosphere(f"/slots/{vid}", radius=0.09, color=color, opacity=0.35, visible=False)
        self.error = scene.add_line_segments(f"/errors/{vid}", np.zeros((1, 2, 3)), ALARM_COLOR, thickness=3.0,
                                             thickness_units="screen", visible=False)
        self.reference = scene.add_icosphere(f"/reference/{vid}", radius=0.05, color=(20, 20, 20), visible=False)
        self.wind = scene.add_arrows(f"/wind/{vid}", np.zeros((1, 2, 3)), WIND_COLOR, shaft_radius=0.03,
                                     head_radius=0.08, head_length=0.15, visible=False)
        self.pulse = scene.add_arrows(f"/pulse/{vid}", np.zeros((1, 2, 3)), PULSE_COLOR, shaft_radius=0.03,
                                      head_radius=0.08, head_length=0.15, visible=False)
        self._shown: dict = {}
        self._lost: bool | None = None

    def show(self, handle, visible: bool) -> None:
        if self._shown.get(id(handle)) != visible:
            handle.visible = visible
            self._shown[id(handle)] = visible

    def draw(self, v: VehicleFrame, trail: np.ndarray | None, p: ViewParams) -> None:
        pos = np.array(v.pos_enu_m)
        self.show(self.frame, True)
        self.frame.position, self.frame.wxyz = pos, v.wxyz
        self.show(self.label, True)
        self.label.position = pos + (0.0, 0.0, LABEL_ABOVE_M)
        if self._lost != v.lost:        # a lost vehicle greys out where it was last seen
            self._lost = v.lost
            self.body.color = LOST_COLOR if v.lost else self.color
            for r in self.rotors:
                r.color = LOST_COLOR if v.lost else self.color
            self.label.text = f"{v.vid} (lost)" if v.lost else v.vid
        if trail is not None and len(trail) >= 2:
            self.trail.points = segments(trail)
        self.show(self.trail, trail is not None and len(trail) >= 2)
        self.show(self.slot, v.slot_enu_m is not None)
        self.show(self.error, v.slot_enu_m is not None and not v.lost)
        if v.slot_enu_m is not None:
            self.slot.position = v.slot_enu_m
            self.error.points = np.array([[v.pos_enu_m, v.slot_enu_m]])
        self.show(self.reference, v.reference_enu_m is not None)
        if v.reference_enu_m is not None:
            self.reference.position = v.reference_enu_m
        for handle, vec, scale in ((self.wind, v.wind_m_s, p.wind_arrow_m_per_m_s),
                                   (self.pulse, v.pulse_force_n, p.pulse_arrow_m_per_n)):
            on = vec is not None and not v.lost and math.hypot(*vec) > 1e-6
            if on:
                handle.points = np.array([[pos, pos + np.array(vec) * scale]])
            self.show(handle, on)

    def hide(self) -> None:
        for h in (self.frame, self.label, self.trail, self.slot, self.error, self.reference, self.wind, self.pulse):
            self.show(h, False)


class FleetScene:
    def __init__(self, server, params: ViewParams):
        self.server, self.params = server, params
        server.scene.set_up_direction("+z")              # ENU: viser's default, said explicitly
        server.scene.add_grid("/ground", width=40.0, height=40.0, cell_size=1.0, section_size=5.0)
        server.scene.add_frame("/enu", axes_length=1.0, axes_radius=0.02)    # x East red, y North green, z Up blue
        self.alarms = server.scene.add_line_segments("/alarms", np.zeros((1, 2, 3)), ALARM_COLOR, thickness=6.0,
                                                     thickness_units="screen", visible=False)
        self._alarms_on = False
        self.vehicles: dict[str, VehicleNodes] = {}
        self.framed = False

    def _nodes(self, vid: str, role: str) -> VehicleNodes:
        if vid not in self.vehicles:
            k = len(self.vehicles)
            color = LEADER_COLOR if role == "leader" else FOLLOWER_COLORS[k % len(FOLLOWER_COLORS)]
            self.vehicles[vid] = VehicleNodes(self.server.scene, vid, color)
        return self.vehicles[vid]

    def frame_camera(self, frame: FleetFrame) -> None:
        """Look at the fleet once it is there (every client that connects later starts there too)."""
        centre = np.mean([v.pos_enu_m for v in frame.vehicles.values()], axis=0)
        centre[2] = max(centre[2], 1.0)
        self.look_at(centre, CAMERA_OFFSET_M)
        self.framed = True

    def look_at(self, centre, offset) -> None:
        """The camera at centre + offset looking at centre, for every client and those to come."""
        centre = np.asarray(centre, dtype=float)
        cam = self.server.initial_camera
        cam.look_at, cam.position = centre, centre + offset
        for client in self.server.get_clients().values():
            client.camera.look_at, client.camera.position = centre, centre + offset

    def draw(self, frame: FleetFrame) -> None:
        with self.server.atomic():
            if frame.vehicles and not self.framed:
                self.frame_camera(frame)
            for vid, v in frame.vehicles.items():
                self._nodes(vid, v.role).draw(v, frame.trails.get(vid), self.params)
            for vid, nodes in self.vehicles.items():
                if vid not in frame.vehicles:
                    nodes.hide()
            pos = {vid: v.pos_enu_m for vid, v in frame.vehicles.items()}
            on = bool(frame.alarms)
            if on:
                self.alarms.points = np.array([[pos[a.a], pos[a.b]] for a in frame.alarms])
            if on != self._alarms_on:
                self.alarms.visible = self._alarms_on = on


class TextPanel:
    """The side panel: banner (role=status), the vehicle table, a clock that ticks every update."""

    def __init__(self, server):
        server.gui.configure_theme(control_width="large", show_share_button=False, show_logo=False)
        self.banner = server.gui.add_html('<div id="banner" role="status">starting</div>', order=0)
        self.table = server.gui.add_html('<table id="vehicles"></table>', order=1)
        self.clock = server.gui.add_html('<div id="clock"></div>', order=2)
        self._last = {}

    def _set(self, handle, text: str) -> None:
        if self._last.get(id(handle)) != text:          # unchanged text is not re-sent
            handle.content = text
            self._last[id(handle)] = text

    def show(self, frame: FleetFrame, table: bool = True) -> None:
        self._set(self.clock, clock_html(frame))
        if table:
            self._set(self.banner, banner_html(frame))
            self._set(self.table, table_html(frame))
