"""The formation manager behind `fleet up`: an embedded Zenoh router, N sitl processes, one agent
per vehicle, and the flight: take off -> form up at the scenario's start -> fly -> land.

It talks to its agents only over Zenoh (queries to fleet/<vid>/agent), whether they are threads of
this process or run in processes of their own (`--agent-processes`); followers get the
leader's state over Zenoh too. A one-line status every second; `fleet/manager/status` answers
`fleet status`.
"""
from __future__ import annotations

import json
import math
import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from fleet.live import agent_calls, monitor, recovery, separation, spawn, timebase
from fleet.live import external_leader as ext
from fleet.live import processes as procs
from fleet.live.errors import FleetError
from fleet.live.fleet_state import FleetState
from fleet.live.latest_states import LatestStates
from fleet.live.mission_keeper import MissionKeeper
from fleet.live.operator import OperatorDesk
from fleet.planning import formation
from fleet.planning.scenario import Scenario
from fleet.sim.user_law import law_choices, law_key
from flightlink import gc_freeze as gcpause
from flightlink import keys
from flightlink import requests as rq
from flightlink.mcap_log import export_quietly as export_mcap
from flightlink.ports import GCS_REMOTE_PORT, PAYLOAD_REMOTE_BASE
from flightlink.replies import AgentReply
from flightlink.signing import load_key
from flightlink.wire import SimStatus, WireError
from flightlink.zsession import close_all, open_client, open_router, undeclare_all


@dataclass
class FleetSettings:
    scenario: Scenario
    drones: int = 3
    duration_s: float | None = None
    log_dir: str | None = None
    zenoh: str | None = None              # join this router instead of embedding one
    router_listen: str = keys.DEFAULT_ROUTER
    rate_hz: float = 100.0
    agent_processes: int = 0               # the agents in this many processes of their own (0: threads here)
    min_altitude_m: float = formation.MIN_ALTITUDE_M
    ready_timeout_s: float = 30.0
    formup_timeout_s: float = 40.0
    quiet: bool = False
    vehicles_per_sitl: int | None = None   # None: auto (1 for small fleets, else a process per core)
    restart_crashed: bool = False          # restart a vehicle process that dies, and re-form it
    successor: str = "hold"                # the leader lost: "hold" until `gcs leader set`; "next": the next leads
    resume: dict | None = None             # attach to the vehicles of a manager that died (fleet resume)
    zenoh_config: str | None = None        # a Zenoh config file for every session (auth, TLS, ACL)
    signing_key: str | None = None         # a MAVLink signing key file for every vehicle and agent
    agent_port_base: int = PAYLOAD_REMOTE_BASE  # agents on base+I: payload link (14540: API link; another: a proxy)
    first_instance: int = 0                # vehicles are instances first..first+N-1 (uav<first> leads)
    gcs_port: int = GCS_REMOTE_PORT        # where every vehicle's GCS link sends (PX4's -o 14550)
    gcs_mode: str | None = None            # each link's PX4 mavlink mode (None: procs.sitl_link_modes picks)
    api_mode: str | None = None
    law: str = "stt"                       # the followers' law (the leader's: registry.leader_law_name), or a
                                           # user law's FILE.py:ATTR (absolute) / module:ATTR (fleet/sim/user_law.py)
    agent_engine: str = "auto"             # "python": the built-in STT on the Python path too (AgentCore)
    sensors: str | None = None             # every vehicle's sensors profile (None: sitl's default, ideal)
    motor_tau_s: float | None = None       # every vehicle's rotor lag (None: sitl's default, 0)
    formed_tol_m: float = monitor.FORMED_M  # formup ends when every error is below this
    lockstep: bool = False                 # one simulation clock for the fleet (flightlink/lockstep.py)
    speed: float = 0.0                     # lockstep: x wall clock, 0 = max
    link_delay_ms: int = 1                 # lockstep: the modelled leader-sample-to-setpoint delay
    leader_mode: str = "scenario"          # "external": the leader to its operator once formed (external_leader.py)
    link: str = "mavlink"                  # the agents' link to their vehicles ("px4-zenoh": PX4's Zenoh interface)
    px4_zenoh: bool = True                 # the vehicles' PX4 Zenoh interface (sitl --px4-zenoh; a benchmark's off)


