"""`fleet bench live`: bring up N vehicles in formation and measure what a user feels.

Keys: drones, rtf_min / rtf_median (each vehicle's simulated seconds per wall second between its
last statuses before and in the window, by the manager's clock when each came: the window's own
length would count up to a second of a 1 Hz status's age), setpoint_rate_hz_min (the lowest
follower setpoint rate), latency_ms_p50 / _p99 (leader state sample -> the follower setpoint that
used it), sitl_stalls_max (the most backlogs over MAX_LAG_S any vehicle's process dropped in the
window), cpu_percent and rss_mb per process role (manager = the manager with the embedded router,
and its agent threads if the agents run there; agents = the agents' own processes,
`--agent-processes`; sitl = all vehicle processes). The agents' figures come over Zenoh
(flightlink/requests.py Metrics), wherever they run. Everything is shut down after.
"""
from __future__ import annotations

import os
import signal
import statistics
import threading
import time
from collections import Counter

import numpy as np

from fleet.cli import bench_costs as costs
from fleet.live.manager import FleetSettings, Manager
from fleet.planning.scenario import load_scenario
from flightlink import requests as rq
from flightlink.ports import GCS_REMOTE_PORT

CLK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


def agent_metrics(m, latencies_since: dict | None = None) -> dict:
    """Every agent's Metrics (flightlink/requests.py), asked at once over Zenoh wherever it runs:
    {vid: AgentMetricsReply}, with every latency logged after latencies_since[vid] up to its
    latency_count (fetched a page at a time: a reply holds at most runner.LATENCY_PAGE)."""
    since = latencies_since or {}
    out = m.call_each({v: rq.Metrics(since.get(v)) for v in m.vids}, timeout=10.0)
    at = {v: r["latencies_next"] for v, r in out.items() if since.get(v) is not None}
    while True:
        more = {v: n for v, n in at.items() if n < out[v]["latency_count"]}
        if not more:
            return out
        for v, r in m.call_each({v: rq.Metrics(n) for v, n in more.items()}, timeout=10.0).items():
            end = out[v]["latency_count"]           # the window closes at the first reply's count
            page, after = r["latencies_ms"], r["latencies_next"]
            out[v]["latencies_ms"] += page[:max(0, end - (after - len(page)))]
            at[v] = after if after > more[v] else end      # nothing new: done


def _interrupted(signum, frame):
    raise KeyboardInterrupt


