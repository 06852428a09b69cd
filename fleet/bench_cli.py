"""`fleet bench batch`: closed-loop and plant-only speed of the batch engines (figures, not tests)."""
from __future__ import annotations

import json
import resource
import time

from fleet.batch import NumpyEngine, ScalarEngine, grid_offsets, initial_states, plant_only_numpy
from sitl.errors import UserError

SCALAR_MAX_N = 8      # below this many vehicles plain floats beat numpy's per-call overhead


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="bench", required=True, parser_class=type(p))
    b = sub.add_parser("batch", help="closed-loop drone-steps per second, and the plant alone, in one run")
    b.add_argument("--drones", type=int, default=1000, help="number of vehicles N (default 1000)")
    b.add_argument("--seconds", type=float, default=3.0, help="wall-clock budget per measurement (default 3)")
    b.add_argument("--engine", choices=("auto", "scalar", "numpy"), default="auto",
                   help=f"auto: scalar for N <= {SCALAR_MAX_N}, numpy above")
    b.add_argument("--json", action="store_true", help="print one JSON document")
    b.set_defaults(func=run_batch)
    live = sub.add_parser("live", help="N live vehicles in formation: real-time factor, setpoint rate, latency, CPU")
    live.add_argument("--drones", type=int, default=30, help="number of vehicles N (default 30)")
    live.add_argument("--seconds", type=float, default=10.0, help="measurement window (default 10)")
    live.add_argument("--vehicles-per-sitl", type=int, metavar="K", help="vehicles per sitl process (default auto)")
    live.add_argument("--router", metavar="ENDPOINT", help="where the embedded router listens")
    live.add_argument("--json", action="store_true", help="print one JSON document")
    live.set_defaults(func=run_live)


def _timed(step, budget_s: float, min_steps: int = 5) -> tuple[int, float]:
    """Call step() until the budget is spent; returns (steps, seconds)."""
    t0 = time.perf_counter()
    n = 0
    while True:
        step()
        n += 1
        elapsed = time.perf_counter() - t0
        if n >= min_steps and elapsed >= budget_s:
            return n, elapsed


def run_batch(args) -> int:
    n = args.drones
    if n < 1:
        raise UserError(f"--drones: must be at least 1, got {n}")
    if not args.seconds > 0:
        raise UserError(f"--seconds: must be positive, got {args.seconds}")
    dt = 0.001
    offsets = grid_offsets(n)
    chi0 = initial_states(offsets)
    engine_name = args.engine if args.engine != "auto" else ("scalar" if n <= SCALAR_MAX_N else "numpy")
    engine = (ScalarEngine if engine_name == "scalar" else NumpyEngine)(chi0, offsets, dt)
    steps, wall = _timed(engine.step, args.seconds)
    closed = n * steps / wall
    chunk = max(1, int(2000 / max(1, n // 100 + 1)))
    state = {"chi": chi0.copy()}

    def plant_chunk():
        state["chi"] = plant_only_numpy(state["chi"], dt, chunk)
    chunks, pwall = _timed(plant_chunk, args.seconds, min_steps=1)
    plant = n * chunks * chunk / pwall
    doc = {"drones": n, "engine": engine_name, "dt_s": dt,
           "closed_loop_drone_steps_per_s": round(closed), "plant_only_drone_steps_per_s": round(plant),
           "closed_loop_real_time_factor": round(closed / n * dt, 2),
           "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"N = {n} ({engine_name} engine, dt = 1 ms)")
        print(f"  closed loop (model + attitude + STT): {closed:,.0f} drone-steps/s "
              f"({doc['closed_loop_real_time_factor']}x real time per drone)")
        print(f"  plant only (numpy model + RK4):       {plant:,.0f} drone-steps/s")
        print(f"  peak RSS {doc['peak_rss_mb']} MB")
    return 0


def run_live(args) -> int:
    from fleet.bench_live import measure
    if not 2 <= args.drones <= 200:
        raise UserError(f"--drones: must be 2..200, got {args.drones}")
    if not args.seconds > 0:
        raise UserError(f"--seconds: must be positive, got {args.seconds}")
    try:
        doc = measure(args.drones, args.seconds, router=args.router, vehicles_per_sitl=args.vehicles_per_sitl)
    except RuntimeError as exc:
        raise UserError(str(exc)) from None
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"N = {doc['drones']} live vehicles in {doc['sitl_processes']} sitl processes, {doc['seconds']} s:")
        print(f"  real-time factor min {doc['rtf_min']}, median {doc['rtf_median']}")
        print(f"  follower setpoint rate min {doc['setpoint_rate_hz_min']} Hz")
        print(f"  latency leader sample -> follower setpoint p50 {doc['latency_ms_p50']} ms, p99 {doc['latency_ms_p99']} ms")
        print(f"  CPU % {doc['cpu_percent']}, RSS MB {doc['rss_mb']}")
    return 0
