"""Faults a fleet survives, each stated and measured: the leader's vehicle stalled (followers
hold, then re-form when it is back) or killed (a new leader), a follower's vehicle killed (with
and without --restart-crashed). The manager killed and `fleet resume` are in
test_faults_manager.py; what both use is in faults_helpers.py.

Hermetic: every fleet is on the test's own instances, router and GCS port; only processes the test
started (found by id in the fleet's run file and status) are signalled. Timing promises are
checked on the vehicles' clocks (MAVLink time_boot_ms, the agents' sim time and CSV `sim_s`);
wall-clock waits are for conditions, with generous timeouts.
"""
import csv
import json
import math
import os
import signal
import time

import pytest

from faults_helpers import back_in_formation, foreground, run, sitl_pid, status, wait_converged, wait_flying
from fleet.live.agent.core import LEADER_TIMEOUT_S, START_RAMP_S
from flightlink.wire import decode_json_object, encode_json
from flightlink.zsession import open_client
from waiting import wait_for

# a real-time fleet held to centimetres through a lost leader: no neighbour's load in its figures
pytestmark = pytest.mark.exclusive

LEADER_NOTICE_S = 0.25               # README: followers holding ~0.1 s after the leader's sitl was killed


class Agents:
    """Asks agents for their status (phase, sim time, events) over the fleet's Zenoh router."""

    def __init__(self, endpoint):
        self.session = open_client(endpoint)

    def status(self, vid, timeout=5.0) -> dict:
        for r in self.session.get(f"fleet/{vid}/agent", payload=encode_json({"op": "status"}), timeout=timeout):
            if r.ok is not None:
                return decode_json_object(r.ok.payload.to_bytes())
        raise AssertionError(f"{vid}'s agent did not answer a status query within {timeout:.0f} s")

    def close(self):
        self.session.close()