def measure(n: int, seconds: float, settle_s: float = 3.0, scenario: str = "live-circle", router: str | None = None,
            vehicles_per_sitl: int | None = None, first_instance: int = 0, gcs_port: int = GCS_REMOTE_PORT,
            lockstep: bool = False, speed: float = 0.0, agent_processes: int | None = None, link: str = "mavlink",
            px4_zenoh: bool = True) -> dict:
    """The live figures over `seconds` of wall clock, or in lockstep over `seconds` of sim time
    (rates then per sim second, and sim_s_per_wall_s the lockstep speed reached)."""
    router = router or f"tcp/127.0.0.1:{7700 + (os.getpid() % 200)}"
    settings = FleetSettings(load_scenario(scenario), n, None, None, None, router, quiet=True,
                             vehicles_per_sitl=vehicles_per_sitl, formup_timeout_s=60.0,
                             first_instance=first_instance, gcs_port=gcs_port, lockstep=lockstep, speed=speed,
                             agent_processes=agent_processes or 0, link=link, px4_zenoh=px4_zenoh)
    m = Manager(settings)
    result: dict = {}
    thread = threading.Thread(target=lambda: result.setdefault("code", m.run(install_signals=False)), daemon=True)
    # the manager runs in a thread, which may not take signals: a SIGTERM here ends the benchmark as
    # Ctrl-C does, through the finally below that stops the fleet (its sitl processes were orphans)
    previous = signal.signal(signal.SIGTERM, _interrupted) if threading.current_thread() is threading.main_thread() else None
    thread.start()
    try:
        end = time.monotonic() + 90.0 + (n if not lockstep else 10 * n)
        while m.phase != "fly":
            if not thread.is_alive() or time.monotonic() > end:
                raise RuntimeError(f"the fleet of {n} did not reach formation (phase {m.phase})")
            time.sleep(0.2)
        time.sleep(settle_s)
        pids = {"manager": [os.getpid()], "sitl": [c.pid for c in m.children if c.role == "sitl"]}
        agent_pids = [c.pid for c in m.children if c.role == "agent"]
        if agent_pids:
            pids["agents"] = agent_pids
        cpu0 = {r: sum(cpu_seconds(p) for p in ps) for r, ps in pids.items()}
        met0 = agent_metrics(m)
        costs0 = costs.snapshot(m, met0)
        sim0 = dict(m.sim_heard)
        stalls0 = {v: s.counters.get("stalls", 0) for v, s in m.sim.items()}
        w0 = time.monotonic()
        t0 = m.clock.now_s if lockstep else None
        if lockstep:                # polled often: at 10-16x real time 50 ms of wall clock ran 0.5-0.8 sim s past
            while m.clock.now_s < t0 + seconds and thread.is_alive():
                time.sleep(0.002)
        else:
            time.sleep(seconds)
        wall = time.monotonic() - w0
        span = m.clock.now_s - t0 if lockstep else wall     # what rates are per: sim s in lockstep
        cpu1 = {r: sum(cpu_seconds(p) for p in ps) for r, ps in pids.items()}
        met1 = agent_metrics(m, {v: a["latency_count"] for v, a in met0.items()})
        costs1 = costs.snapshot(m, met1)
        rss = {r: round(sum(rss_mb(p) for p in ps), 1) for r, ps in pids.items()}
        sim1 = dict(m.sim_heard)
        stalls = [s.counters.get("stalls", 0) - stalls0[v] for v, s in m.sim.items() if v in stalls0]
        rtfs = [(sim1[v][0] - sim0[v][0]) / (sim1[v][1] - sim0[v][1]) for v in sim1
                if v in sim0 and sim1[v][1] > sim0[v][1]]
        sim_span = span if lockstep else statistics.mean(sim1[v][0] - sim0[v][0] for v in sim1 if v in sim0)
        followers = [v for v, a in met1.items() if a["role"] == "follower"]
        # per second of each agent's own clock, read with its counter (lockstep: the frame it answered last)
        rates = [(met1[v]["setpoints"] - met0[v]["setpoints"]) / (met1[v]["now_s"] - met0[v]["now_s"])
                 for v in followers]
        lats = np.array([x for v in followers for x in met1[v]["latencies_ms"]])
        errs = [st.formation_error_m for v, st in m.states.items() if st.formation_error_m is not None]
        # how many vehicles and agents ran each engine ("c", "python"; None: a sitl that did not say)
        engines = {"sitl": dict(Counter(s.engine for s in m.sim.values())),
                   "agent": dict(Counter(a.get("engine") for a in met1.values()))}
    finally:
        m.stop.set()
        thread.join(120.0)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    cpu = {r: cpu1[r] - cpu0[r] for r in pids}
    extra = {} if not lockstep else {
        "lockstep_speed": "max" if speed <= 0 else speed, "sim_seconds": round(span, 2),
        "sim_s_per_wall_s": round(span / wall, 3),
        "cpu_ms_per_drone_per_sim_s": {r: round(1000.0 * c / n / span, 2) for r, c in cpu.items()}}
    return {"drones": n, "link": link, "px4_zenoh": px4_zenoh, "sitl_processes": len(pids["sitl"]),
            "agent_processes": len(agent_pids),
            "seconds": round(wall, 2), "engines": engines, **extra,
            "rtf_min": round(min(rtfs), 4) if rtfs else None,
            "rtf_median": round(statistics.median(rtfs), 4) if rtfs else None,
            "setpoint_rate_hz_min": round(min(rates), 1) if rates else None,
            "setpoint_rate_hz_median": round(statistics.median(rates), 1) if rates else None,
            "slowest_follower": followers[rates.index(min(rates))] if rates else None,
            "latency_ms_p50": round(float(np.percentile(lats, 50)), 3) if lats.size else None,
            "latency_ms_p99": round(float(np.percentile(lats, 99)), 3) if lats.size else None,
            "formation_error_m_max": round(max(errs), 4) if errs else None,
            "sitl_stalls_max": max(stalls) if stalls else None,
            "cpu_percent": {r: round(100.0 * (cpu1[r] - cpu0[r]) / wall, 1) for r in pids},
            "rss_mb": rss,
            "cost_us_per_drone_per_sim_s": costs.table(costs0, costs1, n, sim_span)}
