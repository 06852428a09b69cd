"""The formation's heading frame: d = Rz(psi) d_h and its derivatives (flightcore/frames.py
heading_offset), against hand-worked cases and finite differences."""
import math

import numpy as np
import pytest

from flightcore.flat import Flat
from flightcore.frames import heading_offset, world_to_heading


def test_a_forward_slot_points_north_when_the_leader_heads_north():
    """GIVEN psi = 90 deg (ENU: facing North) WHEN the slot is (1, 0, 0) forward and (0, 1, 0) left
    THEN the world offsets are North (0, 1, 0) and West (-1, 0, 0); z is kept."""
    fwd = heading_offset(Flat((1.0, 0.0, 0.5)), (math.pi / 2,))
    left = heading_offset(Flat((0.0, 1.0, 0.0)), (math.pi / 2,))
    assert fwd.pos == pytest.approx((0.0, 1.0, 0.5), abs=1e-12)
    assert left.pos == pytest.approx((-1.0, 0.0, 0.0), abs=1e-12)
    assert fwd.vel == fwd.acc == fwd.jerk == fwd.snap == (0.0, 0.0, 0.0)


def test_a_constant_yaw_rate_turns_a_fixed_slot_on_a_circle():
    """GIVEN a constant yaw rate w and a fixed slot d_h WHEN it is turned THEN |d'| = w |d_xy|,
    d' is perpendicular to d, d'' = -w^2 d_xy (centripetal), d''' = -w^2 d', d'''' = w^4 d_xy."""
    w, d_h = 0.7, (2.0, -1.0, 0.3)
    d = heading_offset(Flat(d_h), (0.4, w, 0.0, 0.0, 0.0))
    dxy = np.array([d.pos[0], d.pos[1], 0.0])
    assert np.linalg.norm(d.vel) == pytest.approx(w * math.hypot(2.0, 1.0), rel=1e-12)
    assert np.dot(d.vel, dxy) == pytest.approx(0.0, abs=1e-12)
    assert d.acc == pytest.approx(tuple(-w * w * dxy), abs=1e-12)
    assert d.jerk == pytest.approx(tuple(-w * w * np.array(d.vel)), abs=1e-12)
    assert d.snap == pytest.approx(tuple(w ** 4 * dxy), abs=1e-12)
    assert d.pos[2] == d_h[2] and d.vel[2] == d.acc[2] == 0.0


def _smooth_case(t):
    """psi(t) and a moving d_h(t), both analytic, with their first four derivatives."""
    a, b, c = 0.8, 1.3, 0.5     # psi = a sin(b t) + c t
    psi = (a * math.sin(b * t) + c * t, a * b * math.cos(b * t) + c, -a * b ** 2 * math.sin(b * t),
           -a * b ** 3 * math.cos(b * t), a * b ** 4 * math.sin(b * t))
    k = 0.9                       # d_h = (2 + cos kt, sin 2kt, 0.1 t^2)
    d_h = Flat((2 + math.cos(k * t), math.sin(2 * k * t), 0.1 * t * t),
               (-k * math.sin(k * t), 2 * k * math.cos(2 * k * t), 0.2 * t),
               (-k ** 2 * math.cos(k * t), -4 * k ** 2 * math.sin(2 * k * t), 0.2),
               (k ** 3 * math.sin(k * t), -8 * k ** 3 * math.cos(2 * k * t), 0.0),
               (k ** 4 * math.cos(k * t), 16 * k ** 4 * math.sin(2 * k * t), 0.0))
    return d_h, psi


@pytest.mark.parametrize("t", [0.0, 0.9, 2.3])
def test_each_derivative_matches_a_finite_difference_of_the_one_below(t):
    """GIVEN psi(t) and d_h(t) smooth and analytic WHEN d(t) is built at t +- h THEN each of d', d'',
    d''', d'''' is the central difference of the one below (O(h^2): 1e-6 at h = 1e-3)."""
    h = 1e-3
    at = lambda s: heading_offset(*_smooth_case(s))
    lo, mid, hi = at(t - h), at(t), at(t + h)
    for n in range(1, 5):
        fd = (np.array(hi[n - 1]) - np.array(lo[n - 1])) / (2 * h)
        assert np.array(mid[n]) == pytest.approx(fd, abs=1e-5 * max(1.0, np.abs(fd).max())), n


def test_the_position_is_the_rotation_of_the_slot_on_a_smooth_yaw():
    d_h, psi = _smooth_case(1.7)
    c, s = math.cos(psi[0]), math.sin(psi[0])
    want = (c * d_h.pos[0] - s * d_h.pos[1], s * d_h.pos[0] + c * d_h.pos[1], d_h.pos[2])
    assert heading_offset(d_h, psi).pos == pytest.approx(want, abs=1e-12)


def test_world_to_heading_undoes_heading_offset_up_to_acceleration():
    d_h, psi = _smooth_case(0.6)
    back = world_to_heading(heading_offset(d_h, psi), psi[:3])
    for n in range(3):
        assert back[n] == pytest.approx(d_h[n], abs=1e-12), n
