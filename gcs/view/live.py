"""The live fleet as the view sees it, from Zenoh: every vehicle's state (`fleet/*/state`), the
simulator planes' status (`fleet/*/sim/status`: wind, pulses), the disturbances the operators
send (`fleet/*/sim/wind`: a pulse's force), and the manager's status and formation, asked once a
second. The session is a client of the fleet's router, multicast scouting off (flightlink/zsession),
opened in the background: a view started before its fleet waits for it, and one whose router
went away keeps drawing and says so.

Callbacks only keep the newest payload per vehicle; `frame()` decodes at most one state per
vehicle per update, so the work per update is bounded whatever the telemetry rate."""
from __future__ import annotations

import json
import threading
import time

from flightcore.frames import quat_from_euler
from flightlink import keys
from flightlink.requests import FormationShow
from flightlink.requests import operator_wire as wire
from flightlink.wire import SimStatus, VehicleState, WindCommand, WireError, encode_json
from flightlink.zsession import BackgroundClient, undeclare_all
from gcs.view.model import FleetFrame, Trail, VehicleFrame, by_instance, close_pairs, live_banner, slot_of
from gcs.view.params import ViewParams

SIM_FRESH_S = 3.0                             # sim status comes at 1 Hz
FORMATION_EVERY = 5                           # formation (the separation limit) every 5th status poll


