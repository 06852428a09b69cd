"""The view's tunables, each declared once with unit, range and default (flightcore/paramspec.py)."""
from __future__ import annotations

from dataclasses import dataclass

from flightcore.paramspec import param


@dataclass(frozen=True)
class ViewParams:
    separation_alarm_m: float = param(0.5, "m", 0.05, 50.0,
                                      "two vehicles closer than this raise a separation alarm (the fleet's "
                                      "default [formation] min_separation_m; the manager's own value wins live)")
    update_hz: float = param(10.0, "Hz", 1.0, 30.0, "scene updates per second (bounded work per update)")
    table_hz: float = param(2.0, "Hz", 0.5, 10.0, "text table and banner updates per second (screen readers)")
    trail_points: int = param(300, "1", 2, 5000, "positions kept per vehicle trail (30 s at 10 Hz)")
    lost_after_s: float = param(1.0, "s", 0.2, 60.0, "no state for this long: the vehicle is lost")
    stopped_after_s: float = param(3.0, "s", 1.0, 120.0, "no manager status for this long: the fleet stopped")
    status_poll_s: float = param(1.0, "s", 0.2, 10.0, "how often the manager's status is asked")
    wind_arrow_m_per_m_s: float = param(0.3, "m/(m/s)", 0.01, 10.0, "length of a wind arrow per m/s of wind")
    pulse_arrow_m_per_n: float = param(0.1, "m/N", 0.01, 10.0, "length of a force-pulse arrow per newton")

    mission_poll_s: float = param(1.0, "s", 0.2, 60.0, "how often the shown vehicle's mission (and current "
                                  "item) is downloaded")
    fence_poll_s: float = param(5.0, "s", 1.0, 600.0, "how often its fence is downloaded (and when the mission "
                                "changed)")
    mission_timeout_s: float = param(2.0, "s", 0.2, 30.0, "a mission download or home request gives up after this")


PARAMS = ViewParams()
