"""A live 3-drone fleet under hostile input for 15 s (FUZZ_SECONDS=60 makes it a minute; the test
marked `long` always runs a minute): random and mutated MAVLink at every vehicle port (each vehicle's
GCS 18570+I, API 14580+I and payload 14280+I link, where its agent flies, as `fleet status` lists them) and malformed payloads on every
Zenoh key the fleet reads (states, wind, sim status, the agents', offsets', formation and status
queryables).

The fleet is the test's own (`detached_fleet`: its own instance block, router, GCS port); nothing
outside it is sent to, looked up or stopped. The window lasts FUZZ_SECONDS of wall time, but no
figure is judged against the wall clock (the real-time factor is printed, not checked), so a slow
or freezing host cannot fail it. Throughout the window and afterwards:

* every process the fleet recorded before the window is still alive (by pid, never a host-wide search);
* every vehicle's own state stream says OFFBOARD and armed at every sample, each follower within
  0.2 m of its slot at every sample, and `gcs status` agrees afterwards;
* each vehicle's sim time advanced between every two of its 1 Hz sim statuses;
* each vehicle obeyed its agent's setpoints and nothing else: accepted per simulated second is
  95-105 % of what its agent sent per simulated second (the counters on both sides must grow: one
  that does not fails);
* the fuzz reached every vehicle (its bad-datagram, rejected-setpoint and rejected-wind counters
  grew) and every agent (it answered fuzzed requests; a follower counted the malformed leader
  states), nothing malformed was answered "ok", no wind command was accepted and no exception was
  logged.

Only malformed input is sent. A well-formed message that the fleet would obey (a forged leader
state, a valid wind pulse, a supported MAVLink command for one of the vehicles) is an attack, not
bad input, and is never generated: a mutated state that still decodes (the leader's template
replayed, stale) is redrawn. Where the only flaw is the schema field, the content is read-only (a
status query, a wind "clear"), so an acceptance shows and harms nothing.

The input is drawn from a fixed seed (DEFAULT_SEED), so every run sends the same sequence of
kinds and mutations (the state payloads carry the leader's state of the moment); FUZZ_SEED=<n>
draws another one. The seed is printed and named in every failure with the command that replays it."""
import json
import os
import random
import re
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pytest

from flightlink.ports import API_LOCAL_BASE, API_REMOTE_BASE, GCS_LOCAL_BASE, PAYLOAD_LOCAL_BASE, PAYLOAD_REMOTE_BASE
from fuzzing.mavlink_inputs import MavFuzzer
from fuzzing.probes import _agent_statuses, _cli, _converged, _json_of, _log_text, _state_template
from fuzzing.verdicts import (
    FORMATION_ERROR_MAX_M,
    _exceptions,
    agent_reach_problems,
    counter_deltas,
    state_problems,
    vehicle_problems,
)
from fuzzing.zenoh_fuzz import ZenohFuzz
from harness import FleetProcesses, pid_alive

# 1,600 malformed datagrams a second and a Zenoh flood: no neighbour's figures moved by it
pytestmark = pytest.mark.exclusive

N = 3
DEFAULT_SEED = 18_2024          # fixed: a run replays the last one unless FUZZ_SEED says otherwise
DEFAULT_SECONDS = 15.0
LONG_SECONDS = 60.0
MAV_RATE_HZ = 1600          # datagrams per second, all six ports together


# -- helpers ----------------------------------------------------------------------------------------

def fuzz_seed() -> int:
    return int(os.environ.get("FUZZ_SEED") or DEFAULT_SEED)


def replay_hint(seed: int, seconds: float, test: str, long: bool = False) -> str:
    env = f"FUZZ_SEED={seed}" + ("" if long else f" FUZZ_SECONDS={seconds:g}")
    return f"seed {seed}; replay: {env} pytest -s{' -m long' if long else ''} 'tests/integration/test_fuzz_fleet.py::{test}'"


# -- the fleet ----------------------------------------------------------------------------------------

