"""`fleet bench batch`: closed-loop and plant-only speed of the batch engines (figures, not tests)."""
from __future__ import annotations

import json
import resource
import time

from fleet.cli.agent_args import add_agent_processes, add_link, agent_processes
from fleet.cli.instance_args import add_instances, check_instances
from fleet.sim.batch import NumpyEngine, ScalarEngine, grid_offsets, initial_states, plant_only_numpy
from flightcore.errors import UserError
from flightlink.ports import check_port

SCALAR_MAX_N = 8      # below this many vehicles plain floats beat numpy's per-call overhead


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="bench", required=True, parser_class=type(p))
    b = sub.add_parser("batch", help="closed-loop drone-steps per second, and the plant alone, in one run")
    b.add_argument("--drones", default="1000", metavar="N[,N...]",
                   help="number of vehicles N, or a list (each measured in a fresh process); default 1000")
    b.add_argument("--seconds", type=float, default=3.0, help="wall-clock budget per measurement (default 3)")
    b.add_argument("--engine", choices=("auto", "kernel", "simd", "scalar", "numpy"), default="auto",
                   help="closed-loop engine: the C kernel (auto, when a C compiler is there), the C kernel four "
                        "drones per vector (simd: vector sin/cos/atan, within 1e-12 of the kernel), plain floats "
                        f"(auto without one for N <= {SCALAR_MAX_N}), or numpy")
    b.add_argument("--threads", type=int, default=1, metavar="K",
                   help="run the C kernel's drones in K threads, one part each (default 1: the host-speed probe "
                        "printed beside every figure is always 1 thread, N = 1000)")
    b.add_argument("--json", action="store_true", help="print one JSON document")
    b.set_defaults(func=run_batch)
    live = sub.add_parser("live", help="N live vehicles in formation: real-time factor, setpoint rate, latency, CPU")
    live.add_argument("--drones", type=int, default=30, help="number of vehicles N (default 30)")
    live.add_argument("--seconds", type=float, default=10.0, help="measurement window (default 10)")
    live.add_argument("--vehicles-per-sitl", type=int, metavar="K", help="vehicles per sitl process (default auto)")
    live.add_argument("--router", metavar="ENDPOINT", help="where the embedded router listens")
    live.add_argument("--lockstep", action="store_true",
                      help="fly on the lockstep clock; --seconds then counts sim time and rates are per sim second")
    live.add_argument("--speed", default="max", metavar="F|max", help="with --lockstep: the clock's speed (default max)")
    live.add_argument("--sweep", metavar="N,N,...",
                      help="measure each N in turn (a fresh process each, the probe before each) and print where "
                           "real time breaks: the knee (rtf_min < 0.98 or a follower under 95 setpoints/s)")
    live.add_argument("--json", action="store_true", help="print one JSON document")
    add_agent_processes(live)
    add_instances(live)
    add_link(live)
    live.add_argument("--px4-zenoh", choices=("on", "off"), default="on",
                      help="the vehicles' PX4 Zenoh interface (sitl --px4-zenoh; default on, as `fleet up`): off "
                           "measures what it costs while no one reads it")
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


def _engine(name: str, n: int, chi0, offsets, dt, threads: int = 1):
    from fleet.sim.native.batch import KernelEngine, KernelUnavailable, ThreadedKernelEngine
    note = None
    if name in ("auto", "kernel", "simd"):
        simd = name == "simd"
        try:
            if threads > 1:
                return name if simd else "kernel", ThreadedKernelEngine(chi0, offsets, dt, threads, simd=simd), None
            return name if simd else "kernel", KernelEngine(chi0, offsets, dt, simd=simd), None
        except (KernelUnavailable, OSError) as exc:
            if name != "auto":
                raise UserError(f"--engine {name}: {exc}") from None
            note = f"C kernel unavailable ({exc}); Python engine used"
    if name == "scalar" or (name == "auto" and n <= SCALAR_MAX_N):
        return "scalar", ScalarEngine(chi0, offsets, dt), note
    return "numpy", NumpyEngine(chi0, offsets, dt), note


