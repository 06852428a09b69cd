"""A batch member's links in the batch step's C: their telemetry streams sent (batch_telemetry.h)
and the agent link's setpoints read (vehicle_kernel.c vehicle_batch_read), with no Python call per tick.

Sending. On a tick when only ODOMETRY and HIGHRES_IMU are due, VehicleMavlink.send_due
(sitl/mav/endpoint.py) would frame them in C (sitl/native/telemetry.py) and send one datagram:
about 12 us of Python around 4 us of C and the system call, 100 times a second per vehicle; the
GCS link's ATTITUDE and GLOBAL_POSITION_INT (MINIMAL, a fleet's) or PX4 SITL's 50 Hz set (NORMAL)
cost a Snapshot and an encoder each in Python. Here each link's streams that C frames are handed
over to the member's slot, each with its own rate and phase (push, after every Python touch); the
slot's next_due becomes the instant anything else is due, so the batch raises EV_DUE only for that.

Reading. A member whose only readable socket is its agent link (VehicleMavlink.agent_link: the payload or
API link, whichever the formation agent flies through) is read in C (link_read.h, what
sitl/native/link_reader.py LinkReader.read does), the partner's setpoints straight into the fit; what
Vehicle.took_setpoints and UdpLink.heard_partner would do after each read is counted in the slot.

Before Python looks at the member again (a message for a handler, a command, its telemetry due, a
status, leaving), pull takes it all back: the streams' phase, the link's seq, the counts,
agent_frame_ms, and the setpoints' effects on the vehicle, link and endpoint. The streams are
Python's again until the next push. A member C cannot serve is as before.
"""
from __future__ import annotations

import ctypes
import math

from flightlink.native.frame_kind import address
from sitl.native import telemetry as fast_telemetry

FRAMED_IN_C = frozenset(fast_telemetry.VARIABLE)     # the streams C frames from the kernel's state
STREAMS = 8                                          # batch_telemetry.h MEMBER_STREAMS


class MemberTelemetry(ctypes.Structure):           # batch_telemetry.h's MemberTelemetry
    _c_struct_ = ("MemberTelemetry", "sitl/native/batch_telemetry.h")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("kind", ctypes.c_void_p * STREAMS), ("k", ctypes.c_int64 * STREAMS),
                ("hz", ctypes.c_double * STREAMS), ("last_t_us", ctypes.c_int64 * STREAMS),
                ("constants", ctypes.c_void_p)] + [
        (name, ctypes.c_int32) for name in ("on", "n", "fd", "seq", "sysid", "compid", "port", "stream_values")] + [
        ("ip", ctypes.c_uint32), ("pad", ctypes.c_int32), ("next", ctypes.c_double)] + [
        (name, ctypes.c_int64) for name in ("sent_frames", "failed_frames", "datagrams")]


