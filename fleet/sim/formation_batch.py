"""Many scenarios flown at once: `simulate`'s closed loop (fleet/sim/simulate.py), vectorised over them.

A sweep varies a scenario's numbers (radius, turns, gains, offsets, pulses, model); every point of
one structure (same follower count, dt, duration, pulse count and targets, ideal inputs, no ground,
an ascending circle) flies in one set of numpy rows, one column per vehicle of each point, through
the *same* law, attitude and model functions as `simulate` (backend NUMPY). The metrics are
accumulated as it flies, so memory stays O(columns), and equal `fleet sim --json`'s (the tests
compare them): error |e| with e = (p_l - p_f) - d at every step, final window, recovery threshold,
max tilt over the followers, divergence as `simulate.divergence` says.
"""
from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from fleet.planning.scenario import Scenario
from fleet.planning.trajectories import AscendingCircle
from fleet.sim.simulate import DIVERGENCE_RADIUS_M, DIVERGENCE_REASONS, LOST_BOUND, TURNED_OVER_RAD, divergence_reason
from flightcore.backend import NUMPY
from flightcore.control.attitude import AttitudeReference, attitude_control
from flightcore.dynamics.model import Coefficients, translational_acceleration
from flightcore.dynamics.rk4 import rk4_step_batch
from flightcore.flat import REST, Flat
from flightcore.laws.pid import PidState, pid_law
from flightcore.laws.saa import saa_law
from flightcore.laws.saa_paper import saa_paper_law
from flightcore.laws.stt import OwnState, stt_law
from flightcore.laws.stt_dob import DobGains, DobState, stt_dob_law

STATELESS_LAWS = {"stt": stt_law, "saa": saa_law, "saa-paper": saa_paper_law}


def unbatchable(sc: Scenario) -> str | None:
    """Why a scenario cannot fly in the vectorised engine (it then flies alone in `simulate`), or None."""
    if not isinstance(sc.trajectory, AscendingCircle):
        return "not an ascending circle"
    if sc.ground:
        return "ground contact"
    if sc.mixer.enabled:
        return "rotor mixer"
    if not sc.offsets:
        return "no follower"
    if sc.wind is not None:
        return "wind (drag and turbulence per vehicle)"
    if sc.motors.tau_s > 0.0:
        return "motor lag"
    if not sc.sensors.ideal:
        return "sensors and estimator (fleet/sim/onboard.py)"
    if sc.yaw_rate_rad_s != 0.0:
        return "a turning yaw reference (and heading-frame slots turning with it)"
    return None


def structure(sc: Scenario) -> tuple:
    """Scenarios with equal structure fly in one batch."""
    return (len(sc.offsets), sc.dt_s, sc.duration_s, sc.attitude.feedforward,
            tuple(d.vehicles for d in sc.disturbances))


def _stacked(groups: list, cls, reps: int, **fixed):
    """One parameter group with every numeric field a row over points, repeated `reps` times."""
    values = {f.name: fixed[f.name] if f.name in fixed else
              np.tile(np.array([getattr(g, f.name) for g in groups], dtype=float), reps)
              for f in fields(cls)}
    return cls(**values)


class _Circle:
    """AscendingCircle.sample on rows: the same expressions in the same order."""

    def __init__(self, circles: list[AscendingCircle]):
        col = lambda get: np.array([get(c) for c in circles], dtype=float)   # noqa: E731
        self.r = col(lambda c: c.radius_m)
        self.w = col(lambda c: -1.0 if c.clockwise else 1.0) * 2.0 * math.pi / col(lambda c: c.period_s)
        self.cx, self.cy = col(lambda c: c.start[0]), col(lambda c: c.start[1]) - self.r
        self.z0, self.climb = col(lambda c: c.start[2]), col(lambda c: c.climb_rate_m_s)

    def sample(self, t: float) -> Flat:
        r, w = self.r, self.w
        a = 0.5 * math.pi + w * t
        ca, sa = np.cos(a), np.sin(a)
        w2 = w * w
        w3, w4 = w2 * w, w2 * w2
        zero = np.zeros_like(r)
        return Flat((self.cx + r * ca, self.cy + r * sa, self.z0 + self.climb * t),
                    (-r * w * sa, r * w * ca, self.climb + zero),
                    (-r * w2 * ca, -r * w2 * sa, zero), (r * w3 * sa, -r * w3 * ca, zero),
                    (r * w4 * ca, r * w4 * sa, zero))


