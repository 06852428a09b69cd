"""Every frame conversion of the project, in one place.

Inside: world ENU (x East, y North, z Up), body FLU (x Forward, y Left, z Up), ZYX Euler angles
(phi, theta, psi) as in the paper's R (2) and T (3): positive theta pitches the nose down, positive
phi rolls the right side down, psi is measured from East, anticlockwise.
On MAVLink: world NED, body FRD, quaternions (w, x, y, z) rotating FRD vectors into NED.

    (N, E, D) = (y, x, -z)         vectors FLU -> FRD: (x, -y, -z)
    roll_FRD = phi,  pitch_FRD = -theta,  yaw_NED = pi/2 - psi   (tests pin these)

A formation's heading frame ([formation] frame = "heading"): FLU turned by the leader's yaw only,
x forward along its heading, y left, z up (heading_offset below).
"""
from __future__ import annotations

import math

from flightcore.backend import wrap_pi
from flightcore.flat import Flat

HALF_SQRT2 = math.sqrt(0.5)
# q_NED<-ENU: the rotation by pi about (1, 1, 0)/sqrt(2) that maps (x, y, z) to (y, x, -z).
Q_NED_FROM_ENU = (0.0, HALF_SQRT2, HALF_SQRT2, 0.0)
# q_FLU<-FRD: the rotation by pi about x that maps (x, y, z) to (x, -y, -z).
Q_FLU_FROM_FRD = (0.0, 1.0, 0.0, 0.0)


# -- vectors -------------------------------------------------------------------------------------

def enu_to_ned(v):
    """World vector ENU -> NED (position, velocity, acceleration, force)."""
    return (v[1], v[0], -v[2])


def ned_to_enu(v):
    """World vector NED -> ENU (the map is its own inverse)."""
    return (v[1], v[0], -v[2])


def flu_to_frd(v):
    """Body vector FLU -> FRD (body rates, specific force)."""
    return (v[0], -v[1], -v[2])


frd_to_flu = flu_to_frd  # its own inverse


# -- Euler angles --------------------------------------------------------------------------------

def euler_enu_to_ned(phi, theta, psi):
    """(roll, pitch, yaw) of the FLU body in ENU -> of the FRD body in NED."""
    return (phi, -theta, wrap_pi(math.pi / 2 - psi))


def euler_ned_to_enu(roll, pitch, yaw):
    """Inverse of euler_enu_to_ned."""
    return (roll, -pitch, wrap_pi(math.pi / 2 - yaw))


def rotation_matrix(phi, theta, psi):
    """R of (2), body FLU -> world ENU, as a row-major 3x3 tuple (ZYX: Rz(psi) Ry(theta) Rx(phi))."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return ((cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * st * cf),
            (sp * ct, cp * cf + sp * st * sf, -cp * sf + sp * st * cf),
            (-st, sf * ct, cf * ct))


def body_to_world(r, v) -> tuple:
    """R v: a body FLU vector in world ENU, for R = rotation_matrix(...)."""
    return tuple(r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] for i in range(3))


def world_to_body(r, v) -> tuple:
    """R^T v: a world ENU vector in body FLU."""
    return tuple(r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2] for i in range(3))


def body_rates_from_euler_rates(phi, theta, phi_rate, theta_rate, psi_rate):
    """omega_B = T^-1 Theta' for T of (3): (p, q, r) in FLU from Euler rates."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return (phi_rate - st * psi_rate,
            cf * theta_rate + sf * ct * psi_rate,
            -sf * theta_rate + cf * ct * psi_rate)


