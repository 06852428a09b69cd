"""Sweep tasks: batches of points of one structure and the laws that fly them, and what a worker
does with one.

Points that the fast engines can fly (fleet/sim/formation_batch.py `unbatchable`) share a task with
others of their structure, and the built-in laws that fly one leader share it too: the C engine
(fleet/sim/native/formation.py) flies each point's leader once for all of them. A worker without a
C compiler flies the same task in the numpy engine, one law at a time; the row's `engine` says
which. The rest fly one by one through `simulate`. Either way a point's result is what
`fleet sim --json` reports for it, reduced to its worst follower.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from fleet.analysis.metrics import FINAL_WINDOW_S, RECOVERY_THRESHOLD_M
from fleet.analysis.summary import law_summary
from fleet.planning.scenario import Scenario
from fleet.sim.formation_batch import fly_batch, structure, unbatchable
from fleet.sim.simulate import simulate
from fleet.sim.user_law import ExternalLaw, law_key
from fleet.sweep.spec import Point

SCALAR_BATCH = 8     # points per task that fly one by one (a task still costs ~1 s, not ~10 ms)


@dataclass(frozen=True)
class Task:
    key: str                 # "<laws>-<n>": the same spec gives the same tasks, which resuming relies on
    laws: tuple              # the law keys this task flies every point with (a user law's declared name)
    indices: tuple
    scenarios: tuple         # of Scenario, in the order of indices
    vectorised: bool
    choice: object = None    # a scalar task's one law: the built-in name or the ExternalLaw (its file's text)


def law_groups(laws: tuple) -> list[tuple]:
    """The laws' keys in the groups that share a vectorised task: every built-in law but stt-dob
    (whose leader flies STT-DOB) in one, stt-dob alone; user laws have no vectorised task."""
    keys = [law_key(law) for law in laws if not isinstance(law, ExternalLaw)]
    shared = tuple(k for k in keys if k != "stt-dob")
    return [g for g in (shared, ("stt-dob",) if "stt-dob" in keys else ()) if g]


def make_tasks(points: list[Point], laws: tuple, batch: int) -> list[Task]:
    """Group points by structure (vectorised) or alone (scalar), then cut groups into tasks. A
    user law (fleet/sim/user_law.py) flies every point through `simulate`: the fast engines run
    only the built-ins."""
    groups: dict = {}
    for p in points:
        why = unbatchable(p.scenario)
        groups.setdefault(("batch", structure(p.scenario)) if why is None else ("scalar",), []).append(p)
    tasks = []

    def cut(members, size, laws_key, vectorised, choice=None):
        for i in range(0, len(members), size):
            chunk = members[i:i + size]
            tasks.append(Task(f"{'+'.join(laws_key)}-{len(tasks):05d}", laws_key, tuple(p.index for p in chunk),
                              tuple(p.scenario for p in chunk), vectorised, choice))

    for group in law_groups(laws):
        for (kind, *_), members in groups.items():
            if kind == "batch":
                cut(members, batch, group, True)
    for law in laws:
        key = law_key(law)
        alone = list(points) if isinstance(law, ExternalLaw) else groups.get(("scalar",), [])
        cut(alone, SCALAR_BATCH, (key,), False, law)
    return tasks


def worst(summary: dict) -> dict:
    """A law summary reduced to one row: the worst follower's final errors and recovery."""
    followers = list(summary["followers"].values())
    row = {"diverged": summary["diverged"], "diverged_at_s": summary["diverged_at_s"],
           "diverged_reason": summary["diverged_reason"], "max_tilt_deg": summary["max_tilt_deg"]}
    for key in ("final_rms_m", "final_max_m", "recovery_s"):
        values = [f[key] for f in followers]
        row[key] = None if any(v is None for v in values) else max(values)
    return row


def fly_scalar(scenario: Scenario, law) -> dict:
    return law_summary(scenario, simulate(scenario, law))


def fly_vectorised(scenarios: list[Scenario], laws: tuple) -> tuple[dict, str]:
    """{law: per point summaries} from the C engine, as many laws a call as its vehicles hold, or from
    numpy's where it cannot build or the followers alone do not fit; the engine's name."""
    from fleet.sim.native.formation import MAX_VEHICLES, fly_points
    from flightlink.native.build import KernelUnavailable
    per_call = (MAX_VEHICLES - 1) // len(scenarios[0].offsets)
    if per_call >= 1:
        try:
            out: dict = {}
            for i in range(0, len(laws), per_call):
                out.update(fly_points(scenarios, laws[i:i + per_call], FINAL_WINDOW_S, RECOVERY_THRESHOLD_M))
            return out, "native"
        except (KernelUnavailable, OSError):
            pass
    return {law: fly_batch(scenarios, law, FINAL_WINDOW_S, RECOVERY_THRESHOLD_M) for law in laws}, "batch"


def run_task(task: Task) -> tuple[list[dict], float]:
    """Fly one task (on a Dask worker): rows of {point, law, engine, final_rms_m, ...}, and its seconds."""
    started = time.perf_counter()
    if task.vectorised:
        by_law, engine = fly_vectorised(list(task.scenarios), task.laws)
    else:
        (law,) = task.laws
        by_law = {law: [fly_scalar(sc, task.choice if task.choice is not None else law) for sc in task.scenarios]}
        engine = "scalar"
    rows = [{"point": i, "law": law, "engine": engine, **worst(s)}
            for law in task.laws for i, s in zip(task.indices, by_law[law])]
    return rows, time.perf_counter() - started