class BatchLinks:
    """The hand-over of each batch member's links (index i: endpoints[i], the vehicle's), in the
    endpoint's batch_order: the agent link's streams in the slot's `telemetry`, the GCS link's in its
    `gcs`, the third link's (the API or the payload link, whichever the agent does not fly) in `third`."""

    def __init__(self, endpoints: list):
        self.endpoints = list(endpoints)
        n = len(self.endpoints)
        self._names: list = [[(), (), ()] for _ in range(n)]     # what member i's three slots send, while on
        self._held: list = [[None, None, None] for _ in range(n)]   # (what _static wrote a slot for, ok, C constants)

    def push(self, i: int, slot, hand_over: bool = True) -> float:
        """After Python touched member i: the streams C may send into its slots; the slot's next_due
        (when anything Python sends is due). hand_over=False: not this step (Python looks at the
        member after it and sends what is due then: once a step, as due() runs)."""
        ep = self.endpoints[i]
        due = ep.next_send_s()
        if not hand_over or due == -math.inf or ep.deferred is not None:
            slot.telemetry.on = slot.gcs.on = slot.third.on = 0
            return due
        links = ep.batch_order
        plans = [self._plan(i, which, m, ep, link)
                 for which, (m, link) in enumerate(zip((slot.telemetry, slot.gcs, slot.third), links))]
        if not any(plans):
            return due
        return min(*(ep.schedulers[link].earliest_except(names) for link, names in zip(links, plans)),
                   ep.missions.next_due())      # the mission protocol's 1 Hz and re-requests run in Python

    def _plan(self, i: int, which: int, m: MemberTelemetry, ep, link) -> tuple:
        """Link `link`'s streams C frames into slot m, each with its rate and k; their names (none
        when it may not: a signed link, no C frame, a partner that is not an IPv4 address)."""
        plan = () if link.signed else ep.schedulers[link].handed(FRAMED_IN_C)
        names = tuple(name for name, _, _ in plan)
        if not plan or not self._static(i, which, m, ep, link, names):
            m.on = 0
            return ()
        nxt = math.inf
        for j, (_, hz, k) in enumerate(plan):
            m.k[j], m.hz[j], m.last_t_us[j] = k, hz, -1
            nxt = min(nxt, k / hz)                        # Scheduler.next_due's own division
        m.seq, m.next, m.on = link.mav.seq, nxt, 1
        return names

    def _static(self, i: int, which: int, m: MemberTelemetry, ep, link, names: tuple) -> bool:
        """The slot's frames, constants, socket and partner for `names` (written when they change);
        False when C cannot send them (a partner that is not an IPv4 address)."""
        v = ep.vehicle
        key = (names, link.remote, v.telemetry_constants, link.fileno(), link.mav.srcSystem, link.mav.srcComponent)
        held = self._held[i][which]
        if held is not None and held[0] == key:
            return held[1]
        ip, port = address(*link.remote)
        ok = port >= 0 and len(names) <= STREAMS
        constants = None
        if ok:
            constants = (ctypes.c_double * len(v.telemetry_constants))(*v.telemetry_constants)
            for j, name in enumerate(names):
                m.kind[j] = ctypes.addressof(fast_telemetry.kind_for(name))
            m.n, m.constants = len(names), ctypes.addressof(constants)
            m.stream_values = int(any(map(fast_telemetry.needs_stream_values, names)))
            m.fd, m.sysid, m.compid, m.ip, m.port = key[3], key[4], key[5], ip, port
            self._names[i][which] = names
        self._held[i][which] = (key, ok, constants)   # the C array lives as long as the slot points at it
        return ok

    def read_setup(self, i: int, slot, vehicle, tick) -> None:
        """Whether member i's agent link may be read in C (LinkReader.read's test: a partner, unsigned,
        not deferred, the fit in the kernel), and the slot's socket, system id and partner for it."""
        ep = self.endpoints[i]
        link = ep.agent_link
        ok = link.peer_seen and not link.signed and ep.deferred is None and vehicle.kernel_fit() is tick
        ip, port = address(*link.remote) if ok else (0, -1)
        slot.read_ok = ok and port >= 0
        slot.read_fd, slot.read_sysid, slot.read_ip, slot.read_port = link.fileno(), vehicle.sysid, ip, port

    def pull(self, i: int, slot, tick) -> None:
        """Before Python looks at member i: what C took and sent since the push, into the vehicle and
        the endpoint; the streams are Python's again (the slot's next_due includes theirs) until
        the next push."""
        if slot.fed_frames:
            self._fed(i, slot, tick)
        ep = self.endpoints[i]
        for which, m in enumerate((slot.telemetry, slot.gcs, slot.third)):
            if not m.on:
                continue
            m.on = 0
            slot.next_due = min(slot.next_due, m.next)
            if not m.datagrams:
                continue
            link, names = ep.batch_order[which], self._names[i][which]
            ep.schedulers[link].take_ks(names, m.k)
            link.mav.seq = m.seq
            c = link.counters
            c["tx_messages"] += m.sent_frames
            c["tx_errors"] += m.failed_frames
            c["tx_telemetry_datagrams_in_c"] += m.datagrams
            if which == 0 and "ODOMETRY" in names:
                t_us = m.last_t_us[names.index("ODOMETRY")]
                if t_us >= 0:
                    ep.agent_frame_ms = t_us // 1000
            m.sent_frames = m.failed_frames = m.datagrams = 0

    def _fed(self, i: int, slot, tick) -> None:
        """fast_link.py LinkReader.read's effects of the setpoints the batch's reads took."""
        ep = self.endpoints[i]
        frames = slot.fed_frames
        ep.agent_link.heard_partner(slot.fed_datagrams, frames)
        ep.agent_link.peer_heard = slot.fed_heard_s              # when they came, not now
        ep.setpoint_read(int(slot.fed_last_ms), ep.agent_link)
        ep.vehicle.batch_fed(frames, tick, slot.last_offboard_s)
        slot.fed_datagrams = slot.fed_frames = 0
        slot.fed_last_ms = -1.0
