"""Estimating the attitude reference's derivatives when only angles (and maybe rates) arrive.

The attitude law (38)-(42) needs phi_d', phi_d'' (and pitch, yaw). An offboard setpoint stream
(SET_ATTITUDE_TARGET at ~100 Hz) carries angles and, optionally, body-rate feed-forward, but never
second derivatives. Per axis, over the last few samples (window):

* angles only: a least-squares cubic in tau = t - t_newest through the angles -> rate, accel at 0;
* angles + rates: the rates as given, accel from a least-squares quadratic through the rates.

Robust to jittered and irregular timestamps (the fit uses them), yaw wrap (angles unwrapped against
the newest sample), gaps and out-of-order samples (the window restarts), steps (a sample further
than STEP_RAD from where the window's fit puts it starts a new window: a cubic through a step
would feed forward rates and accelerations that the step never had, and a 10 deg roll step swung
the vehicle to -21 deg) and spikes (estimates are clamped). Between samples the reference is extrapolated for at most `max_extrapolation_s`.
Pure: state in, state out.
"""
from __future__ import annotations

import functools
import math
from operator import mul
from typing import NamedTuple

from flightcore.backend import wrap_pi
from flightcore.control.attitude import AttitudeReference

WINDOW = 5
GAP_S = 0.1
MAX_RATE = 20.0        # rad/s
MAX_ACCEL = 400.0      # rad/s^2
MAX_EXTRAPOLATION_S = 0.05   # estimate(): how far past the newest sample the fit is extrapolated
MAX_LOOKBACK_S = 0.3         # ... and how far before it (a vehicle catching up)
STEP_RAD = 0.035       # 2 deg off the fit's prediction: a step. A smooth stream at 100 Hz is < 0.1 deg off


class Sample(NamedTuple):
    t: float
    angles: tuple
    rates: tuple | None


class EstimatorState(NamedTuple):
    samples: tuple = ()
    fitted: AttitudeReference | None = None     # the reference at the newest sample's time


def _solve(m: list, rhs: list) -> list:
    """Gaussian elimination with partial pivoting: m x = rhs for several right-hand sides."""
    n = len(m)
    a = [row[:] + list(r) for row, r in zip(m, rhs)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(a[r][col]))
        if abs(a[piv][col]) < 1e-300:
            raise ZeroDivisionError
        a[col], a[piv] = a[piv], a[col]
        for r in range(n):
            if r != col:
                f = a[r][col] / a[col][col]
                a[r] = [x - f * y for x, y in zip(a[r], a[col])]
    return [[x / a[i][i] for x in a[i][n:]] for i in range(n)]


def _sum_left(values) -> float:
    """Left to right from 0.0, as sitl/native/setpoint_fit.h adds: sum() does the same up to Python
    3.11 but compensates from 3.12 on, which would move the last bit of the C kernel's fit."""
    total = 0.0
    for v in values:
        total += v
    return total


# distinct (taus, degree) kept, ~1 KB each. Setpoints 8-12 ms apart, stamped in whole ms, make ~650;
# a loaded host's wider gaps make far more, and a bigger cache would only hold more of them: every
# process that flies a vehicle off its C fast path (a wind pulse, a mode change) fills it to the
# bound, which a soak reads as growth (tests/integration/test_soak.py).
WEIGHT_CACHE = 1024


@functools.lru_cache(maxsize=WEIGHT_CACHE)
def _weights(taus_ns: tuple, degree: int) -> tuple:
    """Least-squares polynomial of `degree` through points at `taus_ns` (whole ns), as weights:
    derivative k at tau = 0 is sum_j w[k][j] y_j. They depend on the sample times only, and the
    times repeat (an agent stamps each setpoint with the vehicle's time_boot_ms), so they are solved once."""
    taus = [k / 1e9 for k in taus_ns]
    powers = [[t ** k for k in range(degree + 1)] for t in taus]
    normal = [[_sum_left(p[i] * p[j] for p in powers) for j in range(degree + 1)] for i in range(degree + 1)]
    rhs = [[p[i] for p in powers] for i in range(degree + 1)]           # A^T: one column per sample
    coef = _solve(normal, rhs)                                          # (A^T A)^-1 A^T
    return tuple(tuple(c * math.factorial(k) for c in coef[k]) for k in range(degree + 1))


