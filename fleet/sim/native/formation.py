"""A sweep task's formations in C (fleet/sim/native/formation_kernel.c): what fly_batch returns,
from `simulate`'s scalar arithmetic, one point after another in one call that lets the GIL go.

Compiled on first use and cached (flightlink/native/build.py); without a compiler `fly_points`
raises KernelUnavailable and the sweep flies its numpy engine (fleet/sim/formation_batch.py).
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np

from fleet.planning.scenario import Scenario
from fleet.sim.formation_batch import point_summary, structure, unbatchable
from flightcore.dynamics.model import Coefficients
from flightlink.native import build as native_build
from flightlink.native.build import KernelUnavailable

SOURCE = Path(__file__).resolve().parent / "formation_kernel.c"
LAWS = {"stt": 0, "saa": 1, "saa-paper": 2, "pid": 3, "stt-dob": 4}
MAX_VEHICLES = 64                  # formation_kernel.c's
OUT_FIXED, OUT_PER_FOLLOWER = 6, 4
FIELDS = ("mass", "inv_mass", "gravity", "roll_coupling", "pitch_coupling", "yaw_coupling", "roll_gyro",
          "pitch_gyro", "inv_ixx", "inv_iyy", "inv_izz", "ixx", "iyy", "izz",
          "k1", "k2", "k3", "k4", "min_collective", "max_tilt_deg", "k7", "k8", "k9", "k10", "k11", "k12",
          "kp", "ki", "kd", "integral_limit", "dob_bandwidth", "dob_max_accel", "dob_tau",
          "radius", "omega", "cx", "cy", "z0", "climb", "yaw", "start_x", "start_y", "start_z", "pulse_end")


class Point(ctypes.Structure):
    _c_struct_ = ("Point", "fleet/sim/native/formation_laws.h")    # checked by tests/unit/test_struct_layouts.py
    _fields_ = [(name, ctypes.c_double) for name in FIELDS]


_DP, _IP = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
_I, _D = ctypes.c_int, ctypes.c_double
SIGNATURES = {"fly_points": (ctypes.c_int, (_I, _I, _I, _I, _D, _I, _IP, _I, _D, _D, ctypes.POINTER(Point),
                                            _DP, _DP, _IP, _DP))}


def load():
    lib = native_build.load(SOURCE)
    native_build.bind(lib, "fly_points", SIGNATURES, checked=True)     # one call flies a whole task
    return lib


def why_not(sc: Scenario, law: str) -> str | None:
    """Why this engine cannot fly a point with `law` (it then flies elsewhere), or None."""
    if law not in LAWS:
        return f"law {law!r} is not built in"
    if 1 + len(sc.offsets) > MAX_VEHICLES:
        return f"more than {MAX_VEHICLES - 1} followers"
    return unbatchable(sc)


def _point(sc: Scenario) -> Point:
    c = Coefficients.from_params(sc.model)
    g, a, pid, dob, tr = sc.gains, sc.attitude, sc.pid, sc.dob, sc.trajectory
    omega = (-1.0 if tr.clockwise else 1.0) * 2.0 * math.pi / tr.period_s       # AscendingCircle.sample's
    pulse_end = max((d.at_s + d.duration_s for d in sc.disturbances), default=math.nan)
    return Point(c.mass_kg, c.inv_mass, c.gravity, c.roll_coupling, c.pitch_coupling, c.yaw_coupling, c.roll_gyro,
                 c.pitch_gyro, c.inv_ixx, c.inv_iyy, c.inv_izz, c.ixx, c.iyy, c.izz,
                 g.k1, g.k2, g.k3, g.k4, g.min_collective_m_s2, g.max_tilt_deg,
                 a.k7, a.k8, a.k9, a.k10, a.k11, a.k12, pid.kp, pid.ki, pid.kd, pid.integral_limit_m_s,
                 dob.bandwidth_rad_s, dob.max_accel_m_s2, dob.actuator_tau_s,
                 tr.radius_m, omega, tr.start[0], tr.start[1] - tr.radius_m, tr.start[2], tr.climb_rate_m_s,
                 sc.yaw_rad, sc.start[0], sc.start[1], sc.start[2], pulse_end)


def shares_leader(laws) -> bool:
    """Whether these laws' runs of a point can fly one leader: all but stt-dob fly it on STT."""
    return len(laws) == 1 or "stt-dob" not in laws