class LiveSource:
    def __init__(self, endpoint: str, config_file: str | None, params: ViewParams, connect: bool = True):
        self.endpoint, self.params = endpoint, params
        self._lock = threading.Lock()
        self._raw: dict[str, tuple[bytes, float]] = {}        # vid -> (newest state payload, received at)
        self._decoded: dict[str, tuple[bytes, VehicleState, tuple | None]] = {}
        self._sim: dict[str, tuple[SimStatus, float]] = {}
        self._pulse: dict[str, tuple[tuple, float]] = {}      # vid -> (force, until)
        self._status: tuple[dict, float] | None = None        # (manager status, answered at)
        self._formation: dict | None = None
        self.trails: dict[str, Trail] = {}
        self._pushed_seq: dict[str, int] = {}
        self.bad_payloads = 0
        self.updates = 0
        self._stop = threading.Event()
        self._subscribers: list = []
        self._client = BackgroundClient(endpoint, self._on_open, config_file=config_file) if connect else None

    # -- Zenoh side (callback threads) ---------------------------------------------------------

    def _on_open(self, session) -> None:
        self._subscribers = [session.declare_subscriber(keys.state("*"), self._on_state),
                             session.declare_subscriber(keys.SIM_STATUS_ALL, self._on_sim),
                             session.declare_subscriber(keys.wind("*"), self._on_wind)]
        threading.Thread(target=self._poll, args=(session,), name="view-status", daemon=True).start()

    def _on_state(self, sample) -> None:
        self.ingest_state(keys.vehicle_of(str(sample.key_expr)), sample.payload.to_bytes(), time.monotonic())

    def ingest_state(self, vid: str, raw: bytes, at: float) -> None:
        with self._lock:
            self._raw[vid] = (raw, at)

    def ingest_status(self, doc: dict, at: float) -> None:
        with self._lock:
            self._status = (doc, at)

    def _on_sim(self, sample) -> None:
        try:
            st = SimStatus.decode(sample.payload.to_bytes())
        except WireError:
            self.bad_payloads += 1
            return
        with self._lock:
            self._sim[keys.vehicle_of(str(sample.key_expr))] = (st, time.monotonic())

    def _on_wind(self, sample) -> None:
        """A pulse an operator sent: its force is drawn while it lasts (sim status says only 'active')."""
        try:
            cmd = WindCommand.decode(sample.payload.to_bytes())
        except WireError:
            self.bad_payloads += 1
            return
        vid = keys.vehicle_of(str(sample.key_expr))
        with self._lock:
            if cmd.kind == "pulse":
                self._pulse[vid] = (cmd.force_n, time.monotonic() + cmd.duration_s)
            elif cmd.kind == "clear":
                self._pulse.pop(vid, None)

    def _query(self, session, key: str, payload: dict | None = None) -> dict | None:
        try:
            for reply in session.get(key, payload=encode_json(payload or {}), timeout=self.params.status_poll_s):
                if reply.ok is not None:
                    doc = json.loads(reply.ok.payload.to_bytes())
                    if isinstance(doc, dict):
                        return doc
        except Exception:              # no router, a closed session, a bad answer: no status this time
            return None
        return None

    def _poll(self, session) -> None:
        n = 0
        while not self._stop.is_set():
            t0 = time.monotonic()
            doc = self._query(session, keys.MANAGER_STATUS)
            if doc is not None and isinstance(doc.get("vehicles"), dict):
                self.ingest_status(doc, time.monotonic())
            if n % FORMATION_EVERY == 0 and doc is not None:
                formation = self._query(session, keys.FORMATION, wire(FormationShow()))
                if formation is not None and formation.get("ok"):
                    self._formation = formation
            n += 1
            self._stop.wait(max(0.0, self.params.status_poll_s - (time.monotonic() - t0)))

    def close(self) -> None:
        self._stop.set()
        undeclare_all(self._subscribers)
        if self._client is not None:
            self._client.close()

    # -- the frame (the view's update thread) --------------------------------------------------

    def _decode(self, vid: str, raw: bytes):
        cached = self._decoded.get(vid)
        if cached is not None and cached[0] is raw:
            return cached[1], cached[2]
        try:
            st = VehicleState.decode(raw)
        except WireError:
            self.bad_payloads += 1
            return (cached[1], cached[2]) if cached else (None, None)
        ref = st.reference_pos_enu_m               # decode checked it: three finite numbers, or None
        self._decoded[vid] = (raw, st, ref)
        return st, ref

    def separation_m(self) -> float:
        f = self._formation or {}
        sep = f.get("min_separation_m")
        return float(sep) if isinstance(sep, (int, float)) and sep > 0 else self.params.separation_alarm_m

    def frame(self, now: float | None = None) -> FleetFrame:
        now = time.monotonic() if now is None else now
        p = self.params
        with self._lock:
            raw, sim, pulse, status = dict(self._raw), dict(self._sim), dict(self._pulse), self._status
        manager, manager_age = (status[0], now - status[1]) if status else ({}, None)
        fresh_manager = manager_age is not None and manager_age <= p.stopped_after_s
        listed = manager.get("vehicles", {}) if fresh_manager else {}
        states = {vid: (self._decode(vid, r[0]), r[1]) for vid, r in raw.items()}
        leader = manager.get("leader") if fresh_manager else None
        if leader is None:
            leader = next((v for v, ((st, _), _) in states.items() if st is not None and st.role == "leader"), None)
        lead_state = states.get(leader, ((None, None), 0))[0][0]
        vehicles = {}
        for vid in by_instance(set(states) | set(listed)):
            (st, ref), received = states.get(vid, ((None, None), None))
            if st is None:
                vehicles[vid] = VehicleFrame(vid, listed.get(vid, {}).get("role") or "-", "-", (0.0, 0.0, 0.0),
                                             (1.0, 0.0, 0.0, 0.0), lost=True)
                continue
            age = now - received
            lost = age > p.lost_after_s or bool(listed.get(vid, {}).get("lost"))
            slot = (slot_of(lead_state.pos_enu_m, st.offset_m)
                    if st.role == "follower" and st.offset_m and lead_state is not None else None)
            s = sim.get(vid)
            wind = s[0].wind_m_s if s and now - s[1] < SIM_FRESH_S else None
            force = pulse[vid][0] if vid in pulse and now < pulse[vid][1] else None
            vehicles[vid] = VehicleFrame(vid, st.role, st.mode, st.pos_enu_m, quat_from_euler(*st.euler_enu_rad),
                                         st.formation_error_m, slot, ref if vid == leader else None, wind, force,
                                         age, lost)
            if not lost and self._pushed_seq.get(vid) != st.seq:
                self._pushed_seq[vid] = st.seq
                self.trails.setdefault(vid, Trail(p.trail_points)).push(st.pos_enu_m)
        sep = self.separation_m()
        alarms = close_pairs({v: f.pos_enu_m for v, f in vehicles.items() if not f.lost}, sep)
        banner = live_banner(self.endpoint, manager_age, manager.get("phase"), manager.get("scenario"),
                             vehicles, alarms, sep, p.stopped_after_s)
        if self._client is not None and self._client.session is None:
            banner = [f"no router at {self.endpoint} yet ({self._client.error or 'connecting'}); retrying"]
        self.updates += 1
        clock = f"live {time.strftime('%H:%M:%S')}, update {self.updates}"
        return FleetFrame(vehicles, banner, clock, sep, alarms, {v: t.points() for v, t in self.trails.items()})
