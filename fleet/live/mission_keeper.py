"""An external leader's mission, kept for its successor (`fleet up --leader external`).

The operator uploads a mission to the leader with their own tool (QGroundControl, MAVSDK, `gcs
mission upload`), straight to the vehicle: the manager never sees it go by. So while the leader is
its operator's, the manager reads it back every KEEP_PERIOD_S over the leader's payload link (PX4's
mission protocol from an ephemeral port, flightlink/mission_client.py), in a thread of its own: the
items, the item marked current, and the leader's mode. When a follower takes the lead (`gcs leader
set`, or the leader lost), `hand_over` gives it the same mission from that item on and puts it in
AUTO.MISSION if the old leader was flying it (PX4's mission resumes at the current item), or in
AUTO.RTL if it was returning: RTL goes home, the new leader's own. The hand-over runs in the
keeper's thread, before any further read (a read of the new leader while its upload is under way
would be a second mission transaction on it): the manager's request returns at once, and the
hand-over's result is said when it is done (`fleet: <vid> carries on <old>'s flight: ...`). What
is kept is frozen from the moment a change of leader begins (`freeze`): while the manager reconfigures
the vehicles the old leader already turns follower (OFFBOARD), and a read then would keep that mode,
or the new leader's empty mission, in place of the flight to carry on. The payload link's partner is the vehicle's agent, so these requests (answered to their sender) never
take a ground station's link: on the GCS link, asking before QGroundControl spoke would have made
the manager its partner.
"""
from __future__ import annotations

import threading
from typing import NamedTuple

from flightcore.mission.items import MISSION
from flightlink import keys
from flightlink import mission_client as mc
from flightlink.ports import PAYLOAD_LOCAL_BASE
from flightlink.px4modes import Mode

KEEP_PERIOD_S = 2.0


class KeptMission(NamedTuple):
    leader: str
    items: tuple            # MissionItem, as stored
    current: int | None     # the item marked current when read
    mode: str | None        # the leader's mode then (PX4's name)


class MissionKeeper:
    def __init__(self, manager, period_s: float = KEEP_PERIOD_S):
        self.m, self.period_s = manager, period_s
        self.kept: KeptMission | None = None
        self.reads = self.failures = 0
        self.pending: str | None = None        # the new leader a hand-over is queued for
        self._frozen = False                   # a change of leader under way: keep what is kept
        self._lock = threading.Lock()          # the freeze against a read's store
        self._stop, self._wake = threading.Event(), threading.Event()
        self._thread = threading.Thread(target=self._run, name="mission-keeper", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=self.period_s + 12.0)

    def freeze(self) -> None:
        """A change of leader begins: no read from now on replaces what is kept."""
        with self._lock:
            self._frozen = True

    def thaw(self) -> None:
        """The change of leader did not happen: read on."""
        with self._lock:
            self._frozen = self.pending is not None

    def hand_over(self, new: str) -> None:
        """Queue the kept mission's hand-over to `new`, which now leads (done in the keeper's thread)."""
        with self._lock:
            self.pending, self._frozen = new, True
        self._wake.set()

    def _run(self) -> None:
        while True:
            self._wake.wait(self.period_s)
            self._wake.clear()
            if self._stop.is_set():
                return
            with self._lock:
                new, frozen = self.pending, self._frozen
            if new is not None:
                old = self.kept.leader if self.kept is not None else None
                carried = self._carry_on(new)
                with self._lock:
                    if self.pending == new:    # not queued for another meanwhile
                        self.pending, self._frozen = None, False
                if carried:
                    self.m.say(f"fleet: {new} carries on {old}'s flight: {carried}")
                continue
            if not frozen:
                self._read()

    def _read(self) -> None:
        leader = self.m.fleet.leader
        if leader in self.m.fleet.lost:
            return                             # what it flew last is what its successor flies
        state = self.m.states.get(leader)
        link = mc.MissionLink(keys.instance_of(leader), signing_key=self.m.signing_key, local_base=PAYLOAD_LOCAL_BASE)
        try:
            got = mc.download(link, MISSION, timeout=3.0)
        finally:
            link.close()
        if got is None:
            self.failures += 1
            return
        self.reads += 1
        with self._lock:
            if not self._frozen and self.m.fleet.leader == leader:     # no change of leader begun meanwhile
                self.kept = KeptMission(leader, tuple(mc.as_items(got)), mc.current_seq(got),
                                        state.mode if state is not None else None)

    def _carry_on(self, new: str) -> str | None:
        """The kept mission to `new`: what it was told, or None (nothing to carry on)."""
        kept = self.kept
        if kept is None or kept.leader == new or kept.mode not in ("AUTO.MISSION", "AUTO.RTL"):
            return None
        link = mc.MissionLink(keys.instance_of(new), signing_key=self.m.signing_key, local_base=PAYLOAD_LOCAL_BASE)
        try:
            if kept.mode == "AUTO.RTL":
                r = mc.set_mode(link, *Mode.RTL.value)
                return f"returning home: AUTO.RTL {_result(r)}"
            r = mc.upload(link, kept.items, MISSION)
            if r != 0:
                return f"mission upload {mc.result_name(r)}"
            seq = kept.current if kept.current is not None else 0
            if not mc.set_current(link, seq):
                return f"mission uploaded; MISSION_SET_CURRENT {seq} not answered"
            r = mc.set_mode(link, *Mode.MISSION.value)
            return f"the mission from item {seq} ({len(kept.items)} items): AUTO.MISSION {_result(r)}"
        finally:
            link.close()


def _result(r: int | None) -> str:
    return {None: "not answered", 0: "ACCEPTED"}.get(r, f"refused ({r})")
