"""The manager's MissionKeeper (fleet/live/mission_keeper.py) against two real `sitl` vehicles: it
reads the leader's mission over the payload link, keeps it frozen while a change of leader is
under way, and gives the successor the same mission. The manager is a stand-in with what the
keeper reads of it (the leader, the lost, the latest modes); the vehicles and wires are real."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from fleet.live.mission_keeper import MissionKeeper
from flightcore.mission.items import MISSION
from flightlink import mission_client as mc
from flightlink.ports import PAYLOAD_LOCAL_BASE
from mavclient import MavClient
from waiting import wait_for

pytestmark = pytest.mark.integration
PLAN = Path(__file__).resolve().parents[2] / "configs" / "missions" / "example.plan"
PERIOD_S = 0.3


class _Manager:
    """What MissionKeeper reads of the fleet manager."""

    def __init__(self, leader: str, mode: str):
        self.fleet = SimpleNamespace(leader=leader, lost=())
        self.states = {leader: SimpleNamespace(mode=mode)}
        self.signing_key = None
        self.said: list[str] = []

    def say(self, line: str) -> None:
        self.said.append(line)


def _two_vehicles(spawn, ports, cli_env):
    for k in (0, 1):
        spawn("sitl", *ports.sitl_args(k), "--zenoh", "none")
        c = MavClient.calling(14580 + ports.instance(k), ports.instance(k) + 1)
        try:
            c.connect(30.0)
        finally:
            c.close()
    up = subprocess.run([sys.executable, "-m", "gcs.cli", "mission", "upload", ports.vid(0), str(PLAN)],
                        env=cli_env, capture_output=True, text=True, timeout=60)
    assert up.returncode == 0, up.stderr


def test_a_change_of_leader_keeps_the_old_leaders_flight_and_hands_it_over(spawn, ports, cli_env):
    """GIVEN a keeper reading leader A's 7-item mission while A flies it (AUTO.MISSION)
    WHEN a change of leader begins (freeze) and A turns follower (OFFBOARD) before the hand-over
    THEN no read replaces what is kept: it stays A's mission in AUTO.MISSION
    WHEN the hand-over to B is queued
    THEN B gets the 7 items and the fleet is told B carries on A's flight from item 0;
    and a change that did not happen (thaw) lets the reads go on."""
    _two_vehicles(spawn, ports, cli_env)
    a, b = ports.vid(0), ports.vid(1)
    m = _Manager(a, "AUTO.MISSION")
    keeper = MissionKeeper(m, period_s=PERIOD_S)
    try:
        kept = wait_for("the keeper to read A's mission", lambda: keeper.kept, 30)
        assert (kept.leader, len(kept.items), kept.current, kept.mode) == (a, 7, 0, "AUTO.MISSION")
        keeper.freeze()
        reads = keeper.reads
        m.states[a] = SimpleNamespace(mode="OFFBOARD")
        time.sleep(5 * PERIOD_S)
        assert keeper.reads in (reads, reads + 1)     # at most the read already under way, not stored
        assert keeper.kept == kept

        keeper.thaw()                                 # nothing changed: reads go on and see OFFBOARD
        wait_for("a read after the thaw", lambda: keeper.kept.mode == "OFFBOARD", 30)
        m.states[a] = SimpleNamespace(mode="AUTO.MISSION")
        wait_for("a read of A in its mission again", lambda: keeper.kept.mode == "AUTO.MISSION", 30)

        keeper.freeze()
        m.states[a] = SimpleNamespace(mode="OFFBOARD")
        m.fleet.leader = b
        keeper.hand_over(b)
        said = wait_for("the hand-over's result", lambda: m.said, 60)
        assert said[0].startswith(f"fleet: {b} carries on {a}'s flight: the mission from item 0 (7 items)"), said
        assert keeper.pending is None
    finally:
        keeper.close()
    link = mc.MissionLink(ports.instance(1), local_base=PAYLOAD_LOCAL_BASE)
    try:
        got = mc.download(link, MISSION, timeout=10.0)
    finally:
        link.close()
    assert got is not None and [i.command for i in mc.as_items(got)] == [i.command for i in kept.items]
