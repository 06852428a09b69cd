"""`fleet report`: a live fleet's log directory summarised in `fleet sim --json`'s schema.

`fleet up --log-dir DIR` leaves DIR/fleet.json (the fleet) and one agent CSV per vehicle
(`uav<I>.csv`, columns `CSV_COLUMNS`: a row per setpoint sent). Only rows of the fly phase count.
Each vehicle's columns are resampled (np.interp on wall_s) onto a uniform GRID_HZ grid over the
interval where every vehicle flies; the metrics are those of `fleet sim` on the logged errors
e = (p_leader - p_follower) - d(t) (the leader's: reference - position). Added keys: `rtf` (the
lowest Δsim_s/Δwall_s of a vehicle), `setpoint_rate_hz` (the lowest follower's rows per second),
`latency_ms` (p50/p99 of the leader-sample-to-follower-setpoint delay over follower rows) and
`whole_flight` (each follower's rms and max error over every row from its first fly row to its last
flying one, whatever the phase: a re-forming after a hiccup counts, as in a leader flown by its
operator, `fleet up --leader external`, whose own rows are in phase "external").
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fleet.analysis.metrics import follower_metrics, tilt_deg
from fleet.analysis.metrics import whole_flight as whole_flight_of
from fleet.sim.simulate import LOG_COLUMNS, Run
from flightcore.errors import UserError
from flightlink.logs import CSV_COLUMNS

LAW = "stt"                     # the followers' law of a fleet.json from before it said (fleet up --law)
GRID_HZ = 100.0
FLY = ("fly", "external")      # an external leader's rows fly too (fleet/live/external_leader.py)
FLYING = ("formup", "fly", "hold", "external")    # whole_flight: every phase but idle, from the first fly row
TEXT_COLUMNS = ("phase", "role")
NUMERIC_COLUMNS = tuple(c for c in CSV_COLUMNS if c not in TEXT_COLUMNS)
ANGLE_COLUMNS = ("psi", "psi_d")                     # unwrapped before interpolation
CSV_OF_LOG = {"u1": "thrust_n", "u2": None, "u3": None, "u4": None}   # u2..u4 are not logged
ERROR_COLUMNS = ("ex", "ey", "ez")


@dataclass(frozen=True)
class FleetInfo:
    """What fleet.json says about the run."""

    scenario: str
    leader: str
    followers: dict[str, tuple[float, float, float]]
    dt_s: float
    lockstep: bool = False         # one sim clock for the fleet: the rows are aligned on sim_s
    law: str = LAW                 # the followers' law's key (a user law's declared name)

    @property
    def vids(self) -> list[str]:
        return [self.leader] + list(self.followers)


# -- reading --------------------------------------------------------------------------------------

def load_fleet_json(logdir: Path) -> FleetInfo:
    path = logdir / "fleet.json"
    if not path.is_file():
        raise UserError(f"{path}: no such file (not a `fleet up --log-dir` directory, or from before fleet.json)")
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: invalid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise UserError(f"{path}: expected a JSON object")
    for key in ("scenario", "leader", "followers", "dt_s"):
        if key not in doc:
            raise UserError(f"{path}: missing key '{key}'")
    if not isinstance(doc["leader"], str) or not isinstance(doc["followers"], dict):
        raise UserError(f"{path}: 'leader' must be a vehicle id and 'followers' an object vid -> offset")
    followers = {}
    for vid, d in doc["followers"].items():
        if not (isinstance(d, list) and len(d) == 3 and all(isinstance(v, (int, float)) for v in d)):
            raise UserError(f"{path}: followers.{vid}: expected an offset [x, y, z], got {d!r}")
        followers[vid] = tuple(float(v) for v in d)
    dt = doc["dt_s"]
    if not isinstance(dt, (int, float)) or isinstance(dt, bool) or not dt > 0:
        raise UserError(f"{path}: dt_s: expected a positive number, got {dt!r}")
    law = doc.get("law", LAW)
    if not isinstance(law, str) or not law:
        raise UserError(f"{path}: law: expected a law's name, got {law!r}")
    return FleetInfo(str(doc["scenario"]), doc["leader"], followers, float(dt), bool(doc.get("lockstep")), law)


def _parse_row(row: list[str], index: dict[str, int]) -> tuple[str, list[float]]:
    return row[index["phase"]], [float(row[index[c]]) for c in NUMERIC_COLUMNS]


def read_fly_rows(path: Path) -> dict[str, np.ndarray]:
    """The fly-phase rows of one agent CSV as column -> array, sorted by wall_s; under "_flight" the
    rows of the whole flight (whole_flight's).

    A truncated last line (an agent stopped mid-write) is ignored; any other bad row is an error.
    """
    if not path.is_file():
        raise UserError(f"{path}: no such file (every vehicle of fleet.json needs its agent CSV)")
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise UserError(f"{path}: empty file")
    index = {name: i for i, name in enumerate(rows[0])}
    missing = [c for c in CSV_COLUMNS if c not in index]
    if missing:
        raise UserError(f"{path}: no column '{missing[0]}' (not a fleet agent log?)")
    fly, flight = [], []
    for n, row in enumerate(rows[1:], start=2):
        try:
            if len(row) != len(index):
                raise ValueError(f"{len(row)} fields, expected {len(index)}")
            phase, values = _parse_row(row, index)
        except ValueError as exc:
            if n == len(rows):
                break
            raise UserError(f"{path}:{n}: bad row ({exc})") from None
        if phase in FLY:
            fly.append(values)
        if (fly or phase in FLY) and phase in FLYING:
            flight.append(values)
    if not fly:
        raise UserError(f"{path.name} has no rows in the fly phase: did the fleet reach formation?")
    if len(fly) < 2:
        raise UserError(f"{path.name} has a single row in the fly phase: too short to report")
    data = np.array(fly, dtype=float)
    data = data[np.argsort(data[:, NUMERIC_COLUMNS.index("wall_s")], kind="stable")]
    cols = {c: data[:, j] for j, c in enumerate(NUMERIC_COLUMNS)}
    cols["_flight"] = np.array(flight, dtype=float)
    return cols


def load_logs(logdir: Path) -> tuple[FleetInfo, dict[str, dict[str, np.ndarray]]]:
    """fleet.json and every vehicle's fly rows (leader first)."""
    if not logdir.exists():
        raise UserError(f"{logdir}: no such directory")
    if not logdir.is_dir():
        raise UserError(f"{logdir}: not a directory")
    info = load_fleet_json(logdir)
    logs = {vid: read_fly_rows(logdir / f"{vid}.csv") for vid in info.vids}
    if info.lockstep:        # every vehicle on one sim clock: resample on it, rates per sim second
        for cols in logs.values():
            cols["wall_clock_s"], cols["wall_s"] = cols["wall_s"], cols["sim_s"]
    return info, logs


# -- resampling -----------------------------------------------------------------------------------

def fly_interval(logs: dict[str, dict[str, np.ndarray]]) -> tuple[float, float]:
    """The wall-clock interval in which every vehicle is in the fly phase."""
    start = max(float(c["wall_s"][0]) for c in logs.values())
    end = min(float(c["wall_s"][-1]) for c in logs.values())
    if not end > start:
        raise UserError("the vehicles' fly phases do not overlap in wall time")
    return start, end


def wall_grid(start: float, end: float) -> np.ndarray:
    n = max(2, int(round((end - start) * GRID_HZ)) + 1)
    return np.linspace(start, end, n)


def resample(cols: dict[str, np.ndarray], name: str, wall: np.ndarray) -> np.ndarray:
    """Column `name` at the wall times `wall` (angles unwrapped, interpolated, wrapped back)."""
    y = cols[name]
    if name in ANGLE_COLUMNS and np.isfinite(y).all():
        z = np.interp(wall, cols["wall_s"], np.unwrap(y))
        return (z + np.pi) % (2 * np.pi) - np.pi
    return np.interp(wall, cols["wall_s"], y)


def resample_all(cols: dict[str, np.ndarray], names, wall: np.ndarray) -> np.ndarray:
    """(len(wall), len(names)); a name of None gives a NaN column."""
    nan = np.full(len(wall), np.nan)
    return np.stack([nan if n is None else resample(cols, n, wall) for n in names], axis=1)


# -- the figures' run -----------------------------------------------------------------------------

def build_run(info: FleetInfo, logs: dict[str, dict[str, np.ndarray]], wall: np.ndarray) -> Run:
    """A `Run` of the resampled logs, with the logged (time-varying offset) formation errors."""
    names = [CSV_OF_LOG.get(c, c) for c in LOG_COLUMNS]
    vehicle_logs = np.stack([resample_all(logs[v], names, wall) for v in info.vids], axis=1)
    leader = logs[info.leader]
    errors = [resample_all(logs[v], ERROR_COLUMNS, wall) for v in info.followers]
    offsets = [[logs[v][c][-1] for c in ("dx", "dy", "dz")] for v in info.followers]
    return Run(info.law, wall - wall[0], vehicle_logs, np.array(offsets, dtype=float).reshape(-1, 3), False, None,
               resample_all(leader, ("ref_x", "ref_y", "ref_z"), wall),
               np.stack(errors, axis=1) if errors else np.zeros((len(wall), 0, 3)))


# -- the numbers ----------------------------------------------------------------------------------

def _round(x: float, digits: int) -> float | None:
    return round(float(x), digits) if math.isfinite(x) else None


def real_time_factor(cols: dict[str, np.ndarray]) -> float:
    """Δsim_s / Δwall_s over one vehicle's fly rows (the wall clock's, in lockstep too)."""
    wall = cols.get("wall_clock_s", cols["wall_s"])
    return float((cols["sim_s"][-1] - cols["sim_s"][0]) / (wall[-1] - wall[0]))


def setpoint_rate_hz(cols: dict[str, np.ndarray]) -> float:
    """Rows (setpoints) per second over one vehicle's fly rows."""
    return float((len(cols["wall_s"]) - 1) / (cols["wall_s"][-1] - cols["wall_s"][0]))


def latency_ms(followers: list[dict[str, np.ndarray]]) -> dict:
    lat = np.concatenate([c["latency_ms"] for c in followers]) if followers else np.zeros(0)
    lat = lat[np.isfinite(lat)]
    if lat.size == 0:
        return {"p50": None, "p99": None}
    return {"p50": _round(np.percentile(lat, 50), 3), "p99": _round(np.percentile(lat, 99), 3)}


def max_tilt_deg(followers: list[dict[str, np.ndarray]]) -> float | None:
    """The followers' largest tilt over their fly rows (0 without followers, as `fleet sim`)."""
    if not followers:
        return 0.0
    tilt = np.concatenate([tilt_deg(c["phi"], c["theta"]) for c in followers])
    return _round(np.max(tilt), 3)


def summarize(info: FleetInfo, logs: dict[str, dict[str, np.ndarray]], wall: np.ndarray, run: Run) -> dict:
    """The `fleet sim --json` document of the run, plus rtf, setpoint_rate_hz and latency_ms."""
    t = run.t
    leader_err = np.linalg.norm(resample_all(logs[info.leader], ERROR_COLUMNS, wall), axis=1)
    err = np.linalg.norm(run.formation_errors(), axis=2)
    followers = [logs[v] for v in info.followers]
    return {"scenario": info.scenario, "duration_s": round(float(t[-1]), 3), "dt_s": info.dt_s,
            "leader": follower_metrics(t, leader_err, None, False),
            "laws": {info.law: {"diverged": False, "diverged_at_s": None, "diverged_reason": None,
                           "max_tilt_deg": max_tilt_deg(followers),
                           "followers": {v: follower_metrics(t, err[:, i], None, False)
                                         for i, v in enumerate(info.followers)}}},
            "rtf": _round(min(real_time_factor(c) for c in logs.values()), 4),
            "setpoint_rate_hz": _round(min(setpoint_rate_hz(c) for c in followers), 3) if followers else None,
            "latency_ms": latency_ms(followers),
            "whole_flight": {v: whole_flight(logs[v]) for v in info.followers}}


def whole_flight(cols: dict[str, np.ndarray]) -> dict:
    """A follower's error over every row of its flight (rows come at its setpoint rate)."""
    rows = cols["_flight"]
    return whole_flight_of(np.linalg.norm(rows[:, [NUMERIC_COLUMNS.index(c) for c in ERROR_COLUMNS]], axis=1))


def report(logdir: Path) -> tuple[dict, Run]:
    """The report document of a fleet log directory and the `Run` its figures are drawn from."""
    info, logs = load_logs(Path(logdir))
    wall = wall_grid(*fly_interval(logs))
    run = build_run(info, logs, wall)
    return summarize(info, logs, wall, run), run
