"""A batch member's 100 Hz telemetry to its agent sent from the batch step in C (batch_telemetry.h),
with no Python call on the ticks when only those streams are due.

On such a tick VehicleMavlink.send_due (sitl/mav/endpoint.py) would frame ODOMETRY and HIGHRES_IMU
in C (sitl/mav/fast_telemetry.py) and send one datagram: about 12 us of Python around 4 us of C and
the system call, 100 times a second per vehicle. Here the API link's streams that C frames are handed
over to the member's slot while they share one rate and phase (push, after every Python touch); the
slot's next_due becomes the instant anything else is due, so the batch raises EV_DUE only for that.
Before Python looks at the member again (a datagram came, a command, its telemetry is due, a status,
leaving), pull takes back the streams' phase, the link's seq, the counts and api_frame_ms, and the
streams are Python's again until the next push. Without a handed-over stream a member is as before.
"""
from __future__ import annotations

import ctypes
import math

from sitl.frame_kind import address
from sitl.mav import fast_telemetry

FRAMED_IN_C = frozenset(fast_telemetry.VARIABLE)     # the streams C frames from the kernel's state


class MemberTelemetry(ctypes.Structure):           # batch_telemetry.h's MemberTelemetry
    _fields_ = [("kinds", ctypes.c_void_p), ("constants", ctypes.c_void_p)] + [
        (name, ctypes.c_int32) for name in ("on", "n_kinds", "fd", "seq", "sysid", "compid", "port", "pad")] + [
        ("ip", ctypes.c_uint32), ("pad2", ctypes.c_int32), ("k", ctypes.c_int64), ("hz", ctypes.c_double),
        ("other_due", ctypes.c_double)] + [
        (name, ctypes.c_int64) for name in ("sent_frames", "failed_frames", "datagrams", "last_t_us")]


def next_send_s(endpoint) -> float:
    """The sim time at which the endpoint next has something to send (its send_due's first test):
    at once while STATUSTEXT or a parameter burst waits, else its earliest stream."""
    if endpoint.vehicle.texts or endpoint.params.queue:
        return -math.inf
    return endpoint.earliest_due()


class BatchTelemetry:
    """The hand-over of each batch member's API streams (index i: endpoints[i], the vehicle's)."""

    def __init__(self, endpoints: list):
        self.endpoints = list(endpoints)
        self._names: list = [None] * len(self.endpoints)     # what member i's slot sends, while on
        self._held: list = [None] * len(self.endpoints)      # (what _static wrote it for, ok, C constants)

    def push(self, i: int, m: MemberTelemetry, hand_over: bool = True) -> float:
        """After Python touched member i: its streams into the slot if C may send them; the slot's
        next_due (when anything Python sends is due). hand_over=False: not this step (Python
        looks at the member after it and sends what is due then: once a step, as due() runs)."""
        ep = self.endpoints[i]
        due = next_send_s(ep)
        link = ep.api
        plan = None
        if hand_over and due != -math.inf and not link.signed and ep.deferred is None and \
                ep.vehicle.commander is ep._commander_seen:
            plan = ep.schedulers[link].shared_phase(FRAMED_IN_C)
        if plan is None or not self._static(i, m, ep, plan[0]):
            m.on = 0
            return due
        m.seq, m.k, m.hz = link.mav.seq, plan[2], plan[1]
        m.other_due = others = min(ep.schedulers[ep.gcs].earliest, ep.schedulers[link].earliest_except(plan[0]))
        m.on = 1
        return others

    def _static(self, i: int, m: MemberTelemetry, ep, names: tuple) -> bool:
        """The slot's frames, constants, socket and partner for `names` (written when they change);
        False when C cannot send them (no C frame for one, a partner that is not an IPv4 address)."""
        link, v = ep.api, ep.vehicle
        key = (names, link.remote, v.telemetry_constants, link.fileno(), link.mav.srcSystem, link.mav.srcComponent)
        held = self._held[i]
        if held is not None and held[0] == key:
            return held[1]
        table = fast_telemetry.table_for(names)
        ip, port = address(*link.remote) if table is not None else (0, -1)
        ok = port >= 0
        if ok:
            constants = (ctypes.c_double * len(v.telemetry_constants))(*v.telemetry_constants)
            m.kinds, m.n_kinds, m.constants = table[0].value, table[1], ctypes.addressof(constants)
            m.fd, m.sysid, m.compid, m.ip, m.port = key[3], key[4], key[5], ip, port
            self._names[i] = names
        else:
            constants = None
        self._held[i] = (key, ok, constants)      # the C array lives as long as the slot points at it
        return ok

    def pull(self, i: int, m: MemberTelemetry, slot) -> None:
        """Before Python looks at member i: what C sent since the push, into the endpoint; the streams
        are Python's again (the slot's next_due includes theirs) until the next push."""
        if not m.on:
            return
        m.on = 0
        names = self._names[i]
        slot.next_due = min(slot.next_due, m.k / m.hz)
        if not m.datagrams:
            return
        ep = self.endpoints[i]
        link = ep.api
        ep.schedulers[link].take_phase(names, m.k)
        link.mav.seq = m.seq
        c = link.counters
        c["tx_messages"] += m.sent_frames
        c["tx_errors"] += m.failed_frames
        c["tx_telemetry_datagrams_in_c"] += m.datagrams
        if "ODOMETRY" in names:
            ep.api_frame_ms = m.last_t_us // 1000
        m.sent_frames = m.failed_frames = m.datagrams = 0
