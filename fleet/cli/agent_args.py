"""`--agent-processes` for `fleet up` and `fleet bench live`: where the agents run, as threads of
the manager or in processes of their own (`fleet agent --vehicle I,I,...`, fleet/live/spawn.py)."""
from __future__ import annotations

from flightcore.errors import UserError
from flightlink.px4zenoh.topics import FRAME_HZ

ONE_EACH = -1               # `--agent-processes` without K: one process per agent
LINKS = ("mavlink", "px4-zenoh")


def add_link(p) -> None:
    p.add_argument("--link", choices=LINKS, default="mavlink",
                   help="how each agent talks to its vehicle: mavlink (its payload link, default) or px4-zenoh "
                        "(PX4's own Zenoh interface, px4_msgs CDR on rmw_zenoh keys: no MAVLink; "
                        "docs/reference/px4-zenoh.md)")


def check_link_rate(link: str, rate_hz: float) -> None:
    """--rate sets the rates the MAVLink link asks its vehicle for; over px4-zenoh the vehicle
    publishes at PX4's rates (as a real PX4's zenoh module does) and the agent flies each sample."""
    if link == "px4-zenoh" and rate_hz != FRAME_HZ:
        raise UserError(f"--rate: over --link px4-zenoh the vehicle publishes vehicle_odometry at {FRAME_HZ:g} Hz "
                        f"and the agents fly on each sample; --rate sets the MAVLink link's rates (got {rate_hz:g})")


def add_agent_processes(p) -> None:
    p.add_argument("--agent-processes", type=agent_count, nargs="?", const=ONE_EACH, default=None, metavar="K",
                   help="run the agents in K processes of their own (`fleet agent`; K alone: one per agent); "
                        "default 0: threads of the manager, which cost less CPU on one machine (docs/performance.md)")


def agent_count(text: str) -> int:
    k = int(text)
    if k < 0:
        raise ValueError(text)
    return k


def agent_processes(asked: int | str | None, drones: int) -> int:
    """The agents' processes, 0 for threads of the manager. Threads are the default: on one 2-core
    machine, 60 drones' agents in 2 processes cost 33 ms of CPU per drone-second against 28 in the
    manager (every state then crosses the router) and missed real time (docs/performance.md)."""
    if asked is None:
        return 0
    return drones if asked == ONE_EACH else min(asked, drones)
