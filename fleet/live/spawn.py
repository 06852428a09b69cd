"""The processes a fleet starts: sitl processes (several vehicles each in a big fleet) and the
agents, as threads of the manager or in processes of their own (`--agent-processes`)."""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

from fleet.live import processes as procs
from fleet.live.errors import FleetError
from flightlink.ports import agent_link


def child_args(m) -> list[str]:
    """What every child gets: the Zenoh config and the MAVLink signing key, if any."""
    out = ["--zenoh-config", os.path.abspath(m.s.zenoh_config)] if m.s.zenoh_config else []
    return out + (["--signing-key", os.path.abspath(m.s.signing_key)] if m.s.signing_key else [])


def vehicles_per_sitl(drones: int, asked: int | None) -> int:
    """Vehicles hosted by each sitl process: one each for a handful, else one process per core
    (one Python process per vehicle cannot hold dozens in real time on a laptop; since the fast-path
    vehicles of a process step in one C call, fuller processes cost less: at N = 60 two processes
    took 51 % of a core where four took 61 %, docs/performance.md)."""
    if asked:
        return asked
    return 1 if drones <= 4 else math.ceil(drones / (os.cpu_count() or 2))


def groups(items: list, k: int) -> list[list]:
    """items in k consecutive groups whose sizes differ by at most one."""
    q, r = divmod(len(items), k)
    out, at = [], 0
    for j in range(k):
        n = q + (j < r)
        out.append(items[at:at + n])
        at += n
    return [g for g in out if g]


def start_vehicles(m) -> None:
    log = Path(m.s.log_dir) if m.s.log_dir else None
    k = m.vehicles_per_sitl()
    yaw = math.degrees(m.s.scenario.yaw_rad)
    for first in range(0, m.s.drones, k):
        count = min(k, m.s.drones - first)
        spawns = [f"--spawn={x},{y},{z},{yaw}" for x, y, z in m.spawns[first:first + count]]
        argv = procs.python_module("sitl.cli", "--instance", m.instances[first], "--count", count,
                                   *(["--lockstep"] if m.s.lockstep else []),
                                   "--zenoh", m.endpoint, "--gcs-port", m.s.gcs_port,
                                   *procs.sitl_link_modes(m.s.drones, m.s.gcs_mode, m.s.api_mode),
                                   "--agent-link", "px4-zenoh" if m.s.link == "px4-zenoh" else agent_link(m.s.agent_port_base),
                                   *([] if m.s.px4_zenoh else ["--px4-zenoh", "off"]),
                                   *spawns, *child_args(m),
                                   *procs.sitl_realism_args(m.s.sensors, m.s.motor_tau_s, m.s.log_dir))
        vid = m.vids[first] if count == 1 else f"{m.vids[first]}-{m.vids[first + count - 1]}"
        m.children.append(procs.start("sitl", vid, argv, log / f"{vid}-sitl.log" if log else None,
                                      m.vids[first:first + count]))


def start_agents(m, vids=None) -> None:
    """The agents of vids (default: every vehicle), as `--agent-processes` asks."""
    log = Path(m.s.log_dir) if m.s.log_dir else None
    chosen = [(i, v) for i, v in zip(m.instances, m.vids) if vids is None or v in vids]
    if not chosen:                       # fleet resume: every agent process still runs
        return
    if m.s.agent_processes:
        for group in groups(chosen, m.s.agent_processes):
            argv = procs.python_module("fleet.cli", "agent", "--vehicle", ",".join(str(i) for i, _ in group),
                                       "--zenoh", m.endpoint, *child_args(m), "--port-base", m.s.agent_port_base,
                                       "--rate", m.s.rate_hz, "--law", m.s.law,
                                       "--agent-engine", m.s.agent_engine,
                                       *(["--law-params", json.dumps(m.s.scenario.law_params)]
                                         if m.s.scenario.law_params else []),
                                       "--motor-tau", m.s.motor_tau_s or 0.0,
                                       *(["--sensors", m.s.sensors] if m.s.sensors else []),
                                       *(["--lockstep"] if m.s.lockstep else []), "--link", m.s.link,
                                       *(["--log-dir", m.s.log_dir] if log else []))
            served = [v for _, v in group]
            name = served[0] if len(served) == 1 else f"{served[0]}-{served[-1]}"
            m.children.append(procs.start("agent", name, argv, log / f"{name}-agent.log" if log else None, served))
        return
    from fleet.live.agent.runner import Agent, AgentHub
    m.hub = AgentHub()
    for i, _ in chosen:
        try:
            m.agents.append(Agent(i, m.session, m.s.rate_hz, m.s.log_dir, hub=m.hub,
                                  signing_key=m.signing_key, port_base=m.s.agent_port_base,
                                  law=m.s.law, motor_tau_s=m.s.motor_tau_s or 0.0, lockstep=m.s.lockstep,
                                  law_params=m.s.scenario.law_params, engine=m.s.agent_engine,
                                  sensors=m.s.sensors, link=m.s.link))
        except OSError as exc:
            raise FleetError(f"{exc.strerror} (is another fleet running?)") from None
    m.hub.start()
