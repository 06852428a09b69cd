"""The manager's operations on one agent (flightlink/requests.py's typed requests), acted on:
configure, take off, form up, fly, hold, land, offsets, trajectories."""
from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from fleet.live.agent.mavlink_io import NAN
from fleet.planning.scenario import trajectory_from_table
from flightlink import requests as rq
from flightlink.px4modes import Mode
from flightlink.replies import AgentReply


def operate(agent, req: rq.AgentRequest) -> AgentReply:
    """One typed request (flightlink/requests.py), already validated, acted on."""
    core, now = agent.core, agent.now()
    match req:
        case rq.Status():
            return agent.status()
        case rq.Metrics():
            return agent.metrics(req.latencies_since)
        case rq.ConfigureLeader():
            traj, _ = trajectory_from_table(req.trajectory, req.duration_s)
            core.configure_leader(traj, req.lift_m)
            agent.bus.follow(None)
            if agent.lockstep is not None:
                agent.lockstep.reset_leader()
            core.yaw_rad, core.yaw_rate_rad_s = req.yaw_rad, req.yaw_rate_rad_s
            return {"ok": True}
        case rq.ConfigureFollower():
            core.configure_follower(req.leader, req.offset_m, req.frame, req.heading_bandwidth_rad_s)
            if agent.lockstep is not None and req.leader != agent.bus.leader:
                agent.lockstep.reset_leader()
            agent.bus.follow(req.leader)
            core.yaw_rad = req.yaw_rad
            return {"ok": True}
        case rq.Reset():              # its vehicle restarted: forget the flight, keep the role
            core.phase, core.own, core.last_command, core.mission_t0_sim = "idle", None, None, None
            agent.link.reset_clock()
            return {"ok": True}
    if core.own is None:
        return {"ok": False, "error": f"{agent.vid}: no telemetry from the vehicle yet"}
    match req:
        case rq.Takeoff():
            if not agent.await_home():       # NAV_TAKEOFF's altitude is AMSL: home + the height asked for
                return {"ok": False, "error": f"{agent.vid}: no HOME_POSITION from the vehicle in "
                                              f"{agent.link.home_wait_s:.0f} s (the takeoff altitude is above home)"}
            home = agent.link.home_alt_m
            r = agent.send_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, NAN)
            if r != 0:
                return {"ok": False, "error": f"{agent.vid}: arm refused ({r})"}
            r = agent.send_command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, home + req.altitude_m)
            return {"ok": r == 0, "error": None if r == 0 else f"{agent.vid}: takeoff refused ({r})"}
        case rq.Formup():
            return formup(agent, now)
        case rq.Fly():
            core.fly()
            return {"ok": True}
        case rq.Hold():
            core.hold_here()
            return {"ok": True}
        case rq.Resume():
            r = agent.set_mode(*Mode.OFFBOARD.value) if agent.link.mode != "OFFBOARD" else 0
            core.formup(now)
            return {"ok": r == 0}
        case rq.Release():            # PX4's Hold until the operator's tool flies it (fleet/live/external_leader.py)
            if core.role != "leader":
                return {"ok": False, "error": f"{agent.vid} is not the leader"}
            r = agent.set_mode(*Mode.HOLD.value)
            if r != 0:
                return {"ok": False, "error": f"{agent.vid}: hold refused ({r})"}
            core.release()
            return {"ok": True}
        case rq.Land():
            core.phase = "idle"
            r = agent.send_command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN)
            return {"ok": r == 0, "error": None if r == 0 else f"{agent.vid}: land refused ({r})"}
        case rq.StatusText():         # to the vehicle, which forwards it to its ground station
            if not agent.link.status_text(req.severity, req.text):
                return {"ok": False, "error": f"{agent.vid}: no STATUSTEXT over PX4's Zenoh interface"}
            return {"ok": True}
        case rq.ChangeTrajectory():
            try:
                core.change_trajectory(req.change.kind, req.change.params(), req.blend_s)
            except ValueError as exc:
                return {"ok": False, "error": str(exc)}
            return {"ok": True}
        case rq.SetOffset():
            if core.role != "follower":
                return {"ok": False, "error": f"{agent.vid} is not a follower"}
            return {"ok": True, "duration_s": core.set_offset(req.offset_m, now, req.duration_s)}
    return {"ok": False, "error": f"{type(req).__name__}: not an agent request"}

def formup(agent, now: float) -> dict:
    core = agent.core
    core.formup(now)
    if core.role == "follower" and core.phase == "hold":
        agent.held_for_leader = True       # no leader state yet: re-form as soon as it comes
    r = None
    for _ in range(5):            # OFFBOARD needs a fresh setpoint: send one, switch, retry
        agent.send_setpoint(agent.now())
        r = agent.set_mode(*Mode.OFFBOARD.value)
        if r == 0:
            break
        agent.hub.iterate(0.1)
    age = agent.now() - core.own.stamp_unix_s
    return {"ok": r == 0, "error": None if r == 0 else
            f"{agent.vid}: offboard refused ({r}); telemetry age {age * 1000:.0f} ms, phase {core.phase}"}