def _cat(leader, followers, n_p: int, n_f: int) -> np.ndarray:
    """Leader rows then follower rows, a scalar (a zero yaw rate, say) spread over its columns."""
    return np.concatenate([np.broadcast_to(leader, (n_p,)), np.broadcast_to(followers, (n_f * n_p,))])


def fly_batch(scenarios: list[Scenario], law: str, final_window_s: float, recovery_threshold_m: float) -> list[dict]:
    """Fly points of one `structure` with the leader on STT (STT-DOB under stt-dob) and the followers on `law`.

    Returns per point what `fleet sim --json` gives per law: diverged, diverged_at_s,
    diverged_reason, max_tilt_deg and per follower (uav1, ...) final_rms_m, final_max_m, recovery_s.
    """
    first = scenarios[0]
    n_p, n_f = len(scenarios), len(first.offsets)
    n_v = 1 + n_f
    dt, steps = first.dt_s, int(round(first.duration_s / first.dt_s))
    c_all = Coefficients.from_params(_stacked([s.model for s in scenarios], type(first.model), n_v))
    c_p = Coefficients.from_params(_stacked([s.model for s in scenarios], type(first.model), 1))
    c_f = Coefficients.from_params(_stacked([s.model for s in scenarios], type(first.model), n_f))
    gains_p = _stacked([s.gains for s in scenarios], type(first.gains), 1)
    gains_f = _stacked([s.gains for s in scenarios], type(first.gains), n_f)
    att = _stacked([s.attitude for s in scenarios], type(first.attitude), n_v, feedforward=first.attitude.feedforward)
    pid = _stacked([s.pid for s in scenarios], type(first.pid), n_f)
    circle = _Circle([s.trajectory for s in scenarios])
    yaw_p = np.array([s.yaw_rad for s in scenarios])
    yaw_f = np.tile(yaw_p, n_f)
    # columns: vehicle v of point p is column v * n_p + p (leaders first, then follower 1 of every point, ...)
    offsets = np.array([[s.world_offsets[f][a] for f in range(n_f) for s in scenarios] for a in range(3)])
    offset = Flat(tuple(offsets))
    chi = np.zeros((12, n_v * n_p))
    starts = np.array([s.start for s in scenarios], dtype=float).T
    chi[[0, 2, 4]] = np.tile(starts, n_v)
    acc = tuple(np.zeros(n_v * n_p) for _ in range(3))
    law_fn = STATELESS_LAWS.get(law)
    pid_state = PidState(tuple(np.zeros(n_f * n_p) for _ in range(3)))
    dob = _stacked([s.dob for s in scenarios], DobGains, n_f)
    dob_state = DobState(tuple(np.zeros(n_f * n_p) for _ in range(3)))
    dob_p = _stacked([s.dob for s in scenarios], DobGains, 1)     # under stt-dob the leader flies it too
    lead_dob = DobState(tuple(np.zeros(n_p) for _ in range(3)))
    # pulse j of every point: start (P,), end = start + duration (P,), force (3, P); on which vehicles
    pulses = [(np.array([s.disturbances[j].at_s for s in scenarios]),
               np.array([s.disturbances[j].at_s + s.disturbances[j].duration_s for s in scenarios]),
               np.array([s.disturbances[j].force_n for s in scenarios], dtype=float).T)
              for j in range(len(first.disturbances))]
    targets = [np.array([d.applies_to(v) for v in range(n_v)]) for d in first.disturbances]
    pulse_end = np.array([max((d.at_s + d.duration_s for d in s.disturbances), default=np.nan) for s in scenarios])

    t_end = steps * dt
    sum_sq, max_err, count = np.zeros(n_f * n_p), np.zeros(n_f * n_p), 0
    last_above = np.full(n_f * n_p, -1)          # last step k >= pulse end with err >= threshold
    err = np.zeros(n_f * n_p)
    min_cos_tilt = np.ones(n_p)
    active = np.ones(n_p, dtype=bool)            # not yet lost (a lost point stops, as simulate breaks)
    diverged_at = np.full(n_p, np.nan)
    reason = [None] * n_p
    last_k = np.full(n_p, steps)
    with np.errstate(all="ignore"):
        for k in range(steps + 1):
            t = k * dt
            # the logged sample k: states at t (simulate logs a row before it steps)
            p_l = (chi[0, :n_p], chi[2, :n_p], chi[4, :n_p])
            e = [np.tile(p_l[a], n_f) - chi[2 * a, n_p:] - offsets[a] for a in range(3)]
            err = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            live_f = np.tile(active, n_f)
            cos_tilt = np.cos(chi[6, n_p:]) * np.cos(chi[8, n_p:])
            min_cos_tilt = np.where(active, np.minimum(min_cos_tilt, cos_tilt.reshape(n_f, n_p).min(axis=0)),
                                    min_cos_tilt)
            if t >= t_end - final_window_s + 1e-9:
                sum_sq += np.where(live_f, err * err, 0.0)
                max_err = np.where(live_f, np.maximum(max_err, err), max_err)
                count += 1
            after = np.tile(t >= pulse_end, n_f) & live_f
            last_above = np.where(after & (err >= recovery_threshold_m), k, last_above)
            if k == steps:
                break
            ref = circle.sample(t)
            yaw_ref_p = (yaw_p, 0.0, 0.0)
            chi_l = chi[:, :n_p]
            acc_l = tuple(a[:n_p] for a in acc)
            if law == "stt-dob":                 # registry.leader_law_name, as simulate flies it
                lead_dob, cmd_l = stt_dob_law(lead_dob, ref, REST, OwnState(chi_l, acc_l), yaw_ref_p, dt, gains_p, dob_p,
                                              c_p, NUMPY)
            else:
                cmd_l = stt_law(ref, REST, OwnState(chi_l, acc_l), yaw_ref_p, gains_p, c_p, NUMPY)
            tile = lambda rows: tuple(np.tile(r, n_f) for r in rows)     # noqa: E731  the leader, once per follower
            seen = Flat(tile(chi_l[[0, 2, 4]]), tile(chi_l[[1, 3, 5]]), tile(acc_l), tile(cmd_l.jerk_cmd),
                        tile(cmd_l.snap_cmd))
            own_f = OwnState(chi[:, n_p:], tuple(a[n_p:] for a in acc))
            yaw_ref_f = (yaw_f, 0.0, 0.0)
            if law_fn is not None:
                cmd_f = law_fn(seen, offset, own_f, yaw_ref_f, gains_f, c_f, NUMPY)
            elif law == "stt-dob":
                dob_state, cmd_f = stt_dob_law(dob_state, seen, offset, own_f, yaw_ref_f, dt, gains_f, dob, c_f, NUMPY)
            else:
                pid_state, cmd_f = pid_law(pid_state, seen, offset, own_f, yaw_ref_f, dt, pid, gains_f, c_f, NUMPY)
            ref_att = AttitudeReference(*(tuple(_cat(a, b, n_p, n_f) for a, b in zip(getattr(cmd_l.attitude, name),
                                                                                    getattr(cmd_f.attitude, name)))
                                          for name in ("angles", "rates", "accels")))
            u1 = _cat(cmd_l.u1, cmd_f.u1, n_p, n_f)
            torques = attitude_control(chi, ref_att, 0.0, att, c_all, NUMPY)
            force = [np.zeros(n_v * n_p) for _ in range(3)]
            for (at, until, push), on_vehicle in zip(pulses, targets):
                on = (at <= t) & (t < until)                       # Disturbance.force_at, per point
                if on.any():
                    for v in np.nonzero(on_vehicle)[0]:
                        for a in range(3):
                            force[a][v * n_p:(v + 1) * n_p] += np.where(on, push[a], 0.0)
            u = (u1,) + tuple(torques)
            new = rk4_step_batch(chi, dt, u, 0.0, tuple(force), c_all)
            acc = translational_acceleration(new[6], new[8], new[10], u1, tuple(force), c_all, NUMPY)
            chi = np.where(np.tile(active, n_v), new, chi)
            _check_divergence(chi, n_p, n_v, t + dt, active, diverged_at, reason, last_k, k)
    return [point_summary(i, n_f, n_p, diverged_at, reason, min_cos_tilt, sum_sq, max_err, count, last_above, pulse_end,
                          last_k, dt, recovery_threshold_m, err) for i in range(n_p)]


