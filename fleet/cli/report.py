"""`fleet report LOGDIR`: summarise a live fleet's log directory (table, JSON, figures)."""
from __future__ import annotations

import json
from pathlib import Path

from fleet.analysis.report import report
from fleet.analysis.summary import table
from flightcore.errors import UserError


def add_arguments(p) -> None:
    p.add_argument("logdir", metavar="LOGDIR", help="a `fleet up --log-dir` directory (fleet.json, uav<I>.csv)")
    p.add_argument("--out", metavar="DIR", help="write figures (PNG) and report.json here")
    p.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")
    p.add_argument("--mcap", action="store_true",
                   help="instead: the topics of LOGDIR/fleet.mcap (or of LOGDIR itself, a .mcap file), their "
                        "types, message counts and rates")


def live_lines(doc: dict) -> list[str]:
    """The live-only numbers of a report, one line each."""
    def fmt(v, unit, digits=3):
        return "-" if v is None else f"{v:.{digits}f}{unit}"
    lat = doc["latency_ms"]
    return [f"real-time factor (lowest vehicle) {fmt(doc['rtf'], '', 4)}",
            f"setpoint rate (lowest follower) {fmt(doc['setpoint_rate_hz'], ' Hz')}",
            f"latency leader sample -> follower setpoint: p50 {fmt(lat['p50'], ' ms')}, p99 {fmt(lat['p99'], ' ms')}"]


def run_mcap(args) -> int:
    from flightlink.mcap_log import FILE_NAME, summary
    path = Path(args.logdir)
    path = path if path.suffix == ".mcap" else path / FILE_NAME
    if not path.is_file():
        raise UserError(f"{path}: no such file (`fleet up --log-dir` and `fleet sim --out` write it)")
    try:
        rows = summary(path)
    except Exception as exc:               # a truncated or foreign file: one line naming it
        raise UserError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {str(exc)[:80]})") from None
    if args.json:
        print(json.dumps({"mcap": str(path), "topics": rows}))
        return 0
    width = max(len(r["topic"]) for r in rows) if rows else 5
    print(f"{'topic':<{width}}  {'type':<38} {'messages':>9} {'rate Hz':>8}")
    for r in rows:
        rate = "-" if r["rate_hz"] is None else f"{r['rate_hz']:.1f}"
        print(f"{r['topic']:<{width}}  {r['schema']:<38} {r['messages']:>9} {rate:>8}")
    return 0


def run(args) -> int:
    if args.mcap:
        return run_mcap(args)
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise UserError(f"--out: {out} exists and is not a directory")
    doc, fleet_run = report(Path(args.logdir))
    if out is not None:
        from fleet.analysis.figures import write_all
        out.mkdir(parents=True, exist_ok=True)
        write_all({fleet_run.law: fleet_run}, out)
        (out / "report.json").write_text(json.dumps(doc, indent=2) + "\n")
    if args.json:
        print(json.dumps(doc))
    else:
        print(table(doc, f"live fleet, {args.logdir}"))
        print("\n" + "\n".join(live_lines(doc)))
        if out is not None:
            print(f"\nwrote figures and report.json to {out}")
    return 0
