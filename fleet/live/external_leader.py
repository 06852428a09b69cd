"""`fleet up --leader external`: the fleet forms up around a hovering leader, then leaves the leader to
its operator (a QGroundControl mission, a MAVSDK script on the leader's PX4 port 14540+I, sticks);
the followers fly the formation law on the leader's measured state, as a companion computer beside
each follower would. When the operator lands the leader, the followers land beside it.

The leader's agent stays on the vehicle's onboard link only to publish its state (with the jerk and
snap flightcore/estimation/leader_derivatives.py derives from the telemetry) and sends no setpoint.
Pure decisions here; the manager acts on them.
"""
from __future__ import annotations

from fleet.planning.formation import too_low
from flightlink.ports import API_REMOTE_BASE, GCS_REMOTE_PORT

MODES = ("scenario", "external")


def leader_trajectory(scenario) -> dict:
    """What the leader flies until it is released: a hover at the scenario's start."""
    return {"kind": "hover", "start": list(scenario.start)}


def landing_reason(leader_state, slots: dict) -> str | None:
    """Why the followers must land now, or None: the operator landed or disarmed the leader, or
    brought it so low that a slot below it (p_f = p_l - d, d_z > 0) nears the ground."""
    if leader_state is None:
        return None
    if not leader_state.armed:
        return "the leader disarmed"
    if leader_state.mode == "AUTO.LAND":
        return "the leader is landing (AUTO.LAND)"
    if too_low(leader_state.pos_enu_m[2], slots.values()):
        return f"the leader descended to {leader_state.pos_enu_m[2]:.1f} m"
    return None


def handover_line(leader: str, instance: int, gcs_port: int = GCS_REMOTE_PORT) -> str:
    """Where the operator's tools reach the released leader (PX4 SITL's ports, flightlink/ports.py)."""
    return (f"fleet: {leader} is yours (Hold): MAVSDK udpin://0.0.0.0:{API_REMOTE_BASE + instance}, "
            f"QGroundControl UDP {gcs_port}; the followers hold the formation on it")
