"""Frame conversions pinned against hand-worked cases (ENU/FLU inside, NED/FRD on MAVLink)."""
import math

import numpy as np
import pytest

from flightcore import frames as F
from flightcore.backend import wrap_pi


def mat(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


P_ENU_TO_NED = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
B_FRD_TO_FLU = np.diag([1, -1, -1])


def test_position_east_1_north_2_up_3_is_ned_2_1_minus3():
    assert F.enu_to_ned((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    assert F.ned_to_enu((2.0, 1.0, -3.0)) == (1.0, 2.0, 3.0)


def test_body_rates_flu_to_frd():
    assert F.flu_to_frd((0.1, 0.2, 0.3)) == (0.1, -0.2, -0.3)


def test_facing_east_is_yaw_ned_90_deg():
    # GIVEN the vehicle level and facing East (psi_ENU = 0) THEN its NED yaw is +90 deg
    assert F.euler_enu_to_ned(0.0, 0.0, 0.0) == pytest.approx((0.0, 0.0, math.pi / 2))
    # facing North (psi_ENU = 90 deg) is NED yaw 0
    assert F.euler_enu_to_ned(0.0, 0.0, math.pi / 2) == pytest.approx((0.0, 0.0, 0.0))


def test_nose_down_in_flu_is_negative_pitch_in_frd():
    # theta_FLU > 0 tilts the nose down (x -> (c, 0, -s)); FRD pitch up is positive, so -theta
    r = np.array(F.rotation_matrix(0.0, 0.3, 0.0))
    assert r @ np.array([1, 0, 0]) == pytest.approx([math.cos(0.3), 0, -math.sin(0.3)])
    assert F.euler_enu_to_ned(0.0, 0.3, 0.0)[1] == pytest.approx(-0.3)


def test_rotation_matrix_is_eq2_and_quaternion_agrees():
    rng = np.random.default_rng(3)
    for _ in range(50):
        phi, th, psi = rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4), rng.uniform(-3.1, 3.1)
        r = np.array(F.rotation_matrix(phi, th, psi))
        # (5): the thrust direction R e3 gives the translational lines of the model
        cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
        assert r[:, 2] == pytest.approx([cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct], abs=1e-12)
        assert mat(F.quat_from_euler(phi, th, psi)) == pytest.approx(r, abs=1e-12)
        assert F.euler_from_quat(F.quat_from_euler(phi, th, psi)) == pytest.approx((phi, th, psi), abs=1e-9)


def test_ned_frd_quaternion_is_the_same_attitude_and_matches_the_euler_mapping():
    rng = np.random.default_rng(4)
    for _ in range(50):
        phi, th, psi = rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4), rng.uniform(-3.1, 3.1)
        q_enu = F.quat_from_euler(phi, th, psi)
        q_ned = F.quat_enu_flu_to_ned_frd(q_enu)
        # R_NED<-FRD = P R_ENU<-FLU B
        assert mat(q_ned) == pytest.approx(P_ENU_TO_NED @ mat(q_enu) @ B_FRD_TO_FLU, abs=1e-12)
        roll, pitch, yaw = F.euler_from_quat(q_ned)
        assert (roll, pitch, yaw) == pytest.approx(F.euler_enu_to_ned(phi, th, psi), abs=1e-9)
        assert F.quat_ned_frd_to_enu_flu(q_ned) == pytest.approx(q_enu, abs=1e-12)


def test_flipped_quaternion_is_the_same_attitude():
    # GIVEN q and -q WHEN converted to Euler angles THEN both give the same attitude
    q = F.quat_from_euler(0.2, -0.4, 2.5)
    assert F.euler_from_quat(tuple(-c for c in q)) == pytest.approx(F.euler_from_quat(q), abs=1e-12)
    assert F.quat_ned_frd_to_enu_flu(tuple(-c for c in F.quat_enu_flu_to_ned_frd(q))) == pytest.approx(q, abs=1e-12)


def test_yaw_wraps_across_pi():
    # GIVEN psi_ENU = -100 deg THEN yaw_NED = 90 - (-100) = 190 deg, wrapped to -170 deg
    assert F.euler_enu_to_ned(0, 0, math.radians(-100))[2] == pytest.approx(math.radians(-170))
    assert wrap_pi(math.radians(181)) == pytest.approx(math.radians(-179))
    assert wrap_pi(np.array([3 * math.pi, -0.5])) == pytest.approx([-math.pi, -0.5])


def test_euler_and_body_rates_round_trip_eq3():
    phi, th = 0.3, -0.5
    rates = (0.4, -0.2, 0.9)
    body = F.body_rates_from_euler_rates(phi, th, *rates)
    assert F.euler_rates_from_body_rates(phi, th, *body) == pytest.approx(rates, abs=1e-12)
    # level: Euler rates are body rates
    assert F.body_rates_from_euler_rates(0.0, 0.0, *rates) == pytest.approx(rates)


def test_geodetic_offsets_from_home():
    lat, lon, alt = F.enu_to_geodetic((100.0, 200.0, 5.0), 47.397742, 8.545594, 488.0)
    assert (lat - 47.397742) * math.pi / 180 * 6371000 == pytest.approx(200.0, rel=1e-4)
    assert (lon - 8.545594) * math.pi / 180 * 6371000 * math.cos(math.radians(47.397742)) == pytest.approx(100.0, rel=1e-3)
    assert alt == 493.0


def test_a_ned_velocity_into_the_body_frame_by_hand():
    # GIVEN the vehicle facing East (NED yaw +90 deg) and pitched nose up 30 deg
    q = F.quat_from_euler(0.0, math.radians(30), math.pi / 2)
    # WHEN it moves East at 2 m/s THEN in FRD that is 2 cos 30 forward and 2 sin 30 along +z (the
    # body's z axis tilts East as the nose goes up); Up (NED -z) is sin 30 forward and cos 30 body-up
    assert F.quat_rotate_inverse(q, (0.0, 2.0, 0.0)) == pytest.approx((2 * math.cos(math.radians(30)), 0.0,
                                                                        2 * math.sin(math.radians(30))))
    assert F.quat_rotate_inverse(q, (0.0, 0.0, -1.0)) == pytest.approx((math.sin(math.radians(30)), 0.0,
                                                                         -math.cos(math.radians(30))))
    assert np.array(F.quat_rotate_inverse(q, (0.3, -0.2, 0.5))) == pytest.approx(mat(q).T @ [0.3, -0.2, 0.5])