def _derivatives_at_newest(taus_ns: tuple, columns: list, degree: int, orders: tuple) -> list:
    """Least-squares polynomial of `degree` through (taus_ns, each column), as derivatives at tau = 0
    of the given orders: one list per order, a value per column (0 above the fit's degree). Plain
    floats, and only the orders asked for: it runs for every setpoint of every vehicle."""
    degree = min(degree, len(taus_ns) - 1)
    try:
        weights = _weights(taus_ns, degree)
    except ZeroDivisionError:
        return [list(columns[-1]) if k == 0 else [0.0, 0.0, 0.0] for k in orders]
    per_axis = tuple(zip(*columns))
    return [[_sum_left(map(mul, weights[k], ys)) for ys in per_axis] if k <= degree else [0.0, 0.0, 0.0]
            for k in orders]


def _fit(samples: tuple) -> AttitudeReference:
    last = samples[-1]
    if len(samples) == 1:
        rates = last.rates if last.rates is not None else (0.0, 0.0, 0.0)
        return AttitudeReference(last.angles, tuple(rates), (0.0, 0.0, 0.0))
    # in whole ns: the float noise of the stamps' differences would defeat the weight cache
    t_last = last.t
    taus_ns = tuple([round((s.t - t_last) * 1e9) for s in samples])
    if last.rates is not None:
        # rates as given; accel = slope at the newest sample of a quadratic through the rates
        (accels,) = _derivatives_at_newest(taus_ns, [s.rates for s in samples], 2, (1,))
        rates = last.rates
    else:
        # cubic through the angles, each unwrapped against the newest (yaw crossing +-pi)
        angles = [[la + wrap_pi(a - la) for a, la in zip(s.angles, last.angles)] for s in samples]
        rates, accels = _derivatives_at_newest(taus_ns, angles, 3, (1, 2))
    (r0, r1, r2), (q0, q1, q2) = rates, accels      # unrolled: this runs for every setpoint
    return AttitudeReference(last.angles, (min(max(r0, -MAX_RATE), MAX_RATE), min(max(r1, -MAX_RATE), MAX_RATE),
                                           min(max(r2, -MAX_RATE), MAX_RATE)),
                             (min(max(q0, -MAX_ACCEL), MAX_ACCEL), min(max(q1, -MAX_ACCEL), MAX_ACCEL),
                              min(max(q2, -MAX_ACCEL), MAX_ACCEL)))


def is_step(fitted: AttitudeReference, dt: float, angles) -> bool:
    """Whether angles, dt after the fit's time, are further than STEP_RAD from its prediction."""
    return any(abs(wrap_pi(a - (a0 + r * dt + 0.5 * q * dt * dt))) > STEP_RAD
               for a, a0, r, q in zip(angles, fitted.angles, fitted.rates, fitted.accels))


def add_sample(state: EstimatorState, t: float, angles, rates=None) -> EstimatorState:
    """Append a setpoint received at time t (s); restarts the window on a gap, a step back in time
    or a step in the angles."""
    sample = Sample(t, tuple(angles), None if rates is None else tuple(rates))
    kept = state.samples
    if kept and (t <= kept[-1].t or t - kept[-1].t > GAP_S or (rates is None) != (kept[-1].rates is None)
                 or is_step(state.fitted, t - kept[-1].t, sample.angles)):
        kept = ()
    samples = (kept + (sample,))[-WINDOW:]
    return EstimatorState(samples, _fit(samples))


def estimate(state: EstimatorState, t_now: float, max_extrapolation_s: float = MAX_EXTRAPOLATION_S,
             max_lookback_s: float = MAX_LOOKBACK_S) -> AttitudeReference | None:
    """The reference at t_now from the fit at the newest sample; None before the first sample.

    t_now may precede the newest sample (a vehicle catching up after a stall already holds
    setpoints stamped later than its clock): the fit is then evaluated back in time, so each
    catch-up step flies the reference of its own instant rather than the newest one.
    """
    ref = state.fitted
    if ref is None:
        return None
    tau = min(max(t_now - state.samples[-1].t, -max_lookback_s), max_extrapolation_s)
    (a0, a1, a2), (r0, r1, r2), (q0, q1, q2) = ref     # unrolled: this runs at the physics rate
    return AttitudeReference((a0 + r0 * tau + 0.5 * q0 * tau * tau, a1 + r1 * tau + 0.5 * q1 * tau * tau,
                              wrap_pi(a2 + r2 * tau + 0.5 * q2 * tau * tau)),
                             (r0 + q0 * tau, r1 + q1 * tau, r2 + q2 * tau), ref.accels)
