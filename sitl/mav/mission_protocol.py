"""PX4's MAVLink mission protocol as a pure state machine: state in, state out, no I/O, no pymavlink.

PX4 src/modules/mavlink/mavlink_mission.cpp (MavlinkMissionManager) rewritten as functions. Two kinds
of state, as PX4 has them: one `MissionStore` per vehicle (flightcore/mission/store.py; PX4's
statics and dataman: the stored mission, fence and rally items, the current item,
`_transfer_in_progress` across links) and one
`LinkState` per MAVLink link (PX4 runs one manager per `mavlink` instance: its transfer, partner,
int mode and timers). `handle` takes one received message (any object with the MAVLink field names:
pymavlink's messages in sitl/mav/endpoint.py, plain namespaces in the unit tests); `tick` is PX4's
`send()`, run as time passes: MISSION_CURRENT at 1 Hz and on change, MISSION_ITEM_REACHED, the
re-request of an item that did not arrive and the protocol timeout. Both return the new states and
what to send, as `Ack`/`Request`/`Count`/`Item`/`Current`/`Reached`/`Text` values the endpoint
packs. Times are the vehicle's seconds (PX4 SITL's hrt time is its lockstep clock).

Where this differs from PX4 on purpose (docs/reference/missions.md): a MISSION_REQUEST_LIST during an
upload is ignored as PX4 does, without PX4's `maybe_completed` shortcut dropping the upload when its
next index happens to equal the stored count (that leaves PX4 refusing every later upload); items
PX4 stores but this vehicle cannot fly (camera, gimbal, VTOL, ...) are refused with
MAV_MISSION_UNSUPPORTED, as PX4 refuses the commands it does not know.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from flightcore.mission.items import FENCE, MISSION, RALLY, MissionItem
from flightcore.mission.store import MissionStore
from sitl.mav.mission_answers import Ack, Count, Current, Item, Reached, Request, Text
from sitl.mav.mission_items import (
    ACCEPTED,
    ERROR,
    FENCE_AND_RALLY,
    NO_SPACE,
    POLYGON_VERTICES,
    UNSUPPORTED,
    crc32_for_item,
    download_params,
    download_position,
    parse_item,
)
from sitl.mav.sentinels import UINT16_MAX

# PX4 mavlink_mission.h
IDLE, SENDLIST, GETLIST = 0, 1, 2                 # MAVLINK_WPM_STATES
RETRY_TIMEOUT_S = 0.25                            # MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT 250000 us
PROTOCOL_TIMEOUT_S = 5.0                          # MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT 5000000 us
CURRENT_PERIOD_S = 1.0                            # _slow_rate_limiter{1000 * 1000}: MISSION_CURRENT at 1 Hz
REACHED_REPEATS = 10                              # send(): "send the reached message another 10 times"
# MAX_COUNT[] = {DM_KEY_WAYPOINTS_OFFBOARD_0_MAX, DM_KEY_FENCE_POINTS_MAX, DM_KEY_SAFE_POINTS_MAX}:
# CONFIG_NUM_MISSION_ITMES_SUPPORTED=10000 (boards/px4/sitl/default.px4board), dataman.h 64 and 32
MAX_COUNT = (10000, 64, 32)
MISSION_TYPE_ALL = 255

OPERATION_CANCELLED = 15                          # MAV_MISSION_RESULT (the rest: sitl/mav/mission_items.py)
# MISSION_STATE (common.xml), PX4 get_mission_state()
STATE_UNKNOWN, STATE_NOT_STARTED, STATE_ACTIVE, STATE_PAUSED, STATE_COMPLETE = 0, 2, 3, 4, 5
SEV_CRITICAL, SEV_INFO = 2, 6                     # MAV_SEVERITY of mavlink_log_critical / _info
MAV_COMP_ID_MISSIONPLANNER = 190

# -- state ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LinkState:
    """One link's transfer (PX4's per-instance MavlinkMissionManager members)."""
    state: int = IDLE
    mission_type: int = MISSION
    int_mode: bool = False                   # PX4 starts in float mode (_int_mode{false})
    partner: tuple = (0, 0)                  # (sysid, compid) of the transfer's client
    transfer_seq: int = 0
    transfer_count: int = 0
    received: tuple = ()                     # the items of an upload so far
    transfer_crc32: int = 0
    transfer_current_seq: int = -1
    time_last_sent: float | None = None
    time_last_recv: float | None = None
    next_current_s: float = 0.0              # the 1 Hz MISSION_CURRENT limiter
    told_current: int = 0                    # _current_seq as this link last knew it
    last_reached: int = -1
    reached_sent: int = 0


def _target_ok(msg, sysid: int) -> bool:
    # PX4 CHECK_SYSID_COMPID_MISSION: our system; autopilot, mission planner or broadcast component
    return msg.target_system == sysid and msg.target_component in (1, MAV_COMP_ID_MISSIONPLANNER, 0)


def _stored(store: MissionStore, mission_type: int, items: tuple, crc: int, current_seq: int = 0) -> MissionStore:
    stored = list(store.stored)
    crcs = list(store.crc32)
    stored[mission_type], crcs[mission_type] = items, crc
    changes = dict(stored=tuple(stored), crc32=tuple(crcs))
    if mission_type == MISSION:      # a new mission starts over (update_active_mission)
        changes.update(current_seq=current_seq, reached_seq=-1, finished=False)
    return replace(store, **changes)


def _cleared(store: MissionStore, mission_type: int) -> MissionStore:
    return _stored(store, mission_type, (), 0) if 0 <= mission_type < 3 else store


# -- the handlers --------------------------------------------------------------------------------

def handle(store: MissionStore, link: LinkState, kind: str, msg, sender: tuple, now: float,
           sysid: int) -> tuple[MissionStore, LinkState, list]:
    """One received mission message (`kind` its MAVLink name) from `sender` (sysid, compid)."""
    handler = _HANDLERS.get(kind)
    if handler is None:
        return store, link, []
    if kind in ("MISSION_REQUEST", "MISSION_ITEM"):
        link = replace(link, int_mode=False)     # PX4 handle_mission_request / handle_mission_item
    elif kind in ("MISSION_REQUEST_INT", "MISSION_ITEM_INT"):
        link = replace(link, int_mode=True)
    if not _target_ok(msg, sysid):
        return store, link, []
    out: list = []
    store, link = handler(store, link, msg, sender, now, out)
    return store, link, out


def _ack(link: LinkState, target: tuple, result: int, out: list) -> None:
    out.append(Ack(target, result, link.mission_type))      # send_mission_ack: the link's _mission_type


def _request(link: LinkState, now: float, out: list) -> LinkState:
    """send_mission_request for transfer_seq (it stamps _time_last_sent)."""
    if link.transfer_seq >= _max_count(link.mission_type):
        out.append(Text(SEV_CRITICAL, "ERROR: Waypoint index exceeds list capacity"))
        return link
    out.append(Request(link.partner, link.transfer_seq, link.mission_type, link.int_mode))
    return replace(link, time_last_sent=now)


def _max_count(mission_type: int) -> int:
    return MAX_COUNT[mission_type] if 0 <= mission_type < 3 else 0


def _mission_ack(store, link, msg, sender, now, out):
    if sender != link.partner:
        out.append(Text(SEV_CRITICAL, "REJ. WP CMD: partner id mismatch"))
        return store, link
    if link.state == SENDLIST and link.mission_type == msg.mission_type:
        return store, replace(link, time_last_recv=now, state=IDLE)
    if link.state == GETLIST:
        if msg.type == UNSUPPORTED:             # the client wants the other encoding: ask again in it
            link = _request(replace(link, int_mode=not link.int_mode), now, out)
        elif msg.type == OPERATION_CANCELLED:
            return replace(store, transfer_in_progress=False), replace(link, state=IDLE)
    return store, link


def _set_current(store, link, msg, sender, now, out):
    if link.state != IDLE:
        out.append(Text(SEV_CRITICAL, "WPM: IGN WP CURR CMD: Busy"))
        return store, link
    link = replace(link, time_last_recv=now)
    if msg.seq < store.count(MISSION):
        return replace(store, current_seq=msg.seq, finished=False), link
    out.append(Text(SEV_CRITICAL, "WPM: WP CURR CMD: Not in list"))
    return store, link


def _request_list(store, link, msg, sender, now, out):
    if link.state == SENDLIST and link.transfer_seq == store.count(link.mission_type):
        link = replace(link, state=IDLE)        # all sent, the ACK lost: a new download may start
    if link.state == IDLE or (link.state == SENDLIST and link.mission_type == msg.mission_type
                              and sender == link.partner):
        count = store.count(msg.mission_type)
        link = replace(link, time_last_recv=now, state=SENDLIST, mission_type=msg.mission_type, transfer_seq=0,
                       transfer_count=count, partner=sender, time_last_sent=now)
        out.append(Count(sender, count, msg.mission_type))
        return store, link
    out.append(Text(SEV_INFO, "Mission download request ignored, already active"))
    return store, link


def _request_item(store, link, msg, sender, now, out):
    if sender != link.partner:
        out.append(Text(SEV_CRITICAL, "WPM: REJ. CMD: partner id mismatch"))
        return store, link
    if link.state == IDLE:
        return store, link                      # PX4: silently ignored (buggy OSDs)
    if link.state != SENDLIST:
        out.append(Text(SEV_CRITICAL, "WPM: REJ. CMD: Busy"))
        return store, link
    if msg.mission_type != link.mission_type:
        return store, link                      # PX4: "Unexpected mission type", ignored
    link = replace(link, time_last_recv=now)
    if msg.seq == link.transfer_seq and link.transfer_seq < link.transfer_count:
        link = replace(link, transfer_seq=link.transfer_seq + 1)
    elif msg.seq != link.transfer_seq - 1:      # not the next nor the last one again
        _ack(link, link.partner, ERROR, out)
        out.append(Text(SEV_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected"))
        return store, replace(link, state=IDLE)
    items = store.items(link.mission_type)
    if msg.seq < len(items):
        out.append(_formatted(items[msg.seq], link, store))
        return store, replace(link, time_last_sent=now)
    _ack(link, link.partner, ERROR, out)
    out.append(Text(SEV_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected"))
    return store, replace(link, state=IDLE)


def _count(store, link, msg, sender, now, out):
    if link.state == IDLE:
        link = replace(link, time_last_recv=now)
        if store.transfer_in_progress:           # an upload on the other link
            _ack(link, sender, ERROR, out)
            return store, link
        link = replace(link, partner=sender, mission_type=msg.mission_type, transfer_crc32=0)
        if msg.count > _max_count(msg.mission_type):
            _ack(link, sender, NO_SPACE, out)
            return store, link
        if msg.count == 0:                       # a count of 0 clears the type
            _ack(link, sender, ACCEPTED, out)
            return _cleared(store, msg.mission_type), link
        link = replace(link, state=GETLIST, transfer_seq=0, transfer_count=msg.count, transfer_current_seq=-1,
                       received=())
        store = replace(store, transfer_in_progress=True)
    elif link.state == GETLIST:
        link = replace(link, time_last_recv=now)
        if sender != link.partner:
            _ack(link, sender, ERROR, out)
            return store, link
        if link.transfer_seq != 0:               # 0: our first MISSION_REQUEST was lost, ask again
            out.append(Text(SEV_CRITICAL, "WPM: REJ. CMD: Busy"))
            _ack(link, link.partner, ERROR, out)
            return store, link
    else:
        out.append(Text(SEV_CRITICAL, "WPM: IGN MISSION_COUNT: Busy"))
        _ack(link, sender, ERROR, out)
        return store, link
    return store, _request(link, now, out)


def _item(store, link, msg, sender, now, out):
    if sender != link.partner:
        out.append(Text(SEV_CRITICAL, "REJ. MIS ITEM: partner id mismatch"))
        return store, link
    if msg.mission_type != link.mission_type:
        _ack(link, link.partner, ERROR, out)
        return store, link
    if link.state == IDLE:
        if link.transfer_seq == msg.seq + 1:     # the last item again: our ACK was lost
            _ack(link, link.partner, ACCEPTED, out)
        else:
            out.append(Text(SEV_CRITICAL, "IGN MISSION_ITEM: No transfer"))
            _ack(link, link.partner, ERROR, out)
        return store, link
    if link.state != GETLIST:
        out.append(Text(SEV_CRITICAL, "IGN MISSION_ITEM: Busy"))
        _ack(link, link.partner, ERROR, out)
        return store, link
    link = replace(link, time_last_recv=now)
    if msg.seq != link.transfer_seq:
        return store, link                       # not the one asked for: ignored, the retry asks again
    result, item, int_mode = parse_item(msg, link.int_mode, link.mission_type)
    link = replace(link, int_mode=int_mode)
    if result != ACCEPTED:
        out.append(Text(SEV_CRITICAL, "IGN MISSION_ITEM: Invalid item"))
        _ack(link, link.partner, result, out)
        return replace(store, transfer_in_progress=False), replace(link, state=IDLE)
    if _check_failed(item):
        _ack(link, link.partner, ERROR, out)
        return replace(store, transfer_in_progress=False), replace(link, state=IDLE)
    link = replace(link, received=link.received + (item,), transfer_seq=msg.seq + 1,
                   transfer_crc32=crc32_for_item(item, link.transfer_crc32),
                   transfer_current_seq=msg.seq if msg.current else link.transfer_current_seq)
    if link.transfer_seq < link.transfer_count:
        return store, _request(link, now, out)
    mt = link.mission_type
    if link.transfer_crc32 != store.crc32[mt] or len(link.received) != store.count(mt):   # only if it changed
        store = _stored(store, mt, link.received, link.transfer_crc32, max(link.transfer_current_seq, 0))
    out.append(Ack(link.partner, ACCEPTED, mt))
    return replace(store, transfer_in_progress=False), replace(link, state=IDLE, received=())


def _check_failed(item: MissionItem) -> bool:
    """PX4's hardening against wrong clients: fence or rally items in a mission, a polygon of < 3 vertices."""
    if item.mission_type == MISSION:
        return item.command in FENCE_AND_RALLY
    if item.mission_type == FENCE and item.command in POLYGON_VERTICES:
        return not math.isfinite(item.param1) or int(item.param1 + 0.5) < 3
    return False


