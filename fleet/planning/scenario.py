"""Scenarios: TOML files in configs/scenarios/ describing a formation flight. Strictly validated.

    duration = 10.0                  # s
    dt = 0.001                       # s, physics and control step (optional)
    yaw_deg = 0.0                    # yaw reference, ENU (from East, anticlockwise) (optional)
    yaw_rate_deg_s = 0.0             # the leader's yaw reference turns at this rate from the mission's start
                                     # (yaw_deg + rate t; followers hold yaw_deg) (optional)
    [trajectory]
    kind = "ascending_circle"        # or "hover", "waypoints", "figure_eight", or code of your own:
                                     # "FILE.py:ATTR", "module:ATTR" (fleet/planning/user_trajectory.py)
    radius = 2.0                     # m
    turns = 3                        # full circles within `duration` (or `period` in s)
    climb_rate = 0.1                 # m/s
    start = [0.0, 1.0, 0.0]          # m; every vehicle also starts here, as in the paper
    direction = "ccw"                # seen from above (optional)
    [formation]
    offsets = [[1.0, 1.0, 0.2], [-1.0, -1.0, 0.4]]   # d_i (m) of followers uav1, uav2, ...
    frame = "world"                  # or "heading": d_i in FLU turned by the leader's yaw (optional)
    heading_bandwidth_rad_s = 6.0    # "heading": w of the leader's yaw tracked (flightcore/heading_track.py)
    [[disturbance]]                  # optional, repeatable
    at = 3.0                         # s
    duration = 0.5                   # s
    force = [5.0, 5.0, 0.0]          # N, world frame
    vehicles = "followers"           # or "all", or a list of vehicle ids (0, 1, "uav2")
    [world]
    ground = false                   # ground plane at z = 0 (optional, default true)
    [wind]                           # optional: steady wind, gusts, Dryden turbulence (fleet/planning/wind.py)
    velocity_m_s = [3.0, 0.0, 0.0]
    turbulence = "moderate"
    [vehicle.model] / [vehicle.mixer] / [vehicle.attitude] / [gains] / [pid] / [dob]   # parameter overrides
    [vehicle.motors]                 # optional: rotor-speed lag, needs [vehicle.mixer] enabled = true
    tau_s = 0.05                     # s (PX4 SIH's SIH_T_TAU); default 0 = instant
    [vehicle.sensors]                # optional: what the vehicles measure (flightcore/sensors/params.py)
    profile = "px4-sih"              # "ideal" (default: the truth), "px4-sih" or "gazebo-iris"
    seed = 0                         # plus any field of SensorParams as an override
    [laws.<name>.params]             # a user law's declared parameters (flightcore/laws/protocol.py),
    k5 = 0.5                         # checked against its declaration when the law is loaded

Any error is one line naming the file and the key.

Formation frames: with frame = "world" (the default, the paper's) d_i is ENU. With "heading", d_i
is d_h in the leader's heading frame (x forward along its yaw psi, y left, z up) and a follower
tracks d = Rz(psi) d_h, its derivatives from psi's (flightcore/frames.py heading_offset). In
`fleet sim` the leader's yaw is its yaw reference (yaw_deg + yaw_rate_deg_s t); live, its measured
yaw and yaw rate.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleet.planning.formation import FormationLimits, enu_offsets
from fleet.planning.trajectories import AscendingCircle, FigureEight, Hover, Waypoints
from fleet.planning.user_trajectory import is_user_kind, user_trajectory
from fleet.planning.wind import wind_from_table
from flightcore.dynamics.motors import MotorParams
from flightcore.errors import ConfigError
from flightcore.gains import BacksteppingGains, PidGains
from flightcore.heading_track import HeadingParams
from flightcore.laws.registry import LAW_NAMES
from flightcore.laws.stt_dob import DobGains
from flightcore.paramspec import load_group, read_toml, specs
from flightcore.sensors.params import SensorParams, load_sensor_params
from flightcore.vehicle_params import AttitudeGains, MixerParams, ModelParams
from flightlink.requests import MAX_YAW_RATE_RAD_S, ConfigureFollower

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "configs" / "scenarios"
LIVE_SCENARIO = "live-circle"        # what `fleet up` flies by default (and `fleet sim --mission` forms)
AGENT_RATE_HZ = 100.0                # fleet up's telemetry and setpoint rate (--rate), which fleet sim --mission flies
FORMATION_FRAMES = ("world", "heading")


@dataclass(frozen=True)
class Disturbance:
    at_s: float
    duration_s: float
    force_n: tuple
    vehicles: str | tuple    # "followers", "all", or a tuple of instance numbers

    def applies_to(self, instance: int) -> bool:
        if self.vehicles == "all":
            return True
        if self.vehicles == "followers":
            return instance != 0
        return instance in self.vehicles

    def force_at(self, t: float) -> tuple | None:
        return self.force_n if self.at_s <= t < self.at_s + self.duration_s else None


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    duration_s: float
    dt_s: float
    yaw_rad: float
    trajectory: Any
    start: tuple
    offsets: tuple
    disturbances: tuple = ()
    ground: bool = True
    model: ModelParams = field(default_factory=ModelParams)
    mixer: MixerParams = field(default_factory=MixerParams)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    gains: BacksteppingGains = field(default_factory=BacksteppingGains)
    pid: PidGains = field(default_factory=PidGains)
    description: str = ""
    trajectory_table: dict = field(default_factory=dict)   # as written, for agents (over Zenoh)
    limits: FormationLimits = field(default_factory=FormationLimits)
    wind: Any = None                      # flightcore/wind/field.py WindField, or None: no wind, no drag
    dob: DobGains = field(default_factory=DobGains)
    motors: MotorParams = field(default_factory=MotorParams)     # [vehicle.motors]: rotor-speed lag
    sensors: SensorParams = field(default_factory=SensorParams)  # [vehicle.sensors]: profile, noise, seed
    law_params: dict = field(default_factory=dict)   # [laws.<name>.params] as written: user law name -> table
    frame: str = "world"                  # [formation] frame: "world" (d_i ENU) or "heading" (d_i FLU about psi)
    heading: HeadingParams = field(default_factory=HeadingParams)   # [formation] heading_bandwidth_rad_s
    yaw_rate_rad_s: float = 0.0           # the leader's yaw reference turns at this rate from the start

    def leader_yaw(self, t: float) -> tuple:
        """The leader's yaw reference (psi, psi', psi'') at mission time t."""
        return (self.yaw_rad + self.yaw_rate_rad_s * t, self.yaw_rate_rad_s, 0.0)

    @property
    def world_offsets(self) -> tuple:
        """The d_i in ENU with the leader at the yaw reference's start (where followers spawn, what
        `fleet sim` flies while it does not turn): Rz(yaw) d_h in the heading frame, else as written."""
        return tuple(enu_offsets(self.offsets, self.frame, self.yaw_rad))

    def follower_request(self, leader: str, offset) -> ConfigureFollower:
        """The request that makes an agent a follower of `leader` in slot `offset` of this formation."""
        return ConfigureFollower(leader, offset, self.yaw_rad, self.frame, self.heading.heading_bandwidth_rad_s)

    @property
    def follower_ids(self) -> list[str]:
        return [f"uav{i + 1}" for i in range(len(self.offsets))]


# -- typed readers: each error names file and key ----------------------------------------------

def _number(table: dict, key: str, where: str, *, default=None, positive=False, nonneg=False) -> float:
    if key not in table:
        if default is None:
            raise ConfigError(f"{where}.{key}: missing (a number is required)")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}.{key}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}.{key}: must be finite, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(f"{where}.{key}: must be positive, got {value!r}")
    if nonneg and value < 0:
        raise ConfigError(f"{where}.{key}: must not be negative, got {value!r}")
    return float(value)


def _vector3(value: Any, where: str) -> tuple:
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: expected [x, y, z], got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{where}[{i}]: expected a finite number, got {v!r}")
        out.append(float(v))
    return tuple(out)


def _table(doc: dict, key: str, where: str, required=False) -> dict:
    value = doc.get(key)
    if value is None:
        if required:
            raise ConfigError(f"{where}.{key}: missing table [{key}]")
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{where}.{key}: expected a table, got {value!r}")
    return value


def _only(table: dict, allowed: set, where: str) -> None:
    for key in table:
        if key not in allowed:
            raise ConfigError(f"{where}.{key}: unknown key (known: {', '.join(sorted(allowed))})")


def _vehicle_id(value: Any, where: str) -> int:
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return value
    if isinstance(value, str) and value.startswith("uav") and value[3:].isdigit():
        return int(value[3:])
    raise ConfigError(f"{where}: expected a vehicle id (2 or \"uav2\"), got {value!r}")


# -- sections --------------------------------------------------------------------------------

def trajectory_from_table(t: dict, duration: float, where: str = "trajectory", base_dir: Path | None = None):
    """A [trajectory] table -> (trajectory, start); also used by agents receiving it over Zenoh."""
    if not isinstance(t, dict):
        raise ConfigError(f"{where}: expected a table")
    kind = t.get("kind")
    if is_user_kind(kind):
        return user_trajectory(t, duration, where, base_dir)[:2]
    start = _vector3(t["start"], f"{where}.start") if "start" in t else None
    if start is None:
        raise ConfigError(f"{where}.start: missing (the start point [x, y, z] is required)")
    if kind in ("ascending_circle", "figure_eight"):
        size_key = "radius" if kind == "ascending_circle" else "size"
        _only(t, {"kind", size_key, "turns", "period", "climb_rate", "start", "direction"}, where)
        size = _number(t, size_key, where, positive=True)
        if "turns" in t and "period" in t:
            raise ConfigError(f"{where}.period: give either turns or period, not both")
        if "period" in t:
            period = _number(t, "period", where, positive=True)
        else:
            period = duration / _number(t, "turns", where, positive=True)
        climb = _number(t, "climb_rate", where, default=0.0)
        if kind == "figure_eight":
            return FigureEight(size, period, climb, start), start
        direction = t.get("direction", "ccw")
        if direction not in ("ccw", "cw"):
            raise ConfigError(f"{where}.direction: expected \"ccw\" or \"cw\", got {direction!r}")
        return AscendingCircle(size, period, climb, start, clockwise=direction == "cw"), start
    if kind == "hover":
        _only(t, {"kind", "start"}, where)
        return Hover(start), start
    if kind == "waypoints":
        _only(t, {"kind", "start", "points", "hold", "transition"}, where)
        pts = t.get("points")
        if not isinstance(pts, list) or not pts:
            raise ConfigError(f"{where}.points: expected a list of [x, y, z]")
        points = (start,) + tuple(_vector3(p, f"{where}.points[{i}]") for i, p in enumerate(pts))
        return Waypoints(points, _number(t, "hold", where, default=0.0, nonneg=True),
                         _number(t, "transition", where, default=2.0, positive=True)), start
    raise ConfigError(f"{where}.kind: expected one of ascending_circle, hover, waypoints, figure_eight, "
                      f"or FILE.py:ATTR / module:ATTR, got {kind!r}")


def _disturbances(items: Any, n_vehicles: int, where: str) -> tuple:
    if items is None:
        return ()
    if not isinstance(items, list):
        raise ConfigError(f"{where}: expected [[disturbance]] tables")
    out = []
    for i, d in enumerate(items):
        w = f"{where}[{i}]"
        if not isinstance(d, dict):
            raise ConfigError(f"{w}: expected a table")
        _only(d, {"at", "duration", "force", "vehicles"}, w)
        vehicles = d.get("vehicles", "followers")
        if isinstance(vehicles, list):
            vehicles = tuple(_vehicle_id(v, f"{w}.vehicles[{j}]") for j, v in enumerate(vehicles))
            for v in vehicles:
                if v >= n_vehicles:
                    raise ConfigError(f"{w}.vehicles: uav{v} is not in this scenario (uav0..uav{n_vehicles - 1})")
        elif vehicles not in ("followers", "all"):
            raise ConfigError(f"{w}.vehicles: expected \"followers\", \"all\" or a list of ids, got {vehicles!r}")
        if "force" not in d:
            raise ConfigError(f"{w}.force: missing")
        out.append(Disturbance(_number(d, "at", w, nonneg=True), _number(d, "duration", w, positive=True),
                               _vector3(d["force"], f"{w}.force"), vehicles))
    return tuple(out)


def parse_scenario(doc: dict, source: str, name: str, base_dir: Path | None = None) -> Scenario:
    """Validate a parsed TOML document; `source` (the file) prefixes every error. A user trajectory's
    file is relative to `base_dir` (default: the scenario file's folder)."""
    top = {"duration", "dt", "yaw_deg", "yaw_rate_deg_s", "description", "trajectory", "formation", "disturbance",
           "world", "vehicle", "gains", "pid", "wind", "dob", "laws"}
    _only(doc, top, source)
    duration = _number(doc, "duration", source, positive=True)
    dt = _number(doc, "dt", source, default=0.001, positive=True)
    if dt > 0.02 or dt > duration:
        raise ConfigError(f"{source}.dt: {dt} s is too coarse (at most 0.02 s and the duration)")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{source}.description: expected a string")
    trajectory_table = _table(doc, "trajectory", source, required=True)
    if base_dir is None and Path(source).is_file():
        base_dir = Path(source).parent
    if is_user_kind(trajectory_table.get("kind")):      # the table as agents get it: the file's path absolute
        trajectory, start, trajectory_table = user_trajectory(trajectory_table, duration, f"{source}.trajectory",
                                                              base_dir)
    else:
        trajectory, start = trajectory_from_table(trajectory_table, duration, f"{source}.trajectory")
    formation = dict(_table(doc, "formation", source))
    raw = formation.pop("offsets", [])
    if not isinstance(raw, list):
        raise ConfigError(f"{source}.formation.offsets: expected a list of [dx, dy, dz]")
    offsets = tuple(_vector3(o, f"{source}.formation.offsets[{i}]") for i, o in enumerate(raw))
    frame = formation.pop("frame", "world")
    if frame not in FORMATION_FRAMES:
        raise ConfigError(f"{source}.formation.frame: expected \"world\" or \"heading\", got {frame!r}")
    _only(formation, {s.name for group in (FormationLimits, HeadingParams) for s in specs(group)},
          f"{source}.formation")
    heading = load_group(HeadingParams, {k: formation.pop(k) for k in list(formation)
                                         if k in {s.name for s in specs(HeadingParams)}}, f"{source}.formation")
    limits = load_group(FormationLimits, formation, f"{source}.formation")
    world = _table(doc, "world", source)
    _only(world, {"ground"}, f"{source}.world")
    ground = world.get("ground", True)
    if not isinstance(ground, bool):
        raise ConfigError(f"{source}.world.ground: expected true or false, got {ground!r}")
    vehicle = _table(doc, "vehicle", source)
    _only(vehicle, {"model", "mixer", "attitude", "motors", "sensors"}, f"{source}.vehicle")
    mixer = load_group(MixerParams, vehicle.get("mixer"), f"{source}.vehicle.mixer")
    motors = load_group(MotorParams, vehicle.get("motors"), f"{source}.vehicle.motors")
    if motors.tau_s > 0.0 and not mixer.enabled:   # the lag acts on rotor speeds (flightcore/dynamics/motors.py)
        raise ConfigError(f"{source}.vehicle.motors.tau_s: a rotor lag needs [vehicle.mixer] enabled = true")
    return Scenario(
        name=name, source=source, duration_s=duration, dt_s=dt,
        yaw_rad=math.radians(_number(doc, "yaw_deg", source, default=0.0)),
        yaw_rate_rad_s=math.radians(_yaw_rate_deg_s(doc, source)),
        trajectory=trajectory, start=start, offsets=offsets,
        disturbances=_disturbances(doc.get("disturbance"), 1 + len(offsets), f"{source}.disturbance"),
        ground=ground,
        model=load_group(ModelParams, vehicle.get("model"), f"{source}.vehicle.model"),
        mixer=mixer, motors=motors,
        sensors=load_sensor_params(vehicle.get("sensors"), f"{source}.vehicle.sensors"),
        attitude=load_group(AttitudeGains, vehicle.get("attitude"), f"{source}.vehicle.attitude"),
        gains=load_group(BacksteppingGains, doc.get("gains"), f"{source}.gains"),
        pid=load_group(PidGains, doc.get("pid"), f"{source}.pid"),
        description=description, trajectory_table=dict(trajectory_table), limits=limits,
        wind=wind_from_table(doc.get("wind"), f"{source}.wind"),
        dob=_dob(doc.get("dob"), motors, f"{source}.dob"),
        law_params=_law_tables(_table(doc, "laws", source), f"{source}.laws"), frame=frame,
        heading=heading)


MAX_YAW_RATE_DEG_S = round(math.degrees(MAX_YAW_RATE_RAD_S), 9)    # the request's limit: a turn a second


def _yaw_rate_deg_s(doc: dict, source: str) -> float:
    rate = _number(doc, "yaw_rate_deg_s", source, default=0.0)
    if abs(rate) > MAX_YAW_RATE_DEG_S:
        raise ConfigError(f"{source}.yaw_rate_deg_s: {rate!r} is outside [-{MAX_YAW_RATE_DEG_S:g}, "
                          f"{MAX_YAW_RATE_DEG_S:g}] deg/s")
    return rate


def _law_tables(laws: dict, where: str) -> dict:
    """[laws.<name>.params] of user laws; a law's own declaration checks the values when it is loaded
    (fleet/sim/user_law.py law_params). The built-ins take theirs from [gains], [pid], [dob]."""
    out = {}
    for name, table in laws.items():
        if name in LAW_NAMES:
            raise ConfigError(f"{where}.{name}: the built-in laws take their parameters from [gains], [pid] and [dob]")
        if not isinstance(table, dict):
            raise ConfigError(f"{where}.{name}: expected a table [laws.{name}.params]")
        _only(table, {"params"}, f"{where}.{name}")
        params = table.get("params", {})
        if not isinstance(params, dict):
            raise ConfigError(f"{where}.{name}.params: expected a table")
        out[name] = dict(params)
    return out


def _dob(table, motors, where: str) -> DobGains:
    """[dob]; the observer models the airframe's rotor lag unless the table says otherwise."""
    dob = load_group(DobGains, table, where)
    if not (isinstance(table, dict) and "actuator_tau_s" in table):
        dob = dataclasses.replace(dob, actuator_tau_s=motors.tau_s)
    return dob


def resolve_scenario_path(name_or_path: str) -> Path:
    """A scenario name (configs/scenarios/NAME.toml) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or "/" in name_or_path or p.exists():
        return p
    candidate = SCENARIO_DIR / f"{name_or_path}.toml"
    if not candidate.exists():
        known = ", ".join(sorted(f.stem for f in SCENARIO_DIR.glob("*.toml")))
        raise ConfigError(f"--scenario: no scenario named {name_or_path!r} (known: {known})")
    return candidate


def load_scenario(name_or_path: str) -> Scenario:
    path = resolve_scenario_path(name_or_path)
    return parse_scenario(read_toml(path), str(path), path.stem)


def list_scenarios() -> list[str]:
    return sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
