"""A follower in steady formation flight served in C (native/follower_cycle.h): at N = 60 the agents'
thread spent 72 % of its time in the Python interpreter (perf), around C calls and system calls
that took the rest. Here a telemetry datagram costs one C call and the Zenoh put of the state it
encoded, and a leader sample one C call for every follower it moves.

The agent stays the one that decides. It enters (`enter`) when nothing but the steady cycle can
happen: a follower in formup or fly in the world frame, its leader fresh, its offset d_i(t) at rest, its link up and
unsigned, no logs, not in lockstep. Anything else (a HEARTBEAT or any other message for Python, a
query, the leader lost, the timer's heartbeat, a sample too old) makes it `leave` first: the slot's
results are taken back into the agent's objects (core.own, last_command, the link's seq and
counters, the latencies, the costs) and Python runs its own path, as if it had run all along.
"""
from __future__ import annotations

import ctypes
import struct

from fleet.live.agent.native.telemetry import ESTIMATE_SIZE, SIGNATURES, estimate
from flightcore.control.attitude import AttitudeReference
from flightcore.laws.stt import Command
from flightlink.native.build import bind
from flightlink.native.frame_kind import address, sender

LATENCY_RING, STATE_TAIL_MAX, LEADER_SIZE, COMMAND_SIZE = 512, 800, 16, 35     # follower_cycle.h's
OFFSET_SETTLED_S = 1.0       # an offset path this long past its end is constant (minjerk.py holds each end)
_LEADER = struct.Struct(f"={LEADER_SIZE}d")
_STATE_TEXTS = struct.Struct("3B")
_ARMED, _HAS_OFFSET = 1, 2          # flightlink/wire.py's state flags


class _Slot(ctypes.Structure):      # follower_cycle.h's FollowerSlot
    _c_struct_ = ("FollowerSlot", "fleet/live/agent/native/follower_cycle.h")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [("clock", ctypes.c_void_p), ("link", ctypes.c_void_p), ("seq", ctypes.c_int32),
                ("has_cmd", ctypes.c_int32), ("has_err", ctypes.c_int32), ("has_ref", ctypes.c_int32),
                ("flags_base", ctypes.c_int32), ("tail_len", ctypes.c_int32), ("state_seq", ctypes.c_uint64),
                ("params", ctypes.c_double * 8), ("offset", ctypes.c_double * 15), ("yaw", ctypes.c_double * 3),
                ("max_thrust_n", ctypes.c_double), ("own", ctypes.c_double * ESTIMATE_SIZE),
                ("jerk", ctypes.c_double * 3), ("snap", ctypes.c_double * 3), ("e1", ctypes.c_double * 3),
                ("ref", ctypes.c_double * 3), ("tail", ctypes.c_uint8 * STATE_TAIL_MAX),
                ("new_own", ctypes.c_int32), ("commands", ctypes.c_int32), ("setpoints", ctypes.c_int32),
                ("rx", ctypes.c_int32), ("peer_seen", ctypes.c_int32), ("n_latency", ctypes.c_int32),
                ("datagrams", ctypes.c_int32),
                ("peer_ip", ctypes.c_uint32), ("peer_port", ctypes.c_int32),
                ("cmd", ctypes.c_double * COMMAND_SIZE), ("law_t", ctypes.c_double), ("latency_s", ctypes.c_double),
                ("leader_stamp", ctypes.c_double), ("latency_ms", ctypes.c_double * LATENCY_RING),
                ("cost_law_ns", ctypes.c_int64), ("cost_in_ns", ctypes.c_int64), ("cost_out_ns", ctypes.c_int64)]


def command_from(o) -> Command:
    """follower_command's out as stt_native.py's NativeStt.follow reads it."""
    return Command(o[0], AttitudeReference(o[1:4], o[4:7], o[7:10]), o[10:13], o[13:16], o[16:19], o[19:22], o[22:25])