def fly_points(scenarios: list[Scenario], laws, final_window_s: float, recovery_threshold_m: float) -> dict:
    """Fly points of one `structure`, each with the leader on STT (STT-DOB under stt-dob) and the
    followers on each of `laws`, one leader per point for all of them (`shares_leader`).

    Returns {law: [per point what `fleet sim --json` gives for it (fly_batch's dicts)]}.
    """
    laws = list(laws)
    first = scenarios[0]
    for law in laws:
        for sc in scenarios:
            why = why_not(sc, law)
            if why is not None:
                raise ValueError(f"scenario {sc.name}: the C engine cannot fly it with {law} ({why})")
    if len({structure(sc) for sc in scenarios}) != 1:
        raise ValueError("points of one task must share a structure (fleet/sim/formation_batch.py)")
    if not shares_leader(laws):
        raise ValueError(f"laws {laws} do not fly one leader: stt-dob's flies STT-DOB")
    if 1 + len(laws) * len(first.offsets) > MAX_VEHICLES:
        raise ValueError(f"{len(laws)} laws x {len(first.offsets)} followers: more than {MAX_VEHICLES} vehicles")
    lib = load()
    n_p, n_f, n_j, n_l = len(scenarios), len(first.offsets), len(first.disturbances), len(laws)
    dt, steps = first.dt_s, int(round(first.duration_s / first.dt_s))
    points = (Point * n_p)(*[_point(sc) for sc in scenarios])
    offsets = np.ascontiguousarray([[list(d) for d in sc.world_offsets] for sc in scenarios], dtype=float)
    pulses = np.ascontiguousarray([[(d.at_s, d.at_s + d.duration_s, *d.force_n) for d in sc.disturbances]
                                   for sc in scenarios], dtype=float).reshape(n_p, n_j, 5)
    targets = np.ascontiguousarray([[d.applies_to(v) for v in range(1 + n_f)] for d in first.disturbances],
                                   dtype=np.intc).reshape(n_j, 1 + n_f)
    codes = np.array([LAWS[law] for law in laws], dtype=np.intc)
    out = np.zeros((n_p, n_l, OUT_FIXED + OUT_PER_FOLLOWER * n_f))
    ptr = lambda a, t=_DP: a.ctypes.data_as(t)          # noqa: E731
    rc = lib.fly_points(n_p, n_f, n_j, steps, dt, n_l, ptr(codes, _IP), int(first.attitude.feedforward),
                        final_window_s, recovery_threshold_m, points, ptr(offsets), ptr(pulses), ptr(targets, _IP),
                        ptr(out))
    if rc != 0:
        raise KernelUnavailable(f"formation kernel refused the task (rc {rc})")
    pulse_end = np.array([p.pulse_end for p in points])
    return {law: _summaries(out[:, j], n_f, dt, recovery_threshold_m, pulse_end) for j, law in enumerate(laws)}


def _summaries(out: np.ndarray, n_f: int, dt: float, threshold: float, pulse_end: np.ndarray) -> list[dict]:
    """point_summary of every point from one law's rows of the kernel's output."""
    n_p = len(out)
    per = out[:, OUT_FIXED:].reshape(n_p, n_f, OUT_PER_FOLLOWER)
    col = lambda j: per[:, :, j].T.reshape(-1)            # noqa: E731  fly_batch's columns: f * n_p + p
    reasons = [None if out[i, 2] < 0 else _reason(int(out[i, 2]), int(out[i, 3])) for i in range(n_p)]
    sum_sq, max_err, last_above, err_last = col(0), col(1), col(2).astype(int), col(3)
    diverged_at, min_cos_tilt, last_k = out[:, 1], out[:, 0], out[:, 4].astype(int)
    return [point_summary(i, n_f, n_p, diverged_at, reasons, min_cos_tilt, sum_sq, max_err, out[i, 5], last_above,
                          pulse_end, last_k, dt, threshold, err_last) for i in range(n_p)]

def _reason(vehicle: int, code: int) -> str:
    from fleet.sim.simulate import DIVERGENCE_REASONS, divergence_reason
    return divergence_reason(vehicle, DIVERGENCE_REASONS[code])
