"""The simulator plane of one vehicle over Zenoh: wind/disturbance commands in, liveliness and a
1 Hz status out. Optional: without a reachable router the vehicle flies over MAVLink alone, and the
connection is retried in the background.

Zenoh callbacks run on Zenoh's threads; they only append raw payloads to a deque, which the
vehicle's loop drains (bounded) and validates, so a bad payload is counted, never fatal. The planes
of one session also name themselves in its `arrivals` deque, so the loop looks at the planes
something came for rather than at all of them every step.
"""
from __future__ import annotations

import math
from collections import deque

from flightlink import keys
from flightlink.wire import SimStatus, WindCommand, WireError, encode
from flightlink.zsession import BackgroundClient, undeclare_all
from sitl.vehicle import wind as wind_model

MAX_PAYLOADS_PER_TICK = 32


class SharedSession:
    """One Zenoh client session for every vehicle of a sitl process, opened in the background;
    each vehicle's plane declares its entities once it is up."""

    def __init__(self, endpoint: str, config_file: str | None = None):
        self.planes: list = []
        self.arrivals: deque = deque()       # the planes of this session a command came for (loop: drained)
        self.session = None
        self.client = BackgroundClient(endpoint, self._on_open, config_file=config_file)

    def _on_open(self, session) -> None:
        self.session = session
        for plane in list(self.planes):
            plane.attach(session)

    def add(self, plane):
        """Another plane (sitl/zenoh/clock_plane.py) attached to this session when it is up."""
        self.planes.append(plane)
        if self.session is not None:
            plane.attach(self.session)
        return plane

    def plane(self, instance: int, px4=None) -> "ZenohPlane":
        """The vehicle's plane; `px4`: its PX4 interface (sitl/zenoh/px4_plane.py), attached with it."""
        p = ZenohPlane(instance, self.arrivals, px4)
        self.planes.append(p)
        if self.session is not None:
            p.attach(self.session)
        return p

    def close(self) -> None:
        for p in self.planes:
            p.close()
        self.client.close()


class ZenohPlane:
    def __init__(self, instance: int, arrivals: deque | None = None, px4=None):
        self.vid = keys.vid(instance)
        self.px4 = px4                # PX4's Zenoh interface of this vehicle, or None (--px4-zenoh off)
        self.inbox: deque = deque(maxlen=1024)
        self.arrivals = deque() if arrivals is None else arrivals     # where it names itself on arrival
        self.named = False            # it is in `arrivals` (once: a loop that never drains it holds N at most)
        self.alert = None             # a ctypes c_int32 set when it names itself (the loop in C polls it)
        self.counters = {"wind_accepted": 0, "wind_rejected": 0}
        self._entities = []
        self._status_pub = None
        self.session = None
        self.changed = False          # the wind changed since the last status
        if px4 is not None:           # its counters in the status, its arrivals name this plane
            self.counters.update(px4.counters)
            px4.counters = self.counters
            px4.notify = self._name_self

    def attach(self, session) -> None:
        self.session = session
        self._entities.append(session.declare_subscriber(keys.wind(self.vid), self._arrived))
        self._entities.append(session.liveliness().declare_token(keys.alive("sitl", self.vid)))
        self._status_pub = session.declare_publisher(keys.sim_status(self.vid))
        if self.px4 is not None:
            self.px4.attach(session)

    def _arrived(self, sample) -> None:          # on a Zenoh thread: deque appends and a flag only
        self.inbox.append(sample.payload.to_bytes())
        self._name_self()

    def _name_self(self) -> None:
        if not self.named:
            self.named = True
            self.arrivals.append(self)
            if self.alert is not None:
                self.alert.value = 1

    @property
    def connected(self) -> bool:
        return self.session is not None

    def pending(self) -> bool:
        """Something arrived that apply_commands has not taken yet."""
        return bool(self.inbox) or (self.px4 is not None and bool(self.px4.inbox))

    def apply_commands(self, vehicle, px4: bool = True) -> None:
        """Validate and apply what arrived; `changed` tells the loop to publish the status at once.
        px4=False: not PX4's Zenoh inbox (lockstep reads it only where a step waits, as MAVLink's)."""
        if px4 and self.px4 is not None and self.px4.inbox:
            self.px4.apply(vehicle)
        for _ in range(min(len(self.inbox), MAX_PAYLOADS_PER_TICK)):
            payload = self.inbox.popleft()
            try:
                cmd = WindCommand.decode(payload)
            except WireError:
                self.counters["wind_rejected"] += 1
                continue
            self.counters["wind_accepted"] += 1
            self.changed = True
            if cmd.kind == "pulse":
                vehicle.wind = wind_model.add_pulse(vehicle.wind, vehicle.t, cmd.force_n, cmd.duration_s)
            elif cmd.kind == "wind":
                vehicle.wind = wind_model.set_wind(vehicle.wind, cmd.velocity_m_s, cmd.gust_amplitude_m_s,
                                                   cmd.gust_period_s, cmd.turbulence, cmd.turbulence_seed,
                                                   stream=vehicle.instance, altitude_m=vehicle.plant_state.chi[4])
            else:
                vehicle.wind = wind_model.clear(vehicle.wind)

    def publish_status(self, vehicle, rtf: float, counters: dict) -> None:
        self.changed = False
        if self._status_pub is None:
            return
        w = vehicle.wind
        msg = SimStatus(self.vid, round(vehicle.t, 3), round(rtf, 4), w.velocity_m_s,
                        any(p.start_s <= vehicle.t < p.end_s for p in w.pulses), counters, estimator_status(vehicle),
                        vehicle.engine_in_use)
        try:
            self._status_pub.put(encode(msg))
        except Exception:
            pass

    def close(self) -> None:
        if self.px4 is not None:
            self.px4.close()
        undeclare_all(self._entities)
        self._entities.clear()


def estimator_status(vehicle) -> dict | None:
    """The truth beside the estimate, for SimStatus (None with ideal sensors: they are the same)."""
    ob = vehicle.onboard
    if ob is None:
        return None
    true, est = vehicle.true_chi, vehicle.chi
    tp, ep = (true[0], true[2], true[4]), (est[0], est[2], est[4])
    return {"profile": vehicle.config.sensors.profile, "healthy": ob.healthy, "fault": ob.fault,
            "truth_pos_enu_m": [round(v, 4) for v in tp], "estimate_pos_enu_m": [round(v, 4) for v in ep],
            "position_error_m": round(math.dist(tp, ep), 4)}
