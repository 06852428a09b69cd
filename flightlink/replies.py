"""Every control reply, defined once (the requests are in flightlink/requests.py). On the wire a
reply is a JSON object with the schema version of flightlink/wire.py; `ok` says whether the request
was carried out and `error` why not, in one line. Units are in the field names."""
from __future__ import annotations

from typing import TypedDict


class AgentReply(TypedDict, total=False):
    """An agent's answer to any request: ok, and why not; an offset's transition time."""
    ok: bool
    error: str | None
    duration_s: float | None      # SetOffset: how long the minimum-jerk move takes


class AgentStatusReply(AgentReply, total=False):
    """An agent's answer to Status."""
    vehicle: str
    connected: bool
    armed: bool | None
    mode: str | None              # PX4's name: OFFBOARD, AUTO.LOITER, ...
    phase: str                    # idle, takeoff, formup, fly, hold
    role: str | None              # leader, follower
    leader: str | None
    pos_enu_m: list | None
    sim_time_s: float | None
    telemetry_age_s: float | None
    offset_m: list | None         # d(t) now (followers)
    formation_error_m: float | None
    setpoints: int
    bad_payloads: int
    failures: int
    events: list
    clock_ready: bool             # lockstep: linked to its vehicle (streams set, parameters read), ready for the clock
    link: str                     # its link to the vehicle: "mavlink" or "px4-zenoh" (`fleet up --link`)
    link_counters: dict           # that link's: rx, bad (dropped undecoded), refused, setpoints, ...
    lockstep: dict | None         # lockstep: the frames it has not answered, the leader states it holds


class AgentMetricsReply(AgentReply, total=False):
    """An agent's answer to Metrics: what `fleet bench live` reads at each end of its window."""
    vehicle: str
    role: str | None
    pid: int                      # the process it runs in (agents of one process share leader_decode_ns)
    now_s: float                  # its clock when it answered (wall time; lockstep: the frame it answered last)
    setpoints: int
    latency_count: int            # latencies logged so far
    latencies_ms: list            # those after Metrics.latencies_since, at most a page (runner.LATENCY_PAGE)
    latencies_next: int           # the count after the last one given: the next page's latencies_since
    cost_ns: dict                 # its CPU parts, perf-counter ns (runner.AGENT_COST_KEYS)
    leader_decode_ns: int         # its process's leader-state decoding (LeaderFeeds), ns
    engine: str                   # what its law runs: "c" or "python"


class MoveReply(TypedDict, total=False):
    """The manager's answer to OffsetSet or Preset: the offsets accepted and their transition times."""
    ok: bool
    error: str | None
    vehicle: str                  # one follower moved
    offset_m: list
    duration_s: float | None
    vehicles: dict                # several moved (a preset): vehicle -> {"offset_m", "duration_s"}


class OffsetReply(TypedDict, total=False):
    """The manager's answer to OffsetGet."""
    ok: bool
    error: str | None
    vehicle: str
    offset_m: list                # the slot d_i, in `frame`
    current_m: list               # d(t) now (during a transition, on its way to the slot)
    frame: str                    # the formation's: "world" (ENU) or "heading" (FLU about the leader's yaw)


class FormationReply(TypedDict, total=False):
    """The manager's answer to FormationShow."""
    ok: bool
    error: str | None
    leader: str
    offsets: dict                 # follower -> d_i, m, in `frame`
    trajectory: dict
    min_separation_m: float
    max_offset_m: float
    phase: str
    frame: str                    # the formation's: "world" (ENU) or "heading" (FLU about the leader's yaw)


class LeaderReply(TypedDict, total=False):
    """The manager's answer to SetLeader: the new leader and every follower's new offset."""
    ok: bool
    error: str | None
    leader: str
    offsets: dict
