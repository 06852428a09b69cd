"""The Zenoh key space, in one place (docs/design.md). <vid> is uav<instance>."""
from __future__ import annotations

import re

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
VID = re.compile(r"^uav(\d+)$")


def vid(instance: int) -> str:
    return f"uav{instance}"


def instance_of(vehicle_id: str) -> int | None:
    m = VID.match(vehicle_id)
    return int(m.group(1)) if m else None


def state(v: str) -> str:            # the vehicle's agent publishes its state
    return f"fleet/{v}/state"


def offset(v: str) -> str:           # queryable on the manager: get/set d_i
    return f"fleet/{v}/offset"


OFFSET_ALL = "fleet/*/offset"
FORMATION = "fleet/formation"        # queryable on the manager: leader, offsets, presets, trajectory
MANAGER_STATUS = "fleet/manager/status"   # queryable on the manager: `fleet status`, `gcs status`


def agent(v: str) -> str:            # queryable on the agent: the manager's control requests
    return f"fleet/{v}/agent"


def vehicle_of(key: str) -> str:     # fleet/<vid>/... -> <vid>
    return key.split("/")[1]


def wind(v: str) -> str:             # gcs -> sitl: disturbances
    return f"fleet/{v}/sim/wind"


def sim_status(v: str) -> str:       # sitl -> anyone: rtf, counters (1 Hz)
    return f"fleet/{v}/sim/status"


SIM_STATUS_ALL = "fleet/*/sim/status"


def alive(role: str, v: str) -> str:  # liveliness tokens of sitl and agent processes
    return f"fleet/alive/{role}/{v}"


ALIVE_ALL = "fleet/alive/**"


def alive_any(v: str) -> str:        # every liveliness token of one vehicle (its sitl and its agent)
    return f"fleet/alive/*/{v}"


def alive_all(role: str) -> str:     # every token of one role
    return f"fleet/alive/{role}/*"


# -- lockstep (flightlink/lockstep.py): one simulation clock for every vehicle and agent ----------

CLOCK_GRANT = "fleet/clock/grant"      # the clock -> everyone: run your simulation up to this instant


def clock_agent(v: str) -> str:      # the agent -> its vehicle and the clock: frame answered
    return f"fleet/clock/agent/{v}"


def clock_sitl(v: str) -> str:       # the vehicle -> the clock: the granted instant is reached
    return f"fleet/clock/sitl/{v}"


CLOCK_SITL_ALL = "fleet/clock/sitl/*"


def vehicle_of_alive(key: str) -> str:   # fleet/alive/<role>/<vid> -> <vid>
    return key.split("/")[3]
