"""Everything a vehicle is configured with, loaded from one TOML file (`sitl --config PATH`).

    [model]      flightcore/vehicle_params.py ModelParams (Table 1)
    [mixer]      MixerParams (eq 6)
    [attitude]   AttitudeGains (k7..k12)
    [position]   flightcore/gains.py BacksteppingGains (k1..k4 of the onboard hold controller)
    [commander]  [thrust]  [home]  [battery]   sitl/vehicle/params.py
    [mpc]        flightcore/control/position.py PositionControlParams (PX4 MPC_* position controller)
    [trajectory] flightcore/planning/params.py TrajectoryParams (MPC_XY_CRUISE, MPC_ACC_HOR, MPC_JERK_AUTO, ...)
    [navigator]  [manual]   flightcore/mission/params.py (NAV_*, RTL_*, MPC_VEL_MANUAL, ...)
    [streams]    flightlink/px4_streams.py StreamRates (telemetry rates, Hz)
    [motors]     flightcore/dynamics/motors.py MotorParams (rotor lag tau_s; needs [mixer] enabled = true)
    [sensors]    flightcore/sensors/params.py: profile = "ideal" | "px4-sih" | "gazebo-iris", seed, overrides
    [ekf]        sitl/vehicle/params.py EkfParams (EKF2_HGT_REF; the estimator's noises follow [sensors])
    [vehicle.model], [vehicle.sensors], ...: the same tables as a scenario writes them (not both spellings)

Each key is validated against its declaration (unit, range) at load time; an error is one line naming
file and key. Motors and sensors are set at start only: they are not MAVLink parameters.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from functools import cached_property

from flightcore.control.position import PositionControlParams
from flightcore.dynamics.motors import MotorParams
from flightcore.errors import ConfigError
from flightcore.gains import BacksteppingGains
from flightcore.mission.nav_control import NavConfig
from flightcore.mission.params import ManualParams, NavigatorParams, SpeedLimits
from flightcore.paramspec import check_value, load_group, read_toml, replace_checked, specs
from flightcore.planning.params import TrajectoryParams
from flightcore.sensors import PROFILES, SensorParams, load_sensor_params
from flightcore.thrust import ThrustParams
from flightcore.vehicle_params import AIRFRAMES, DEFAULT_AIRFRAME, AttitudeGains, MixerParams, ModelParams
from flightlink.px4_streams import StreamRates
from sitl.vehicle.params import BatteryParams, CommanderParams, EkfParams, HomeParams


@dataclass(frozen=True)
class VehicleConfig:
    model: ModelParams = field(default_factory=ModelParams)
    mixer: MixerParams = field(default_factory=MixerParams)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    position: BacksteppingGains = field(default_factory=BacksteppingGains)
    commander: CommanderParams = field(default_factory=CommanderParams)
    thrust: ThrustParams = field(default_factory=ThrustParams)
    home: HomeParams = field(default_factory=HomeParams)
    battery: BatteryParams = field(default_factory=BatteryParams)
    streams: StreamRates = field(default_factory=StreamRates)
    motors: MotorParams = field(default_factory=MotorParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    mpc: PositionControlParams = field(default_factory=PositionControlParams)
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)
    navigator: NavigatorParams = field(default_factory=NavigatorParams)
    manual: ManualParams = field(default_factory=ManualParams)
    ekf: EkfParams = field(default_factory=EkfParams)

    @property
    def realism(self) -> str | None:
        """What the C tick kernel lacks (non-ideal sensors and their estimator, a rotor lag), or None."""
        parts = ([] if self.sensors.ideal else [f"sensors {self.sensors.profile}"]) + \
            ([f"motor lag {self.motors.tau_s:g} s"] if self.motors.tau_s > 0.0 else [])
        return ", ".join(parts) or None

    @cached_property
    def nav(self) -> NavConfig:
        """What the navigation modes' control path reads (flightcore/mission/nav_control.py); built
        once per config (a frozen dataclass: PARAM_SET makes a new one)."""
        c = self.commander
        return NavConfig(self.trajectory, self.navigator, self.mpc, self.manual,
                         SpeedLimits(c.land_speed_m_s, c.max_speed_m_s))

    def with_param(self, px4_name: str, value: int | float) -> "VehicleConfig":
        """A copy with one parameter (by MAVLink name) changed; ConfigError if unknown or out of range."""
        for f in fields(self):
            if f.name in START_ONLY:
                continue
            group = getattr(self, f.name)
            for s in specs(group):
                if s.px4 == px4_name:
                    v = value
                    if s.kind is bool:
                        v = bool(round(value)) if value in (0.0, 1.0) else value
                    elif s.kind is int and float(value).is_integer():
                        v = int(value)
                    new_group = replace_checked(group, px4_name, **{s.name: v})
                    return _replace(self, f.name, new_group)
        raise ConfigError(f"{px4_name}: unknown parameter")


START_ONLY = ("motors", "sensors")      # chosen at start (they pick the tick engine), not PARAM_SET-able
VEHICLE_ALIASES = ("model", "mixer", "attitude", "motors", "sensors")   # a scenario's [vehicle.*] tables


def _replace(cfg: VehicleConfig, name: str, group) -> VehicleConfig:
    return replace(cfg, **{name: group})


def parameter_table(cfg: VehicleConfig) -> list[tuple[str, int | float, object]]:
    """(MAVLink name, value, Spec) of every onboard parameter, in a stable order (PARAM indices);
    the value an int for an integer parameter (bool: 0 / 1), else a float."""
    rows = []
    for f in fields(cfg):
        if f.name in START_ONLY:
            continue
        group = getattr(cfg, f.name)
        for s in specs(group):
            if s.px4:
                value = getattr(group, s.name)
                rows.append((s.px4, int(value) if s.integer else float(value), s))
    return rows


def airframe_groups(name: str, where: str = "--airframe") -> dict:
    """The [model], [mixer] and [thrust] an airframe preset (flightcore/vehicle_params.py AIRFRAMES) gives."""
    if name not in AIRFRAMES:
        raise ConfigError(f"{where}: expected one of {', '.join(AIRFRAMES)}, got {name!r}")
    a = AIRFRAMES[name]
    return {"model": a.model, "mixer": a.mixer, "thrust": ThrustParams(max_thrust_n=a.max_thrust_n)}


def load_vehicle_config(path: str | None, sensors_profile: str | None = None,
                        motor_tau_s: float | None = None, airframe: str = DEFAULT_AIRFRAME) -> VehicleConfig:
    """The file's tables; `sensors_profile` / `motor_tau_s` (`--sensors`, `--motor-tau`) replace its
    [sensors] profile (its overrides stay) and [motors] tau_s; a lag turns the rotor mixer on.
    `airframe` (`--airframe`) gives the defaults of [model], [mixer] and [thrust]; the file's keys
    override them one by one."""
    bases = airframe_groups(airframe)
    doc = read_toml(path) if path is not None else {}
    where = path or "sitl"
    tables = _flatten(doc, where)
    known = {f.name: f for f in fields(VehicleConfig)}
    for key in tables:
        if key not in known:
            raise ConfigError(f"{where}.{key}: unknown table (known: {', '.join(known)}, vehicle)")
    if sensors_profile is not None:
        if sensors_profile not in PROFILES:
            raise ConfigError(f"--sensors: expected one of {', '.join(PROFILES)}, got {sensors_profile!r}")
        tables["sensors"] = {**_table(tables.get("sensors"), f"{where}.sensors"), "profile": sensors_profile}
    groups = {}
    for key, table in tables.items():
        if key == "sensors":
            groups[key] = load_sensor_params(table, f"{where}.sensors")
        else:
            loaded = load_group(type(getattr(VehicleConfig(), key)), table, f"{where}.{key}")
            groups[key] = replace(bases[key], **{k: getattr(loaded, k) for k in table}) if key in bases else loaded
    groups = {**bases, **groups}
    if motor_tau_s is not None:
        tau_spec = next(s for s in specs(MotorParams) if s.name == "tau_s")
        groups["motors"] = MotorParams(tau_s=check_value(tau_spec, motor_tau_s, "--motor-tau"))
        if motor_tau_s > 0.0:
            mixer = groups["mixer"]
            groups["mixer"] = replace_checked(mixer, f"{where}.mixer", enabled=True)
    cfg = VehicleConfig(**groups)
    if cfg.motors.tau_s > 0.0 and not cfg.mixer.enabled:     # the lag acts on the mixer's rotor speeds
        raise ConfigError(f"{where}.motors.tau_s: a rotor lag needs [mixer] enabled = true")
    return cfg


def _table(value, where: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a table, got {value!r}")
    return value


def _flatten(doc: dict, where: str) -> dict:
    """Top-level tables, with a scenario's [vehicle.model] etc. accepted as [model] etc."""
    tables = {k: v for k, v in doc.items() if k != "vehicle"}
    vehicle = _table(doc.get("vehicle"), f"{where}.vehicle")
    for key, table in vehicle.items():
        if key not in VEHICLE_ALIASES:
            raise ConfigError(f"{where}.vehicle.{key}: unknown table (known: {', '.join(VEHICLE_ALIASES)})")
        if key in tables:
            raise ConfigError(f"{where}.vehicle.{key}: given twice (also as [{key}])")
        tables[key] = table
    return tables
