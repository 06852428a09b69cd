"""A vehicle's jerk and snap from its own telemetry, for a leader that no formation law flies.

The STT law's feed-forward needs the leader's flat outputs up to snap: P_l, P_l', P_l'' for (27),
P_l''' and P_l'''' for the attitude and body-rate feed-forward of (31)-(35). A leader flown by its
own position controller (a QGroundControl mission, a MAVSDK goto, sticks) publishes no commanded
jerk, so its agent derives them from what it measures, every telemetry sample:

    a + g e3 = R f_B                          (5): the specific force f_B (body FLU) turned to ENU
    a'   = R (w x f_B) + R f_B'               R' = R [w]x, w the body rates (FLU)
    a''  = R (w x (w x f_B) + w' x f_B + 2 w x f_B' + f_B'')

The rotation terms use the measured rates w at the sample, so the bulk of the jerk (a thrust
vector turning) has no lag. Only f_B' (thrust and drag changing), w' and f_B'' are differenced
between consecutive samples, and only from a clean accelerometer: PX4 SIH's (about 1.4 m/s^2 a
sample, flightcore/sensors/params.py) differenced at 100 Hz is ~140 m/s^3 of jerk noise and still
~10 m/s^3 low-passed at 0.1 s, far above a mission's jerk, and a follower flying on it diverged.
From a noisy one (`differenced=False`) the rotation terms alone are kept, whose noise is the gyro's
times the thrust (~0.4 m/s^3). PX4's jerk-limited trajectories (flightcore/planning/)
step their jerk, so the true snap is a train of impulses the attitude loop smooths: the snap
estimate is low-passed (SNAP_TAU_S), the documented trade between a lagged and a spiky
feed-forward (docs/tutorials/fly-the-leader.md).

State in, state out: `step(previous, sample...) -> (state, jerk, snap)`; None starts afresh.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from flightcore import frames

SNAP_TAU_S = 0.02        # first-order low-pass of the snap estimate (two telemetry periods at 100 Hz)
MAX_GAP_S = 0.1          # samples further apart than this: no difference across the gap
ZERO = (0.0, 0.0, 0.0)


class DerivativeState(NamedTuple):
    t_s: float               # the sample's time (the vehicle's clock)
    force_body: tuple        # f_B, specific force in FLU (m/s^2)
    force_rate: tuple        # f_B' (m/s^3), differenced
    rates: tuple             # w, FLU (rad/s)
    snap: tuple              # the low-passed snap estimate, ENU (m/s^4)
    rated: bool = False      # force_rate is a difference (not the first sample's zero)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def step(previous: DerivativeState | None, t_s: float, angles: tuple, acc_enu: tuple, rates_flu: tuple,
         gravity: float, differenced: bool = True) -> tuple[DerivativeState, tuple, tuple]:
    """One telemetry sample (time, Euler angles phi, theta, psi, ENU acceleration, FLU body rates)
    -> (state, jerk ENU, snap ENU); differenced False: f_B', f_B'' and w' taken as 0."""
    r = frames.rotation_matrix(*angles)
    f_b = frames.world_to_body(r, (acc_enu[0], acc_enu[1], acc_enu[2] + gravity))   # f_B = R^T (a + g e3)
    w = tuple(rates_flu)
    dt = t_s - previous.t_s if previous is not None else 0.0
    rated = differenced and previous is not None and 0.0 < dt <= MAX_GAP_S     # this sample differenced
    if not rated:
        f_rate, f_acc, w_rate, snap_prev, alpha = ZERO, ZERO, ZERO, ZERO, 1.0
    else:
        f_rate = tuple((f_b[i] - previous.force_body[i]) / dt for i in range(3))      # f_B'
        f_acc = tuple((f_rate[i] - previous.force_rate[i]) / dt for i in range(3)) \
            if previous.rated else ZERO                                               # f_B''
        w_rate = tuple((w[i] - previous.rates[i]) / dt for i in range(3))             # w'
        snap_prev, alpha = previous.snap, 1.0 - math.exp(-dt / SNAP_TAU_S)
    wxf = _cross(w, f_b)
    jerk_b = tuple(wxf[i] + f_rate[i] for i in range(3))                              # w x f_B + f_B'
    wxwxf, dwxf, wxdf = _cross(w, wxf), _cross(w_rate, f_b), _cross(w, f_rate)
    snap_raw = frames.body_to_world(r, tuple(wxwxf[i] + dwxf[i] + 2.0 * wxdf[i] + f_acc[i] for i in range(3)))
    snap = tuple(snap_prev[i] + alpha * (snap_raw[i] - snap_prev[i]) for i in range(3))
    return DerivativeState(t_s, f_b, f_rate, w, snap, rated), frames.body_to_world(r, jerk_b), snap