class Manager:
    def __init__(self, s: FleetSettings):
        self.s = s
        self.endpoint = s.zenoh or s.router_listen
        self.instances = [s.first_instance + i for i in range(s.drones)]
        self.vids = [keys.vid(i) for i in self.instances]
        self.signing_key = load_key(s.signing_key) if s.signing_key else None
        sc = s.scenario
        formation.assignment_solver()              # now, not at the first preset (see there)
        offsets = formation.follower_offsets(sc.offsets, s.drones - 1)
        self.fleet = FleetState.initial(self.vids, offsets)   # who leads, slots, lost, alarms: the one owner
        self.lift = formation.lift(sc.start, offsets, s.min_altitude_m)
        self.spawns = formation.spawn_points(sc.start, formation.enu_offsets(offsets, sc.frame, sc.yaw_rad))
        self.altitudes = formation.slot_altitudes(sc.start, offsets, self.lift)   # the first takeoff's
        self.children: list[procs.Child] = []
        self.agents = []
        self.sim: dict[str, SimStatus] = {}
        self.sim_heard: dict[str, tuple] = {}      # (sim_time_s, monotonic s when it came) of each one's latest
        self.alive: set[str] = set()
        self.phase = "starting"
        self.stop = threading.Event()
        self.t_fly: float | None = None
        self.router = self.session = self.desk = self.hub = self.supervisor = None
        self._entities = []
        self._latest: LatestStates | None = None
        self.clock = None                          # the lockstep clock (fleet/live/clock.py), or None
        self.keeper = None                         # external leader: its mission, kept (mission_keeper.py)

    # -- plumbing -----------------------------------------------------------------------------

    def say(self, text: str) -> None:
        if not self.s.quiet:
            print(text, flush=True)

    def _open_zenoh(self) -> None:
        if self.s.zenoh is None:
            try:
                self.router = open_router(self.s.router_listen, self.s.zenoh_config)
            except Exception as exc:
                raise FleetError(f"cannot start the Zenoh router on {self.s.router_listen}: "
                                 f"{str(exc).split(' at ')[0]} (is another fleet running? try --router)") from None
        try:
            self.session = open_client(self.endpoint, self.s.zenoh_config)
        except Exception as exc:
            raise FleetError(f"cannot reach the Zenoh router {self.endpoint}: {str(exc).split(' at ')[0]}") from None
        ses = self.session
        self._latest = LatestStates(ses, self.vids)
        self._entities += self._latest.subscribers
        self._entities += [
            ses.declare_subscriber(keys.SIM_STATUS_ALL, self._on_sim),
            ses.liveliness().declare_subscriber(keys.ALIVE_ALL, self._on_alive, history=True)]
        self.desk = OperatorDesk(self, ses)
        if self.s.lockstep:
            from fleet.live.clock import LockstepClock
            self.clock = LockstepClock(ses, self.vids, self.s.speed, self.s.link_delay_ms)

    # -- time: the wall clock, or the lockstep clock (fleet/live/timebase.py) ----------------------

    def now(self) -> float:
        return timebase.now(self.clock)

    def elapsed(self) -> float:
        return timebase.elapsed(self.clock)

    def pass_time(self, dt: float) -> None:
        live = [v for v in self.vids if v not in self.fleet.lost and keys.alive("agent", v) in self.alive]
        # meanwhile a lockstep fleet is on its way to the grant: reads only (OperatorDesk.serve)
        timebase.pass_time(self.clock, dt, lambda: self._serve_waiting(self.clock is None), live, lambda: self.states)
        if self.clock is not None:
            self.desk.serve()                # the fleet stands: what the operator changes, now

    def _serve_waiting(self, changes: bool = True) -> None:
        self.desk.serve(changes)
        if self.phase not in ("fly", "landing"):      # flying, the supervisor deals with a lost vehicle
            self._check_children()
        if self.stop.is_set() and self.phase != "landing":     # Ctrl-C while landing: land still
            raise KeyboardInterrupt

    @property
    def states(self) -> dict:
        """The latest VehicleState of every vehicle (fleet/live/latest_states.py)."""
        return self._latest.read() if self._latest is not None else {}

    def _on_sim(self, sample) -> None:
        try:
            st = SimStatus.decode(sample.payload.to_bytes())
        except WireError:
            return
        self.sim[st.vehicle] = st
        self.sim_heard[st.vehicle] = (st.sim_time_s, time.monotonic())    # one assignment: read as a pair

    def _on_alive(self, sample) -> None:
        key = str(sample.key_expr)
        if str(sample.kind).endswith("PUT"):
            self.alive.add(key)
        else:
            self.alive.discard(key)

    def call(self, vid: str, req: rq.AgentRequest, timeout: float = 5.0) -> AgentReply:
        """One typed request (flightlink/requests.py) to vid's agent; its reply, or FleetError."""
        return self.call_each({vid: req}, timeout)[vid]

    def call_each(self, reqs: dict, timeout: float = 5.0) -> dict:
        """{vid: request} sent at once (fleet/live/agent_calls.py); {vid: reply}, or FleetError."""
        return agent_calls.call_each(self.session, reqs, timeout)

    # -- start ----------------------------------------------------------------------------------

    def vehicles_per_sitl(self) -> int:
        return spawn.vehicles_per_sitl(self.s.drones, self.s.vehicles_per_sitl)

    def _spawn(self) -> None:
        spawn.start_vehicles(self)
        self.start_agents()

    def start_agents(self, vids=None) -> None:
        spawn.start_agents(self, vids)

    def _check_children(self) -> None:
        for c in self.children:
            if not c.alive():
                hint = f"; see {c.log_path}" if c.log_path else ""
                raise FleetError(f"{c.vehicle}: {c.role} exited with code {c.returncode}{hint}")

    def _wait(self, what: str, cond, timeout: float, on_clock: bool = True) -> None:
        """Until cond(), checked every 0.1 s of the fleet's time (lockstep: sim time, the fleet still
        while cond is read, so it holds at the same instant in every run); on_clock False: wall time."""
        clock = self.elapsed if on_clock else time.monotonic
        end = clock() + timeout
        while not cond():
            self._serve_waiting()
            if clock() > end:
                raise FleetError(f"timed out after {timeout:.0f} s waiting for {what}")
            if on_clock:
                self.pass_time(0.1)
            else:
                time.sleep(0.1)

    def _statuses(self) -> dict:
        return self.call_each({vid: rq.Status() for vid in self.vids}, timeout=2.0)

    # -- the flight -----------------------------------------------------------------------------

    def _write_fleet_json(self) -> None:
        """LOGDIR/fleet.json: what `fleet report` needs to know about the run."""
        if not self.s.log_dir:
            return
        sc = self.s.scenario
        doc = {"scenario": sc.name, "scenario_source": sc.source, "drones": self.s.drones, "leader": self.vids[0],
               "law": law_key(law_choices(self.s.law, "--law")[0]),
               "followers": {v: list(d) for v, d in self.fleet.slots.items()}, "lift_m": list(self.lift),
               "rate_hz": self.s.rate_hz, "started_unix_s": time.time(), "dt_s": 0.001,
               "lockstep": {"speed": "max" if self.s.speed <= 0 else self.s.speed,
                            "link_delay_ms": self.s.link_delay_ms} if self.s.lockstep else None,
               "leader_mode": self.s.leader_mode}
        (Path(self.s.log_dir) / "fleet.json").write_text(json.dumps(doc, indent=2) + "\n")

    def fly(self) -> None:
        s, sc = self.s, self.s.scenario
        self._write_fleet_json()
        self._open_zenoh()
        if s.resume:
            recovery.adopt(self, s.resume)
        else:
            self._spawn()
        procs.write_run_file(self.endpoint, recovery.run_info(self))
        self.phase = "connecting"
        self._wait("every vehicle's sitl and agent", lambda: all(
            keys.alive("sitl", v) in self.alive and keys.alive("agent", v) in self.alive for v in self.vids),
            s.ready_timeout_s, on_clock=False)
        if self.clock is not None:               # linked up before the clock runs: every run starts alike
            self._wait("every agent linked to its vehicle", lambda: all(
                timebase.linked(st) for st in self._statuses().values()), s.ready_timeout_s, on_clock=False)
        self._wait("telemetry from every vehicle", lambda: all(
            st.get("connected") and st.get("pos_enu_m") for st in self._statuses().values()), s.ready_timeout_s)
        gcpause.settle()                         # every agent is set up (flightlink/gc_freeze.py)
        external = s.leader_mode == "external"
        for i, vid in enumerate(self.vids):
            if i == 0:
                table = ext.leader_trajectory(sc) if external else sc.trajectory_table
                r = self.call(vid, rq.ConfigureLeader(table, sc.duration_s, self.lift, sc.yaw_rad,
                                                      0.0 if external else sc.yaw_rate_rad_s))
            else:
                r = self.call(vid, sc.follower_request(self.fleet.leader, self.fleet.slot(vid)))
            self._ok(r)
        self.phase = "takeoff"
        statuses = self._statuses()
        grounded = [i for i, vid in enumerate(self.vids) if not statuses[vid]["armed"] or
                    statuses[vid]["pos_enu_m"][2] < 0.3]     # resuming: those still in the air stay there
        self.say(f"fleet: {s.drones} vehicles up; taking off "
                  + ", ".join(f"{self.vids[i]} to {self.altitudes[i]:.1f} m" for i in grounded))
        for i in grounded:
            self._ok(self.call(self.vids[i], rq.Takeoff(self.altitudes[i])))
        self._wait("every vehicle to finish its takeoff", lambda: all(
            st["mode"] in ("AUTO.LOITER", "OFFBOARD") and abs(st["pos_enu_m"][2] - self.altitudes[i]) < 0.25
            for i, st in enumerate(self._statuses().values()) if i in grounded), 30.0)
        self.phase = "formup"
        for vid in self.vids:
            self._ok(self.call(vid, rq.Formup()))
        self.say("fleet: forming up")
        self._wait(f"the formation to converge ({s.formed_tol_m * 100:g} cm)", self.formed, s.formup_timeout_s)
        for vid in self.vids:
            self._ok(self.call(vid, rq.Release() if external and vid == self.fleet.leader else rq.Fly()))
        self.phase, self.t_fly = "fly", self.elapsed()
        gcpause.settle()                         # and what takeoff and form-up made
        self.say(f"fleet: flying {'around the external leader' if external else sc.name}"
                 + (f" for {s.duration_s:g} s" if s.duration_s else " (Ctrl-C to land)"))
        if external:
            self.say(ext.handover_line(self.fleet.leader, keys.instance_of(self.fleet.leader), s.gcs_port))
            self.keeper = MissionKeeper(self)         # the operator's mission, for a successor
        next_line, next_check = time.monotonic(), self.elapsed()
        self.supervisor = recovery.Supervisor(self)
        while not self.stop.is_set():
            self.desk.serve()
            self.supervisor.watch()
            if self.elapsed() >= next_check:
                next_check = self.elapsed() + 0.2
                why = monitor.divergence(self.states, self.fleet)
                if why is not None:
                    raise FleetError(why)
                separation.watch_separation(self)
                if external and (why := ext.landing_reason(self.states.get(self.fleet.leader), self.fleet.slots)):
                    self.say(f"fleet: {why}; the followers land beside it")
                    break
            if s.duration_s is not None and self.elapsed() - self.t_fly >= s.duration_s - 1e-9:
                break
            if time.monotonic() >= next_line:
                next_line += 1.0
                self.say(monitor.status_line(self))
            self.pass_time(self._fly_step(s.duration_s))

    def _fly_step(self, duration_s: float | None) -> float:
        """How long the fly loop lets pass between looks: 50 ms; in lockstep 0.2 s (its checks' period:
        the fleet runs ahead between looks, the longer the faster) or what is left of --duration."""
        if self.clock is None:
            return 0.05
        left = math.inf if duration_s is None else duration_s - (self.elapsed() - self.t_fly)
        return max(0.01, min(0.2, left))

    def _ok(self, reply: dict) -> None:
        if not reply.get("ok"):
            raise FleetError(reply.get("error") or "an agent refused")

    def formed(self, vids=None) -> bool:
        """vids (default: every follower, and the leader at the trajectory's start) within formed_tol_m."""
        states, now, tol = self.states, self.now(), self.s.formed_tol_m
        if vids is not None:
            return monitor.formed(states, vids, now, tol)
        start = tuple(a + b for a, b in zip(self.s.scenario.start, self.lift))
        return monitor.formed(states, self.fleet.followers, now, tol) and \
            monitor.leader_at(states, self.fleet.leader, start, tol)

    def status(self) -> dict:
        return monitor.status(self)

    def land_all(self) -> None:
        self.phase = "landing"
        for vid in self.vids:            # freeze the formation first: followers stop tracking the leader
            try:
                self.call(vid, rq.Hold(), timeout=3.0)
            except FleetError:
                pass
        for vid in self.vids:
            try:
                self.call(vid, rq.Land(), timeout=3.0)
            except FleetError:
                pass
        end = self.elapsed() + 30.0
        while self.elapsed() < end and any(st.armed for v, st in self.states.items()
                                           if v in self.vids and v not in self.fleet.lost):
            if not any(c.alive() for c in self.children if c.role == "sitl"):
                break
            try:
                self.pass_time(0.2)
            except (FleetError, KeyboardInterrupt):
                break

    # -- run --------------------------------------------------------------------------------------

    def run(self, install_signals: bool = True) -> int:
        if install_signals:                      # only the main thread may (a benchmark runs us in another)
            signal.signal(signal.SIGTERM, lambda *a: self.stop.set())
            signal.signal(signal.SIGINT, lambda *a: self.stop.set())
        code, error = 0, None
        try:
            procs.write_run_file(self.endpoint, {"pid": os.getpid(), "endpoint": self.endpoint})
            self.fly()
            if self.fleet.lost:
                error = FleetError("lost during the flight: " + "; ".join(f"{v} ({why})" for v, why in self.fleet.lost.items()))
                code = 1
        except KeyboardInterrupt:
            pass
        except FleetError as exc:
            code, error = 1, exc
        finally:
            try:
                if self.session is not None and self.phase not in ("starting", "connecting"):
                    self.land_all()
            finally:
                self.shutdown()
        if error is not None:
            raise error
        self.say("fleet: landed, every process stopped")
        return code

    def shutdown(self) -> None:
        if self.keeper is not None:
            self.keeper.close()
        if self.clock is not None:
            self.clock.close()
        if self.desk is not None:
            self.desk.close()
        if self.hub is not None:
            self.hub.close()
        procs.stop_all(self.children)
        undeclare_all(self._entities)
        close_all((self.session, self.router))
        if self.s.log_dir:                  # every agent's ULog closed: one MCAP of them all
            export_mcap(Path(self.s.log_dir), self.say)
        procs.remove_run_file(self.endpoint, os.getpid())
