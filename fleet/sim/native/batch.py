"""The C batch kernel (fleet/sim/native/batch_kernel.c), compiled with the machine's C compiler on
first use and cached; loaded with ctypes. No build step at install: without a compiler the batch
benchmark falls back to the numpy engine and says so.

It is built with -O3 -march=native but strict IEEE arithmetic (no -ffast-math, no fused
multiply-add), so it reproduces the Python engines bit for bit (the tests check 1e-12).
"""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from flightcore.dynamics.model import Coefficients
from flightcore.gains import BacksteppingGains
from flightcore.vehicle_params import AttitudeGains, ModelParams
from flightlink.native import build as native_build
from flightlink.native.build import KernelUnavailable

SOURCE = Path(__file__).resolve().parent / "batch_kernel.c"
SIMD_SOURCE = Path(__file__).resolve().parent / "batch_simd.c"     # four drones per vector, held to 1e-12
FIELDS = ("inv_mass", "gravity", "roll_coupling", "pitch_coupling", "yaw_coupling", "roll_gyro", "pitch_gyro",
          "inv_ixx", "inv_iyy", "inv_izz", "ixx", "iyy", "izz", "k1", "k2", "k3", "k4", "min_collective",
          "max_tilt_rad", "k7", "k8", "k9", "k10", "k11", "k12", "radius", "omega", "climb", "cx", "cy", "z0")


class Params(ctypes.Structure):
    _c_struct_ = ("Params", "fleet/sim/native/batch_params.h")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [(name, ctypes.c_double) for name in FIELDS]


_DP = ctypes.POINTER(ctypes.c_double)
SIGNATURES = {"closed_loop": (None, (ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double, _DP, _DP, _DP,
                                     ctypes.POINTER(Params)))}           # batch_kernel.c's: (restype, argtypes)


SIMD_SIGNATURES = {"closed_loop_simd": SIGNATURES["closed_loop"]}     # batch_simd.c's


def load(simd: bool = False):
    """The scalar kernel (bit for bit the Python engines), or the SIMD one (within 1e-12 of it)."""
    if simd:
        lib = native_build.load(SIMD_SOURCE)
        native_build.bind(lib, "closed_loop_simd", SIMD_SIGNATURES, checked=True)
        return lib
    lib = native_build.load(SOURCE)
    native_build.bind(lib, "closed_loop", SIGNATURES, checked=True)     # one call flies many steps
    return lib


def params(trajectory, model: ModelParams | None = None, gains: BacksteppingGains | None = None,
           attitude: AttitudeGains | None = None) -> Params:
    c = Coefficients.from_params(model or ModelParams())
    g, a = gains or BacksteppingGains(), attitude or AttitudeGains()
    w = (-1.0 if trajectory.clockwise else 1.0) * 2.0 * np.pi / trajectory.period_s
    return Params(c.inv_mass, c.gravity, c.roll_coupling, c.pitch_coupling, c.yaw_coupling, c.roll_gyro,
                  c.pitch_gyro, c.inv_ixx, c.inv_iyy, c.inv_izz, c.ixx, c.iyy, c.izz, g.k1, g.k2, g.k3, g.k4,
                  g.min_collective_m_s2, np.radians(g.max_tilt_deg), a.k7, a.k8, a.k9, a.k10, a.k11, a.k12,
                  trajectory.radius_m, w, trajectory.climb_rate_m_s, trajectory.start[0],
                  trajectory.start[1] - trajectory.radius_m, trajectory.start[2])


class KernelEngine:
    """The batch closed loop in C: same constructor and `step()` as fleet/sim/batch.py's engines."""

    def __init__(self, chi: np.ndarray, offsets: np.ndarray, dt: float, trajectory=None,
                 model=None, gains=None, attitude=None, simd: bool = False):
        from fleet.sim.batch import BENCH_TRAJECTORY
        if (attitude or AttitudeGains()).feedforward is False:
            raise KernelUnavailable("the kernel always feeds the attitude reference's derivatives forward")
        self.trajectory = trajectory or BENCH_TRAJECTORY
        self.lib = load(simd)
        self.fly = self.lib.closed_loop_simd if simd else self.lib.closed_loop
        self.p = params(self.trajectory, model, gains, attitude)
        self.chi = np.ascontiguousarray(chi, dtype=float).copy()
        self.acc = np.zeros((3, self.chi.shape[1]))
        self.grid = np.ascontiguousarray(offsets, dtype=float)
        self.dt, self.t = dt, 0.0

    def _ptr(self, a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def run(self, steps: int) -> None:
        self.fly(self.chi.shape[1], steps, self.dt, self.t, self._ptr(self.chi), self._ptr(self.acc),
                 self._ptr(self.grid), ctypes.byref(self.p))
        self.t += steps * self.dt

    def step(self) -> None:
        self.run(1)


class ThreadedKernelEngine:
    """The batch kernel on `threads` cores: the drones split into contiguous parts, each a
    KernelEngine of its own, run side by side in threads (ctypes lets the GIL go for the call).
    The bench's drones do not interact, so a part flies exactly as it would in one engine: chi and
    acc are the single engine's bit for bit (tests/unit/fleet/test_batch.py)."""

    def __init__(self, chi: np.ndarray, offsets: np.ndarray, dt: float, threads: int = 2, **kw):
        from concurrent.futures import ThreadPoolExecutor
        n = chi.shape[1]
        cuts = np.linspace(0, n, min(threads, n) + 1).astype(int)
        self.parts = [KernelEngine(chi[:, a:b], offsets[:, a:b], dt, **kw) for a, b in zip(cuts, cuts[1:])]
        self.pool = ThreadPoolExecutor(len(self.parts), thread_name_prefix="batch")

    @property
    def chi(self) -> np.ndarray:
        return np.concatenate([p.chi for p in self.parts], axis=1)

    @property
    def acc(self) -> np.ndarray:
        return np.concatenate([p.acc for p in self.parts], axis=1)

    def run(self, steps: int) -> None:
        for f in [self.pool.submit(p.run, steps) for p in self.parts]:
            f.result()

    def step(self) -> None:
        self.run(1)

    def close(self) -> None:
        self.pool.shutdown()
