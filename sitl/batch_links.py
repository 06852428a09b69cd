"""A batch member's API link in the batch step's C: its 100 Hz telemetry sent (batch_telemetry.h)
and its setpoints read (vehicle_kernel.c vehicle_batch_read), with no Python call per tick.

Sending. On a tick when only ODOMETRY and HIGHRES_IMU are due, VehicleMavlink.send_due
(sitl/mav/endpoint.py) would frame them in C (sitl/mav/fast_telemetry.py) and send one datagram:
about 12 us of Python around 4 us of C and the system call, 100 times a second per vehicle. Here
the API link's streams that C frames are handed over to the member's slot while they share one
rate and phase (push, after every Python touch); the slot's next_due becomes the instant anything
else is due, so the batch raises EV_DUE only for that.

Reading. A member whose only readable socket is its API link is read in C (link_read.h, what
sitl/mav/fast_link.py LinkReader.read does), the partner's setpoints straight into the fit; what
Vehicle.took_setpoints and UdpLink.heard_partner would do after each read is counted in the slot.

Before Python looks at the member again (a message for a handler, a command, its telemetry due, a
status, leaving), pull takes it all back: the streams' phase, the link's seq, the counts,
api_frame_ms, and the setpoints' effects on the vehicle, link and endpoint. The streams are
Python's again until the next push. A member C cannot serve is as before.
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


class BatchLinks:
    """The hand-over of each batch member's API link (index i: endpoints[i], the vehicle's)."""

    def __init__(self, endpoints: list):
        self.endpoints = list(endpoints)
        self._names: list = [None] * len(self.endpoints)     # what member i's slot sends, while on
        self._held: list = [None] * len(self.endpoints)      # (what _static wrote it for, ok, C constants)

    def push(self, i: int, m: MemberTelemetry, hand_over: bool = True) -> float:
        """After Python touched member i: its streams into the slot if C may send them; the slot's
        next_due (when anything Python sends is due). hand_over=False: not this step (Python
        looks at the member after it and sends what is due then: once a step, as due() runs)."""
        ep = self.endpoints[i]
        due = ep.next_send_s()
        link = ep.api
        plan = None
        if hand_over and due != -math.inf and not link.signed and ep.deferred is None:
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

    def read_setup(self, i: int, slot, vehicle, tick) -> None:
        """Whether member i's API link may be read in C (LinkReader.read's test: a partner, unsigned,
        not deferred, the fit in the kernel), and the slot's socket, system id and partner for it."""
        ep = self.endpoints[i]
        link = ep.api
        ok = link.peer_seen and not link.signed and ep.deferred is None and vehicle.kernel_fit() is tick
        ip, port = address(*link.remote) if ok else (0, -1)
        slot.read_ok = ok and port >= 0
        slot.read_fd, slot.read_sysid, slot.read_ip, slot.read_port = link.fileno(), vehicle.sysid, ip, port

    def pull(self, i: int, m: MemberTelemetry, slot, tick) -> None:
        """Before Python looks at member i: what C took and sent since the push, into the vehicle and
        the endpoint; the streams are Python's again (the slot's next_due includes theirs) until
        the next push."""
        if slot.fed_frames:
            self._fed(i, slot, tick)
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

    def _fed(self, i: int, slot, tick) -> None:
        """fast_link.py LinkReader.read's effects of the setpoints the batch's reads took."""
        ep = self.endpoints[i]
        frames = slot.fed_frames
        ep.api.heard_partner(slot.fed_datagrams, frames)
        ep.api.peer_heard = slot.fed_heard_s              # when they came, not now
        ep.last_setpoint_ms = max(ep.last_setpoint_ms, int(slot.fed_last_ms))
        ep.vehicle.batch_fed(frames, tick, slot.last_offboard_s)
        slot.fed_datagrams = slot.fed_frames = 0
        slot.fed_last_ms = -1.0
