"""`fleet sim` in the heading frame: the leader's yaw there is the yaw reference (constant), so a
follower flies d = Rz(yaw) d_h, in the per-run engine and in the sweeps' batch engine alike."""
import dataclasses
import math

import numpy as np
import pytest

from fleet.planning.scenario import load_scenario
from fleet.sim.formation_batch import fly_batch, unbatchable
from fleet.sim.simulate import simulate

pytestmark = pytest.mark.unit


def rotated(d, psi):
    """Rz(psi) d, by hand."""
    return (math.cos(psi) * d[0] - math.sin(psi) * d[1], math.sin(psi) * d[0] + math.cos(psi) * d[1], d[2])


def scenarios(yaw_deg: float, seconds: float = 3.0):
    base = dataclasses.replace(load_scenario("paper-6pi-10s"), duration_s=seconds, yaw_rad=math.radians(yaw_deg))
    heading = dataclasses.replace(base, frame="heading")
    world = dataclasses.replace(base, offsets=tuple(rotated(d, base.yaw_rad) for d in base.offsets))
    return heading, world


def test_the_simulation_flies_heading_slots_turned_by_the_yaw_reference():
    """GIVEN paper-6pi-10s with yaw 90 deg and its slots in the heading frame WHEN flown THEN it is
    the world-frame run with the slots turned by hand (to 1e-9 m), and the followers sit within 5 cm
    of p_l - Rz(90 deg) d_h after 3 s, which is metres from p_l - d_h read as ENU."""
    heading, world = scenarios(90.0)
    a, b = simulate(heading, "stt"), simulate(world, "stt")
    assert np.abs(a.logs - b.logs).max() < 1e-9
    p = a.positions()[-1]
    for i, d_h in enumerate(heading.offsets):
        rel = p[0] - p[i + 1]
        assert np.linalg.norm(rel - rotated(d_h, math.pi / 2)) < 0.05
        assert np.linalg.norm(rel - np.array(d_h)) > 1.0
    assert np.abs(a.formation_errors()[-1]).max() < 0.05     # its errors are against the world offsets


def flat(summary: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in summary.items():
        out.update(flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {prefix + key: value})
    return out


def test_the_batch_engine_flies_the_heading_frame_as_the_simulation_does():
    """GIVEN yaw -30 deg WHEN the sweeps' batch engine flies the heading-frame scenario THEN its
    summary (final errors, tilt) is the world-frame one with the slots turned by hand."""
    heading, world = scenarios(-30.0, 2.0)
    assert unbatchable(heading) is None
    a, b = flat(fly_batch([heading], "stt", 1.0, 0.1)[0]), flat(fly_batch([world], "stt", 1.0, 0.1)[0])
    assert a.keys() == b.keys() and "followers.uav1.final_rms_m" in a
    for key, value in a.items():
        assert value == pytest.approx(b[key], abs=1e-9), key