def _clear_all(store, link, msg, sender, now, out):
    if link.state != IDLE:
        out.append(Text(SEV_CRITICAL, "WPM: IGN CLEAR CMD: Busy"))
        return store, link
    link = replace(link, time_last_recv=now, mission_type=msg.mission_type)
    if msg.mission_type == MISSION_TYPE_ALL:
        for mt in (MISSION, FENCE, RALLY):
            store = _cleared(store, mt)
    else:
        store = _cleared(store, msg.mission_type)
    out.append(Ack(sender, ACCEPTED, msg.mission_type))
    return store, link


_HANDLERS = {
    "MISSION_ACK": _mission_ack, "MISSION_SET_CURRENT": _set_current, "MISSION_REQUEST_LIST": _request_list,
    "MISSION_REQUEST": _request_item, "MISSION_REQUEST_INT": _request_item, "MISSION_COUNT": _count,
    "MISSION_ITEM": _item, "MISSION_ITEM_INT": _item, "MISSION_CLEAR_ALL": _clear_all,
}


def _formatted(item: MissionItem, link: LinkState, store: MissionStore) -> Item:
    """send_mission_item: a stored item as MISSION_ITEM_INT (int mode) or MISSION_ITEM."""
    frame, x, y = download_position(item, link.int_mode)
    current = int(link.mission_type == MISSION and store.current_seq == item.seq)
    return Item(link.partner, item.seq, frame, item.command, current, item.autocontinue, download_params(item),
                x, y, item.z, link.mission_type, link.int_mode)


