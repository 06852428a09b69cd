"""Tasks onto Dask (dask.distributed): a LocalCluster on this machine, or an existing scheduler.

    fleet sweep SPEC --workers 2                      one worker process per core on 127.0.0.1
    fleet sweep SPEC --scheduler tcp://host:8786      `dask scheduler` + `dask worker`s elsewhere

Each finished task's rows are written at once (fleet/sweep/results.py), so a sweep stopped at any
point resumes where it was; a worker that dies costs its running tasks, which Dask reschedules.
"""
from __future__ import annotations

import logging
import os
import pickle
import sys
import threading
import time
from typing import Callable

from fleet.sweep.results import SweepDir
from fleet.sweep.tasks import Task, run_task
from flightcore.errors import UserError

CONNECT_TIMEOUT_S = 10


def run_packed(packed: bytes) -> tuple[list[dict], float]:
    """run_task on a pickled Task (on a Dask worker)."""
    task: Task = pickle.loads(packed)
    return run_task(task)


def _client(scheduler: str | None, workers: int | None):
    from dask.distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s"), None
        except (OSError, TimeoutError) as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect ({exc.__class__.__name__}: "
                            f"{str(exc).splitlines()[0] if str(exc) else 'no answer'})") from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run(tasks: list[Task], out: SweepDir, done: set[str], attach: Callable[[dict], dict],
        scheduler: str | None = None, workers: int | None = None, bar: bool = False,
        say: Callable[[str], None] = lambda line: print(line, file=sys.stderr)) -> dict:
    """Fly every task not in `done`, writing each as it finishes; returns figures of the run."""
    from dask.distributed import as_completed, progress
    todo = [t for t in tasks if t.key not in done]
    client, cluster = _client(scheduler, workers)
    started = time.monotonic()
    try:
        n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
        say(f"sweep: {len(todo)} of {len(tasks)} tasks to fly on {n_workers} worker(s) at {client.scheduler.address}; "
            f"dashboard {client.dashboard_link}")
        if not todo:
            return {"tasks_run": 0, "workers": n_workers, "wall_s": 0.0, "busy_s": 0.0, "overhead_ms": 0.0}
        # each task travels as one pickle: Dask walks plain arguments (tuples, dataclasses) looking for
        # its own keys, which for 10,000 points' Scenarios took seconds before the first task started
        futures = client.map(run_packed, [pickle.dumps(t, protocol=pickle.HIGHEST_PROTOCOL) for t in todo],
                             key=[f"fleet-sweep-{t.key}" for t in todo])
        if bar:
            threading.Thread(target=progress, args=(futures,), kwargs={"notebook": False, "multi": False},
                             daemon=True).start()
        by_key = {f.key: t for f, t in zip(futures, todo)}
        busy = 0.0
        for future in as_completed(futures):
            task = by_key[future.key]
            rows, seconds = future.result()
            busy += seconds
            out.write_part(task.key, [attach(row) for row in rows])
            future.release()
        if bar:
            print(file=sys.stderr if not sys.stdout.isatty() else sys.stdout)
        wall = time.monotonic() - started
        # what the workers' wall time did not spend flying, per task: scheduling, transfer, the tail
        overhead_ms = 1e3 * max(0.0, wall * min(n_workers, len(todo)) - busy) / len(todo)
        return {"tasks_run": len(todo), "workers": n_workers, "wall_s": wall, "busy_s": busy,
                "overhead_ms": overhead_ms}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
