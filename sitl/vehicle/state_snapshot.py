"""Telemetry values of a vehicle at one instant, already in MAVLink's frames and units.

Computed from the vehicle's state and commander state through flightcore/frames.py (the only place
frames are converted), lazily: the MAVLink adapter only packs these numbers. The state is what the
vehicle believes (`vehicle.chi`: its estimate with non-ideal sensors, sitl/vehicle/onboard_estimator.py); HIGHRES_IMU,
the baro and GPS_RAW_INT then carry the sensors' own (noisy) samples, and SYS_STATUS clears the
AHRS health bit after an estimator fault, as PX4 does.
"""
from __future__ import annotations

import math

from flightcore import frames
from flightcore.sensors.ideal import Imu, imu
from flightlink.px4modes import STATE_ACTIVE, STATE_CRITICAL, STATE_STANDBY, base_mode
from sitl.vehicle.commander import landed_state
from sitl.vehicle.sensors import battery_remaining, battery_voltage, pressure_pa


class _lazy:
    """A value computed on first read and kept in the instance (functools.cached_property without
    its lock, which cost more than the values here)."""

    def __init__(self, compute):
        self.compute, self.name = compute, compute.__name__

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.compute(obj)
        return value


def time_usec(vehicle) -> int:
    """The vehicle's instant in whole µs, as its telemetry stamps it: t accumulates dt, 0.00999.. is 10 ms."""
    return int(round(vehicle.t * 1e6))