@dataclass
class FuzzedFleet:
    """The test's own fleet, as `fleet status` describes it (leader first)."""

    env: dict
    ep: str
    logs: Path
    vids: list                  # leader first
    sysids: dict                # vid -> MAVLink system id
    mav_ports: list             # (vid, sysid, link, UDP port) of every vehicle link
    processes: FleetProcesses   # every pid the fleet recorded
    roles: dict                 # pid -> "manager/router/agent" or "sitl uav<I>"

    @property
    def leader(self) -> str:
        return self.vids[0]


@pytest.fixture
def fleet(detached_fleet, cli_env, tmp_path):
    ep = detached_fleet(drones=N)
    ports = detached_fleet.ports
    st = _json_of(_cli(cli_env, "fleet", "status", "--json", "--zenoh", ep))
    expected = [ports.vid(k) for k in range(N)]
    assert sorted(st["vehicles"]) == sorted(expected) and st["leader"] == expected[0], \
        f"the fleet is not on this test's instance block {expected}: {sorted(st['vehicles'])}, leader {st['leader']}"
    sysids, mav_ports = {}, []
    for vid in expected:
        v = st["vehicles"][vid]
        sysids[vid] = v["sysid"]
        inst = int(vid[3:])
        want = {"gcs": [GCS_LOCAL_BASE + inst, ports.gcs_port], "api": [API_LOCAL_BASE + inst, API_REMOTE_BASE + inst],
                "payload": [PAYLOAD_LOCAL_BASE + inst, PAYLOAD_REMOTE_BASE + inst]}
        assert v["sysid"] == inst + 1 and {k: v["ports"][k] for k in want} == want, \
            f"{vid}: system id {v['sysid']}, ports {v['ports']} (expected {inst + 1}, {want})"
        for link in ("gcs", "api", "payload"):      # the payload link: the agent's
            mav_ports.append((vid, v["sysid"], link, v["ports"][link][0]))
    roles = {}
    for p in st["processes"]:
        roles.setdefault(p["pid"], set()).add(p["role"] + (f" {p['vehicle']}" if p["role"] == "sitl" else ""))
    detached_fleet.processes.record(st)
    return FuzzedFleet(cli_env, ep, tmp_path, expected, sysids, mav_ports, detached_fleet.processes,
                       {pid: "/".join(sorted(r)) for pid, r in roles.items()})


# -- the run ---------------------------------------------------------------------------------------------

