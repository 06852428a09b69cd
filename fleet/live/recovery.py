"""Losing and regaining vehicles in flight, changing the leader, and resuming after the manager.

* A vehicle process that dies in flight does not stop the fleet: its vehicles are marked lost
  (`fleet status`, the status line), the others fly on, and the run ends with exit 1 naming them.
  With `--restart-crashed` the process is started again and each of its vehicles is walked back
  in: telemetry -> takeoff -> form up (its offset reached from where it is) -> flying again.
* The leader lost: its followers hold by themselves (the agents watch the leader's state and
  liveliness); `gcs leader set VEHICLE` makes a follower the leader: it holds where it is and every
  other follower re-forms around it with the same relative geometry, d'_j = d_j - d_new.
* The manager lost (SIGKILL): the vehicles' offboard failsafe holds them, then lands them; `fleet
  resume` starts a manager that adopts the running vehicle processes from the run file and takes
  them back into formation (those on the ground take off again).
"""
from __future__ import annotations

import os
import time
from pathlib import Path

from fleet.live import processes as procs
from fleet.live.errors import FleetError
from flightlink import keys
from flightlink import requests as rq
from flightlink.replies import LeaderReply

RECOVERY_TIMEOUT_S = 60.0


def run_info(m) -> dict:
    """What `fleet resume` needs to adopt this fleet (kept in the run file while it flies)."""
    s = m.s
    return {"pid": os.getpid(), "endpoint": m.endpoint, "embedded_router": s.zenoh is None,
            "scenario": s.scenario.source, "drones": s.drones, "first_instance": s.first_instance,
            "gcs_port": s.gcs_port, "rate_hz": s.rate_hz, "log_dir": s.log_dir, "leader": m.fleet.leader, "signing_key": s.signing_key, "zenoh_config": s.zenoh_config,
            "lockstep": {"speed": s.speed, "link_delay_ms": s.link_delay_ms} if s.lockstep else None,
            "children": [{"role": c.role, "vehicle": c.vehicle, "vehicles": list(c.vehicles), "pid": c.pid,
                          "argv": list(c.argv), "log": str(c.log_path) if c.log_path else None}
                         for c in m.children if c.role in ("sitl", "agent")],
            "pids": [c.pid for c in m.children]}      # every child, agents too: who started what


def adopt(m, info: dict) -> None:
    """Take over the sitl processes of a manager that died, and its agent processes that still run
    (`--agent-processes`: they hold their vehicles' API ports); fresh agents for the others."""
    for c in info["children"]:
        if not procs.pid_alive(c["pid"]):
            continue
        m.children.append(procs.ForeignChild(c["role"], c["vehicle"], c["pid"], Path(c["log"]) if c["log"] else None,
                                             tuple(c["vehicles"]), tuple(c["argv"])))
    alive = {v for c in m.children if c.role == "sitl" for v in c.vehicles}
    missing = [v for v in m.vids if v not in alive]
    if missing:
        raise FleetError(f"fleet resume: no running vehicle process for {', '.join(missing)}")
    served = {v for c in m.children if c.role == "agent" for v in c.vehicles}
    m.start_agents([v for v in m.vids if v not in served])