def _check_divergence(chi, n_p, n_v, t_next, active, diverged_at, reason, last_k, k) -> None:
    """`simulate.divergence` and `simulate.lost` per point, vehicles in order, on the new states."""
    finite = np.isfinite(chi).reshape(12, n_v, n_p).all(axis=0)
    over = ((np.abs(chi[6]) > TURNED_OVER_RAD) | (np.abs(chi[8]) > TURNED_OVER_RAD)).reshape(n_v, n_p)
    far = (np.sqrt(chi[0] ** 2 + chi[2] ** 2 + chi[4] ** 2) > DIVERGENCE_RADIUS_M).reshape(n_v, n_p)
    bad = np.stack([~finite, over & finite, far & finite & ~over])          # (reason, vehicle, point)
    fresh = np.isnan(diverged_at) & bad.any(axis=(0, 1)) & active
    for p in np.nonzero(fresh)[0]:
        diverged_at[p] = t_next
        v = int(np.nonzero(bad[:, :, p].any(axis=0))[0][0])
        r = int(np.nonzero(bad[:, v, p])[0][0])
        reason[p] = divergence_reason(v, DIVERGENCE_REASONS[r])
    lost = ~(np.isfinite(chi) & (np.abs(chi) < LOST_BOUND)).reshape(12, n_v, n_p).all(axis=(0, 1))
    stop = lost & ~np.isnan(diverged_at) & active
    last_k[stop] = k
    active &= ~stop


