"""The sweeps' C engine (fleet/sim/native/formation_kernel.c) flies every point as `fleet sim` does:
the same summaries, point by point, for every built-in law, and one leader shared by several laws
changes nothing of any law's run."""
import dataclasses

import pytest

from fleet.analysis.metrics import FINAL_WINDOW_S, RECOVERY_THRESHOLD_M
from fleet.analysis.summary import law_summary
from fleet.planning.scenario import Disturbance, load_scenario
from fleet.sim.formation_batch import fly_batch
from fleet.sim.native.formation import fly_points, why_not
from fleet.sim.simulate import simulate
from fleet.sweep.tasks import fly_vectorised, law_groups, make_tasks
from flightlink.native.build import KernelUnavailable

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module", autouse=True)
def kernel():
    from fleet.sim.native import formation
    try:
        formation.load()
    except KernelUnavailable as exc:
        pytest.skip(f"no C compiler: {exc}")


def shortened(name, duration, **trajectory):
    sc = load_scenario(name)
    return dataclasses.replace(sc, duration_s=duration, trajectory=dataclasses.replace(sc.trajectory, **trajectory))


def fly(points, laws):
    return fly_points(points, laws, FINAL_WINDOW_S, RECOVERY_THRESHOLD_M)


def reference(sc, law):
    summary = law_summary(sc, simulate(sc, law))
    for f in summary["followers"].values():
        f.pop("rms_m")                      # over the whole run: the sweep keeps the final window's
    return summary


def assert_same(got: dict, want: dict):
    """Equal to `fleet sim --json`, the sums of squares to rounding (numpy sums them in another order)."""
    assert {k: v for k, v in got.items() if k != "followers"} == {k: v for k, v in want.items() if k != "followers"}
    assert list(got["followers"]) == list(want["followers"])
    for g, w in zip(got["followers"].values(), want["followers"].values()):
        assert (g["final_max_m"], g["recovery_s"]) == (w["final_max_m"], w["recovery_s"])
        assert (g["final_rms_m"] is None) == (w["final_rms_m"] is None)
        if w["final_rms_m"] is not None:
            assert g["final_rms_m"] == pytest.approx(w["final_rms_m"], rel=1e-12, abs=0.0)


FAST = [shortened("paper-6pi-10s", 3.0), shortened("paper-6pi-10s", 3.0, radius_m=10.0)]


@pytest.mark.parametrize("law", ["stt", "saa", "saa-paper", "pid", "stt-dob"])
def test_each_law_flies_each_point_as_fleet_sim_does(law):
    # GIVEN the fast circle at radii 2 and 10 m (SAA-paper turns over at 0.81 s on the second)
    points = [FAST[0], dataclasses.replace(FAST[1], gains=dataclasses.replace(FAST[1].gains, k3=2.5))]
    # WHEN the C engine flies them in one call THEN each is its own `fleet sim` run's summary
    got = fly(points, [law])[law]
    for g, sc in zip(got, points):
        assert_same(g, reference(sc, law))
    if law == "saa-paper":
        assert got[1]["diverged_at_s"] == 0.81 and got[1]["diverged_reason"].startswith("uav1: turned over")


def test_pulses_two_followers_and_a_pushed_leader_match_with_recovery():
    # GIVEN the disturbance scenario (two followers), a harder pulse, and one that pushes the leader too
    sc = shortened("paper-disturbance", 8.0)
    harder = dataclasses.replace(sc, disturbances=(dataclasses.replace(sc.disturbances[0], force_n=(12.0, -4.0, 1.0),
                                                                       at_s=2.0),))
    everyone = dataclasses.replace(sc, disturbances=sc.disturbances + (Disturbance(1.0, 0.3, (0.0, 6.0, 2.0), "all"),))
    for law in ("stt", "stt-dob", "pid"):
        for g, s in zip(fly([sc, harder], [law])[law], (sc, harder)):
            assert_same(g, reference(s, law))
            if law != "pid":                          # PID does not come back within 5 cm in 8 s
                assert all(f["recovery_s"] is not None for f in g["followers"].values())
        (g,) = fly([everyone], [law])[law]
        want = reference(everyone, law)
        assert_same(g, want)                          # under stt-dob the leader's own observer answers
        (n,) = fly_batch([everyone], law, FINAL_WINDOW_S, RECOVERY_THRESHOLD_M)      # and in the numpy engine
        assert n["followers"]["uav1"]["final_max_m"] == pytest.approx(want["followers"]["uav1"]["final_max_m"],
                                                                      rel=1e-9)