def measure_batch(n: int, seconds: float, engine: str = "auto", threads: int = 1) -> dict:
    dt = 0.001
    offsets = grid_offsets(n)
    chi0 = initial_states(offsets)
    name, eng, note = _engine(engine, n, chi0, offsets, dt, threads)
    native = name in ("kernel", "simd")
    if threads > 1 and not native:
        note = (note + "; " if note else "") + f"--threads {threads}: only the C kernel runs in threads, 1 used"
    if native:
        chunk = max(1, int(20000 / n))
        steps, wall = _timed(lambda: eng.run(chunk), seconds, min_steps=2)
        steps *= chunk
    else:
        steps, wall = _timed(eng.step, seconds)
    closed = n * steps / wall
    chunk = max(1, int(2000 / max(1, n // 100 + 1)))
    state = {"chi": chi0.copy()}

    def plant_chunk():
        state["chi"] = plant_only_numpy(state["chi"], dt, chunk)
    chunks, pwall = _timed(plant_chunk, seconds, min_steps=1)
    plant = n * chunks * chunk / pwall
    if hasattr(eng, "close"):
        eng.close()
    doc = {"drones": n, "engine": name, "threads": threads if native else 1, "dt_s": dt,
           "closed_loop_drone_steps_per_s": round(closed), "plant_only_drone_steps_per_s": round(plant),
           "closed_loop_real_time_factor": round(closed / n * dt, 2),
           "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    if note:
        doc["note"] = note
    return doc


def run_batch(args) -> int:
    try:
        sizes = [int(v) for v in str(args.drones).split(",")]
    except ValueError:
        raise UserError(f"--drones: expected N or N,N,..., got {args.drones!r}") from None
    if any(n < 1 for n in sizes):
        raise UserError(f"--drones: every N must be at least 1, got {args.drones}")
    if not args.seconds > 0:
        raise UserError(f"--seconds: must be positive, got {args.seconds}")
    if not 1 <= args.threads <= 64:
        raise UserError(f"--threads: must be 1..64, got {args.threads}")
    if len(sizes) == 1:
        docs = [measure_batch(sizes[0], args.seconds, args.engine, args.threads)]
    else:                       # a fresh process per N, so each peak RSS is its own
        import subprocess
        import sys
        docs = []
        for n in sizes:
            r = subprocess.run([sys.executable, "-m", "fleet.cli", "bench", "batch", "--drones", str(n), "--seconds",
                                str(args.seconds), "--engine", args.engine, "--threads", str(args.threads), "--json"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                raise UserError(f"bench batch N = {n} failed: {r.stderr.strip().splitlines()[-1:]}")
            docs.append(json.loads(r.stdout))
    # the host's speed as every figure quotes it: the 1-thread scalar kernel, N = 1000
    probe = batch_probe() if args.threads > 1 or args.engine == "simd" else None
    if probe is not None:
        for doc in docs:
            doc["probe_drone_steps_per_s"] = round(probe)
    if args.json:
        print(json.dumps(docs[0] if len(docs) == 1 else {"runs": docs}))
        return 0
    if probe is not None:
        print(f"probe (1 thread, N = 1000): {probe:,.0f} drone-steps/s")
    for doc in docs:
        n = doc["drones"]
        threads = f", {doc['threads']} threads" if doc.get("threads", 1) > 1 else ""
        print(f"N = {n} ({doc['engine']} engine{threads}, dt = 1 ms)" + (f"  [{doc['note']}]" if doc.get("note") else ""))
        print(f"  closed loop (model + attitude + STT): {doc['closed_loop_drone_steps_per_s']:,} drone-steps/s "
              f"({doc['closed_loop_real_time_factor']}x real time per drone)")
        print(f"  plant only (numpy model + RK4):       {doc['plant_only_drone_steps_per_s']:,} drone-steps/s")
        print(f"  peak RSS {doc['peak_rss_mb']} MB")
    return 0


KNEE_RTF, KNEE_RATE_HZ = 0.98, 95.0


def run_live_sweep(args) -> int:
    """--sweep: each N in a fresh `fleet bench live --json` (which measures the probe before its
    fleet), then the table."""
    import subprocess
    import sys
    try:
        sizes = [int(x) for x in args.sweep.split(",")]
    except ValueError:
        raise UserError(f"--sweep: expected comma-separated vehicle counts, got {args.sweep!r}") from None
    if not sizes or any(not 2 <= n <= 200 for n in sizes):
        raise UserError(f"--sweep: every N must be 2..200, got {args.sweep}")
    for n in sizes:
        check_instances(args.first_instance, n)
    rows = []
    for n in sizes:
        argv = [sys.executable, "-m", "fleet.cli", "bench", "live", "--drones", str(n), "--seconds", str(args.seconds),
                "--first-instance", str(args.first_instance), "--gcs-port", str(args.gcs_port), "--json"]
        argv += (["--router", args.router] if args.router else []) + (["--lockstep", "--speed", args.speed]
                                                                      if args.lockstep else [])
        argv += ["--agent-processes", str(agent_processes(args.agent_processes, n)), "--link", args.link,
                 "--px4-zenoh", args.px4_zenoh]
        r = subprocess.run(argv, capture_output=True, text=True)
        if r.returncode != 0:
            raise UserError(f"bench live N = {n} failed: {(r.stderr.strip().splitlines() or ['?'])[-1]}")
        doc = json.loads(r.stdout)              # the probe measured in the child, just before its fleet
        probe = doc["probe_drone_steps_per_s"]
        rows.append(doc)
        if not args.json:
            c = doc["cost_us_per_drone_per_sim_s"]
            print(f"N = {n:>3}: rtf min {doc['rtf_min']}, setpoints min {doc['setpoint_rate_hz_min']} Hz, latency p50 "
                  f"{doc['latency_ms_p50']} p99 {doc['latency_ms_p99']} ms, CPU % {doc['cpu_percent']}, "
                  f"{sum(c.values()) / 1000:.1f} ms CPU per "
                  f"drone per sim s  [probe {probe / 1e6:.2f} M drone-steps/s]", flush=True)
    knee = next((d["drones"] for d in rows if d["rtf_min"] is None or d["rtf_min"] < KNEE_RTF
                 or (d["setpoint_rate_hz_min"] or 0) < KNEE_RATE_HZ), None)
    if args.json:
        print(json.dumps({"runs": rows, "knee_drones": knee}))
    elif knee is None:
        print(f"knee: not reached up to N = {sizes[-1]} (rtf_min >= {KNEE_RTF}, setpoints >= {KNEE_RATE_HZ} Hz)")
    else:
        print(f"knee: real time breaks at N = {knee} (rtf_min < {KNEE_RTF} or setpoints < {KNEE_RATE_HZ} Hz)")
    return 0


def run_live(args) -> int:
    from fleet.cli.bench_live import measure
    if args.sweep:
        return run_live_sweep(args)
    if not 2 <= args.drones <= 200:
        raise UserError(f"--drones: must be 2..200, got {args.drones}")
    if not args.seconds > 0:
        raise UserError(f"--seconds: must be positive, got {args.seconds}")
    check_instances(args.first_instance, args.drones)
    check_port("--gcs-port", args.gcs_port)
    if args.link == "px4-zenoh" and args.px4_zenoh == "off":
        raise UserError("--link px4-zenoh: the agents fly over the vehicles' PX4 Zenoh interface; not with --px4-zenoh off")
    from fleet.cli.clock import parse_speed
    speed = parse_speed(args.speed) if args.lockstep else 0.0
    probe = batch_probe()
    try:
        doc = measure(args.drones, args.seconds, router=args.router, vehicles_per_sitl=args.vehicles_per_sitl,
                      first_instance=args.first_instance, gcs_port=args.gcs_port, lockstep=args.lockstep,
                      speed=speed, agent_processes=agent_processes(args.agent_processes, args.drones),
                      link=args.link, px4_zenoh=args.px4_zenoh == "on")
    except RuntimeError as exc:
        raise UserError(str(exc)) from None
    if args.json:                        # the probe beside the figures there too
        print(json.dumps({**doc, "probe_drone_steps_per_s": probe}))
    else:
        print(f"host probe (fleet bench batch --drones 1000): {probe / 1e6:.2f} M drone-steps/s")
        agents = f"{doc['agent_processes']} agent processes" if doc["agent_processes"] else "agents in the manager"
        print(f"N = {doc['drones']} live vehicles in {doc['sitl_processes']} sitl processes, {agents}, "
              f"--link {doc['link']}, PX4 Zenoh interface {'on' if doc['px4_zenoh'] else 'off'}, {doc['seconds']} s:")
        print(f"  real-time factor min {doc['rtf_min']}, median {doc['rtf_median']}")
        print(f"  follower setpoint rate min {doc['setpoint_rate_hz_min']} Hz")
        print(f"  latency leader sample -> follower setpoint p50 {doc['latency_ms_p50']} ms, p99 {doc['latency_ms_p99']} ms")
        print(f"  CPU % {doc['cpu_percent']}, RSS MB {doc['rss_mb']}")
        print("  engines: " + "; ".join(f"{side} " + ", ".join(f"{k} x{v}" for k, v in sorted(c.items(), key=str))
                                        for side, c in doc["engines"].items()))
        from fleet.cli.bench_costs import print_table
        print_table(doc["cost_us_per_drone_per_sim_s"])
        if args.lockstep:
            print(f"  lockstep speed {doc['lockstep_speed']}: {doc['sim_seconds']} sim s in {doc['seconds']} wall s = "
                  f"{doc['sim_s_per_wall_s']} sim s per wall s; setpoint rate per sim second; "
                  f"CPU ms per drone per sim s {doc['cpu_ms_per_drone_per_sim_s']}; "
                  f"formation error max {doc['formation_error_m_max']} m")
    return 0


def batch_probe() -> float:
    """The host's speed now: `fleet bench batch --drones 1000`'s closed-loop drone-steps/s over 1 s,
    printed beside every live figure (this VM's speed drifts through the day)."""
    return float(measure_batch(1000, 1.0, "auto")["closed_loop_drone_steps_per_s"])
