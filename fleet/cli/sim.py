"""`fleet sim`: run a scenario in-process under one or all laws; table, JSON, figures, CSV. With
`--mission FILE` the leader flies a QGroundControl mission as PX4 flies it (fleet/sim/mission_leader.py)."""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from fleet.analysis.summary import mission_summary, mission_table, summary, table
from fleet.cli.progress import ProgressBar
from fleet.planning.scenario import LIVE_SCENARIO as MISSION_SCENARIO  # fleet up's, as a live mission flies
from fleet.planning.scenario import load_scenario
from fleet.sim.live_path import live_path
from fleet.sim.mission_leader import MAX_MISSION_S, load_mission
from fleet.sim.simulate import simulate
from fleet.sim.user_law import ExternalLaw, law_choices, law_key, law_params
from flightcore.errors import UserError
from flightcore.laws.registry import LAW_NAMES


def law_list(text: str) -> tuple:
    """`--law stt,saa-paper`, `--law all`, user laws `FILE.py:ATTR` / `module:ATTR` / an installed
    name (fleet/sim/user_law.py): the laws in the order given, each loaded and known."""
    return law_choices(text, "--law")


def add_arguments(p) -> None:
    p.add_argument("--scenario", metavar="NAME|PATH",
                   help="a scenario of configs/scenarios (e.g. paper-6pi-10s) or a TOML file (required without "
                   f"--mission; with it the formation, vehicle and sensors, default {MISSION_SCENARIO}, fleet up's)")
    p.add_argument("--mission", metavar="FILE",
                   help="the leader flies this QGroundControl .plan or QGC WPL 110 .waypoints mission through PX4's "
                   "navigator and position controller, from a hover in formation; the followers fly on its measured "
                   "state; the run ends with the mission (landed, or 2 s after its last item) or at --duration")
    p.add_argument("--duration", type=float, metavar="S",
                   help=f"fly at most S seconds (default: the scenario's; with --mission {MAX_MISSION_S:g})")
    p.add_argument("--law", default="all", type=law_list, metavar="LAW[,LAW...]|all",
                   help=f"laws flying the followers, a comma list of {', '.join(LAW_NAMES)}, laws of your own "
                   "(FILE.py:ATTR, module:ATTR, a name installed in the entry-point group stt_fleet.laws), or all "
                   "(default); the leader flies STT")
    p.add_argument("--out", metavar="DIR",
                   help="write figures (PNG), summary.json, timeseries.csv and <law>/uav<I>.ulg (PX4 logs) here")
    p.add_argument("--json", action="store_true", help="print exactly one JSON document on stdout")


def run(args) -> int:
    if args.scenario is None and args.mission is None:
        raise UserError("fleet sim: --scenario is required (or --mission FILE)")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be positive, got {args.duration}")
    scenario = load_scenario(args.scenario or MISSION_SCENARIO)
    mission = load_mission(args.mission) if args.mission is not None else None
    duration = args.duration if args.duration is not None else (MAX_MISSION_S if mission else None)
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration_s=float(duration))
    laws = args.law
    for law in laws:                         # a user law's [laws.<name>.params], checked before anything flies
        if isinstance(law, ExternalLaw):
            law_params(law, scenario.law_params, scenario.source)
    if args.out:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise UserError(f"--out: {out} exists and is not a directory")
    runs, t0 = {}, time.monotonic()
    for law in laws:
        runs[law_key(law)] = simulate(scenario, law, progress=ProgressBar(law_key(law)), mission=mission,
                                      live=live_path(scenario.dt_s) if mission is not None else None)
    if mission is not None:                  # the flight's own length: the mission ended it
        scenario = dataclasses.replace(scenario, duration_s=max(float(r.t[-1]) for r in runs.values()))
    doc = summary(scenario, runs)
    if mission is not None:              # the leader flew PX4's chain: its tracking is of the position setpoint
        doc["leader"]["law"] = "px4-mission"
        doc.update(mission_summary(scenario, runs))
    doc["wall_s"] = round(time.monotonic() - t0, 3)
    if args.out:
        from fleet.analysis.figures import write_all
        from fleet.analysis.timeseries import write_csv
        from fleet.analysis.ulog_export import write_ulogs
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_all(runs, out)
        write_csv(runs, out / "timeseries.csv")
        write_ulogs(runs, scenario, out)
        from flightlink.mcap_log import write_dir
        for law in runs:
            write_dir(out / law)
        (out / "summary.json").write_text(json.dumps(doc, indent=2) + "\n")
    if args.json:
        print(json.dumps(doc))
    else:
        print(table(doc, scenario.description))
        if mission is not None:
            print(mission_table(doc))
        if args.out:
            print(f"\nwrote figures, summary.json, timeseries.csv, <law>/uav<I>.ulg and <law>/fleet.mcap to {args.out}")
    return 0
