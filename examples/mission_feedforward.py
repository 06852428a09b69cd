"""The four-corner heading `.plan` of tests/integration/test_external_leader.py in `fleet sim`, flown
with each attitude feed-forward path `simulate` offers, in both formation frames: the rows of the
"Where the two part" table in docs/tutorials/fly-the-leader.md.

    python examples/mission_feedforward.py

Each row: the followers' error |p_l - p_f - d(t)| over the whole mission from its start (rms, max, mm;
one column per follower), with d(t) the slots turned by the formation's tracked heading in the heading frame.
The leader starts where `fleet up --leader external` releases it (live-circle's hover, lifted), and
the plan's waypoints are (east, north) from there at 6 m above home, each facing along its leg.
"""
from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np

from fleet.planning import formation
from fleet.planning.scenario import load_scenario
from fleet.sim.live_path import live_path
from fleet.sim.mission_leader import load_mission
from fleet.sim.simulate import simulate
from flightcore import frames

ORIGIN = (47.397742, 8.545594, 488.0)          # the plan's planned home: the local frame's geodetic origin
CORNERS_EN = ((0.0, 12.0), (12.0, 12.0), (12.0, 0.0), (20.0, -8.0))
YAWS_NED_DEG = (0.0, 90.0, 180.0, 135.0)       # param4: each waypoint faces along its leg
PATHS = ("live", (10, "rates"), (10, "angles"), (1, "rates"), (1, "analytic"))   # (setpoint_period_steps, feedforward)


def write_plan(path: Path, start_enu) -> None:
    items = []
    for k, ((e, n), yaw) in enumerate(zip(CORNERS_EN, YAWS_NED_DEG)):
        lat, lon, _ = frames.enu_to_geodetic((start_enu[0] + e, start_enu[1] + n, 0.0), *ORIGIN)
        items.append({"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": k + 1, "frame": 3,
                      "params": [0, 0, 0, yaw, lat, lon, 6.0]})
    path.write_text(json.dumps({
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
                    "plannedHomePosition": list(ORIGIN), "items": items},
        "geoFence": {"version": 2, "polygons": [], "circles": []}, "rallyPoints": {"version": 2, "points": []}}))


def main() -> None:
    base = load_scenario("live-circle")
    start = tuple(a + b for a, b in zip(base.start, formation.lift(base.start, base.world_offsets)))
    with tempfile.TemporaryDirectory() as tmp:
        plan = Path(tmp) / "corners.plan"
        write_plan(plan, start)
        mission = load_mission(str(plan))
        print(f"{'frame':8} {'setpoint path':24} {'rms (mm)':>16} {'max (mm)':>16}")
        for frame in ("world", "heading"):
            scenario = dataclasses.replace(base, frame=frame)
            for path in PATHS:
                if path == "live":     # fleet sim --mission's: as the live agents fly (fleet/sim/live_path.py)
                    run, name = simulate(scenario, "stt", mission=mission, live=live_path(scenario.dt_s)), "live path"
                else:
                    steps, feedforward = path
                    run = simulate(scenario, "stt", mission=mission, setpoint_period_steps=steps,
                                   feedforward=feedforward)
                    name = f"{steps} step(s), {feedforward}"
                e = np.linalg.norm(run.formation_errors(), axis=2) * 1000.0
                e = e[run.t >= run.mission["started_at_s"] - 1e-9]      # from the mission's start
                rms, peak = np.sqrt((e ** 2).mean(axis=0)), e.max(axis=0)
                print(f"{frame:8} {name:24} {' '.join(f'{v:7.2f}' for v in rms):>16} "
                      f"{' '.join(f'{v:7.2f}' for v in peak):>16}")


if __name__ == "__main__":
    main()
