"""The manager's answers to the operator (`gcs`): offsets, formation presets, the leader's
trajectory, status. Queries arrive on Zenoh queryables and are served from the manager's loop;
the requests are defined, with their limits, in flightlink/requests.py:

    fleet/<vid>/offset      {}                                  -> the follower's offset (formation's frame)
                            {"op": "set", "offset_m": [..], "duration_s": s}
    fleet/formation         {} | {"op": "show"}                 -> leader, offsets, trajectory, limits
                            {"op": "preset", "name": "wedge", "spacing_m": 1.5}
                            {"op": "trajectory", "kind": "circle"|"hover"|"goto", "params": {...}}
    fleet/manager/status    {}                                  -> every vehicle and process
"""
from __future__ import annotations

import json
import math
from collections import deque

import zenoh

from fleet.live import recovery
from fleet.planning import formation
from flightlink import keys
from flightlink import requests as rq
from flightlink.keys import instance_of
from flightlink.replies import AgentReply, FormationReply, LeaderReply, MoveReply, OffsetReply
from flightlink.wire import WireError, decode_json_object
from flightlink.zsession import undeclare_all

MAX_MOVE_M = 1000.0          # farthest hover/goto point from the leader the operator may command


class OperatorDesk:
    def __init__(self, manager, session: zenoh.Session):
        self.m = manager
        self.queues = [session.declare_queryable(keys.MANAGER_STATUS, handler=zenoh.handlers.FifoChannel(64)),
                       session.declare_queryable(keys.OFFSET_ALL, handler=zenoh.handlers.FifoChannel(64)),
                       session.declare_queryable(keys.FORMATION, handler=zenoh.handlers.FifoChannel(64))]
        sc = manager.s.scenario
        self.trajectory = {"kind": sc.trajectory_table.get("kind"), "scenario": sc.name}
        self.bad_requests = 0
        self.held: deque = deque()        # queries that change the fleet, for when it stands (serve)

    def close(self) -> None:
        undeclare_all(self.queues)

    def serve(self, changes: bool = True) -> None:
        """Answer every waiting query (called from the manager's loop, never from Zenoh's threads).
        changes False (a lockstep fleet on its way to the grant): only `fleet status` is answered,
        the rest waits for the next serve with changes, where the fleet stands (flightlink/lockstep.py:
        the manager decides at a grant). A change mid-way came at an instant the host's timing chose,
        and a follower given a new leader then could hold a frame for that leader's state of it,
        already sent before it listened: the fleet stood still for good."""
        if changes:
            while self.held:
                self._answer(self.held.popleft())
        for q in self.queues:
            query = q.try_recv()
            while query is not None:
                if changes or str(query.key_expr) == keys.MANAGER_STATUS:
                    self._answer(query)
                else:
                    self.held.append(query)
                query = q.try_recv()

    def _answer(self, query) -> None:
        key = str(query.key_expr)
        try:
            req = decode_json_object(query.payload.to_bytes()) if query.payload else {}
            if key == keys.MANAGER_STATUS:
                reply = self.m.status()
            elif key == keys.FORMATION:
                reply = self.formation(req)
            else:
                reply = self.offset(keys.vehicle_of(key), req)
        except (WireError, rq.RequestError, ValueError, KeyError, TypeError) as exc:
            reply = {"ok": False, "error": str(exc)[:200]}
        except Exception as exc:          # a request no check foresaw: answer it, never die of it
            reply = {"ok": False, "error": f"bad request ({type(exc).__name__})"}
        self.bad_requests += 0 if reply.get("ok", True) else 1
        try:
            query.reply(query.key_expr, json.dumps(reply))
        except Exception:
            pass

    # -- offsets ----------------------------------------------------------------------------------

    def _current(self, vid: str) -> tuple:
        st = self.m.states.get(vid)
        return tuple(st.offset_m) if st is not None and st.offset_m is not None else self.m.fleet.slot(vid)

    def offset(self, vid: str, req: dict) -> OffsetReply | MoveReply:
        if instance_of(vid) is None or vid not in self.m.vids:
            return {"ok": False, "error": f"{vid}: no such vehicle in this fleet ({', '.join(self.m.vids)})"}
        fleet = self.m.fleet
        if vid == fleet.leader:
            return {"ok": False, "error": f"{vid} is the leader: it has no offset"}
        if vid in fleet.lost:
            return {"ok": False, "error": f"{vid} is lost: it has no slot now"}
        match rq.decode_offset_request(req):
            case rq.OffsetGet():
                return {"ok": True, "vehicle": vid, "offset_m": list(fleet.slot(vid)),
                        "current_m": list(self._current(vid)), "frame": self.m.s.scenario.frame}
            case rq.OffsetSet(offset_m=new, duration_s=duration):
                return self._move({vid: new}, duration)

    def _move(self, new: dict, duration: float | None) -> MoveReply:
        moves = {v: (self._current(v), d) for v, d in new.items()}
        fleet = self.m.fleet
        others = {fleet.leader: (0.0, 0.0, 0.0)}
        others.update({v: d for v, d in fleet.follower_slots().items() if v not in new})
        why = formation.check_moves(moves, others, self.m.s.scenario.limits)
        if why is not None:
            return {"ok": False, "error": why}
        accepted = {}
        for vid, d in new.items():
            r = self.m.call(vid, rq.SetOffset(d, duration))
            if not r.get("ok"):
                return {"ok": False, "error": r.get("error") or f"{vid} refused"}
            self.m.fleet = self.m.fleet.with_slots({vid: d})
            accepted[vid] = {"offset_m": list(d), "duration_s": r.get("duration_s")}
        if len(accepted) == 1:
            vid, a = next(iter(accepted.items()))
            return {"ok": True, "vehicle": vid, **a}
        return {"ok": True, "vehicles": accepted}

    # -- formation and trajectory -------------------------------------------------------------------

    def formation(self, req: dict) -> FormationReply | LeaderReply | MoveReply | AgentReply:
        match rq.decode_formation_request(req):
            case rq.FormationShow():
                lim, fleet = self.m.s.scenario.limits, self.m.fleet
                return {"ok": True, "leader": fleet.leader,
                        "offsets": {v: list(d) for v, d in fleet.follower_slots().items()},
                        "trajectory": self.trajectory, "min_separation_m": lim.min_separation_m,
                        "max_offset_m": lim.max_offset_m, "phase": self.m.phase, "frame": self.m.s.scenario.frame}
            case rq.SetLeader(vehicle=vid):
                return recovery.set_leader(self.m, vid)
            case rq.Preset(name=name, spacing_m=spacing):
                followers = self.m.fleet.followers
                offsets = formation.preset_offsets(name, len(followers), spacing)
                return self._move(formation.assign_slots({v: self._current(v) for v in followers}, offsets), None)
            case rq.LeaderTrajectory(change=change):
                return self.trajectory_change(change)

    def trajectory_change(self, change: rq.TrajectoryChange) -> dict:
        """The checks that need the fleet (how far from the leader, how low for the followers), then
        the leader's agent blends its reference over."""
        fleet = self.m.fleet
        if change.point_enu_m is not None:
            point = change.point_enu_m
            lead = self.m.states.get(fleet.leader)
            if lead is not None and math.dist(point, lead.pos_enu_m) > MAX_MOVE_M:
                return {"ok": False, "error": f"point: {math.dist(point, lead.pos_enu_m):.0f} m from the leader, "
                                              f"more than {MAX_MOVE_M:g} m"}
            if point[2] < formation.MIN_ALTITUDE_M - max([0.0] + [d[2] for d in fleet.follower_slots().values()]):
                return {"ok": False, "error": f"point: z = {point[2]:g} m would put a follower below "
                                              f"{formation.MIN_ALTITUDE_M:g} m"}
        r = self.m.call(fleet.leader, rq.ChangeTrajectory(change))
        if r.get("ok"):
            self.trajectory = {"kind": change.kind, **change.params()}
        return r
