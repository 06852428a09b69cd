"""What an agent knows: its vehicle's state from telemetry, the leader's from Zenoh, both brought
to the present. Pure functions; frames go through flightcore/frames.py.
"""
from __future__ import annotations

from typing import NamedTuple

from flightcore import frames
from flightcore.flat import Flat

MAX_TRANSPORT_S = 0.002     # a sample read later than this after its stamp: the vehicle lags its schedule


class OwnEstimate(NamedTuple):
    stamp_unix_s: float        # the sample's time on the wall clock the vehicle is paced to (see VehicleLink.stamp)
    sim_time_s: float          # the vehicle's clock at the sample
    chi: tuple                 # state of (7): ENU positions/velocities, Euler angles and their rates
    acc: tuple                 # world acceleration, ENU (from the specific force)
    rates_flu: tuple           # body rates, FLU
    rx_unix_s: float           # wall time it was read

    def stamp_at(self, now_unix_s: float) -> float:
        """The vehicle's own time (stamp_unix_s's clock) at wall time now: the sample's stamp plus
        its transport delay (<= MAX_TRANSPORT_S) plus the time since it was read. A vehicle
        catching up after a host freeze runs behind the wall clock, and a setpoint is for the
        vehicle's time, not the wall's (sitl/loop/pacing.py)."""
        return self.stamp_unix_s + min(self.rx_unix_s - self.stamp_unix_s, MAX_TRANSPORT_S) + (now_unix_s - self.rx_unix_s)

    def tau_at(self, now_unix_s: float) -> float:
        """How far past the sample its vehicle is at wall time now (>= 0): what own_now extrapolates."""
        return max(0.0, self.stamp_at(now_unix_s) - self.stamp_unix_s)


def from_telemetry(pos_ned, q_ned_frd, vel_frd, rates_frd, specific_force_frd, gravity: float,
                   sim_time_s: float, stamp_unix_s: float, rx_unix_s: float) -> OwnEstimate:
    """ODOMETRY (pos NED, q NED<-FRD, body velocity FRD, body rates FRD) + HIGHRES_IMU specific force."""
    phi, theta, psi = frames.euler_from_quat(frames.quat_ned_frd_to_enu_flu(q_ned_frd))
    r = frames.rotation_matrix(phi, theta, psi)
    (v0, v1, v2), (f0, f1, f2) = frames.frd_to_flu(vel_frd), frames.frd_to_flu(specific_force_frd)
    w_flu = frames.frd_to_flu(rates_frd)
    r0, r1, r2 = r          # unrolled (R v and R f, row by row): this runs per ODOMETRY of every agent
    vel = (r0[0] * v0 + r0[1] * v1 + r0[2] * v2, r1[0] * v0 + r1[1] * v1 + r1[2] * v2,
           r2[0] * v0 + r2[1] * v1 + r2[2] * v2)
    acc = (r0[0] * f0 + r0[1] * f1 + r0[2] * f2, r1[0] * f0 + r1[1] * f1 + r1[2] * f2,
           r2[0] * f0 + r2[1] * f1 + r2[2] * f2 - gravity)          # a = R f - g e3
    rates = frames.euler_rates_from_body_rates(phi, theta, *w_flu)  # T of (3)
    x, y, z = frames.ned_to_enu(pos_ned)
    chi = (x, vel[0], y, vel[1], z, vel[2], phi, rates[0], theta, rates[1], psi, rates[2])
    return OwnEstimate(stamp_unix_s, sim_time_s, chi, acc, w_flu, rx_unix_s)


def own_now(est: OwnEstimate, tau: float, jerk=(0.0, 0.0, 0.0)) -> tuple[tuple, tuple]:
    """(chi, acc) extrapolated tau seconds past the sample: translation along jerk (the last
    commanded one: on a circle the acceleration turns, and the law's feed-forward needs it
    now, not 10 ms ago), angles along their rates."""
    c, a, j = est.chi, est.acc, jerk
    h, g = 0.5 * tau * tau, tau ** 3 / 6.0
    acc = (a[0] + j[0] * tau, a[1] + j[1] * tau, a[2] + j[2] * tau)
    chi = (c[0] + c[1] * tau + a[0] * h + j[0] * g, c[1] + a[0] * tau + j[0] * h,
           c[2] + c[3] * tau + a[1] * h + j[1] * g, c[3] + a[1] * tau + j[1] * h,
           c[4] + c[5] * tau + a[2] * h + j[2] * g, c[5] + a[2] * tau + j[2] * h,
           c[6] + c[7] * tau, c[7], c[8] + c[9] * tau, c[9], c[10] + c[11] * tau, c[11])
    return chi, acc


def leader_flat(state) -> Flat:
    """The leader's Flat from its VehicleState (pos, vel, measured acc, commanded jerk and snap)."""
    return Flat(state.pos_enu_m, state.vel_enu_m_s, state.acc_enu_m_s2, state.jerk_enu_m_s3, state.snap_enu_m_s4)