class Supervisor:
    """Watches the vehicle processes during the flight; restarts and re-forms when asked to."""

    def __init__(self, m):
        self.m = m
        self.recovering: dict[str, dict] = {}

    def watch(self) -> None:
        m = self.m
        for i, c in enumerate(list(m.children)):
            if c.alive() or all(v in m.fleet.lost for v in c.vehicles):
                continue
            why = f"{c.role} exited with code {c.returncode}"
            for v in c.vehicles:
                m.fleet = m.fleet.with_lost(v, why)
            heir = self._successor() if m.fleet.leader in c.vehicles else None
            m.say(f"fleet: {', '.join(c.vehicles)} lost ({why})" +
                  (f"; {heir} leads on (--successor next)" if heir else
                   "; followers hold until a new leader is set (`gcs leader set VEHICLE`)"
                   if m.fleet.leader in c.vehicles else ""))
            if heir:
                r = set_leader(m, heir)
                if not r.get("ok"):
                    m.say(f"fleet: {heir} could not take the lead: {r.get('error')}; followers hold")
            if m.s.restart_crashed and c.argv:
                log = c.log_path.with_suffix(".restart.log") if c.log_path else None
                m.children[i] = procs.start(c.role, c.vehicle, list(c.argv), log, c.vehicles)
                for v in c.vehicles:
                    self.recovering[v] = {"stage": "telemetry", "since": time.monotonic()}
                    m.call(v, rq.Reset())
                m.say(f"fleet: restarting {', '.join(c.vehicles)}")
                procs.write_run_file(m.endpoint, run_info(m))       # the new pid, for resume and down
        for v in list(self.recovering):
            self._recover(v)

    def _successor(self) -> str | None:
        """--successor next: the first follower, in instance order, still flying (armed, not lost or
        recovering), to lead once the leader is lost; None otherwise (the followers hold)."""
        m = self.m
        if m.s.successor != "next":
            return None
        for v in m.fleet.vids:
            st = m.states.get(v)
            if v != m.fleet.leader and v not in m.fleet.lost and v not in self.recovering and st is not None \
                    and st.armed:
                return v
        return None

    def _recover(self, vid: str) -> None:
        """telemetry -> (its role and slot in the formation as it is now) -> takeoff to that slot's
        altitude -> form up -> flying again."""
        m, r = self.m, self.recovering[vid]
        if time.monotonic() - r["since"] > RECOVERY_TIMEOUT_S:
            m.fleet = m.fleet.with_lost(vid, f"did not recover within {RECOVERY_TIMEOUT_S:.0f} s")
            del self.recovering[vid]
            return
        if r["stage"] == "telemetry":
            st = m.call(vid, rq.Status(), timeout=2.0)
            if st.get("connected") and st.get("telemetry_age_s") is not None and st["telemetry_age_s"] < 0.5 \
                    and keys.alive("sitl", vid) in m.alive:
                r["altitude_m"] = self._slot_altitude(vid)
                m.say(f"fleet: {vid} taking off to {r['altitude_m']:.1f} m, its slot's altitude")
                if vid != m.fleet.leader:    # the formation may have changed while it was down
                    m.call(vid, m.s.scenario.follower_request(m.fleet.leader, m.fleet.slot(vid)))
                if m.call(vid, rq.Takeoff(r["altitude_m"])).get("ok"):
                    r["stage"] = "takeoff"
        elif r["stage"] == "takeoff":
            st = m.call(vid, rq.Status(), timeout=2.0)
            if st.get("mode") == "AUTO.LOITER" and abs(st["pos_enu_m"][2] - r["altitude_m"]) < 0.25:
                if m.call(vid, rq.Formup()).get("ok"):
                    r["stage"] = "formup"
        elif r["stage"] == "formup":
            if vid == m.fleet.leader or m.formed([vid]):
                m.call(vid, rq.Fly())
                del self.recovering[vid]
                m.fleet = m.fleet.with_back(vid)
                m.say(f"fleet: {vid} back in formation")

    def _slot_altitude(self, vid: str) -> float:
        """Where vid's slot is now: the leader's height minus the slot's d_z (the first takeoff's
        altitude when the leader is not flying), never below the formation's minimum."""
        m = self.m
        lead = m.states.get(m.fleet.leader)
        if lead is None or m.fleet.leader == vid or m.fleet.leader in m.fleet.lost:
            return m.altitudes[m.vids.index(vid)]
        return max(m.s.min_altitude_m, m.fleet.slot_altitude(vid, lead.pos_enu_m[2]))


def set_leader(m, new: str) -> LeaderReply:
    """Make follower `new` the leader: it holds where it is; the others keep their geometry
    (FleetState.with_leader), and the lost ones will come back to their place in it."""
    try:
        fleet = m.fleet.with_leader(new)
    except ValueError as exc:
        return {"ok": False, "error": str(exc)}
    if fleet is m.fleet:
        return {"ok": True, "leader": new}
    st = m.states.get(new)
    if st is None:
        return {"ok": False, "error": f"{new}: no state yet"}
    keeper = m.keeper if m.s.leader_mode == "external" else None
    if keeper is not None:
        keeper.freeze()                  # the old leader's flight as it was, not as it turns follower
    changed = False
    try:
        r = _change_leader(m, new, fleet, st)
        changed = r is None
    finally:
        if keeper is not None and changed:
            keeper.hand_over(new)        # its result is said when done (fleet/live/mission_keeper.py)
        elif keeper is not None:
            keeper.thaw()
    if not changed:
        return r
    return {"ok": True, "leader": new, "offsets": {v: list(d) for v, d in fleet.follower_slots().items()}}


def _change_leader(m, new: str, fleet, st) -> LeaderReply | None:
    """set_leader's reconfiguration of every vehicle, and the fleet's new leader: None when done,
    or the new leader's refusal (nothing changed then)."""
    hover = {"kind": "hover", "start": list(st.pos_enu_m)}
    r = m.call(new, rq.ConfigureLeader(hover, 1.0, (0.0, 0.0, 0.0), m.s.scenario.yaw_rad))
    if not r.get("ok"):
        return r
    m.call(new, rq.Formup())
    external = m.s.leader_mode == "external"
    m.call(new, rq.Release() if external else rq.Fly())     # an external leader's successor is the operator's too
    old = m.fleet.leader
    for vid in fleet.vids:
        if vid == new:
            continue
        try:       # lost ones too: one that is coming back must come back as a follower of `new`
            r = m.call(vid, m.s.scenario.follower_request(new, fleet.slot(vid)),
                       timeout=5.0 if vid in fleet.followers else 1.0)
        except FleetError:
            continue                     # a lost agent process: recovery configures it when it is back
        if r.get("ok") and vid in fleet.followers:
            m.call(vid, rq.Formup())
    m.fleet = fleet
    m.desk.trajectory = {"kind": "hover", "point": list(st.pos_enu_m)}
    m.say(f"fleet: {new} leads now" + (f" ({old} was lost)" if old in fleet.lost else ""))
    return None
