"""TIMESYNC on the vehicle's links, as PX4's mavlink module does it (src/modules/mavlink/
mavlink_timesync.cpp): a request (tc1 = 0) is answered at once with the vehicle's boot time in ns
(PX4: hrt_absolute_time() * 1000) and its stamp mirrored; an answer (tc1 > 0) to the vehicle's own
requests (the TIMESYNC stream: flightlink/px4_streams.py, sitl/mav/telemetry.py) goes through that link's synchroniser
(flightlink/timesync.py), and its timesync_status is the vehicle's last (sitl/zenoh/px4_plane.py
publishes it)."""
from __future__ import annotations

from flightlink import timesync
from sitl.vehicle import state_snapshot as snap


def handle(ep, link, msg) -> None:
    vehicle = ep.vehicle
    now_us = snap.time_usec(vehicle)
    if msg.tc1 == 0:
        link.send(link.mav.timesync_encode(now_us * 1000, msg.ts1))
        return
    state, sample = timesync.update(ep.timesync.get(link.link, timesync.TimesyncState()), now_us, msg.tc1, msg.ts1)
    if sample is None:
        return
    ep.timesync[link.link] = state
    count = 1 if vehicle.timesync_status is None else vehicle.timesync_status[0] + 1
    vehicle.timesync_status = (count, now_us, sample)
