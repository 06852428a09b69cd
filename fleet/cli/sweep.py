"""`fleet sweep SPEC.toml`: where the laws hold and where they break, over many scenario variations."""
from __future__ import annotations

import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from flightcore.errors import UserError


def add_arguments(p) -> None:
    p.add_argument("spec", metavar="SPEC.toml", help="base scenario, laws, and the dimensions to vary (docs/tutorials/sweep.md)")
    p.add_argument("--out", metavar="DIR", help="write results.parquet, the spec and figures here; "
                   "an interrupted sweep with the same --out resumes")
    p.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (tcp://host:8786); "
                   "default: a LocalCluster on this machine")
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: one per core)")
    p.set_defaults(func=run)


def summary_lines(rows: list[dict], laws: tuple) -> list[str]:
    w = max([9] + [len(law) for law in laws])
    lines = [f"{'law':<{w}} {'points':>7} {'diverged':>9} {'<= 1 cm':>8} {'median final max (m)':>21} "
             f"{'worst (m)':>10}"]
    for law in laws:
        mine = [r for r in rows if r["law"] == law]
        ok = sorted(r["final_max_m"] for r in mine if not r["diverged"])
        median, worst = (f"{ok[len(ok) // 2]:.3g}", f"{ok[-1]:.3g}") if ok else ("-", "-")
        lines.append(f"{law:<{w}} {len(mine):>7} {sum(r['diverged'] for r in mine):>9} "
                     f"{sum(v <= 0.01 for v in ok):>8} {median:>21} {worst:>10}")
    return lines


def fallback_lines(pts, law_choices) -> list[str]:
    """Which points the fast engines cannot fly, and why: they fly one by one through `simulate`."""
    from fleet.sim.formation_batch import unbatchable
    from fleet.sim.user_law import ExternalLaw
    lines = []
    why = Counter(r for r in (unbatchable(p.scenario) for p in pts) if r is not None)
    if why:
        lines.append(f"sweep: {sum(why.values())} of {len(pts)} points fly one by one in `simulate`: "
                     + ", ".join(f"{n} for {reason}" for reason, n in why.most_common()))
    users = [c.name for c in law_choices if isinstance(c, ExternalLaw)]
    if users:
        lines.append(f"sweep: {', '.join(users)} fl{'ies' if len(users) == 1 else 'y'} every point in `simulate` "
                     "(the fast engines run the built-in laws)")
    return lines


def run(args) -> int:
    from fleet.sweep.spec import load_spec, points
    from fleet.sweep.tasks import make_tasks
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers: expected at least 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise UserError("--workers: only for the local cluster; an external scheduler has its own workers")
    if args.scheduler and not args.scheduler.startswith(("tcp://", "tls://", "inproc://", "ws://", "wss://")):
        raise UserError(f"--scheduler: expected an address like tcp://host:8786, got {args.scheduler!r}")
    spec = load_spec(args.spec)
    t0 = time.monotonic()
    pts = points(spec)                                     # every point validated before anything flies
    tasks = make_tasks(pts, spec.law_choices, spec.batch)
    say = (lambda line: print(line, file=sys.stderr)) if args.json else print
    say(f"sweep: {len(pts)} points x {len(spec.laws)} laws ({', '.join(spec.laws)}) of {Path(spec.base).stem}, "
        f"{len(tasks)} tasks of up to {spec.batch} points")
    for line in fallback_lines(pts, spec.law_choices):
        say(line)
    return _fly(args, spec, pts, tasks, say, t0)


def _fly(args, spec, pts, tasks, say, t0) -> int:
    from fleet.sweep import runner
    from fleet.sweep.results import SweepDir, json_document
    if args.out:
        out_path = Path(args.out)
        if out_path.exists() and not out_path.is_dir():
            raise UserError(f"--out: {out_path} exists and is not a directory")
        scratch = None
    else:
        scratch = tempfile.TemporaryDirectory(prefix="fleet-sweep-")
        out_path = Path(scratch.name)
    try:
        out = SweepDir(out_path)
        done = out.open(spec, len(pts))
        if done:
            say(f"sweep: resuming {out_path}: {len(done)} of {len(tasks)} tasks already flown")
        params = {p.index: p.params for p in pts}
        figures = runner.run(tasks, out, done, lambda row: {**row, "params": params[row["point"]]},
                             scheduler=args.scheduler, workers=args.workers,
                             bar=sys.stdout.isatty() and not args.json, say=say)
        rows = out.read_parts()
        if len(rows) != len(pts) * len(spec.laws):
            raise UserError(f"sweep: {len(rows)} results for {len(pts) * len(spec.laws)} point-laws: "
                            f"{out_path}/parts is not this sweep's (remove it)")
        out.write_results(rows)
        wall = time.monotonic() - t0
        flown = sum(len(t.indices) * len(t.laws) for t in tasks if t.key not in done)
        rate = flown / figures["wall_s"] if figures["tasks_run"] else None
        if args.out:
            from fleet.sweep.figures import heatmaps, scatters
            laws = list(spec.laws)
            written = heatmaps(rows, spec.keys, laws, out_path) + scatters(rows, spec.keys, laws, out_path)
            say(f"wrote results.parquet, spec.toml and {len(written)} figures to {out_path}")
        for line in summary_lines(rows, spec.laws):
            say(line)
        say(f"sweep: {figures['tasks_run']} tasks flown on {figures['workers']} worker(s) in {figures['wall_s']:.1f} s"
            + (f" ({rate:.1f} point-laws/s; Dask's overhead {figures['overhead_ms']:.0f} ms per task)" if rate else "")
            + f"; {wall:.1f} s in all")
        engines = dict(Counter(r["engine"] for r in rows))      # native (C), batch (numpy), scalar (simulate)
        say("sweep: engines " + ", ".join(f"{name} {n} point-laws" for name, n in sorted(engines.items())))
        if args.json:
            speed = {"pairs_per_s": round(rate, 1) if rate else None, "flying_s": round(figures["wall_s"], 3),
                     "dask_overhead_ms_per_task": round(figures["overhead_ms"], 1), "engines": engines}
            print(json.dumps(json_document(rows, spec.keys, len(pts), wall, speed)))
        return 0
    finally:
        if scratch is not None:
            scratch.cleanup()
