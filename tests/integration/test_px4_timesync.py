"""TIMESYNC as PX4 runs it on an onboard link (sitl/mav/timesync.py, flightlink/timesync.py), and its
timesync_status on PX4's Zenoh interface, decoded by rosbags: a real vehicle, a MAVLink companion
on its API link that answers the vehicle's requests as MAVSDK does, a router on this test's port."""
import pytest

from flightlink.zsession import open_client, open_router
from mavclient import MavClient
from px4_zenoh_helpers import Listener
from waiting import wait_for

pytestmark = pytest.mark.integration
COMPANION_CLOCK_NS = 7_000_000_000_000_000      # a companion clock of its own, far from the vehicle's


def test_an_answering_companion_gets_timesync_status_published_with_px4s_numbers(spawn, ports, px4_typestore):
    """GIVEN a vehicle (its API link ONBOARD, as PX4 SITL's) and a ROS-2-like subscriber of
    /fmu/out/timesync_status WHEN a companion answers each TIMESYNC request (tc1 = 0) with its clock
    THEN the requests come every 100 ms of vehicle time (ts1, ns), every answer is one
    timesync_status (source MAVLINK) with remote_timestamp the companion's clock in us,
    round_trip_time = its timestamp - ts1 and observed_offset = (ts1 + timestamp - 2 remote) / 2;
    the estimate lies among the observed offsets; a request of the companion is still answered; the
    vehicle lives on (a sample it could not encode once ended it)."""
    inst = ports.instance(0)
    router = open_router(ports.router)
    session = open_client(ports.router)
    vehicle = spawn("sitl", *ports.sitl_args(0), "--zenoh", ports.router)
    c = MavClient.calling(14580 + inst, inst + 1)
    listener = None
    try:
        c.connect(30)
        listener = Listener(session, px4_typestore, 0, inst, ("timesync_status",))
        wait_for("the vehicle's timesync_status publisher to match", lambda: _answer(c) and listener.all(
            "timesync_status"), 60)
        stamps = [_answer(c) for _ in range(20)]
        want = {(COMPANION_CLOCK_NS + ts1) // 1000 for ts1 in stamps}      # remote_timestamp, us
        wait_for("a timesync_status per answer",
                 lambda: want <= {m.remote_timestamp for m, _, _ in listener.all("timesync_status")}, 30)
        got = [m for m, _, _ in listener.all("timesync_status")]
        ours = {m.remote_timestamp: m for m in got}
        assert all(b - a == 100_000_000 for a, b in zip(stamps, stamps[1:]) if b - a <= 150_000_000), stamps
        assert sum(b - a == 100_000_000 for a, b in zip(stamps, stamps[1:])) >= 10, stamps
        observed = []
        for ts1 in stamps:
            m = ours[(COMPANION_CLOCK_NS + ts1) // 1000]
            assert m.source_protocol == 1           # SOURCE_PROTOCOL_MAVLINK
            assert m.round_trip_time == m.timestamp - ts1 // 1000
            assert m.observed_offset == int((ts1 // 1000 + m.timestamp - 2 * m.remote_timestamp) / 2)
            observed.append(m.observed_offset)
        # the companion's clock is the vehicle's shifted by COMPANION_CLOCK_NS: the offset is about -that
        assert all(abs(o + COMPANION_CLOCK_NS // 1000) < 100_000 for o in observed), observed
        # from the first answer with a round trip under 10 ms (PX4 uses no slower one) the estimate is
        # among the observed offsets (before it, PX4's estimate is still 0)
        every = [m.observed_offset for m in got]
        first = next((i for i, m in enumerate(got) if m.round_trip_time < 10_000), len(got))
        assert all(min(every) - 1000 <= m.estimated_offset <= max(every) + 1000 for m in got[first:]), got
        c.send(c.mav.timesync_encode(0, 4242))
        reply = c.wait("TIMESYNC", 10, lambda m: m.tc1 != 0)
        assert reply.ts1 == 4242 and vehicle.p.poll() is None, vehicle.output()
    finally:
        if listener is not None:
            listener.close()
        c.close()
        session.close()
        router.close()


def _answer(c: MavClient) -> int:
    """The vehicle's next request, answered as MAVSDK answers (tc1 = our clock, ts1 mirrored): its ts1."""
    req = c.wait("TIMESYNC", 10, lambda m: m.tc1 == 0)
    c.send(c.mav.timesync_encode(COMPANION_CLOCK_NS + req.ts1, req.ts1))
    return req.ts1
