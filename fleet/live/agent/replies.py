"""An agent's answers to the Status and Metrics requests (flightlink/requests.py), from its objects."""
from __future__ import annotations

import math
import os

from flightlink.replies import AgentMetricsReply, AgentStatusReply

LATENCY_PAGE = 2000                 # latencies per Metrics reply: ~45 KB of JSON at most
AGENT_COST_KEYS = ("law", "mavlink_in", "mavlink_out", "zenoh_out")    # Agent.cost_ns (perf counter ns)


def metrics(agent, latencies_since: int | None) -> AgentMetricsReply:
    feeds = agent.bus.feeds               # its process's leader subscriptions (decoded once for all)
    return {"ok": True, "vehicle": agent.vid, "role": agent.core.role, "pid": os.getpid(), "now_s": agent.now(),
            "setpoints": agent.link.counters["setpoints"], "latency_count": agent.latencies_ms.count,
            **latency_page(agent, latencies_since),
            "cost_ns": dict(zip(AGENT_COST_KEYS, agent.cost_ns)),
            "leader_decode_ns": feeds.decode_ns if feeds is not None else 0, "engine": agent.core.engine}


def latency_page(agent, since: int | None) -> dict:
    """The latencies after `since`, at most LATENCY_PAGE of them: a reply stays within
    flightlink/wire.py MAX_PAYLOAD (a 45 s window of 4,500 was refused there whole)."""
    if since is None:
        return {"latencies_ms": [], "latencies_next": agent.latencies_ms.count}
    page, after = agent.latencies_ms.page(since, LATENCY_PAGE)
    return {"latencies_ms": page, "latencies_next": after}


def status(agent) -> AgentStatusReply:
    core, est = agent.core, agent.core.own
    err = None if core.last_error_m is None or core.role != "follower" or core.phase not in ("formup", "fly") \
        else math.sqrt(sum(e * e for e in core.last_error_m))
    return {"ok": True, "vehicle": agent.vid, "connected": agent.link.peer is not None, "armed": agent.link.armed,
            "mode": agent.link.mode, "phase": core.phase, "role": core.role, "leader": core.leader,
            "pos_enu_m": None if est is None else [est.chi[0], est.chi[2], est.chi[4]],
            "sim_time_s": None if est is None else est.sim_time_s,
            "telemetry_age_s": None if est is None else agent.now() - est.stamp_unix_s,
            "offset_m": list(core.current_offset(core.vehicle_now(agent.now())).pos) if core.role == "follower" else None,
            "formation_error_m": err, "setpoints": agent.link.counters["setpoints"],
            "bad_payloads": agent.bad_payloads, "failures": agent.failures, "events": agent.events[-5:],
            "clock_ready": agent.link.ready, "link": agent.link.kind, "link_counters": dict(agent.link.counters),
            "lockstep": None if agent.lockstep is None else agent.lockstep.status()}