def run_fuzz(fleet: FuzzedFleet, seconds: float, test_name: str, long: bool = False) -> None:
    from flightlink.wire import SimStatus, VehicleState, WireError
    from flightlink.zsession import open_client

    env, ep, logs, vids, leader = fleet.env, fleet.ep, fleet.logs, fleet.vids, fleet.leader
    seed = fuzz_seed()
    hint = replay_hint(seed, seconds, test_name, long)
    print(f"\nfuzz: {hint}")
    print(f"fuzz: {seconds:g} s, router {ep}, vehicles {vids} (sysids {[fleet.sysids[v] for v in vids]}), "
          f"ports {[(vid, link, port) for vid, _, link, port in fleet.mav_ports]}")
    _converged(env, ep, vids)
    logs_before = _log_text(logs)

    session = open_client(ep)
    sim = {v: [] for v in vids}                   # (monotonic, SimStatus)
    states = {v: [] for v in vids}                # (monotonic, VehicleState)
    stop = threading.Event()
    fuzz = None

    def genuine(sample, suffix):
        """(vid, payload) of a sample the fleet sent on fleet/<vid>/<suffix>, or None (ours, or not)."""
        raw = sample.payload.to_bytes()
        if fuzz is not None and fuzz.mine(raw):
            return None
        key = str(sample.key_expr)
        vid = key[len("fleet/"):-len(suffix) - 1]
        return (vid, raw) if vid in sim and key == f"fleet/{vid}/{suffix}" else None

    def on_sim(sample):
        got = genuine(sample, "sim/status")
        if got is None:
            return
        try:
            s = SimStatus.decode(got[1])
        except (WireError, ArithmeticError, RecursionError, ValueError):
            return
        if s.vehicle == got[0]:
            sim[got[0]].append((time.monotonic(), s))

    def on_state(sample):
        got = genuine(sample, "state")
        if got is None:
            return
        try:
            s = VehicleState.decode(got[1])
        except (WireError, ArithmeticError, RecursionError, ValueError):
            return
        if s.vehicle == got[0]:
            states[got[0]].append((time.monotonic(), s))

    sim_sub = session.declare_subscriber("fleet/*/sim/status", on_sim)
    state_sub = None
    try:
        template = _state_template(session, leader)
        fuzz = ZenohFuzz(session, seed, template, stop, vids)
        state_sub = session.declare_subscriber("fleet/*/state", on_state)
        time.sleep(1.2)                           # a first sim status of each vehicle, before the window
        threads = [threading.Thread(target=fuzz.puts, daemon=True), threading.Thread(target=fuzz.queries, daemon=True)]
        watched = set(fleet.processes.record())
        alive_before = {pid for pid in watched if pid_alive(pid)}
        agents_before = _agent_statuses(session, vids)
        rng = random.Random(seed)
        mav = MavFuzzer(rng, fleet.sysids.values())
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setblocking(False)
        targets = [(sysid, port) for _, sysid, _, port in fleet.mav_ports]
        mav_sent = Counter()
        mav_bytes = 0
        mav_replies = 0
        mav_errors = Counter()
        t0 = time.monotonic()
        for t in threads:
            t.start()
        tick, per_tick = 0.005, max(1, round(MAV_RATE_HZ * 0.005))
        next_t = t0
        k = 0
        while time.monotonic() - t0 < seconds:
            for _ in range(per_tick):
                sysid, port = targets[k % len(targets)]
                k += 1
                kind, data = mav.datagram(sysid)
                try:
                    sock.sendto(data, ("127.0.0.1", port))
                    mav_sent[kind] += 1
                    mav_bytes += len(data)
                except OSError as exc:
                    mav_errors[type(exc).__name__] += 1
            while True:                           # what the vehicles answer us (ACKs, streams once a "peer")
                try:
                    sock.recv(65536)
                    mav_replies += 1
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
            next_t += tick
            time.sleep(max(0.0, next_t - time.monotonic()))
        t1 = time.monotonic()
        stop.set()
        for t in threads:
            t.join(10)
        sock.close()
        wall = t1 - t0

        # -- what happened ------------------------------------------------------------------------------
        problems = []
        for t in threads:
            if t.is_alive():
                problems.append(f"fuzz thread {t.name} still blocked 10 s after the window")
        for pid in sorted(alive_before):
            if not pid_alive(pid):
                problems.append(f"pid {pid} ({fleet.roles.get(pid, 'a child in the run file')}) died")
        r = _cli(env, "gcs", "status", "--json", "--zenoh", ep)
        after = json.loads(r.stdout)["vehicles"] if r.returncode == 0 else None
        if after is None:
            problems.append(f"gcs status failed after the fuzz: {r.stderr.strip()}")
        else:
            for vid in vids:
                v = after.get(vid)
                if v is None:
                    problems.append(f"{vid}: missing from gcs status")
                    continue
                if v["mode"] != "OFFBOARD" or v["armed"] is not True:
                    problems.append(f"{vid}: mode {v['mode']}, armed {v['armed']} (expected OFFBOARD, armed)")
                if not v["link"]["healthy"]:
                    problems.append(f"{vid}: link not healthy: {v['link']}")
                if vid != leader:
                    e = v["formation_error_m"]
                    if e is None or not e < FORMATION_ERROR_MAX_M:
                        problems.append(f"{vid}: formation error {e} m (expected < {FORMATION_ERROR_MAX_M} m)")
        agents_after = _agent_statuses(session, vids)
        for vid in vids:                          # each agent still answers a well-formed request
            a = agents_after.get(vid)
            if a is None or a.get("ok") is not True:
                problems.append(f"{vid}: its agent does not answer a status request after the fuzz: {a}")
            elif vid != leader and (a.get("role"), a.get("leader")) != ("follower", leader):
                problems.append(f"{vid}: its agent is now {a.get('role')!r} following {a.get('leader')!r}")
            elif vid == leader and a.get("role") != "leader":
                problems.append(f"{vid} (the leader): its agent's role is now {a.get('role')!r}")

        figures = []
        for vid in vids:
            window = [s for w, s in sim[vid] if t0 <= w <= t1]
            p, line = vehicle_problems(vid, window, agents_before.get(vid), agents_after.get(vid))
            problems += p
            figures.append(line)
            if len(window) >= 2:
                print(f"fuzz: {vid} counters over the window: "
                      + ", ".join(f"{k} +{v}" for k, v in sorted(counter_deltas(window[0], window[-1]).items()) if v))
            p, line = state_problems(vid, leader, [s for w, s in states[vid] if t0 <= w <= t1])
            problems += p
            figures.append(line)
            problems += agent_reach_problems(vid, leader, agents_before.get(vid), agents_after.get(vid),
                                             fuzz.replies_by_key)

        if fuzz.accepted:
            problems.append(f"{len(fuzz.accepted)} malformed request(s) answered ok: true, e.g.\n    "
                            + "\n    ".join(fuzz.accepted[:8]))
        for name, text in _log_text(logs).items():
            new = text[len(logs_before.get(name, "")):]
            if re.search(r"Traceback|Exception (in|ignored)|panicked|internal error", new):
                problems.append(f"{name}: exceptions logged during the fuzz:\n      " + "\n      ".join(_exceptions(new)))

        total_mav = sum(mav_sent.values())
        print(f"fuzz: MAVLink {total_mav} datagrams ({total_mav / wall:.0f}/s, {mav_bytes / 1e6:.1f} MB) to "
              f"{len(targets)} ports in {wall:.1f} s; {mav_replies} datagrams answered; "
              f"{mav.filtered} obeyable random frames redrawn; send errors {dict(mav_errors)}")
        print("fuzz: MAVLink by kind: " + ", ".join(f"{k} {v}" for k, v in sorted(mav_sent.items())))
        print("fuzz: Zenoh sent: " + ", ".join(f"{k} {v}" for k, v in sorted(fuzz.sent.items())))
        print(f"fuzz: Zenoh query replies {dict(fuzz.replies)}, unanswered {dict(fuzz.unanswered)}, "
              f"accepted {len(fuzz.accepted)}, client errors {len(fuzz.errors)} {fuzz.errors[:3]}")
        print("fuzz: over the window: " + "; ".join(figures))
        if after is not None:
            print("fuzz: after: " + ", ".join(
                f"{vid} {v['mode']} armed={v['armed']} err={v['formation_error_m']}" for vid, v in after.items()))
        assert not problems, (f"the fleet did not survive the fuzz ({hint}):\n  - " + "\n  - ".join(problems))
    finally:
        stop.set()
        for sub in (sim_sub, state_sub):
            try:
                if sub is not None:
                    sub.undeclare()
            except Exception:                      # noqa: BLE001
                pass
        session.close()


def test_fleet_survives_malformed_mavlink_and_zenoh(fleet, request):
    """GIVEN the test's own 3-drone fleet flying live-circle in formation
    WHEN every vehicle link and every Zenoh key the fleet reads get malformed input for FUZZ_SECONDS
         (default 15 s), drawn from a fixed, replayable seed
    THEN no process of the fleet dies, every vehicle flies OFFBOARD and armed at every state sample,
         followers stay within 0.2 m, sim time advances, setpoints keep being obeyed, and nothing
         malformed is accepted or raises."""
    run_fuzz(fleet, float(os.environ.get("FUZZ_SECONDS") or DEFAULT_SECONDS), request.node.name)


@pytest.mark.long
def test_fleet_survives_a_minute_of_fuzz(fleet, request):
    run_fuzz(fleet, LONG_SECONDS, request.node.name, long=True)
