"""Formation metrics of a run, as `fleet sim --json` and `fleet report` give them.

Error = |e|, e = (p_leader - p_follower) - d. `final_*` over the last 2 s; `recovery_s` = time from
the end of the last pulse until the error norm stays below 5 cm to the end (None when there is no
pulse, or when it never does).
"""
from __future__ import annotations

import math

import numpy as np

FINAL_WINDOW_S = 2.0
RECOVERY_THRESHOLD_M = 0.05


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def recovery_time(t: np.ndarray, err: np.ndarray, pulse_end_s: float | None) -> float | None:
    """Seconds after pulse_end_s from which err stays below the threshold to the end of the run."""
    if pulse_end_s is None or t[-1] <= pulse_end_s or err[-1] >= RECOVERY_THRESHOLD_M:
        return None
    after = t >= pulse_end_s
    above = np.nonzero(after & (err >= RECOVERY_THRESHOLD_M))[0]
    if above.size == 0:
        return 0.0
    k = above[-1] + 1                      # first sample of the final below-threshold stretch
    return round(float(t[k] - pulse_end_s), 6)


def final_window(t: np.ndarray) -> np.ndarray:
    """The samples of the last FINAL_WINDOW_S of a run (the `final_*` figures' window)."""
    return t >= t[-1] - FINAL_WINDOW_S + 1e-9


def follower_metrics(t: np.ndarray, err: np.ndarray, pulse_end_s: float | None, diverged: bool) -> dict:
    final = final_window(t)
    out = {"rms_m": _num(np.sqrt(np.mean(err ** 2)))}
    if diverged:
        out.update(final_rms_m=None, final_max_m=None, recovery_s=None)
    else:
        out.update(final_rms_m=_num(np.sqrt(np.mean(err[final] ** 2))), final_max_m=_num(err[final].max()),
                   recovery_s=recovery_time(t, err, pulse_end_s))
    return out


def tilt_deg(phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Angle between body z and world z: acos(c phi c theta)."""
    return np.degrees(np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0)))


def whole_flight(err: np.ndarray) -> dict:
    """A follower's error |e| over every row of its flight: rows, rms and max (m; None without a
    finite row). `fleet report`'s `whole_flight` (rows at the setpoint rate) and `fleet sim
    --mission`'s (every physics step)."""
    e = err[np.isfinite(err)]
    if e.size == 0:
        return {"rows": 0, "rms_m": None, "max_m": None}
    return {"rows": int(e.size), "rms_m": round(float(np.sqrt(np.mean(e * e))), 6), "max_m": round(float(np.max(e)), 6)}