# -- time passing --------------------------------------------------------------------------------

def mission_state(store: MissionStore, nav: str | None) -> int:
    """PX4 get_mission_state: nav is "mission" in AUTO.MISSION, "loiter" in AUTO.LOITER, else None."""
    if store.count(MISSION) == 0:
        return STATE_UNKNOWN
    if store.reached_seq < 0:
        return STATE_NOT_STARTED
    if store.finished:
        return STATE_COMPLETE
    return {"mission": STATE_ACTIVE, "loiter": STATE_PAUSED}.get(nav, STATE_UNKNOWN)


def _current(store: MissionStore, nav: str | None) -> Current:
    total = store.count(MISSION)
    return Current(max(store.current_seq, 0), total if total > 0 else UINT16_MAX, mission_state(store, nav))


def tick(store: MissionStore, link: LinkState, now: float, nav: str | None = None
         ) -> tuple[MissionStore, LinkState, list]:
    """PX4 MavlinkMissionManager::send() at vehicle time `now`."""
    out: list = []
    total = store.count(MISSION)
    changed = False
    if store.current_seq != link.told_current:
        changed = True
        link = replace(link, told_current=store.current_seq)
        if total > 0 and store.current_seq < total:
            out.append(_current(store, nav))
    if store.reached_seq != link.last_reached:
        changed = True
        link = replace(link, last_reached=store.reached_seq, reached_sent=0)
        if total > 0 and store.reached_seq >= 0:
            out.append(Reached(store.reached_seq))
    if not changed and now >= link.next_current_s:
        link = replace(link, next_current_s=now + CURRENT_PERIOD_S)
        out.append(_current(store, nav))
        if total > 0 and store.current_seq >= 0 and link.last_reached >= 0 and link.reached_sent < REACHED_REPEATS:
            out.append(Reached(link.last_reached))
            link = replace(link, reached_sent=link.reached_sent + 1)
    if (link.state == GETLIST and link.time_last_sent is not None
            and now - link.time_last_sent > RETRY_TIMEOUT_S):
        link = _request(link, now, out)          # the item did not come: ask for it again
    elif (link.state != IDLE and link.time_last_recv is not None
          and now - link.time_last_recv > PROTOCOL_TIMEOUT_S):
        out.append(Text(SEV_CRITICAL, "Operation timeout"))
        link = replace(link, state=IDLE, received=())
        store = replace(store, transfer_in_progress=False)
    elif link.state == IDLE and (link.time_last_sent is not None or link.time_last_recv is not None):
        link = replace(link, time_last_sent=None, time_last_recv=None)
    return store, link, out


def next_due(store: MissionStore, link: LinkState) -> float:
    """The earliest vehicle time at which `tick` has something to do (-inf: now)."""
    if store.current_seq != link.told_current or store.reached_seq != link.last_reached:
        return -math.inf
    due = link.next_current_s
    if link.state == GETLIST and link.time_last_sent is not None:
        due = min(due, link.time_last_sent + RETRY_TIMEOUT_S)
    if link.state != IDLE and link.time_last_recv is not None:
        due = min(due, link.time_last_recv + PROTOCOL_TIMEOUT_S)
    return due
