"""Soak (marked long: `pytest -m long`): 10 minutes, 10 drones, offsets changed and wind pulses
every so often. Memory grows less than 5 %, the formation error does not grow, no vehicle lost,
and every counter of dropped input (each vehicle's sim status, each agent's status) is printed:
the soak sends nothing malformed, so the ones that count malformed input stay at zero.

Hermetic: the fleet flies on the test's own instances, router and GCS port (`detached_fleet`), and
only its own processes (by pid, from `fleet status`) are measured and stopped."""
import json
import os
import re
import subprocess
import time

import pytest

from fuzzing.probes import _agent_statuses
from harness import fleet_status

N = 10
RSS_GROWTH_MAX = 0.05
# sim-status counters of input a vehicle dropped or refused, and of its loop falling behind
DROPPED = re.compile(r"(bad|rejected|ignored|dropped|other_system|unsupported|mavlink1|overflow|late_over|stall)")
# of those, the ones that only malformed input makes grow
MALFORMED = ("gcs_rx_bad", "api_rx_bad", "payload_rx_bad", "setpoints_rejected", "wind_rejected")

SOAK_S = float(os.environ.get("SOAK_SECONDS", "600"))


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmRSS:")) / 1024.0


def gcs(env, ep, *args):
    r = subprocess.run(["gcs", *map(str, args), "--zenoh", ep, "--json"], capture_output=True, text=True, env=env,
                       timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout)


def sim_counters(session, vids) -> dict:
    """Each vehicle's newest sim status counters (its 1 Hz SimStatus on fleet/<vid>/sim/status)."""
    from flightlink.wire import SimStatus
    got = {}
    sub = session.declare_subscriber("fleet/*/sim/status", lambda s: got.__setitem__(
        str(s.key_expr).split("/")[1], SimStatus.decode(s.payload.to_bytes()).counters))
    try:
        end = time.monotonic() + 10
        while set(got) < set(vids) and time.monotonic() < end:
            time.sleep(0.1)
    finally:
        sub.undeclare()
    assert set(got) >= set(vids), f"no sim status from {sorted(set(vids) - set(got))}"
    return {v: dict(got[v]) for v in vids}


def dropped(before: dict, after: dict, agents_before: dict, agents_after: dict, vids) -> dict:
    """vid -> {counter: growth} for every dropped-input counter (agents' bad_payloads, failures too)."""
    out = {}
    for v in vids:
        grew = {k: after[v][k] - before[v].get(k, 0) for k in sorted(after[v])
                if DROPPED.search(k) and isinstance(after[v][k], (int, float)) and not isinstance(after[v][k], bool)}
        for k in ("bad_payloads", "failures"):
            a, b = agents_before.get(v, {}).get(k), agents_after.get(v, {}).get(k)
            if isinstance(a, int) and isinstance(b, int):
                grew[f"agent_{k}"] = b - a
        out[v] = grew
    return out


@pytest.mark.long
def test_soak_ten_minutes_ten_drones(cli_env, detached_fleet):
    """GIVEN a detached 10-drone fleet WHEN a preset or a wind pulse comes every 20 s for SOAK_SECONDS
    THEN no process's RSS grows 5 % or more, the settled formation error does not grow, no vehicle is
    lost or has an unhealthy link, and no counter of malformed input grew (every dropped-input
    counter printed)."""
    from flightlink.zsession import open_client

    ep = detached_fleet(drones=N)
    doc = fleet_status(cli_env, ep)
    detached_fleet.processes.record(doc)
    pids = sorted({p["pid"] for p in doc["processes"]})
    vids = [detached_fleet.ports.vid(i) for i in range(N)]
    time.sleep(60)                                   # warm up: caches, buffers, JIT-free steady state
    rss0 = {p: rss_mb(p) for p in pids}
    session = open_client(ep)
    counters0, agents0 = sim_counters(session, vids), _agent_statuses(session, vids)
    quiet_errors, trace = [], []
    presets = ["line", "wedge", "square", "circle"]      # an order whose every change keeps 0.5 m at 2.5 m
    t0, k = time.monotonic(), 0
    while time.monotonic() - t0 < SOAK_S:
        if k % 3 == 0:
            gcs(cli_env, ep, "formation", "preset", presets[(k // 3) % len(presets)], "--spacing", "2.5")
        else:
            gcs(cli_env, ep, "wind", "pulse", "all", "--force", "2,-2,0", "--duration", "0.5")
        time.sleep(20)                               # a quiet stretch: measure after it settles
        v = gcs(cli_env, ep, "status")["vehicles"]
        assert set(v) == set(vids), sorted(v)
        assert all(not x.get("lost") and x["link"]["healthy"] for x in v.values()), v
        quiet_errors.append(max(x["formation_error_m"] for x in v.values() if x["formation_error_m"] is not None))
        trace.append(round(max(rss_mb(p) - rss0[p] for p in pids), 1))
        k += 1
    rss1 = {p: rss_mb(p) for p in pids}
    try:
        drops = dropped(counters0, sim_counters(session, vids), agents0, _agent_statuses(session, vids), vids)
    finally:
        session.close()
    growth = {p: (rss1[p] - rss0[p]) / rss0[p] for p in pids}
    roles = {}
    for p in doc["processes"]:                       # the manager's pid also serves as router and agents
        roles.setdefault(p["pid"], p["role"])
    print("soak RSS MB at the start:", {f"{roles[p]} {p}": round(rss0[p], 1) for p in pids},
          "largest growth every 20 s:", trace)
    print(f"soak {SOAK_S:.0f} s: RSS growth {max(growth.values()) * 100:.1f} % max; "
          f"settled formation error first {quiet_errors[0] * 1000:.1f} mm, last {quiet_errors[-1] * 1000:.1f} mm, "
          f"max {max(quiet_errors) * 1000:.1f} mm over {len(quiet_errors)} changes")
    names = sorted({k for d in drops.values() for k in d})
    print(f"soak dropped-input counters, each vehicle and agent ({', '.join(names)}); non-zero growth:",
          {v: {k: n for k, n in drops[v].items() if n} for v in vids})
    assert max(growth.values()) < RSS_GROWTH_MAX, growth
    malformed = {v: {k: drops[v][k] for k in MALFORMED + ("agent_bad_payloads",) if drops[v].get(k)} for v in vids}
    assert not any(malformed.values()), f"malformed input counted in a clean soak: {malformed}"
    assert max(quiet_errors[len(quiet_errors) // 2:]) <= max(2 * max(quiet_errors[:len(quiet_errors) // 2]), 0.02)