def csv_rows(path) -> list[dict]:
    """An agent CSV as dicts (numbers as floats; phase and role as text)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    out = []
    for row in rows[1:]:
        if len(row) != len(head):
            continue                                  # a truncated last line
        out.append({k: (v if k in ("phase", "role") else float(v)) for k, v in zip(head, row)})
    return out


def test_leader_lost_followers_hold_and_a_new_leader_reforms_them(cli_env, detached_fleet, tmp_path):
    """GIVEN a 3-drone fleet on the circle, past the leader's start ramp
    WHEN the leader's sitl is SIGKILLed THEN both followers hold (noticed by its liveliness token
    within LEADER_NOTICE_S of the leader's last sample, on their clocks; README: ~0.1 s), brake
    to a stop within 0.6 m and hold still; `fleet status` shows the leader lost;
    WHEN `gcs leader set` makes the first follower the leader THEN the other re-forms around it with
    the same geometry (d2 - d1)."""
    ports = detached_fleet.ports
    ep = detached_fleet()
    vids = [ports.vid(k) for k in range(3)]
    leader, f1, f2 = vids
    doc = wait_converged(ep, [f1, f2])
    agents = Agents(ep)
    try:
        t_fly = agents.status(leader)["sim_time_s"]           # flying since before this (vehicle clock)
        wait_for("the leader past its start ramp", lambda: agents.status(leader)["sim_time_s"] - t_fly
                 >= START_RAMP_S + 0.5, 60)
        os.kill(sitl_pid(doc, leader), signal.SIGKILL)
        wait_for("both followers holding", lambda: all(agents.status(v)["phase"] == "hold" for v in (f1, f2)),
                 30, poll_s=0.05)
        hold_seen = {v: agents.status(v)["sim_time_s"] for v in (f1, f2)}
        wait_for("2.5 s of hold on the followers' clocks", lambda: all(
            agents.status(v)["sim_time_s"] - hold_seen[v] >= 2.5 for v in (f1, f2)), 60)
        assert all(agents.status(v)["phase"] == "hold" for v in (f1, f2))
        assert status(ep)["vehicles"][leader]["lost"], "fleet status does not show the leader lost"
    finally:
        agents.close()
    # WHEN uav<I+1> is made the leader THEN uav<I+2> re-forms around it with the same geometry
    r = run(cli_env, "gcs", "leader", "set", str(ports.instance(1)), "--json", "--zenoh", ep)
    assert r.returncode == 0, r.stdout + r.stderr
    doc2 = json.loads(r.stdout)
    assert doc2["leader"] == f1, doc2
    assert doc2["offsets"][f2] == pytest.approx([-2.0, -2.0, 0.2]), doc2       # d2 - d1
    wait_converged(ep, [f2])
    down = run(cli_env, "fleet", "down", "--zenoh", ep, timeout=90)
    assert down.returncode == 0, down.stderr
    lead_rows = csv_rows(tmp_path / f"{leader}.csv")
    assert max(r["mission_t_s"] for r in lead_rows if r["phase"] == "fly") >= START_RAMP_S, "killed during the ramp"
    report = {}
    for v in (f1, f2):
        rows = csv_rows(tmp_path / f"{v}.csv")
        first_hold = next(i for i, r in enumerate(rows) if r["phase"] == "hold")
        before = [r for r in rows[:first_hold] if r["phase"] == "fly" and math.isfinite(r["latency_ms"])]
        last_leader_sample = max(r["sim_s"] - r["latency_ms"] / 1000.0 for r in before)
        t_hold = rows[first_hold]["sim_s"]
        noticed = t_hold - last_leader_sample
        hold = [r for r in rows[first_hold:] if r["phase"] == "hold"]
        p0 = (hold[0]["x"], hold[0]["y"], hold[0]["z"])
        still = [(r["x"], r["y"], r["z"]) for r in hold if t_hold + 1.5 <= r["sim_s"] <= t_hold + 2.5]
        assert still, f"{v}: no hold rows 1.5-2.5 s into the hold"
        stop = max(math.dist(p0, p) for p in still)
        wander = max(math.dist(still[0], p) for p in still)
        report[v] = (round(noticed, 3), round(stop, 3), round(wander, 4))
        # the liveliness token goes with the process: at once, well before the LEADER_TIMEOUT_S fallback
        assert noticed <= LEADER_NOTICE_S, \
            f"{v} held {noticed:.3f} s after the leader's last sample (its clock), expected <= {LEADER_NOTICE_S} s " \
            f"(the liveliness token; the state timeout is {LEADER_TIMEOUT_S} s)"
        assert stop < 0.6, f"{v} did not brake to a stop: {stop:.2f} m from where it noticed"
        # settling back onto the stop point (its brake overshoots a few cm) is fine; flying on is not
        assert wander < 0.05, f"{v} not holding still: moved {wander * 100:.1f} cm over 1 s of hold"
    print(f"leader lost: (noticed s after its last sample, stop m, wander m) {report}; re-formed around {f1}")


class NotSmooth(AssertionError):
    """The re-form after the leader is back is not smooth (a known product issue, see the test)."""


def error_m(row) -> float:
    return math.sqrt(row["ex"] ** 2 + row["ey"] ** 2 + row["ez"] ** 2)


def wait_settled(agents, slots: dict, limit=0.002, timeout=90.0):
    """Every follower at its slot offset (the transition done) and within `limit` (2 mm: past the
    ~1 cm overshoot at the end of a re-form, back to the mm a settled formation flies to)."""
    def settled():
        out = {v: agents.status(v) for v in slots}
        return out if all(st["phase"] in ("formup", "fly") and st["formation_error_m"] is not None
                          and st["formation_error_m"] < limit and math.dist(st["offset_m"], slots[v]) < 1e-3
                          for v, st in out.items()) else None
    return wait_for(f"{list(slots)} settled at their slots (< {limit * 1000:.0f} mm)", settled, timeout)


def test_leader_back_followers_reform_then_a_follower_lost_ends_the_run_with_exit_1(cli_env, tmp_path, ports):
    """GIVEN a foreground 3-drone fleet on the circle, past the leader's start ramp
    WHEN the leader's vehicle stalls (SIGSTOP of its sitl: no leader state for LEADER_TIMEOUT_S)
    THEN both followers hold; WHEN it is back (SIGCONT) THEN they re-form: the offset is blended
    from where they are (no jump of the reference), and they settle at their slots;
    AND WHEN a follower's sitl is then killed (no --restart-crashed) THEN `fleet status` shows it lost,
    the other follower flies on in formation (< 3 cm), and the run ends with exit 1 naming it.
    And the re-form is smooth: the formation error under 5 cm and no step of the commanded tilt
    over 5 deg (a re-form from rest at circle speed stepped it ~23 deg and cost 0.6 m; the offset
    now starts from the measured d, d', d'': fleet.minjerk.Settle)."""
    logs = tmp_path / "logs"
    vids = [ports.vid(k) for k in range(3)]
    leader, f1, f2 = vids
    slots = {f1: [1.0, 1.0, 0.2], f2: [-1.0, -1.0, 0.4]}          # live-circle's offsets
    with foreground(["fleet", "up", "--drones", "3", "--log-dir", logs, *ports.fleet_args()], cli_env,
                    ports.router) as fleet:
        wait_flying(fleet, ports.router)
        doc = wait_converged(ports.router, [f1, f2])
        lead_pid = sitl_pid(doc, leader)
        agents = Agents(ports.router)
        try:
            t_fly = agents.status(leader)["sim_time_s"]
            wait_for("the leader past its start ramp", lambda: agents.status(leader)["sim_time_s"] - t_fly
                     >= START_RAMP_S + 0.5, 60)
            os.kill(lead_pid, signal.SIGSTOP)
            try:
                wait_for("both followers holding", lambda: all(agents.status(v)["phase"] == "hold" for v in (f1, f2)),
                         30, poll_s=0.05)
                hold_seen = {v: agents.status(v)["sim_time_s"] for v in (f1, f2)}
                wait_for("1.5 s of hold on the followers' clocks", lambda: all(
                    agents.status(v)["sim_time_s"] - hold_seen[v] >= 1.5 for v in (f1, f2)), 60)
            finally:
                os.kill(lead_pid, signal.SIGCONT)
            wait_for("both followers re-forming", lambda: all(agents.status(v)["phase"] in ("formup", "fly")
                                                              for v in (f1, f2)), 30, poll_s=0.1)
            events = {v: agents.status(v)["events"] for v in (f1, f2)}
            assert all("leader lost: holding" in e and "leader back: re-forming" in e for e in events.values()), events
            wait_settled(agents, slots)
            t_settled = time.time()
            # AND a follower lost without --restart-crashed
            t_kill = time.time()
            os.kill(sitl_pid(doc, f2), signal.SIGKILL)
            t_kill_sim = agents.status(f1)["sim_time_s"]
            lost = wait_for(f"{f2} shown lost", lambda: (lambda d: d if d["vehicles"][f2]["lost"] else None)(
                status(ports.router)), 30)
            assert not lost["vehicles"][f1]["lost"] and lost["vehicles"][f1]["mode"] == "OFFBOARD", lost["vehicles"][f1]
            wait_for(f"{f1} to fly on for 3 s of its clock",
                     lambda: agents.status(f1)["sim_time_s"] - t_kill_sim >= 3.0, 60)
            st = agents.status(f1)
            assert st["phase"] in ("formup", "fly") and st["mode"] == "OFFBOARD", st
        finally:
            agents.close()
        t_down = time.time()
        run(cli_env, "fleet", "down", "--zenoh", ports.router, timeout=90)
        r, _ = fleet.result(120)
    assert r.returncode == 1, f"a lost follower must end the run with exit 1:\n{r.stdout}\n{r.stderr}"
    assert f"lost during the flight: {f2} (sitl exited" in r.stderr, r.stderr
    assert f"fleet: {f2} lost" in r.stdout, r.stdout
    assert r.leftovers == [], r.leftovers
    rows = csv_rows(logs / f"{f1}.csv")
    after_kill = [error_m(x) for x in rows if t_kill < x["wall_s"] < t_down and x["phase"] in ("formup", "fly")]
    assert after_kill and max(after_kill) < 0.03, f"{f1} disturbed by the loss of {f2}: {max(after_kill):.3f} m"
    report, rough = {}, []
    for v in (f1, f2):
        rows = csv_rows(logs / f"{v}.csv")
        phases = [x["phase"] for x in rows]
        first_hold = phases.index("hold")
        back = next(i for i in range(first_hold, len(rows)) if phases[i] == "formup")
        reform = [x for x in rows[back:] if x["wall_s"] < t_settled and x["phase"] == "formup"]
        assert len(reform) > 10, f"{v}: no rows after the leader came back"
        assert error_m(reform[0]) < 0.1, f"{v}: the re-form started {error_m(reform[0]):.2f} m off: a jump"
        for a_, b_ in zip(reform, reform[1:]):
            step = math.dist([a_[k] for k in ("dx", "dy", "dz")], [b_[k] for k in ("dx", "dy", "dz")])
            assert step <= 2.0 * (b_["wall_s"] - a_["wall_s"]) + 1e-3, \
                f"{v}: the offset jumped {step * 100:.1f} cm in {(b_['wall_s'] - a_['wall_s']) * 1000:.0f} ms"
        err = max(error_m(x) for x in reform)
        seq = [rows[back - 1]] + reform                        # from the last setpoint of the hold on
        tilt_step = max(math.degrees(math.hypot(b_["phi_d"] - a_["phi_d"], b_["theta_d"] - a_["theta_d"]))
                        for a_, b_ in zip(seq, seq[1:]))
        report[v] = (round(err, 3), round(tilt_step, 1))
        if err >= 0.05 or tilt_step > 5.0:
            rough.append(f"{v}: formation error up to {err:.3f} m, commanded tilt step {tilt_step:.1f} deg")
    print(f"leader back: re-form (max formation error m, largest commanded tilt step deg) {report}; "
          f"{f1} after {f2} lost: max {max(after_kill) * 1000:.1f} mm")
    if rough:
        raise NotSmooth("the re-form after the leader is back is not smooth: " + "; ".join(rough))


def test_follower_killed_others_fly_on_and_restart_crashed_brings_it_back(cli_env, detached_fleet, tmp_path):
    """GIVEN a fleet with --restart-crashed WHEN a follower's sitl is killed THEN `fleet status`
    shows it lost, its process is restarted, it takes off and re-forms (< 5 cm) by itself, and
    the other follower's error stays under 3 cm meanwhile (README)."""
    ports = detached_fleet.ports
    ep = detached_fleet("--restart-crashed")
    vids = [ports.vid(k) for k in range(3)]
    doc = wait_converged(ep, vids[1:])
    t_kill = time.time()
    os.kill(sitl_pid(doc, vids[2]), signal.SIGKILL)
    wait_for(f"{vids[2]} shown lost", lambda: status(ep)["vehicles"][vids[2]]["lost"], 30)
    wait_for(f"{vids[2]} back in formation", lambda: back_in_formation(ep, vids[2]), 120, 0.5)
    back = time.time() - t_kill
    detached_fleet.processes.record(status(ep))
    down = run(cli_env, "fleet", "down", "--zenoh", ep, timeout=90)
    assert down.returncode == 0, down.stderr
    rows = csv_rows(tmp_path / f"{vids[1]}.csv")
    meanwhile = [math.sqrt(r["ex"] ** 2 + r["ey"] ** 2 + r["ez"] ** 2) for r in rows
                 if t_kill <= r["wall_s"] <= t_kill + back and r["phase"] in ("formup", "fly")]
    assert meanwhile, f"no rows of {vids[1]} while {vids[2]} was away"
    print(f"follower killed: back in formation after {back:.1f} s (wall); {vids[1]} worst error "
          f"{max(meanwhile) * 1000:.1f} mm meanwhile")
    assert max(meanwhile) < 0.03, f"{vids[1]} disturbed while {vids[2]} was away: {max(meanwhile):.3f} m"
