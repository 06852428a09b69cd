"""The manager's answer to two vehicles closer than the scenario's minimum separation: an alarm in the
status, a line on its console, and a STATUSTEXT from each vehicle to its ground station. What is too
close is monitor.py's pure check."""
from __future__ import annotations

from fleet.live import monitor
from fleet.live.errors import FleetError
from flightlink import requests as rq


def watch_separation(m) -> None:
    sep = m.s.scenario.limits.min_separation_m
    alarms = monitor.separation_alarms(m.states, m.fleet, sep)
    for a in monitor.new_alarms(m.fleet.separation, alarms):
        if a.announce:
            m.say(f"fleet: separation alarm: {a.vehicle} and {a.other} {a.distance_m:.2f} m apart "
                  f"(minimum {sep:g} m)")
        try:
            m.call(a.vehicle, rq.StatusText(f"Separation: {a.other} {a.distance_m:.2f} m", severity=2), timeout=1.0)
        except FleetError:
            pass
    m.fleet = m.fleet.with_separation(alarms)
