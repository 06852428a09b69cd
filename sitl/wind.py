"""Disturbances applied by the simulator plane: force pulses, steady wind with gusts, through a
linear drag model. Pure: state in, state out; the force is evaluated at sim time t.

    F = sum(active pulses) - c (v - w(t)),   w(t) = w0 + A sin(2 pi t / T) * w0/|w0|
(when w0 = 0 the gust blows along x). c is ModelParams.linear_drag_n_s_m; drag acts only while a
wind is set, so the paper's drag-free model is untouched otherwise.
"""
from __future__ import annotations

import math
from typing import NamedTuple


class Pulse(NamedTuple):
    start_s: float
    end_s: float
    force_n: tuple


class WindState(NamedTuple):
    pulses: tuple = ()
    velocity_m_s: tuple | None = None     # steady wind (ENU); None: no wind, no drag
    gust_amplitude_m_s: float = 0.0
    gust_period_s: float = 1.0


def add_pulse(state: WindState, t: float, force_n, duration_s: float) -> WindState:
    kept = tuple(p for p in state.pulses if p.end_s > t)
    return state._replace(pulses=kept + (Pulse(t, t + duration_s, tuple(force_n)),))


def set_wind(state: WindState, velocity_m_s, gust_amplitude_m_s=0.0, gust_period_s=1.0) -> WindState:
    return state._replace(velocity_m_s=tuple(velocity_m_s), gust_amplitude_m_s=gust_amplitude_m_s,
                          gust_period_s=gust_period_s)


def clear(state: WindState) -> WindState:
    return WindState()


def wind_velocity(state: WindState, t: float) -> tuple | None:
    if state.velocity_m_s is None:
        return None
    w = state.velocity_m_s
    if state.gust_amplitude_m_s == 0.0:
        return w
    n = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    direction = (w[0] / n, w[1] / n, w[2] / n) if n > 0 else (1.0, 0.0, 0.0)
    g = state.gust_amplitude_m_s * math.sin(2.0 * math.pi * t / state.gust_period_s)
    return (w[0] + g * direction[0], w[1] + g * direction[1], w[2] + g * direction[2])


def disturbance_force(state: WindState, t: float, vel_enu, drag_n_s_m: float) -> tuple:
    fx = fy = fz = 0.0
    for p in state.pulses:
        if p.start_s <= t < p.end_s:
            fx, fy, fz = fx + p.force_n[0], fy + p.force_n[1], fz + p.force_n[2]
    w = wind_velocity(state, t)
    if w is not None:
        fx -= drag_n_s_m * (vel_enu[0] - w[0])
        fy -= drag_n_s_m * (vel_enu[1] - w[1])
        fz -= drag_n_s_m * (vel_enu[2] - w[2])
    return (fx, fy, fz)


def expire(state: WindState, t: float) -> WindState:
    """Drop finished pulses (bounded memory)."""
    if all(p.end_s > t for p in state.pulses):
        return state
    return state._replace(pulses=tuple(p for p in state.pulses if p.end_s > t))
