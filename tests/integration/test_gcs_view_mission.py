"""`gcs view`'s mission adapter (gcs/view/mission_watch.py) against a real `sitl` over real UDP: the
example .plan uploaded with `gcs mission upload`, then read back from the vehicle's GCS link
(18570+I) from the view's own ephemeral port as waypoints, fence outlines and the current item in
the scene's ENU frame (checked against the plan's coordinates worked out here by hand), the
current item following MISSION_SET_CURRENT, and a vehicle that does not answer counted, not
waited for. The page itself is checked in test_gcs_view.py."""
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flightcore import frames
from flightlink import mission_client as mt
from gcs.view.mission_watch import MissionWatcher
from gcs.view.params import ViewParams
from waiting import wait_for

PLAN = Path(__file__).resolve().parents[2] / "configs" / "missions" / "example.plan"
LAT0, LON0 = 47.397742, 8.545594          # sitl's default home, where the vehicle spawns (0, 0, 0)
FAST = ViewParams(mission_poll_s=0.3, fence_poll_s=2.0, mission_timeout_s=1.0)


def by_hand(lat, lon, up=0.0):
    """ENU of a plan point about home (north = R dlat, east = R cos(lat0) dlon)."""
    r = frames.EARTH_RADIUS_M
    return (r * math.cos(math.radians(LAT0)) * math.radians(lon - LON0), r * math.radians(lat - LAT0), up)


def upload(cli_env, vid):
    r = subprocess.run([sys.executable, "-m", "gcs.cli", "mission", "upload", vid, str(PLAN)], env=cli_env,
                       capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.fixture
def watcher():
    made = []

    def _make(vid, params=FAST):
        made.append(MissionWatcher(vid, params))
        return made[-1]
    yield _make
    for w in made:
        w.close()


def test_the_view_reads_the_plans_waypoints_fence_and_current_item_and_follows_set_current(vehicle, cli_env,
                                                                                           watcher):
    """GIVEN a vehicle storing configs/missions/example.plan WHEN the view's adapter watches it THEN
    its scene holds the five points (takeoff, the 50 m square, RTL over home) at 10 m, current the
    takeoff, the inclusion square and the 10 m exclusion circle; WHEN MISSION_SET_CURRENT 3 THEN the
    current point is the square's second corner."""
    inst, _, _ = vehicle()
    vid = f"uav{inst}"
    upload(cli_env, vid)
    w = watcher(vid)
    ms = wait_for("the mission and its fence", lambda: (lambda s: s if s and len(s.waypoints) == 5 and len(s.fence) == 2
                                                       else None)(w.snapshot()[0]))
    assert [p.seq for p in ms.waypoints] == [0, 2, 3, 4, 6]
    corners = [by_hand(47.397742, 8.545594, 10), by_hand(47.398192, 8.545594, 10), by_hand(47.398192, 8.546258, 10),
               by_hand(47.397742, 8.546258, 10), (0.0, 0.0, 10.0)]
    assert corners[2] == pytest.approx((49.98, 50.04, 10.0), abs=0.01)
    for p, q in zip(ms.waypoints, corners):
        assert p.enu_m == pytest.approx(q, abs=0.02), (p, q)
    assert ms.current == 0
    square, circle = ms.fence
    assert square.inclusion and square.kind == "polygon" and not circle.inclusion and circle.kind == "circle"
    for p, q in zip(square.points, [by_hand(47.3970, 8.5445), by_hand(47.3990, 8.5445), by_hand(47.3990, 8.5475),
                                    by_hand(47.3970, 8.5475), by_hand(47.3970, 8.5445)]):
        assert p == pytest.approx(q, abs=0.05)
    cx, cy, _ = by_hand(47.3980, 8.5470)
    assert all(math.hypot(x - cx, y - cy) == pytest.approx(10.0, abs=0.05) for x, y, _ in circle.points)

    link = mt.MissionLink(inst)
    try:
        def moved():           # the vehicle ignores SET_CURRENT while a download is under way: sent until it holds
            link.send(link.mav.mission_set_current_encode(link.sysid, 1, 3))
            s = w.snapshot()[0]
            return s if s is not None and s.current == 2 else None
        ms = wait_for("the current item at seq 3", moved, poll_s=0.5)
    finally:
        link.close()
    assert ms.waypoints[ms.current].seq == 3 and w.timeouts == 0
    assert w.snapshot()[1] == ""


def test_a_vehicle_without_a_mission_shows_nothing_and_one_that_does_not_answer_is_counted(vehicle, ports, watcher):
    """GIVEN a vehicle with nothing stored THEN its scene is empty; GIVEN no vehicle at an instance
    THEN the adapter says it had no answer and counts the timeouts, and asking it never blocks."""
    inst, _, _ = vehicle()
    w = watcher(f"uav{inst}")
    ms = wait_for("an answer", lambda: w.snapshot()[0])
    assert ms.empty and w.polls >= 1
    silent = watcher(f"uav{ports.instance(3)}", ViewParams(mission_poll_s=0.2, mission_timeout_s=3.0))
    status = wait_for("two timeouts", lambda: (lambda s: s if s[1].endswith("(2 timeouts)") else None)(
        silent.snapshot()))
    assert status == (None, "no answer to HOME_POSITION (2 timeouts)")
    t0 = time.monotonic()
    silent.snapshot()
    assert time.monotonic() - t0 < 1.5, "asking a silent vehicle's adapter waited for its 3 s request"
