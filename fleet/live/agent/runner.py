"""One agent's loop: telemetry in -> state out over Zenoh -> the law -> SET_ATTITUDE_TARGET.

Setpoints are computed the moment fresh information arrives: the leader on its own telemetry, a
follower on each leader state (its own state brought to the present), so the delay from the
leader's sample to the follower's setpoint is the transport alone. `fleet/<vid>/agent` takes the
manager's operations. Many agents share one hub thread (hub.py), in the manager or in a process of
their own (`fleet agent --vehicle I,J,...`).
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from fleet.live.agent import operations, replies
from fleet.live.agent.core import AgentCore
from fleet.live.agent.estimate import own_now
from fleet.live.agent.hub import AgentHub
from fleet.live.agent.latency import LatencyLog
from fleet.live.agent.mavlink_io import ACK_TIMEOUT_S, NAN, RECEIVE_BATCH, TELEMETRY_READER, VehicleLink
from fleet.live.agent.native.follower import FastFollower
from fleet.live.agent.setpoint import attitude_target
from fleet.live.agent.ulog_log import AgentLog
from fleet.live.agent.zenoh_io import LEADER_GONE, AgentBus
from flightcore.laws.stt_dob import DobGains
from flightcore.vehicle_params import MAX_THRUST_N, ModelParams
from flightlink import requests as rq
from flightlink.keys import vid as vid_of
from flightlink.ports import PAYLOAD_REMOTE_BASE
from flightlink.replies import AgentMetricsReply, AgentReply, AgentStatusReply
from flightlink.requests import RequestError, decode_agent_request
from flightlink.wire import WireError, decode_json_object, encode_json, encode_state


class Agent:
    def __init__(self, instance: int, session, rate_hz: float = 100.0, log_dir: str | None = None,
                 model: ModelParams | None = None, hub: "AgentHub | None" = None,
                 signing_key: bytes | None = None, port_base: int = PAYLOAD_REMOTE_BASE, law="stt",
                 motor_tau_s: float = 0.0, lockstep: bool = False, law_params=None, engine="auto",
                 sensors: str | None = None, link: str = "mavlink"):
        """signing_key: the vehicle's MAVLink signing key (sitl.mav.signing.load_key), or None;
        port_base: the agent listens on port_base+I (the vehicle's payload link sends to 14030+I, its API
        link to 14540+I; another base: a proxy sits in between);
        law: the followers' law (a registry name, or a user law with its law_params, AgentCore; engine
        "python": no C); motor_tau_s: the vehicle's rotor lag, which stt-dob's observer models
        (DobGains.actuator_tau_s); lockstep: answer every frame on the fleet's lockstep clock;
        sensors: the vehicle's sensors profile (None, "ideal": the truth); link: "mavlink" (the
        vehicle's payload link, mavlink_io.py) or "px4-zenoh" (PX4's Zenoh interface, px4zenoh_io.py)."""
        self.instance, self.vid = instance, vid_of(instance)
        self.core = AgentCore(self.vid, model=model or ModelParams(), law=law,
                              dob=DobGains(actuator_tau_s=motor_tau_s), law_params=law_params or {},
                              engine_choice=engine)
        if link == "px4-zenoh":
            from fleet.live.agent.px4zenoh_io import Px4ZenohLink
            self.link = Px4ZenohLink(instance, session, self.core.c.gravity, lockstep=lockstep)
        else:
            tlog = Path(log_dir) / f"{self.vid}.tlog" if log_dir else None
            self.link = VehicleLink(instance, rate_hz, self.core.c.gravity, tlog_path=tlog, signing_key=signing_key,
                                    port_base=port_base)
        self.core.accel_noisy = sensors not in (None, "ideal")   # not differenced into a leader's jerk
        self.hub = hub or AgentHub()
        self.bus = AgentBus(session, self.vid, self.hub.feeds_for(session), on_query=lambda: self.hub.asked(self),
                            lockstep=lockstep)
        self.bus.owner = self
        self.log = AgentLog(Path(log_dir), self) if log_dir else None    # uav<I>.csv and .ulg, from the same rows
        self.seq = 0
        self.held_for_leader = False
        self.bad_payloads = 0
        self.failures = 0
        self.max_thrust_n = MAX_THRUST_N
        self.events: list[str] = []
        self.latencies_ms = LatencyLog()                     # leader sample -> setpoint, for benchmarks
        self.cost_ns = [0, 0, 0, 0]      # AGENT_COST_KEYS: law, MAVLink in, MAVLink out, Zenoh state out
        self.lockstep = None
        if lockstep:
            from fleet.live.agent.lockstep import AgentLockstep
            self.link.sim_clock = True
            self.lockstep = AgentLockstep(self, session)
        # a follower's steady cycle in C where it can run: unsigned, the C reader, no logs, not in lockstep
        steady_in_c = self.core.native_follow is not None and self.link._poll_in_c and \
            self.link._setpoints is not None and self.log is None and self.lockstep is None
        self.fast = FastFollower(self, TELEMETRY_READER) if steady_in_c else None
        self.hub.add(self)

    def now(self) -> float:
        """The agent's clock: the wall clock, or in lockstep the instant of the frame it answered last."""
        return time.time() if self.lockstep is None else self.lockstep.now_s

    def close(self) -> None:
        if self.lockstep is not None:
            self.lockstep.close()
        self.bus.close()
        self.link.close()
        if self.log:
            self.log.close()

    # -- events (called by the hub's thread) ------------------------------------------------------

    def serve_queries(self) -> None:
        query = self.bus.next_query()
        if query is None:
            return
        fast = self.fast
        if fast is not None:                  # Python answers with the agent's objects current, and the
            fast.leave()                      # hub turns while it waits for an ACK: not in C meanwhile
            fast.holds += 1
        try:
            while query is not None:
                self._answer(query)
                query = self.bus.next_query()
        finally:
            if fast is not None:
                fast.holds -= 1
                fast.enter(self.now())

    def on_telemetry(self, now: float) -> None:
        core, fast = self.core, self.fast
        if fast is not None and fast.active and core.leader_fresh(now) and not core.leader_stale(now):
            now_rx = self.link.wall_clock()
            if fast.telemetry(now_rx):        # read, and the state published, in C
                return
            estimates = [core.own] if fast.c.new_own else []     # left: the rest is Python's (as _poll_c)
            for data, addr, frames in fast.rest():
                self.link._datagram(data, addr, frames, now_rx, estimates)
            if fast.c.datagrams == RECEIVE_BATCH:            # a full batch: more may wait
                estimates += self.link.poll()
        else:
            if fast is not None:
                fast.leave()
            t0 = time.perf_counter_ns()
            estimates = self.link.poll()
            self.cost_ns[1] += time.perf_counter_ns() - t0
        if self.lockstep is not None:
            if estimates:
                self.lockstep.on_estimates(estimates)
            return
        if estimates:                         # after a burst only the newest sample matters
            # the hub's round began before these reads: what is computed now is for the instant they
            # were read, or a sample heard meanwhile would be flown for a moment before it was taken
            now = max(now, self.link.wall_clock())
            core.own = estimates[-1]
            self.learn_vehicle()
            if self.log:
                self.log.telemetry(estimates)
            # a follower flies on its leader's samples (on_leader); while they are late it goes on at
            # its own telemetry's rate, the leader extrapolated (core.command), never open loop
            if core.role == "leader" or core.phase == "hold" or (core.role == "follower" and core.phase != "idle"
                                                                 and core.leader_stale(now)):
                self.send_setpoint(now)
            self.publish(core.own)
        if fast is not None:
            fast.enter(now)

    def on_leader(self, now: float, batch: list | None = None) -> None:
        """batch: where a follower served in C goes for the hub's one call (FollowerBatch), else sent here."""
        core, fast = self.core, self.fast
        if self.lockstep is not None:
            inbox, items = self.bus.leader_inbox, []
            while inbox:                     # popleft: a Zenoh thread may append meanwhile
                items.append(inbox.popleft())
            self.lockstep.on_leader_items(items)
            return
        fresh = False
        while self.bus.leader_inbox:
            item = self.bus.leader_inbox.popleft()      # decoded once per process (LeaderFeeds)
            if item is LEADER_GONE:
                core.on_leader_lost(now)
            elif isinstance(item, WireError):
                self.bad_payloads += 1
            elif core.on_leader_state(item, now):
                fresh = True
        if fresh and core.role == "follower" and core.phase in ("formup", "fly"):
            if batch is not None and fast is not None and fast.active:
                batch.append(self)
                return
            if fast is not None:
                fast.leave()
            self.send_setpoint(now)          # at once, with the newest leader sample
        if fast is not None:
            fast.enter(now)

    def on_timer(self, now: float) -> None:
        if self.lockstep is not None:        # on the frames' clock once the clock runs (fleet/live/agent/lockstep.py)
            if not self.lockstep.counters["frames_answered"]:
                self.link.housekeeping()     # before: link up on the wall clock (the fleet waits for it)
            if self.bus.leader_inbox:        # never needed, never harmful: nothing waits in an inbox
                self.on_leader(now)
            self.lockstep.on_timer()
            return
        fast = self.fast
        if fast is not None and fast.active:
            if self.core.leader_fresh(now) and not self.link.heartbeat_due():
                return                       # nothing to do: it stays in C
            fast.leave()
        self.watch_leader(now)
        self.link.housekeeping()
        if fast is not None:
            fast.enter(now)

    def learn_vehicle(self) -> None:
        thr = self.link.params.get("SIM_THR_MAX_N")
        if thr and thr > 0:
            self.max_thrust_n = thr

    def watch_leader(self, now: float) -> None:
        core = self.core
        if core.role != "follower" or core.own is None:
            return
        if core.phase in ("formup", "fly") and not core.leader_fresh(now):
            core.hold_here()
            self.held_for_leader = True
            self.events.append("leader lost: holding")
        elif self.held_for_leader and core.leader_fresh(now):
            self.held_for_leader = False
            core.leader_back(now)
            self.events.append("leader back: re-forming")
        if core.track_phase(now):
            self.events.append("re-formed: flying")

    def send_setpoint(self, now: float, time_boot_ms: int | None = None) -> int | None:
        """The law's setpoint for now, sent; its time_boot_ms (the vehicle's instant it is for), or None."""
        t0 = time.perf_counter_ns()
        cmd = self.core.command(now)
        t1 = time.perf_counter_ns()
        self.cost_ns[0] += t1 - t0
        if (fault := self.core.new_law_fault()) is not None:      # this follower holds, the rest fly on
            self.events.append(f"law fault: holding: {fault}"[:200])
            print(f"fleet: {self.vid}: {fault}; holding", file=sys.stderr, flush=True)
        if cmd is None:
            if self.log and self.core.phase == "external":
                self._log_measured(now)
            return None
        target = attitude_target(cmd, self.max_thrust_n, self.core.last_frd)
        if self.core.last_latency_s is not None:
            self.latencies_ms.append(self.core.last_latency_s * 1000.0)
        own = self.core.own
        time_usec = None
        if time_boot_ms is None and self.lockstep is not None:
            time_boot_ms = self.lockstep.apply_ms
        elif time_boot_ms is None:            # the vehicle's instant of law_t (stamp_at(now)): MAVLink's
            t = own.sim_time_s + self.core.law_t - own.stamp_unix_s      # time_boot_ms has the ms, PX4's
            time_boot_ms, time_usec = int(t * 1000), int(t * 1e6)       # timestamp the us
        t2 = time.perf_counter_ns()
        self.link.attitude_target(target, time_boot_ms, time_usec)
        self.cost_ns[2] += time.perf_counter_ns() - t2
        if self.log:
            self._log(now, cmd)
        return time_boot_ms

    def _log(self, now: float, cmd) -> None:
        core = self.core
        tau = core.own.tau_at(now)
        chi, _ = own_now(core.own, tau, cmd.jerk_cmd)
        sim = core.own.sim_time_s + tau
        mission = sim - core.mission_t0_sim if core.mission_t0_sim is not None else NAN
        d = core.current_offset(core.vehicle_now(now)).pos if core.role == "follower" else (NAN, NAN, NAN)
        if core.role == "follower" and core.frame == "heading":    # the log's d is ENU: the one flown last
            d = core.last_offset_enu or (NAN, NAN, NAN)
        lat = core.last_latency_s * 1000 if core.last_latency_s is not None else NAN
        _write_row(self, now, sim, mission, chi, cmd.attitude.angles, cmd.u1, core.last_reference_pos, cmd.e1, d, lat)

    def _log_measured(self, now: float) -> None:
        """An external leader's row: what it flies, measured (no setpoint: NaN; its reference is itself)."""
        own, nan3 = self.core.own, (NAN, NAN, NAN)
        _write_row(self, now, own.sim_time_s, NAN, own.chi, nan3, NAN, (own.chi[0], own.chi[2], own.chi[4]),
                   (0.0, 0.0, 0.0), nan3, NAN)

    def publish_bytes(self, state: bytes) -> None:
        t0 = time.perf_counter_ns()
        self.bus.publish(state)
        self.cost_ns[3] += time.perf_counter_ns() - t0

    def publish(self, est) -> None:
        core = self.core
        cmd = core.last_command
        zero, err = (0.0, 0.0, 0.0), None
        if core.role == "follower" and core.last_error_m is not None and core.phase in ("formup", "fly"):
            err = math.sqrt(sum(e * e for e in core.last_error_m))
        offset = core.current_offset(est.stamp_unix_s).pos if core.role == "follower" else None
        c = est.chi
        if core.phase == "external":          # no law flies it: jerk and snap from what it measures
            jerk, snap = core.measured_derivatives(est)
        else:
            jerk, snap = (cmd.jerk_cmd, cmd.snap_cmd) if cmd else (zero, zero)
        self.seq += 1
        t0 = time.perf_counter_ns()
        self.bus.publish(encode_state(        # a VehicleState's bytes (flightlink/wire.py)
            self.vid, self.seq, est.stamp_unix_s, est.sim_time_s, (c[0], c[2], c[4]), (c[1], c[3], c[5]), est.acc,
            jerk, snap, (c[6], c[8], c[10]), est.rates_flu,
            self.link.armed, self.link.mode, core.role, offset, err, core.last_reference_pos))
        self.cost_ns[3] += time.perf_counter_ns() - t0

    # -- MAVLink commands, waiting for their ACK while the loop keeps running ------------------

    def _iterate_until(self, done, seconds: float) -> bool:
        """Run the hub (every agent keeps flying meanwhile) until done() or `seconds` have passed."""
        end = time.monotonic() + seconds
        while not done() and time.monotonic() < end:
            self.hub.iterate(0.01)
        return done()

    def send_command(self, command: int, *params) -> int | None:
        for attempt in range(4):                       # like MAVSDK: resend every 0.5 s
            self.link.command_long(command, *params)   # (which forgets an older ACK of this command)
            if self._iterate_until(lambda: command in self.link.acks, ACK_TIMEOUT_S / 4):
                return self.link.acks[command]
        return None

    def await_home(self) -> bool:
        """The vehicle's home altitude, asked for at link-up, is known, or comes within the link's
        home_wait_s (asked again): a takeoff requested before the answer came flew to MIS_TAKEOFF_ALT
        instead."""
        if self.link.home_alt_m is None:
            self.link.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
            self._iterate_until(lambda: self.link.home_alt_m is not None, self.link.home_wait_s)
        return self.link.home_alt_m is not None

    def set_mode(self, main: int, sub: int = 0) -> int | None:
        return self.send_command(mavlink.MAV_CMD_DO_SET_MODE, 1, main, sub)

    # -- control operations -----------------------------------------------------------------------

    def _answer(self, query) -> None:
        try:
            req = decode_agent_request(decode_json_object(query.payload.to_bytes() if query.payload else b"{}"))
            reply = self._operate(req)
        except (WireError, RequestError) as exc:
            reply = {"ok": False, "error": f"bad request: {exc}"}
        except Exception as exc:          # whatever the request, the agent keeps flying
            reply = {"ok": False, "error": f"bad request ({type(exc).__name__})"}
        try:
            query.reply(query.key_expr, encode_json(reply))
        except Exception:
            pass

    def _operate(self, req: rq.AgentRequest) -> AgentReply:
        reply = operations.operate(self, req)
        if self.lockstep is not None:
            # what a held frame waits on may have changed (a follower made the leader needs no leader
            # state; a new leader's states may be in): nothing else would look again, since the vehicle
            # sends no frame until this one is answered, and the fleet would stand still for good
            self.lockstep.drive()
        return reply

    def metrics(self, latencies_since: int | None) -> AgentMetricsReply:
        return replies.metrics(self, latencies_since)

    def status(self) -> AgentStatusReply:
        return replies.status(self)


def _write_row(agent, now: float, sim, mission, chi, attitude, u1, reference, error, offset, latency_ms) -> None:
    """One row of an agent's CSV (flightlink/logs.py CSV_COLUMNS), in their order."""
    core = agent.core
    wall = now if agent.lockstep is None else time.time()     # lockstep's now is sim time
    agent.log.writerow([f"{wall:.6f}", f"{sim:.6f}", f"{mission:.6f}", core.phase, core.role]
                       + [f"{v:.7g}" for v in chi] + [f"{v:.7g}" for v in attitude] + [f"{u1:.6g}"]
                       + [f"{v:.7g}" for v in reference] + [f"{v:.6g}" for v in error]
                       + [f"{v:.6g}" for v in offset] + [f"{latency_ms:.4f}"])