class FastFollower:
    """One agent's slot; `active` while C serves it."""

    def __init__(self, agent, reader):
        self.agent, self.reader, self.active, self.holds = agent, reader, False, 0
        self.c = _Slot()
        self.ref = ctypes.c_void_p(ctypes.addressof(self.c))
        self._telemetry = bind(reader.lib, "follower_telemetry", SIGNATURES)
        self._msg = (ctypes.c_uint8 * (12 + 30 * 8 + STATE_TAIL_MAX))()
        self._msg_ref = ctypes.c_void_p(ctypes.addressof(self._msg))
        self.entered = self.served = 0          # how often it entered, and the events C served

    # -- in and out ------------------------------------------------------------------------------

    def eligible(self, now: float) -> bool:
        """Only the steady cycle can happen to the agent now (see the module's docstring)."""
        agent = self.agent
        core, link = agent.core, agent.link
        if self.holds or core.role != "follower" or core.phase not in ("formup", "fly") or core.own is None:
            return False
        if not core.in_c:                     # the heading frame: d = Rz(psi_l) d_h is Python's (core.py)
            return False
        if not core.leader_fresh(now) or link.peer is None or address(*link.peer)[1] < 0:
            return False
        path = core.offset_path
        return path is None or path.t0 + path.duration + OFFSET_SETTLED_S < min(now, core.own.stamp_unix_s)

    def enter(self, now: float) -> None:
        """Hand the agent to C if it is eligible: the slot gets what C reads."""
        if self.active or not self.eligible(now):
            return
        agent = self.agent
        core, link, s = agent.core, agent.link, self.c
        texts = [x.encode() for x in (agent.vid, link.mode, core.role)]
        if max(map(len, texts)) > 255:            # names no VehicleState holds: Python's path raises on them
            return
        sender_ = link._setpoints
        if link.peer != sender_._peer:            # where SetpointSender.send would point the link
            sender_.c.peer_ip, sender_.c.peer_port = address(*link.peer)
            sender_._peer = link.peer
        own, cmd = core.own, core.last_command
        s.clock, s.link = ctypes.addressof(link.telemetry_clock.c), ctypes.addressof(sender_.c)
        s.seq, s.state_seq = link.mav.seq, agent.seq
        s.params[:] = core.native_params
        s.offset[:] = [v for vec in core.current_offset(core.vehicle_now(now)) for v in vec]
        s.yaw[:] = (core.yaw_rad, 0.0, 0.0)
        s.max_thrust_n = agent.max_thrust_n
        s.own[:] = (own.stamp_unix_s, own.sim_time_s, *own.chi, *own.acc, *own.rates_flu, own.rx_unix_s)
        s.has_cmd = cmd is not None
        if cmd is not None:
            s.jerk[:], s.snap[:] = cmd.jerk_cmd, cmd.snap_cmd
        s.has_err = core.last_error_m is not None
        if s.has_err:
            s.e1[:] = core.last_error_m
        s.has_ref = core.last_reference_pos is not None
        if s.has_ref:
            s.ref[:] = core.last_reference_pos
        tail = _STATE_TEXTS.pack(*map(len, texts)) + b"".join(texts)
        s.tail[:len(tail)], s.tail_len = tail, len(tail)
        s.flags_base = (_ARMED if link.armed else 0) | _HAS_OFFSET
        s.new_own = s.commands = s.setpoints = s.rx = s.peer_seen = s.n_latency = 0
        s.cost_law_ns = s.cost_in_ns = s.cost_out_ns = 0
        self.active = True
        self.entered += 1

    def leave(self) -> None:
        """Take the slot's results back into the agent: from here Python serves it."""
        if not self.active:
            return
        self.active = False
        agent, s = self.agent, self.c
        core, link = agent.core, agent.link
        if s.new_own:
            core.own = estimate(tuple(s.own))
        if s.commands:
            o = tuple(s.cmd)
            core.last_command = cmd = command_from(o)
            core.last_frd = (o[28:32], o[32:35])
            core.last_reference_pos, core.last_error_m = o[25:28], cmd.e1
            core.law_states[core.law_name], core.law_t = None, s.law_t
            core.last_latency_s, core.last_leader_stamp = s.latency_s, s.leader_stamp
        for ms in s.latency_ms[:s.n_latency]:
            agent.latencies_ms.append(ms)
        link.mav.seq = s.seq
        link.counters["setpoints"] += s.setpoints
        link.counters["rx"] += s.rx
        if s.peer_seen:
            link.peer = link._setpoints._peer = sender(s.peer_ip, s.peer_port)
        agent.seq = s.state_seq
        agent.cost_ns[0] += s.cost_law_ns
        agent.cost_ns[1] += s.cost_in_ns
        agent.cost_ns[2] += s.cost_out_ns

    # -- the steady cycle ------------------------------------------------------------------------

    def telemetry(self, now: float) -> bool:
        """Agent.on_telemetry's steady case; False when Python must go on: the agent has left, the
        handled datagrams' estimate is core.own, and the rest waits in the reader (`rest`)."""
        r = self.reader
        n = self._telemetry(self.ref, r._recv_ref, r._table_ref, r._recv_rows_ref, ctypes.c_double(now), r._est,
                            self._msg_ref)
        if n < 0:
            self.leave()
            return False
        self.served += 1
        if n:
            self.agent.publish_bytes(ctypes.string_at(self._msg_ref, n))
        return True

    def rest(self) -> list:
        """The datagrams the last `telemetry` left to Python, in order, as TelemetryReader.receive gives them."""
        return self.reader._datagrams(self.agent.link.telemetry_clock.c.handled, self.c.datagrams)


class FollowerBatch:
    """The setpoints of every follower a leader sample moves, in one C call (follower_commands)."""

    def __init__(self, reader):
        self._fn = bind(reader.lib, "follower_commands", SIGNATURES)
        self._size = 0
        self._grow(64)

    def _grow(self, n: int) -> None:
        self._size = n
        self._slots = (ctypes.c_void_p * n)()
        self._which = (ctypes.c_int32 * n)()
        self._codes = (ctypes.c_int32 * n)()
        self._leaders = (ctypes.c_double * (LEADER_SIZE * n))()

    def serve(self, agents: list, now: float) -> list:
        """Send the setpoint of each agent (all FastFollowers inside, each with a fresh leader sample);
        returns those Python must serve (follower_command_one's code 1), already left to it."""
        n = len(agents)
        if n > self._size:
            self._grow(2 * n)
        slots, which, leaders, index = self._slots, self._which, self._leaders, {}
        for i, agent in enumerate(agents):
            ls = agent.core.leader_state
            j = index.get(id(ls))
            if j is None:
                j = index[id(ls)] = len(index)
                _LEADER.pack_into(leaders, 8 * LEADER_SIZE * j, *ls.pos_enu_m, *ls.vel_enu_m_s, *ls.acc_enu_m_s2,
                                  *ls.jerk_enu_m_s3, *ls.snap_enu_m_s4, ls.stamp_unix_s)
            slots[i] = agent.fast.ref.value
            which[i] = j
        left = self._fn(slots, leaders, which, n, ctypes.c_double(now), self._codes)
        for agent in agents:
            agent.fast.served += 1
        if not left:
            return []
        out = [agent for i, agent in enumerate(agents) if self._codes[i]]
        for agent in out:
            agent.fast.served -= 1
            agent.fast.leave()
        return out

