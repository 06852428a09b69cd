"""The mission protocol's adapter on a vehicle's links: pymavlink messages into
sitl/mav/mission_protocol.py, its answers packed and sent, its 1 Hz work run as the vehicle's time
passes. The store lives on the vehicle (`vehicle.mission`, flightcore/mission/store.py), one
LinkState per link, as PX4 runs one MavlinkMissionManager per `mavlink` instance over shared storage.
"""
from __future__ import annotations

import math
import struct

from sitl.mav import mission_protocol as mp

MESSAGES = ("MISSION_ACK", "MISSION_SET_CURRENT", "MISSION_REQUEST_LIST", "MISSION_REQUEST", "MISSION_REQUEST_INT",
            "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_CLEAR_ALL")


def nav_of(mode) -> str | None:
    """What PX4's get_mission_state asks of nav_state: AUTO.MISSION, AUTO.LOITER, or another mode."""
    name = getattr(mode, "name", "")
    return {"MISSION": "mission", "HOLD": "loiter", "LOITER": "loiter"}.get(name)


class MissionLinks:
    def __init__(self, vehicle, links):
        self.vehicle = vehicle
        self.states = {link: mp.LinkState() for link in links}
        self.partner_addr = {link: None for link in links}     # where a transfer's re-requests go
        self.counters = {"messages": 0, "unsendable": 0}
        self._due_for, self._due = None, -math.inf     # next_due's cache: the store it was computed for

    def handle(self, reply, msg) -> None:
        """One mission message received on reply.link from reply.addr."""
        v, link = self.vehicle, reply.link
        self.counters["messages"] += 1
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        before = v.mission
        store, state, out = mp.handle(v.mission, self.states[link], msg.get_type(), msg, sender, v.t, v.sysid)
        if state.partner == sender:
            self.partner_addr[link] = reply.addr
        v.mission, self.states[link] = store, state
        if msg.get_type() == "MISSION_SET_CURRENT" and store is not before and store.current_seq == msg.seq:
            # taken (mission_protocol.py _set_current): PX4's mavlink_mission.cpp hands it to the navigator
            # as DO_SET_MISSION_CURRENT, so a mission in flight goes on to that item at once (MAVSDK's
            # set_current_mission_item sends this message)
            v.set_mission_current(msg.seq, False)
        self._due_for = None
        self._send(link, out, reply.addr)

    def next_due(self) -> float:
        """The vehicle time of the protocol's next work; asked at every physics step (send_due's first
        test), so computed again only after a message, a pump or a new store (the navigator's progress)."""
        v = self.vehicle
        if v.mission is not self._due_for:
            self._due_for = v.mission
            self._due = min(mp.next_due(v.mission, s) for s in self.states.values())
        return self._due

    def pump(self) -> None:
        """PX4's MavlinkMissionManager::send() on every link, at the vehicle's time."""
        v = self.vehicle
        nav = nav_of(v.commander.mode)
        for link, state in self.states.items():
            if v.t < mp.next_due(v.mission, state):
                continue
            store, state, out = mp.tick(v.mission, state, v.t, nav)
            v.mission, self.states[link] = store, state
            self._due_for = None
            self._send(link, out, self.partner_addr[link])

    def _send(self, link, out, addr) -> None:
        mav = link.mav
        for o in out:
            if isinstance(o, mp.Text):
                self.vehicle.texts.append((o.severity, o.text))      # PX4's mavlink_log: to every link
                continue
            try:
                frame = _encode(mav, o)
            except (struct.error, ValueError, TypeError, OverflowError):
                self.counters["unsendable"] += 1        # a stored value the wire cannot carry: never die of it
                continue
            link.send(frame, addr if _addressed(o) else None)


def _addressed(o) -> bool:
    return not isinstance(o, (mp.Current, mp.Reached))


def _encode(mav, o):
    if isinstance(o, mp.Ack):
        return mav.mission_ack_encode(*o.target, o.type, o.mission_type)
    if isinstance(o, mp.Request):
        enc = mav.mission_request_int_encode if o.int_mode else mav.mission_request_encode
        return enc(*o.target, o.seq, o.mission_type)
    if isinstance(o, mp.Count):
        return mav.mission_count_encode(*o.target, o.count, o.mission_type)
    if isinstance(o, mp.Item):
        enc = mav.mission_item_int_encode if o.int_mode else mav.mission_item_encode
        return enc(*o.target, o.seq, o.frame, o.command, o.current, o.autocontinue, *o.params, o.x, o.y, o.z,
                   o.mission_type)
    if isinstance(o, mp.Current):
        return mav.mission_current_encode(o.seq, o.total, o.mission_state)
    if isinstance(o, mp.Reached):
        return mav.mission_item_reached_encode(o.seq)
    raise TypeError(f"no encoding for {o!r}")