def euler_rates_from_body_rates(phi, theta, p, q, r):
    """Theta' = T omega_B, T of (3): Euler rates from FLU body rates (p, q, r)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return (p + sf * tt * q + cf * tt * r,
            cf * q - sf * r,
            (sf * q + cf * r) / ct)


# -- the formation's heading frame ----------------------------------------------------------------
# Formation-frame equation: d = Rz(psi) d_h, with S = [[0,-1,0],[1,0,0],[0,0,0]] (Rz' = psi' S Rz; S and
# Rz commute, S^3 = -S, S^4 = -S^2). With w = psi' and u = Rz v, the k-th derivative of Rz applied to v:
#   Rz' v    = w S u
#   Rz'' v   = w' S u + w^2 S^2 u
#   Rz''' v  = (w'' - w^3) S u + 3 w w' S^2 u
#   Rz'''' v = (w''' - 6 w^2 w') S u + (4 w w'' + 3 w'^2 - w^4) S^2 u
# and by Leibniz d^(n) = sum_k C(n, k) Rz^(k) d_h^(n-k): d' = w S d + Rz d_h', d'' = (w' S + w^2 S^2) d
# + 2 w S Rz d_h' + Rz d_h'', ...: the world offset Flat that the law's (12), (27) take.

def _rz(psi, v):
    c, s = math.cos(psi), math.sin(psi)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], float(v[2]))


def _rz_derivatives(yaw, v) -> tuple:
    """(Rz v, Rz' v, Rz'' v, Rz''' v, Rz'''' v) for yaw = (psi, psi', psi'', psi''', psi'''')."""
    psi, w, w1, w2, w3 = (tuple(yaw) + (0.0,) * 5)[:5]
    u = _rz(psi, v)
    su, s2u = (-u[1], u[0], 0.0), (-u[0], -u[1], 0.0)
    coef = ((w, 0.0), (w1, w * w), (w2 - w ** 3, 3.0 * w * w1),
            (w3 - 6.0 * w * w * w1, 4.0 * w * w2 + 3.0 * w1 * w1 - w ** 4))
    return (u,) + tuple(tuple(a * su[i] + b * s2u[i] for i in range(3)) for a, b in coef)


_BINOMIAL = ((1,), (1, 1), (1, 2, 1), (1, 3, 3, 1), (1, 4, 6, 4, 1))


def heading_offset(d_h: Flat, yaw) -> Flat:
    """A heading-frame offset d_h(t) (FLU turned by the leader's yaw: x forward, y left, z up; with
    its derivatives) -> the world ENU offset d = Rz(psi) d_h and its derivatives up to snap.
    yaw = (psi, psi', psi'', psi''', psi''''), ENU from East anticlockwise; those not given are 0."""
    parts = [_rz_derivatives(yaw, v) for v in d_h]      # parts[j][k] = Rz^(k) d_h^(j)
    out = []
    for n in range(5):
        terms = [(_BINOMIAL[n][k], parts[n - k][k]) for k in range(n + 1)]
        out.append(tuple(sum(c * t[i] for c, t in terms) for i in range(3)))
    return Flat(*out)


def world_to_heading(d: Flat, yaw) -> Flat:
    """heading_offset's inverse up to acceleration (jerk and snap left 0), yaw = (psi, psi', psi''):
    d_h = Rz^T d, d_h' = Rz^T (d' - w S d), d_h'' = Rz^T (d'' - w' S d - 2 w S d' + w^2 S^2 d)."""
    psi, w, w1 = (tuple(yaw) + (0.0,) * 3)[:3]
    s = lambda v: (-v[1], v[0], 0.0)
    p, v, a = d.pos, d.vel, d.acc
    sp, sv, s2p = s(p), s(v), s(s(p))
    vel = tuple(v[i] - w * sp[i] for i in range(3))
    acc = tuple(a[i] - w1 * sp[i] - 2.0 * w * sv[i] + w * w * s2p[i] for i in range(3))
    return Flat(_rz(-psi, p), _rz(-psi, vel), _rz(-psi, acc))


# -- quaternions (w, x, y, z), Hamilton product --------------------------------------------------

def quat_multiply(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_conjugate(q):
    return (q[0], -q[1], -q[2], -q[3])


def quat_rotate_inverse(q, v):
    """v from the frame q rotates into back to q's own, R(q)^T v (e.g. a velocity NED -> FRD with
    q NED<-FRD): conj(q) (0, v) q."""
    _, x, y, z = quat_multiply(quat_multiply(quat_conjugate(q), (0.0, *v)), q)
    return (x, y, z)


def quat_from_euler(phi, theta, psi):
    """ZYX Euler angles -> unit quaternion (w, x, y, z) of Rz(psi) Ry(theta) Rx(phi), w >= 0."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    q = (cf * ct * cp + sf * st * sp,
         sf * ct * cp - cf * st * sp,
         cf * st * cp + sf * ct * sp,
         cf * ct * sp - sf * st * cp)
    return q if q[0] >= 0 else tuple(-c for c in q)


def euler_from_quat(q):
    """Unit quaternion (w, x, y, z) -> ZYX Euler angles; q and -q give the same angles."""
    w, x, y, z = q
    sin_theta = 2.0 * (w * y - z * x)
    theta = math.asin(max(-1.0, min(1.0, sin_theta)))
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (phi, theta, psi)


def quat_enu_flu_to_ned_frd(q):
    """Attitude quaternion FLU->ENU -> FRD->NED: q_NED<-ENU * q * q_FLU<-FRD."""
    out = quat_multiply(quat_multiply(Q_NED_FROM_ENU, q), Q_FLU_FROM_FRD)
    return out if out[0] >= 0 else tuple(-c for c in out)


def quat_ned_frd_to_enu_flu(q):
    """Inverse of quat_enu_flu_to_ned_frd (both fixed rotations are their own inverses up to sign)."""
    out = quat_multiply(quat_multiply(quat_conjugate(Q_NED_FROM_ENU), q), quat_conjugate(Q_FLU_FROM_FRD))
    return out if out[0] >= 0 else tuple(-c for c in out)


def quat_norm(q):
    return math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


# -- geodetic (flat-earth around home, as PX4's map projection for short ranges) -----------------

EARTH_RADIUS_M = 6371000.0


def enu_to_geodetic(pos_enu_m, home_lat_deg, home_lon_deg, home_alt_m):
    """Local ENU position -> (lat_deg, lon_deg, alt_m AMSL), azimuthal equidistant about home."""
    east, north, up = pos_enu_m
    lat0, lon0 = math.radians(home_lat_deg), math.radians(home_lon_deg)
    x, y = north / EARTH_RADIUS_M, east / EARTH_RADIUS_M
    c = math.hypot(x, y)
    if c == 0.0:
        return (home_lat_deg, home_lon_deg, home_alt_m + up)
    sin_c, cos_c = math.sin(c), math.cos(c)
    lat = math.asin(cos_c * math.sin(lat0) + x * sin_c * math.cos(lat0) / c)
    lon = lon0 + math.atan2(y * sin_c, c * math.cos(lat0) * cos_c - x * math.sin(lat0) * sin_c)
    return (math.degrees(lat), math.degrees(lon), home_alt_m + up)


def geodetic_to_enu(lat_deg, lon_deg, alt_m, home_lat_deg, home_lon_deg, home_alt_m):
    """(lat_deg, lon_deg, alt_m AMSL) -> local ENU position about home: the inverse of
    enu_to_geodetic (PX4 lib/geo map_projection_project, azimuthal equidistant)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat0, lon0 = math.radians(home_lat_deg), math.radians(home_lon_deg)
    cos_c = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * math.cos(lon - lon0)
    c = math.acos(max(-1.0, min(1.0, cos_c)))
    k = 1.0 if c == 0.0 else c / math.sin(c)
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * math.cos(lon - lon0))
    east = k * math.cos(lat) * math.sin(lon - lon0)
    return (east * EARTH_RADIUS_M, north * EARTH_RADIUS_M, alt_m - home_alt_m)