class Snapshot:
    """The telemetry of `vehicle` at its current instant. Each value is computed when an encoder
    first reads it and kept: a tick that sends ODOMETRY and HIGHRES_IMU (100 Hz per vehicle) pays
    for those, not for geodetic position, battery and targets. Read it before the vehicle steps."""

    def __init__(self, vehicle):
        self.v = vehicle
        t_us = time_usec(vehicle)
        self.time_usec = t_us
        self.time_boot_ms = t_us // 1000

    @_lazy
    def time_unix_usec(self) -> int:
        return int(self.v.unix_time_s() * 1e6)       # the wall clock, or lockstep's epoch + sim time

    @_lazy
    def pos_ned_m(self) -> tuple:
        return frames.enu_to_ned(self.v.pos)

    @_lazy
    def vel_ned_m_s(self) -> tuple:
        return frames.enu_to_ned(self.v.vel)

    @_lazy
    def euler_ned_rad(self) -> tuple:            # roll, pitch, yaw of FRD in NED
        chi = self.v.chi
        return frames.euler_enu_to_ned(chi[6], chi[8], chi[10])

    @_lazy
    def q_ned_frd(self) -> tuple:                # w, x, y, z
        chi = self.v.chi
        return frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(chi[6], chi[8], chi[10]))

    @_lazy
    def _rotation(self) -> tuple:                # R of (2), shared by the body velocity and the IMU
        chi = self.v.chi
        return frames.rotation_matrix(chi[6], chi[8], chi[10])

    @_lazy
    def vel_frd_m_s(self) -> tuple:              # velocity in the body frame (ODOMETRY)
        vel_enu, r = self.v.vel, self._rotation
        vel_flu = tuple(r[0][i] * vel_enu[0] + r[1][i] * vel_enu[1] + r[2][i] * vel_enu[2] for i in range(3))
        return frames.flu_to_frd(vel_flu)

    @_lazy
    def _imu(self):
        v = self.v
        return imu(v.chi, v.acc, v.c.gravity, self._rotation)

    @_lazy
    def _sensed(self) -> Imu:
        """The IMU and magnetometer samples (the sensors', with an estimator; else the ideal ones)."""
        ob = self.v.onboard
        if ob is None:
            return self._imu
        gyro, accel = ob.imu
        return Imu(accel, gyro, ob.mag_flu_gauss)

    @_lazy
    def rates_frd_rad_s(self) -> tuple:           # the estimate's body rates (ATTITUDE, ODOMETRY)
        return frames.flu_to_frd(self._imu.rates_flu_rad_s)

    @_lazy
    def gyro_frd_rad_s(self) -> tuple:            # the gyro (HIGHRES_IMU)
        return frames.flu_to_frd(self._sensed.rates_flu_rad_s)

    @_lazy
    def specific_force_frd_m_s2(self) -> tuple:
        return frames.flu_to_frd(self._sensed.specific_force_flu_m_s2)

    @_lazy
    def mag_frd_gauss(self) -> tuple:
        return frames.flu_to_frd(self._sensed.mag_flu_gauss)

    @_lazy
    def _geodetic(self) -> tuple:
        home = self.v.config.home
        return frames.enu_to_geodetic(self.v.pos, home.lat_deg, home.lon_deg, home.alt_m)

    @property
    def lat_deg(self) -> float:
        return self._geodetic[0]

    @property
    def lon_deg(self) -> float:
        return self._geodetic[1]

    @property
    def alt_amsl_m(self) -> float:
        return self._geodetic[2]

    @_lazy
    def pressure_alt_m(self) -> float:            # the barometer's altitude AMSL
        ob = self.v.onboard      # ideal: the altitude AMSL, home + up (enu_to_geodetic's, without its lat/lon)
        return self.v.config.home.alt_m + (self.v.pos[2] if ob is None else ob.baro_alt_m)

    @_lazy
    def abs_pressure_hpa(self) -> float:
        return pressure_pa(self.pressure_alt_m) / 100.0

    @_lazy
    def gps_fix(self) -> tuple:                   # lat, lon, alt AMSL, vn, ve of the receiver's last fix
        ob = self.v.onboard
        if ob is None or ob.last_fix is None:
            vn, ve, _ = self.vel_ned_m_s
            return self.lat_deg, self.lon_deg, self.alt_amsl_m, vn, ve
        home, fix = self.v.config.home, ob.last_fix
        lat, lon, alt = frames.enu_to_geodetic(fix.pos_enu_m, home.lat_deg, home.lon_deg, home.alt_m)
        vn, ve, _ = frames.enu_to_ned(fix.vel_enu_m_s)
        return lat, lon, alt, vn, ve

    @property
    def gps_fix_valid(self) -> bool:              # False for a garbage fix (failure injection: NaN)
        return all(math.isfinite(v) for v in self.gps_fix)

    @property
    def gps_vel_down_m_s(self) -> float:          # the fix's vertical velocity, NED
        ob = self.v.onboard
        return -(self.v.vel[2] if ob is None or ob.last_fix is None else ob.last_fix.vel_enu_m_s[2])

    @property
    def gps_sample_usec(self) -> int:             # when the fix was taken (now, ideal)
        ob = self.v.onboard
        return self.time_usec if ob is None or ob.last_fix is None else int(round(ob.last_fix.sample_t_s * 1e6))

    @property
    def estimator_healthy(self) -> bool:          # False after an EKF fault (SYS_STATUS's AHRS health bit)
        return self.v.estimator_ok

    @property
    def rel_alt_m(self) -> float:
        return self.v.pos[2]

    @_lazy
    def heading_deg(self) -> float:
        return math.degrees(self.euler_ned_rad[2]) % 360.0

    @property
    def armed(self) -> bool:
        return self.v.commander.armed

    @property
    def custom_mode(self) -> int:
        return self.v.commander.mode.custom_mode

    @property
    def base_mode(self) -> int:
        state = self.v.commander
        return base_mode(state.mode, state.armed)

    @property
    def system_status(self) -> int:
        state = self.v.commander
        return STATE_CRITICAL if state.failsafe else (STATE_ACTIVE if state.armed else STATE_STANDBY)

    @property
    def landed_state(self) -> int:
        return landed_state(self.v.commander, self.v.situation())

    @property
    def battery_v(self) -> float:
        return battery_voltage(self.v.battery, self.v.config.battery)

    @property
    def battery_a(self) -> float:
        return self.v.battery.current_a

    @property
    def battery_remaining(self) -> float:        # 0..1
        return battery_remaining(self.v.battery, self.v.config.battery)

    @property
    def battery_consumed_mah(self) -> float:
        return self.v.battery.consumed_mah

    @_lazy
    def q_target_ned_frd(self) -> tuple:
        return frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(*self.v.reference.angles))

    @_lazy
    def rates_target_frd_rad_s(self) -> tuple:
        ref = self.v.reference
        return frames.flu_to_frd(frames.body_rates_from_euler_rates(ref.angles[0], ref.angles[1], *ref.rates))

    @property
    def thrust_target(self) -> float:            # normalized 0..1
        return min(1.0, self.v.thrust_cmd_n / self.v.config.thrust.max_thrust_n)

    @_lazy
    def home(self) -> tuple:                     # lat, lon, alt of home (the spawn point)
        home = self.v.config.home
        return frames.enu_to_geodetic(self.v.home_enu, home.lat_deg, home.lon_deg, home.alt_m)

    @property
    def home_ned_m(self) -> tuple:               # home in the local frame
        return frames.enu_to_ned(self.v.home_enu)


def take(vehicle) -> Snapshot:
    """The vehicle's Snapshot; with ideal sensors and the state in the C kernel, the 100 Hz values
    (ODOMETRY, HIGHRES_IMU, ATTITUDE, LOCAL_POSITION_NED) come from one kernel call
    (sitl/native/telemetry_values.h: the same expressions, the same floats) instead of the
    properties above, which stay the reference and serve everything else."""
    s = Snapshot(vehicle)
    tick = vehicle.kernel_holding_state()
    if tick is not None:
        v = tick.telemetry_values(vehicle.telemetry_constants)
        if v is not None:
            s.__dict__.update(pos_ned_m=v[0:3], vel_ned_m_s=v[3:6], euler_ned_rad=v[6:9], q_ned_frd=v[9:13],
                              vel_frd_m_s=v[13:16], rates_frd_rad_s=v[16:19], gyro_frd_rad_s=v[16:19],
                              specific_force_frd_m_s2=v[19:22], mag_frd_gauss=v[22:25], pressure_alt_m=v[25],
                              abs_pressure_hpa=v[26])
    return s
