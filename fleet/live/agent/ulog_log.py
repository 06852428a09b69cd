"""An agent's logs under `--log-dir`: uav<I>.csv (columns flightlink/logs.py CSV_COLUMNS) and
uav<I>.ulg (PX4's ULog, flightlink/ulog/).

From each CSV row (one per setpoint sent), so their values are the CSV's to float32:
vehicle_local_position, vehicle_attitude, vehicle_attitude_setpoint, vehicle_rates_setpoint and
formation_status, stamped with the row's sim_s. What the row does not hold comes from what the
agent has at that instant: q_d, thrust_body and the rates setpoint are the SET_ATTITUDE_TARGET just
sent (setpoint.attitude_target of the same command, a pure function); timestamp_sample is the
ODOMETRY sample the row's state was extrapolated from. ax..az are NaN: the row has no acceleration.

From the telemetry, at its own stamps: sensor_combined for each HIGHRES_IMU sample (its
accelerometer; gyro = the body rates of the ODOMETRY of the same tick, which the vehicle fills
from the same state: the agent keeps no HIGHRES_IMU gyro; NaN when no ODOMETRY shares the tick);
vehicle_status from the HEARTBEAT (armed, mode, CRITICAL = failsafe) on a change and at
STATUS_RATE_HZ, as PX4's commander; parameters the vehicle reports (SIM_THR_MAX_N, ...) where they
differ from the agent's; the agent's events as logged strings. No actuator_motors: the vehicle
streams no actuator outputs.

The file opens at the first telemetry (its start timestamp is the vehicle's time then). The clock
is the vehicle's; if it jumps back (the vehicle restarted) the log goes on in a new file,
uav<I>-1.ulg, ..., as PX4 starts a log per boot.
"""
from __future__ import annotations

import csv
import math
import struct
from pathlib import Path

from fleet.live.agent.setpoint import attitude_target
from flightcore import frames
from flightcore.thrust import ThrustParams
from flightlink.logs import CSV_COLUMNS
from flightlink.ulog import ULogWriter, info_header, parameters
from flightlink.ulog.topics import (
    ARMING_STATE_ARMED,
    ARMING_STATE_DISARMED,
    FORMATION_STATUS,
    MAV_TYPE_QUADROTOR,
    NAV_STATES,
    PHASES,
    ROLES,
    SENSOR_COMBINED,
    VEHICLE_ATTITUDE,
    VEHICLE_ATTITUDE_SETPOINT,
    VEHICLE_LOCAL_POSITION,
    VEHICLE_RATES_SETPOINT,
    VEHICLE_STATUS,
    VEHICLE_TYPE_ROTARY_WING,
)

LIVE_TOPICS = (VEHICLE_LOCAL_POSITION, VEHICLE_ATTITUDE, VEHICLE_ATTITUDE_SETPOINT, VEHICLE_RATES_SETPOINT,
               VEHICLE_STATUS, SENSOR_COMBINED, FORMATION_STATUS)
STATUS_RATE_HZ = 2.0
RESTART_JUMP_S = 1.0           # the vehicle's clock went back this far: it restarted
COLUMN = {name: i for i, name in enumerate(CSV_COLUMNS)}
NAN = math.nan


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _us(seconds: float) -> int:
    return int(round(seconds * 1e6))


def _xyz(row, *names) -> tuple:
    return tuple(float(row[COLUMN[n]]) for n in names)