def test_a_shared_leader_changes_no_law_run_even_when_one_is_lost():
    # GIVEN a push of 2 MN on the first follower: it leaves the 1 km sphere and then every bound
    def pushed(sc, force):
        return dataclasses.replace(sc, disturbances=(Disturbance(1.0, 0.5, (force, 0.0, 0.0), (1,)),))
    lost = pushed(FAST[0], 2e6)
    points = [pushed(FAST[0], 0.0), pushed(FAST[1], 0.0), lost]
    laws = ["stt", "saa", "saa-paper", "pid"]
    # WHEN the four laws fly one leader per point THEN each law's runs are its runs alone, bit for bit
    shared = fly(points, laws)
    for law in laws:
        assert shared[law] == fly(points, [law])[law]
    # AND the lost run is simulate's: it diverged leaving the sphere, and the others flew on
    want = reference(lost, "stt")
    assert want["diverged"] and "left the 1000 m sphere" in want["diverged_reason"]
    assert_same(shared["stt"][2], want)
    assert not shared["stt"][0]["diverged"]


def test_the_numpy_engine_agrees_and_the_engine_names_what_it_cannot_fly():
    got, numpy = fly(FAST, ["stt"])["stt"], fly_batch(FAST, "stt", FINAL_WINDOW_S, RECOVERY_THRESHOLD_M)
    for g, n in zip(got, numpy):
        assert g["followers"]["uav1"]["final_max_m"] == pytest.approx(n["followers"]["uav1"]["final_max_m"],
                                                                      rel=1e-9)
    assert why_not(FAST[0], "stt") is None
    assert why_not(FAST[0], "my-law") == "law 'my-law' is not built in"
    assert why_not(dataclasses.replace(FAST[0], ground=True), "stt") == "ground contact"
    with pytest.raises(ValueError, match="stt-dob"):
        fly(FAST, ["stt", "stt-dob"])


def test_laws_that_share_a_leader_share_a_task():
    assert law_groups(("stt", "saa", "stt-dob", "pid")) == [("stt", "saa", "pid"), ("stt-dob",)]
    assert law_groups(("stt-dob",)) == [("stt-dob",)]
    from fleet.sweep.spec import Point
    pts = [Point(i, {}, sc) for i, sc in enumerate(FAST)]
    tasks = make_tasks(pts, ("stt", "stt-dob", "saa"), 10)
    assert [(t.laws, t.indices, t.vectorised) for t in tasks] == [(("stt", "saa"), (0, 1), True),
                                                                  (("stt-dob",), (0, 1), True)]


def test_a_task_whose_laws_and_followers_overflow_one_call_flies_in_several():
    # GIVEN 20 followers and four laws: 81 vehicles, more than one call of the engine holds (64)
    many = dataclasses.replace(FAST[0], duration_s=0.5, offsets=tuple((1.0 + i, 1.0, 0.4) for i in range(20)))
    laws = ("stt", "saa", "saa-paper", "pid")
    # WHEN a worker flies the task THEN it is still the C engine, two laws a call, each law as alone
    by_law, engine = fly_vectorised([many], laws)
    assert engine == "native" and set(by_law) == set(laws)
    for law in laws:
        assert by_law[law] == fly([many], [law])[law]
