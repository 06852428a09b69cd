"""fleet sim --mission's live setpoint path (fleet/sim/live_path.py): the followers on the leader's
telemetry samples, their setpoints one link delay after each sample at the agents' rate, the
heading tracked at those instants, after the leader's hover in Hold."""
import numpy as np
import pytest

from fleet.planning.scenario import load_scenario
from fleet.sim.live_path import HOLD_S, LeaderView, LivePath, SampledHeading, live_path
from fleet.sim.mission_leader import MissionFile
from fleet.sim.simulate import simulate
from flightcore import frames
from flightcore.flat import Flat
from flightcore.mission import items as mi

pytestmark = pytest.mark.unit


def test_fleet_ups_rate_and_link_delay_in_steps():
    """GIVEN 1 kHz physics THEN a sample every 10 steps (fleet up's 100 Hz), the setpoint 1 step
    (lockstep's 1 ms) after it; 50 Hz: 20 steps; the hover before the mission HOLD_S."""
    assert live_path(0.001) == LivePath(10, 1, HOLD_S)
    assert live_path(0.001, rate_hz=50.0).telemetry_steps == 20
    assert live_path(0.01).delay_steps == 0          # 1 ms is no whole step of 10 ms: at the sample


def test_the_leader_sample_is_brought_forward_along_its_derivatives():
    """GIVEN a sample at t = 2 s: p 1, v 2, a 3, j 6, s 24 (x) WHEN seen 0.5 s later THEN the Taylor
    series: p = 1 + 1 + 0.375 + 0.125 + 0.0625, v = 2 + 1.5 + 0.75 + 0.5, a = 3 + 3 + 3, j = 6 + 12."""
    view = LeaderView()
    view.take(2.0, Flat((1.0, 0, 0), (2.0, 0, 0), (3.0, 0, 0), (6.0, 0, 0), (24.0, 0, 0)))
    f = view.at(2.5)
    assert f.pos[0] == pytest.approx(2.5625) and f.vel[0] == pytest.approx(4.75)
    assert f.acc[0] == pytest.approx(9.0) and f.jerk[0] == pytest.approx(18.0) and f.snap[0] == 24.0


def test_the_heading_goes_on_from_the_last_law_instant_only():
    """GIVEN a steady turn (psi = 0.5 t) sampled at 100 Hz, the law 1 ms after each sample
    THEN the tracked heading meets the turn with no lag (type 2) after the filter settles; and an
    `at` between law instants (for the error rows) does not move the filter: the next law instant
    reads the same whether or not it was asked."""
    w, rate = 6.0, 0.5
    a, b = SampledHeading(w), SampledHeading(w)
    for k in range(300):
        t = k * 0.01
        for h in (a, b):
            h.take(t, rate * t, rate)
        for h in (a, b):
            track, yaw = h.at(t + 0.001)
            h.commit(track)
        b.at(t + 0.005)                      # asked between law instants: no commit
    assert yaw[0] == pytest.approx(rate * 2.991, abs=1e-6) and yaw[1] == pytest.approx(rate, abs=1e-6)
    assert a.track == b.track
    track0 = a.track
    a.at(a.track.t + 0.004)
    assert a.track is track0


def _one_leg_mission(east_m: float) -> MissionFile:
    """A waypoint east_m east of live-circle's lifted start, at its height, on fleet sim's default origin."""
    from fleet.planning import formation
    base = load_scenario("live-circle")
    start = tuple(a + b for a, b in zip(base.start, formation.lift(base.start, base.world_offsets)))
    origin = (47.397742, 8.545594, 488.0)
    lat, lon, _ = frames.enu_to_geodetic((start[0] + east_m, start[1], 0.0), *origin)
    wp = mi.MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_WAYPOINT, 0.0, 0.5, x=round(lat * 1e7),
                        y=round(lon * 1e7), z=start[2])
    return MissionFile("one-leg", (wp,), origin)


def test_a_live_path_flight_holds_first_and_sets_points_one_step_after_each_sample():
    """GIVEN a one-waypoint mission and fleet sim's live path WHEN flown
    THEN the leader hovers HOLD_S in Hold (moving < 1 mm) before AUTO.MISSION starts (`started_at_s`),
    and each follower's thrust, held between setpoints, changes only on the steps 1 ms after a
    telemetry sample (k = 1 mod 10); the followers hold the formation within 1 cm."""
    scenario = load_scenario("live-circle")
    run = simulate(scenario, "stt", mission=_one_leg_mission(6.0), live=live_path(scenario.dt_s))
    assert run.mission["started_at_s"] == HOLD_S and run.mission["reached"], run.mission
    lead = run.positions()[:, 0, :]
    hold = np.asarray(run.t) < HOLD_S - 1e-9
    assert np.abs(lead[hold] - lead[0]).max() < 1e-3
    assert np.abs(lead[-1, 0] - lead[0, 0]) > 5.0           # then it flew the leg
    for f in (1, 2):
        u1 = run.logs[:, f, 15]
        changed = np.nonzero(np.diff(u1) != 0.0)[0] + 1
        assert len(changed) > 100 and set(changed % 10) == {1}, sorted(set(changed % 10))
    e = np.linalg.norm(run.formation_errors(), axis=2)
    assert e.max() < 0.01 and not run.diverged


def test_the_live_path_flies_missions_only():
    scenario = load_scenario("live-circle")
    with pytest.raises(ValueError, match="mission"):
        simulate(scenario, "stt", live=live_path(scenario.dt_s))