class AgentLog:
    """One agent's CSV and ULog. writerow(row) for each setpoint, telemetry(estimates) for each
    batch of own-state samples; close() with the agent."""

    def __init__(self, log_dir: Path, agent):
        self.dir, self.agent = Path(log_dir), agent
        self.csv_file = open(self.dir / f"{agent.vid}.csv", "w", newline="")
        self.csv = csv.writer(self.csv_file)
        self.csv.writerow(CSV_COLUMNS)
        self.ulog: ULogWriter | None = None
        self.files = 0                       # files before this one (vehicle restarts)
        self.params: dict = {}
        self.clock_us = -1                   # the newest vehicle time seen
        self.last_row_us = -1
        self.last_status: tuple | None = None
        self.next_status_us = 0
        self.imu_logged_us = -1
        self.events_logged = 0               # agent.events already logged
        self.failed: str | None = None

    def writerow(self, row: list) -> None:
        self.csv.writerow(row)
        self._guarded(self._row, row)

    def telemetry(self, estimates: list) -> None:
        self._guarded(self._telemetry, estimates)

    def close(self) -> None:
        self.csv_file.close()
        if self.ulog is None and self.failed is None:   # no telemetry ever: definitions only, still valid
            self._open(0)
        if self.ulog is not None:
            self.ulog.close()

    def path(self) -> Path:
        vid = self.agent.vid
        return self.dir / (f"{vid}.ulg" if self.files == 0 else f"{vid}-{self.files}.ulg")

    # -- the ULog ----------------------------------------------------------------------------------

    def _guarded(self, fn, arg) -> None:
        if self.failed is not None:
            return
        try:
            fn(arg)
        except Exception as exc:     # a log that cannot be written must not stop the flight (the hub
            self.failed = f"{type(exc).__name__}: {str(exc)[:80]}"     # would hold the vehicle): stop it
            self.agent.events.append(f"ulog stopped: {self.failed}")

    def _open(self, start_us: int) -> None:
        a = self.agent
        if self.ulog is not None:
            self.ulog.close()
            self.files += 1
        self.params = parameters(a.core.model, a.core.gains, ThrustParams(max_thrust_n=a.max_thrust_n))
        self.ulog = ULogWriter.open(self.path(), LIVE_TOPICS, start_us,
                                    info_header(a.vid, a.link.sysid, "fleet agent", law=a.core.law_name), self.params)
        self.clock_us, self.last_row_us, self.last_status, self.next_status_us, self.imu_logged_us = -1, -1, None, 0, -1

    def _clock(self, ts: int) -> ULogWriter:
        """The writer for vehicle time ts: a new file if there is none or the vehicle restarted."""
        if self.ulog is None or ts < self.clock_us - RESTART_JUMP_S * 1e6:
            self._open(ts)
        self.clock_us = max(self.clock_us, ts)
        return self.ulog

    def _telemetry(self, estimates: list) -> None:
        w = self._clock(_us(estimates[-1].sim_time_s))
        self._changed_parameters(w)
        self._events(w)
        self._status(w)
        link = self.agent.link
        if link.imu_last is None or _us(link.imu_last[0]) <= self.imu_logged_us:
            return
        t, accel = link.imu_last
        self.imu_logged_us = _us(t)
        same_tick = [e for e in estimates if _us(e.sim_time_s) == self.imu_logged_us]
        gyro = frames.flu_to_frd(same_tick[-1].rates_flu) if same_tick else (NAN, NAN, NAN)
        dt_us = _us(t - link.imu_prev[0]) if link.imu_prev is not None and link.imu_prev[0] < t else 0
        w.write("sensor_combined", {
            "timestamp": self.imu_logged_us, "gyro_rad": gyro, "gyro_integral_dt": dt_us,
            "accelerometer_timestamp_relative": 0, "accelerometer_m_s2": accel, "accelerometer_integral_dt": dt_us})

    def _row(self, row: list) -> None:
        stamp = _us(float(row[COLUMN["sim_s"]]))
        w = self._clock(stamp)
        # a row's instant is extrapolated from its sample and may fall a few us behind the row before
        ts = self.last_row_us = max(stamp, self.last_row_us)
        a = self.agent
        own, target = a.core.own, attitude_target(a.core.last_command, a.max_thrust_n)
        sample = _us(own.sim_time_s)
        x, y, z = frames.enu_to_ned(_xyz(row, "x", "y", "z"))
        vx, vy, vz = frames.enu_to_ned(_xyz(row, "vx", "vy", "vz"))
        phi, theta, psi = _xyz(row, "phi", "theta", "psi")
        w.write("vehicle_local_position", {
            "timestamp": ts, "timestamp_sample": sample, "xy_valid": True, "z_valid": True, "v_xy_valid": True,
            "v_z_valid": True, "x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz, "ax": NAN, "ay": NAN, "az": NAN,
            "heading": frames.euler_enu_to_ned(phi, theta, psi)[2]})
        w.write("vehicle_attitude", {"timestamp": ts, "timestamp_sample": sample,
                                     "q": frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(phi, theta, psi))})
        roll_d, pitch_d, yaw_d = frames.euler_enu_to_ned(*_xyz(row, "phi_d", "theta_d", "psi_d"))
        thrust_body = (0.0, 0.0, -target.thrust)
        w.write("vehicle_attitude_setpoint", {"timestamp": ts, "roll_body": roll_d, "pitch_body": pitch_d,
                                              "yaw_body": yaw_d, "q_d": target.q_ned_frd, "thrust_body": thrust_body})
        roll_rate, pitch_rate, yaw_rate = target.body_rates_frd
        w.write("vehicle_rates_setpoint", {"timestamp": ts, "roll": roll_rate, "pitch": pitch_rate, "yaw": yaw_rate,
                                           "thrust_body": thrust_body})
        error = _xyz(row, "ex", "ey", "ez")
        w.write("formation_status", {
            "timestamp": ts, "mission_time_s": float(row[COLUMN["mission_t_s"]]), "error_enu_m": error,
            "error_norm_m": math.sqrt(sum(e * e for e in error)), "offset_enu_m": _xyz(row, "dx", "dy", "dz"),
            "reference_enu_m": _xyz(row, "ref_x", "ref_y", "ref_z"),
            "leader_latency_ms": float(row[COLUMN["latency_ms"]]), "phase": PHASES.get(row[COLUMN["phase"]], 0),
            "role": ROLES.get(row[COLUMN["role"]], 0)})

    def _status(self, w: ULogWriter) -> None:
        link, ts = self.agent.link, self.clock_us
        nav_state = NAV_STATES.get(link.mode)
        if nav_state is None:
            return
        failsafe = link.failsafe
        status = (link.armed, nav_state, failsafe)
        if status == self.last_status and ts < self.next_status_us:
            return
        self.last_status, self.next_status_us = status, ts + _us(1.0 / STATUS_RATE_HZ)
        w.write("vehicle_status", {
            "timestamp": ts, "arming_state": ARMING_STATE_ARMED if link.armed else ARMING_STATE_DISARMED,
            "nav_state": nav_state, "failsafe": failsafe, "vehicle_type": VEHICLE_TYPE_ROTARY_WING,
            "system_type": MAV_TYPE_QUADROTOR, "system_id": link.sysid, "component_id": 1})

    def _changed_parameters(self, w: ULogWriter) -> None:
        for name, value in self.agent.link.params.items():
            if name in self.params and _f32(value) != _f32(self.params[name]):
                self.params[name] = value
                w.set_parameter(name, value)

    def _events(self, w: ULogWriter) -> None:
        events = self.agent.events
        for text in events[self.events_logged:]:
            w.log(self.clock_us, f"{self.agent.vid}: {text}", "error" if text.startswith("error") else "info")
        self.events_logged = len(events)