def point_summary(i, n_f, n_p, diverged_at, reason, min_cos_tilt, sum_sq, max_err, count, last_above, pulse_end,
                  last_k, dt, threshold, err_last) -> dict:
    """Point i's `fleet sim --json` law summary from the metrics accumulated in flight (columns f * n_p + i)."""
    diverged = not math.isnan(diverged_at[i])
    followers = {}
    for f in range(n_f):
        col = f * n_p + i
        if diverged:
            followers[f"uav{f + 1}"] = {"final_rms_m": None, "final_max_m": None, "recovery_s": None}
            continue
        t_last = last_k[i] * dt
        recovery = None
        if not math.isnan(pulse_end[i]) and t_last > pulse_end[i] and err_last[col] < threshold:
            k = last_above[col]
            recovery = 0.0 if k < 0 else round(float((k + 1) * dt - pulse_end[i]), 6)
        followers[f"uav{f + 1}"] = {"final_rms_m": float(math.sqrt(sum_sq[col] / count)),
                                    "final_max_m": float(max_err[col]), "recovery_s": recovery}
    tilt = math.degrees(math.acos(min(max(float(min_cos_tilt[i]), -1.0), 1.0)))
    return {"diverged": diverged, "diverged_at_s": float(diverged_at[i]) if diverged else None,
            "diverged_reason": reason[i], "max_tilt_deg": round(tilt, 3), "followers": followers}
