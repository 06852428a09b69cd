"""What the manager watches and shows: convergence, divergence, separation, the status line and
the status document (`fleet status`, `gcs status`). The checks are pure: they read the vehicles'
states and the FleetState and return what they found; the manager acts on it."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

from fleet.live.fleet_state import FleetState
from flightlink import keys
from flightlink.ports import link_ports

DIVERGED_M = 25.0              # a follower this far out of its slot ends the run (exit 1)
FORMED_M = 0.05                # formed: every error below this


def formed(states: dict, vids, now: float, tol_m: float = FORMED_M) -> bool:
    """Every vehicle in vids reports a fresh formation error below tol_m."""
    for vid in vids:
        st = states.get(vid)
        if st is None or st.formation_error_m is None or st.formation_error_m > tol_m or now - st.stamp_unix_s > 0.5:
            return False
    return True


def leader_at(states: dict, leader: str, target, tol_m: float = FORMED_M) -> bool:
    lead = states.get(leader)
    return lead is not None and math.dist(lead.pos_enu_m, target) < tol_m


def divergence(states: dict, fleet: FleetState) -> str | None:
    """Why the run must stop (a follower more than DIVERGED_M out of its slot), or None."""
    for vid in fleet.followers:
        st = states.get(vid)
        if st is not None and st.formation_error_m is not None and not st.formation_error_m < DIVERGED_M:
            return f"{vid} diverged: formation error {st.formation_error_m:.1f} m"
    return None


def separation_alarms(states: dict, fleet: FleetState, min_separation_m: float) -> dict:
    """vehicle -> (its nearest vehicle closer than min_separation_m, distance), over the vehicles
    that fly (lost ones excluded). Wind can push two vehicles there; slots never are."""
    pos = {v: st.pos_enu_m for v, st in states.items() if v in fleet.vids and v not in fleet.lost}
    alarms = {}
    names = sorted(pos)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            d = math.dist(pos[a], pos[b])
            if d < min_separation_m:
                for x, y in ((a, b), (b, a)):
                    if x not in alarms or d < alarms[x][1]:
                        alarms[x] = (y, d)
    return alarms


@dataclass(frozen=True)
class SeparationAlarm:
    """A vehicle newly too close to another: it sends a STATUSTEXT; `announce` once per pair."""

    vehicle: str
    other: str
    distance_m: float
    announce: bool


def new_alarms(old: dict, alarms: dict) -> list[SeparationAlarm]:
    out = []
    for vid in sorted(set(alarms) - set(old)):
        other, d = alarms[vid]
        out.append(SeparationAlarm(vid, other, d, vid < other or other not in alarms or alarms[other][0] != vid))
    return out


def status_line(m) -> str:
    t = m.elapsed() - m.t_fly if m.t_fly else 0.0
    rtfs = [s.rtf for s in m.sim.values()]
    rtf = min(rtfs) if rtfs else float("nan")
    states = m.states
    errs = " ".join(f"{v} {st.formation_error_m:.3f} m" if (st := states.get(v)) and
                    st.formation_error_m is not None else f"{v} -" for v in m.fleet.followers)
    lost = "".join(f"  {v} LOST" for v in m.fleet.lost)
    return f"t {t:6.1f} s  rtf {rtf:.2f}  {errs}{lost}"


def status(m) -> dict:
    states, fleet, now = m.states, m.fleet, m.now()
    vehicles = {}
    agents = {a.vid: a for a in m.agents}
    for i, vid in zip(m.instances, m.vids):
        st, sim, p = states.get(vid), m.sim.get(vid), link_ports(i, m.s.gcs_port)
        vehicles[vid] = {
            "sysid": i + 1, "ports": {"gcs": [p["gcs_local"], p["gcs_remote"]], "api": [p["api_local"], p["api_remote"]],
                                      "payload": [p["payload_local"], p["payload_remote"]]},
            "role": "leader" if vid == fleet.leader else "follower",
            "lost": fleet.lost.get(vid),
            "separation_alarm": ({"with": fleet.separation[vid][0], "distance_m": round(fleet.separation[vid][1], 3)}
                                 if vid in fleet.separation else None),
            "mode": st.mode if st else None, "armed": st.armed if st else None,
            "position_enu_m": list(st.pos_enu_m) if st else None,
            "offset_m": list(st.offset_m) if st and st.offset_m else None,
            "formation_error_m": st.formation_error_m if st and now - st.stamp_unix_s < 1.0 else None,
            "wind_m_s": list(sim.wind_m_s) if sim and sim.wind_m_s else None,
            "pulse_active": sim.pulse_active if sim else False,
            # what each side runs, "c" or "python" (None: not heard yet, or an agent of another process)
            "engine": {"sitl": sim.engine if sim else None,
                       "agent": agents[vid].core.engine if vid in agents else None},
            "link": {"telemetry_age_s": round(now - st.stamp_unix_s, 3) if st else None,
                     "sitl_alive": keys.alive("sitl", vid) in m.alive,
                     "agent_alive": keys.alive("agent", vid) in m.alive,
                     "rtf": sim.rtf if sim else None}}
    me = os.getpid()
    processes = [{"role": "manager", "pid": me, "vehicle": None}]
    if m.router is not None:
        processes.append({"role": "router", "pid": me, "vehicle": None})
    processes += [{"role": c.role, "pid": c.pid, "vehicle": v} for c in m.children for v in c.vehicles]
    processes += [{"role": "agent", "pid": me, "vehicle": a.vid} for a in m.agents]
    return {"manager_pid": me, "router": m.endpoint, "phase": m.phase, "scenario": m.s.scenario.name,
            "leader": fleet.leader, "leader_mode": m.s.leader_mode, "frame": m.s.scenario.frame,
            "kept_mission": kept_mission(getattr(m, "keeper", None)),
            "log_dir": m.s.log_dir, "vehicles": vehicles, "processes": processes,
            "lockstep": m.clock.status() if m.clock is not None else None}


def kept_mission(keeper) -> dict | None:
    """An external leader's mission as the manager last read it (fleet/live/mission_keeper.py)."""
    kept = keeper.kept if keeper is not None else None
    if kept is None:
        return None
    return {"leader": kept.leader, "items": len(kept.items), "current": kept.current, "mode": kept.mode,
            "reads": keeper.reads, "failures": keeper.failures, "handing_over_to": keeper.pending}
