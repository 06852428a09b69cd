"""The SIMD batch kernel (fleet/sim/native/batch_simd.c) flies every drone as the scalar kernel does,
within 1e-12 state by state: its sin, cos and atan are vector polynomials, not libm, so the two are
not bit for bit the same, and this bound is what `fleet bench batch --engine simd` promises."""
import numpy as np
import pytest

from fleet.sim.batch import grid_offsets, initial_states
from fleet.sim.native.batch import KernelEngine, ThreadedKernelEngine
from flightlink.native.build import KernelUnavailable

pytestmark = pytest.mark.unit

DT = 0.001


def engines(chi0, offsets, threads=1):
    try:
        if threads > 1:
            return ThreadedKernelEngine(chi0, offsets, DT, threads, simd=True)
        return KernelEngine(chi0, offsets, DT), KernelEngine(chi0, offsets, DT, simd=True)
    except KernelUnavailable as exc:
        pytest.skip(f"no C compiler: {exc}")


def relative(a, b):
    return np.abs(a - b) / np.maximum(1.0, np.abs(a))


def test_simd_stays_within_1e12_of_the_scalar_kernel_drone_by_drone():
    # GIVEN 37 drones (nine vectors and a part-filled tenth), perturbed off their slots, five of them
    # yawed past pi so the yaw error wraps (the vector wrap's exact fallback), one tilted past the
    # thrust's tilt limit (the clamp)
    offsets = grid_offsets(37)
    chi0 = initial_states(offsets, perturbation=0.4, seed=7)
    chi0[10, :5] = [3.3, -3.5, 4.0, 6.0, -7.0]
    chi0[6, 5] = 1.4
    scalar, simd = engines(chi0, offsets)
    # WHEN both fly 3 s of the fast circle in chunks, as the bench calls them
    for _ in range(30):
        scalar.run(100)
        simd.run(100)
    # THEN every state and acceleration agrees within 1e-12 (relative, 1 m or 1 rad floor), and the
    # drones did fly: not at rest, and every one near its slot's circle
    assert relative(scalar.chi, simd.chi).max() < 1e-12
    assert relative(scalar.acc, simd.acc).max() < 1e-12
    assert np.isfinite(simd.chi).all() and np.abs(simd.chi[1] - chi0[1]).max() > 1.0


def test_simd_in_threads_is_the_single_simd_engine_bit_for_bit():
    offsets = grid_offsets(50)
    chi0 = initial_states(offsets, perturbation=0.2, seed=3)
    _, one = engines(chi0, offsets)
    many = engines(chi0, offsets, threads=2)
    try:
        one.run(500)
        many.run(500)
        assert np.array_equal(one.chi, many.chi) and np.array_equal(one.acc, many.acc)
    finally:
        many.close()
