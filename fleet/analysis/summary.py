"""The JSON summary of runs (`fleet sim --json`; `fleet report` extends it), and its table form."""
from __future__ import annotations

import math

import numpy as np

from fleet.analysis.metrics import final_window, follower_metrics, tilt_deg, whole_flight
from fleet.planning.scenario import Scenario
from fleet.sim.simulate import Run
from flightcore.estimation.floor import estimation_floor
from flightcore.laws.registry import leader_law_name


def last_pulse_end(scenario: Scenario) -> float | None:
    ends = [d.at_s + d.duration_s for d in scenario.disturbances]
    return max(ends) if ends else None


def law_summary(scenario: Scenario, run: Run) -> dict:
    err = np.linalg.norm(run.formation_errors(), axis=2)          # (K, n_f)
    followers = {}
    pulse_end = last_pulse_end(scenario)
    for i, vid in enumerate(scenario.follower_ids):
        followers[vid] = follower_metrics(run.t, err[:, i], pulse_end, run.diverged)
    if run.estimates is not None and not run.diverged:
        final = final_window(run.t)
        seen = run.seen_formation_errors()                                # the formation error the laws see
        eps = run.estimated_positions() - run.positions()                 # each vehicle's estimate error
        rel = eps[:, :1] - eps[:, 1:]                                     # e = e_hat - (eps_l - eps_f)
        for i, vid in enumerate(scenario.follower_ids):
            followers[vid]["seen_final_rms_m"] = _rms(seen[final, i])
            followers[vid]["estimate_error_final_rms_m"] = _rms(rel[final, i])
    tilt = tilt_deg(run.logs[:, 1:, 6], run.logs[:, 1:, 8]) if run.logs.shape[1] > 1 else np.zeros(1)
    max_tilt = float(np.max(tilt)) if tilt.size else 0.0
    return {"diverged": run.diverged, "diverged_at_s": run.diverged_at_s, "diverged_reason": run.diverged_reason,
            "max_tilt_deg": round(max_tilt, 3) if math.isfinite(max_tilt) else None, "followers": followers}


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(v * v, axis=-1))))


def floor_summary(scenario: Scenario) -> dict | None:
    """The estimation floor of the scenario's sensors (flightcore/estimation/floor.py), None if ideal."""
    if scenario.sensors.ideal:
        return None
    f = estimation_floor(scenario.sensors)
    return {"horizontal_m": round(f.horizontal_m, 5), "vertical_m": round(f.vertical_m, 5),
            "position_rms_m": round(f.position_m, 5), "formation_rms_m": round(f.formation_m, 5)}


def leader_summary(run: Run) -> dict:
    """Leader tracking error |p_ref - p_leader| (the same leader flies every law)."""
    err = np.linalg.norm(run.reference - run.positions()[:, 0, :], axis=1)
    return follower_metrics(run.t, err, None, run.diverged and not np.isfinite(err).all())


def summary(scenario: Scenario, runs: dict[str, Run]) -> dict:
    """The leader's figures come from a run whose leader flew STT (every law's but stt-dob's,
    flightcore/laws/registry.py `leader_law_name`), when there is one."""
    lead_law = next((law for law in runs if leader_law_name(law) == "stt"), next(iter(runs)))
    return {"scenario": scenario.name, "duration_s": scenario.duration_s, "dt_s": scenario.dt_s,
            "leader": {**leader_summary(runs[lead_law]), "law": leader_law_name(lead_law)},
            "laws": {law: law_summary(scenario, run) for law, run in runs.items()},
            "estimation_floor": floor_summary(scenario)}


def mission_summary(scenario: Scenario, runs: dict[str, Run]) -> dict:
    """A `fleet sim --mission` flight: the mission (file, when it started, items reached with their
    sim times, why it ended) and each law's followers' `whole_flight` error, `fleet report --json`'s
    definition, over the mission from its start (the hover before it is not counted)."""
    first = next(iter(runs.values()))
    wf = {}
    for law, run in runs.items():
        err = np.linalg.norm(run.formation_errors(), axis=2)
        err = err[np.asarray(run.t)[:len(err)] >= (run.mission or {}).get("started_at_s", 0.0) - 1e-9]
        wf[law] = {vid: whole_flight(err[:, i]) for i, vid in enumerate(scenario.follower_ids)}
    return {"mission": first.mission, "whole_flight": wf}


def mission_table(doc: dict) -> str:
    m = doc["mission"]
    lines = ["", f"mission {m['file']}: started at {m.get('started_at_s', 0.0):.3f} s, {len(m['reached'])} items "
                 f"reached, ended at {m['ended_at_s']:.3f} s: {m['ended']}",
             f"{'law':<9} {'follower':<9} {'whole-flight rms (m)':>21} {'whole-flight max (m)':>21}"]
    for law, followers in doc["whole_flight"].items():
        for vid, f in followers.items():
            lines.append(f"{law:<9} {vid:<9} {_fmt(f['rms_m']):>21} {_fmt(f['max_m']):>21}")
    return "\n".join(lines)


def _fmt(v, digits=6):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}" if 1e-3 <= abs(v) < 1000 or v == 0 else f"{v:.3e}"
    return str(v)


def table(doc: dict, description: str = "") -> str:
    w = max([9] + [len(law) for law in doc["laws"]])      # user laws' names are longer than the built-ins'
    lines = [f"scenario {doc['scenario']}: {description}".rstrip(": "),
             f"duration {doc['duration_s']} s, dt {doc['dt_s'] * 1000:g} ms; "
             f"leader ({doc['leader'].get('law', 'stt').upper()}) tracking rms {_fmt(doc['leader']['rms_m'], 4)} m, "
             f"final rms {_fmt(doc['leader']['final_rms_m'])} m",
             "",
             f"{'law':<{w}} {'follower':<9} {'rms (m)':>10} {'final rms (m)':>14} {'final max (m)':>14} "
             f"{'recovery (s)':>13} {'max tilt (deg)':>15}"]
    for law, s in doc["laws"].items():
        for vid, m in s["followers"].items():
            lines.append(f"{law:<{w}} {vid:<9} {_fmt(m['rms_m'], 4):>10} {_fmt(m['final_rms_m']):>14} "
                         f"{_fmt(m['final_max_m']):>14} {_fmt(m['recovery_s'], 2):>13} "
                         f"{_fmt(s['max_tilt_deg'], 1):>15}")
        if s["diverged"]:
            lines.append(f"{law:<{w}} DIVERGED at t = {s['diverged_at_s']:.3f} s: {s['diverged_reason']}")
    floor = doc.get("estimation_floor")
    if floor:
        lines += ["", f"estimation floor (flightcore/estimation/floor.py): with these sensors no estimator knows a "
                      f"vehicle's position better than {_fmt(floor['position_rms_m'], 4)} m rms "
                      f"({_fmt(floor['horizontal_m'], 4)} m per horizontal axis, {_fmt(floor['vertical_m'], 4)} m "
                      f"vertical), so no law's true formation error rms goes below {_fmt(floor['formation_rms_m'], 4)} m",
                  f"{'law':<{w}} {'follower':<9} {'final rms as the laws see it (m)':>33} "
                  f"{'final rms of the estimates relative error (m)':>46}"]
        for law, s in doc["laws"].items():
            for vid, m in s["followers"].items():
                lines.append(f"{law:<{w}} {vid:<9} {_fmt(m.get('seen_final_rms_m')):>33} "
                             f"{_fmt(m.get('estimate_error_final_rms_m')):>46}")
    return "\n".join(lines)
