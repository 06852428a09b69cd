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



def test_slots_turn_with_a_turning_leader_yaw_reference():
    """GIVEN a leader on a 2 m circle (10 s a turn) whose yaw reference turns at 36 deg/s (its track's
    rate) and followers 2 m behind and 1.5 m right of it in the heading frame (heading-circle) WHEN
    simulated for 8 s
    THEN the leader's yaw is the reference (288 deg), each follower sits at p_l - Rz(psi_l) d_h (1 mm at
    the end, 2 cm over the last 4 s, with its yaw rate's d', d'' fed forward), metres from p_l - d_h;
    the batch engine, which has no turning yaw, names why it leaves the scenario to this one."""
    sc = dataclasses.replace(load_scenario("heading-circle"), duration_s=8.0)
    assert sc.frame == "heading" and sc.offsets == ((2.0, 0.0, 0.0), (0.0, -1.5, 0.0))
    assert sc.yaw_rate_rad_s == pytest.approx(math.radians(36.0))
    run = simulate(sc, "stt")
    assert math.degrees(run.logs[-1, 0, 10]) == pytest.approx(288.0, abs=0.01)
    p = run.positions()
    for k in (len(run.t) // 2, -1):
        psi = math.radians(36.0) * run.t[k]
        for i, d_h in enumerate(sc.offsets):
            err = np.linalg.norm(p[k, 0] - p[k, i + 1] - rotated(d_h, psi))
            assert err < (0.001 if k == -1 else 0.02), (run.t[k], i, err)
            assert np.linalg.norm(p[k, 0] - p[k, i + 1] - np.array(d_h)) > 1.0
    late = np.linalg.norm(run.formation_errors()[run.t >= 4.0], axis=2)
    assert late.max() < 0.02
    assert unbatchable(sc) == "a turning yaw reference (and heading-frame slots turning with it)"
