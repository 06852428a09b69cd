"""The two batch engines run the same closed loop (model + attitude + STT) to 1e-12."""
import numpy as np
import pytest

from fleet.sim.batch import NumpyEngine, ScalarEngine, grid_offsets, initial_states, plant_only_numpy


def test_scalar_and_numpy_closed_loops_agree_to_1e12():
    offsets = grid_offsets(9)
    chi0 = initial_states(offsets, perturbation=0.3, seed=2)
    a, b = ScalarEngine(chi0, offsets, 0.001), NumpyEngine(chi0, offsets, 0.001)
    for _ in range(1500):
        a.step()
        b.step()
    assert np.max(np.abs(a.chi - b.chi)) < 1e-12
    # and the loop did something: the vehicles moved towards their slots on the circle
    assert np.max(np.abs(a.chi - chi0)) > 0.5


def test_closed_loop_tracks_each_slot():
    offsets = grid_offsets(4)
    e = NumpyEngine(initial_states(offsets), offsets, 0.001)
    for _ in range(6000):
        e.step()
    ref = np.array(e.trajectory.sample(e.t).pos)
    err = np.linalg.norm(e.chi[[0, 2, 4]] - (ref[:, None] + offsets), axis=0)
    assert err.max() < 0.01


def test_plant_only_holds_hover():
    chi0 = initial_states(grid_offsets(5))
    assert np.allclose(plant_only_numpy(chi0, 0.001, 100), chi0, atol=1e-12)


def nine_drones_in_the_kernel(seed: int):
    """(offsets, chi0, a KernelEngine) for 9 perturbed drones; the test skips where no C kernel builds."""
    from fleet.sim.native.batch import KernelEngine, KernelUnavailable
    offsets = grid_offsets(9)
    chi0 = initial_states(offsets, perturbation=0.3, seed=seed)
    try:
        return offsets, chi0, KernelEngine(chi0, offsets, 0.001)
    except KernelUnavailable as exc:
        pytest.skip(f"no C kernel here: {exc}")


@pytest.mark.native
def test_c_kernel_reproduces_the_scalar_engine():
    """The C batch kernel mirrors the Python engines: bit for bit on this compiler (1e-12 allowed)."""
    offsets, chi0, k = nine_drones_in_the_kernel(seed=2)
    s = ScalarEngine(chi0, offsets, 0.001)
    k.run(1500)
    for _ in range(1500):
        s.step()
    assert np.max(np.abs(k.chi - s.chi)) < 1e-12
    assert np.max(np.abs(k.acc - np.array(s.accs).T)) < 1e-9
    assert np.max(np.abs(k.chi - chi0)) > 0.5


@pytest.mark.native
@pytest.mark.parametrize("threads", [2, 4])
def test_the_kernel_in_threads_flies_each_drone_as_one_kernel_does(threads):
    """GIVEN 9 drones (parts of 5 and 4, or 3, 2, 2, 2) WHEN the threaded kernel and one kernel fly
    1,500 steps THEN every state and acceleration is the same, bit for bit (the parts are the
    same arithmetic on the same drones)."""
    from fleet.sim.native.batch import ThreadedKernelEngine
    offsets, chi0, one = nine_drones_in_the_kernel(seed=5)
    many = ThreadedKernelEngine(chi0, offsets, 0.001, threads)
    try:
        for _ in range(3):
            one.run(500)
            many.run(500)
        assert len(many.parts) == threads
        assert np.array_equal(many.chi, one.chi) and np.array_equal(many.acc, one.acc)
        assert np.max(np.abs(one.chi - chi0)) > 0.5
    finally:
        many.close()
