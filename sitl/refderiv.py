"""Estimating the attitude reference's derivatives when only angles (and maybe rates) arrive.

The attitude law (38)-(42) needs phi_d', phi_d'' (and pitch, yaw). An offboard setpoint stream
(SET_ATTITUDE_TARGET at ~100 Hz) carries angles and, optionally, body-rate feed-forward, but never
second derivatives. Per axis, over the last few samples (window):

* angles only: a least-squares cubic in tau = t - t_newest through the angles -> rate, accel at 0;
* angles + rates: the rates as given, accel from a least-squares quadratic through the rates.

Robust to jittered and irregular timestamps (the fit uses them), yaw wrap (angles unwrapped against
the newest sample), gaps and out-of-order samples (the window restarts) and spikes (estimates are
clamped). Between samples the reference is extrapolated for at most `max_extrapolation_s`.
Pure: state in, state out.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sitl.attitude import AttitudeReference
from sitl.backend import wrap_pi

WINDOW = 5
GAP_S = 0.1
MAX_RATE = 20.0        # rad/s
MAX_ACCEL = 400.0      # rad/s^2


class Sample(NamedTuple):
    t: float
    angles: tuple
    rates: tuple | None


class EstimatorState(NamedTuple):
    samples: tuple = ()
    fitted: AttitudeReference | None = None     # the reference at the newest sample's time


def _derivatives_at_newest(taus: np.ndarray, values: np.ndarray, degree: int) -> np.ndarray:
    """Least-squares polynomial through (taus, values), returned as derivatives at tau = 0."""
    degree = min(degree, len(taus) - 1)
    vander = np.vander(taus, degree + 1, increasing=True)
    coef = np.linalg.lstsq(vander, values, rcond=None)[0]
    return coef * np.array([math.factorial(k) for k in range(degree + 1)])[:, None]


def _fit(samples: tuple) -> AttitudeReference:
    last = samples[-1]
    taus = np.array([s.t - last.t for s in samples])
    angles = np.array([s.angles for s in samples])
    # unwrap every sample against the newest so yaw crossing +-pi stays continuous
    angles = np.array(last.angles) + wrap_pi(angles - np.array(last.angles))
    if len(samples) == 1:
        rates = last.rates if last.rates is not None else (0.0, 0.0, 0.0)
        return AttitudeReference(last.angles, tuple(rates), (0.0, 0.0, 0.0))
    if last.rates is not None:
        # rates as given; accel = slope at the newest sample of a quadratic through the rates
        d = _derivatives_at_newest(taus, np.array([s.rates for s in samples]), 2)
        rates, accels = np.array(last.rates), d[1]
    else:
        # cubic through the angles: rate and accel at the newest sample
        d = _derivatives_at_newest(taus, angles, 3)
        rates = d[1]
        accels = d[2] if len(d) > 2 else np.zeros(3)
    rates = np.clip(rates, -MAX_RATE, MAX_RATE)
    accels = np.clip(accels, -MAX_ACCEL, MAX_ACCEL)
    return AttitudeReference(last.angles, tuple(float(r) for r in rates), tuple(float(a) for a in accels))


def add_sample(state: EstimatorState, t: float, angles, rates=None) -> EstimatorState:
    """Append a setpoint received at time t (s); restarts the window on a gap or a step back in time."""
    sample = Sample(t, tuple(angles), None if rates is None else tuple(rates))
    kept = state.samples
    if kept and (t <= kept[-1].t or t - kept[-1].t > GAP_S or (rates is None) != (kept[-1].rates is None)):
        kept = ()
    samples = (kept + (sample,))[-WINDOW:]
    return EstimatorState(samples, _fit(samples))


def estimate(state: EstimatorState, t_now: float, max_extrapolation_s: float = 0.05,
             max_lookback_s: float = 0.3) -> AttitudeReference | None:
    """The reference at t_now from the fit at the newest sample; None before the first sample.

    t_now may precede the newest sample (a vehicle catching up after a stall already holds
    setpoints stamped later than its clock): the fit is then evaluated back in time, so each
    catch-up step flies the reference of its own instant rather than the newest one.
    """
    ref = state.fitted
    if ref is None:
        return None
    tau = min(max(t_now - state.samples[-1].t, -max_lookback_s), max_extrapolation_s)
    angles = [a + r * tau + 0.5 * q * tau * tau for a, r, q in zip(ref.angles, ref.rates, ref.accels)]
    angles[2] = wrap_pi(angles[2])
    return AttitudeReference(tuple(angles), tuple(r + q * tau for r, q in zip(ref.rates, ref.accels)), ref.accels)
