"""Every control request, defined once: the manager's requests to an agent (`fleet/<vid>/agent`) and
the operator's to the manager (`fleet/<vid>/offset`, `fleet/formation`); replies: flightlink/replies.py.

One validation and one set of limits, shared by `gcs` (before anything is sent), the manager and the
agents (when a request arrives): each request is a frozen dataclass that checks itself when built, and
`decode_*` builds one from a wire object or raises RequestError naming the field. On the wire: a JSON
object with "op" and the schema version of flightlink/wire.py; units in the field names. Contextual
checks (an offset's distance to the other slots, a point's to the leader) stay with whoever knows the
context (fleet/planning/formation.py, the operator desk).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from flightcore.heading_track import BANDWIDTH_RAD_S, HeadingParams
from flightcore.paramspec import specs
from flightlink.request_fields import RequestError, finite, number, request_wire, vector, vehicle

# -- the limits, once ------------------------------------------------------------------------------
MAX_OFFSET_M = 1000.0            # any component of an offset or a lift (a scenario's max_offset_m is tighter)
MAX_TRANSITION_S = 600.0         # an offset's minimum-jerk transition
TAKEOFF_ALTITUDE_M = (0.5, 500.0)
MAX_MISSION_S = 86400.0
MAX_RADIUS_M = 1000.0
MAX_PERIOD_S = 3600.0
MAX_CLIMB_RATE_M_S = 10.0
MAX_POINT_M = 1e5                # a hover / goto point, from the origin
MAX_BLEND_S = 60.0               # old -> new leader reference
MAX_YAW_RATE_RAD_S = 2 * math.pi  # a leader's turning yaw reference (a turn a second)
DEFAULT_BLEND_S = 3.0
MAX_SPACING_M = 100.0
DEFAULT_SPACING_M = 1.5          # presets, and the grid that seats followers beyond a scenario's offsets
MAX_TEXT = 200                   # a STATUSTEXT request (the vehicle sends the first 50 characters)
PRESETS = ("line", "wedge", "triangle", "square", "circle")
FRAMES = ("world", "heading")    # a formation's frame: d_i in ENU, or in FLU turned by the leader's yaw
HEADING_W = next((s.lo, s.hi) for s in specs(HeadingParams) if s.name == "heading_bandwidth_rad_s")
TRAJECTORY_KINDS = ("circle", "hover", "goto")


# -- the leader's trajectory, as the operator changes it --------------------------------------------

@dataclass(frozen=True)
class TrajectoryChange:
    """A circle through where the leader is, a hover (there, or at a point) or a goto."""

    kind: str
    radius_m: float | None = None
    period_s: float | None = None
    climb_rate_m_s: float = 0.0
    clockwise: bool = False
    point_enu_m: tuple | None = None

    def __post_init__(self):
        if self.kind not in TRAJECTORY_KINDS:
            raise RequestError(f"trajectory: expected kind {', '.join(TRAJECTORY_KINDS)}, got {str(self.kind)[:20]!r}")
        if self.kind == "circle":
            object.__setattr__(self, "radius_m", number(self.radius_m, "radius", 0.0, MAX_RADIUS_M))
            object.__setattr__(self, "period_s", number(self.period_s, "period", 0.0, MAX_PERIOD_S))
            object.__setattr__(self, "climb_rate_m_s", finite(self.climb_rate_m_s, "climb rate", MAX_CLIMB_RATE_M_S))
            if not isinstance(self.clockwise, bool):
                raise RequestError("clockwise: expected true or false")
        elif self.kind == "goto" or self.point_enu_m is not None:
            object.__setattr__(self, "point_enu_m", vector(self.point_enu_m, "point", MAX_POINT_M))

    @classmethod
    def from_wire(cls, kind, params) -> "TrajectoryChange":
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise RequestError("params: expected an object")
        if kind == "circle":
            return cls("circle", params.get("radius"), params.get("period"), params.get("climb_rate", 0.0),
                       params.get("clockwise", False))
        return cls(kind, point_enu_m=params.get("point"))

    def params(self) -> dict:
        """The wire's `params` object (what the agent's trajectory code reads)."""
        if self.kind == "circle":
            return {"radius": self.radius_m, "period": self.period_s, "climb_rate": self.climb_rate_m_s,
                    **({"clockwise": True} if self.clockwise else {})}
        return {"point": None if self.point_enu_m is None else list(self.point_enu_m)}


# -- the manager's requests to an agent (fleet/<vid>/agent) -----------------------------------------

@dataclass(frozen=True)
class Status:
    OP: ClassVar[str] = "status"


@dataclass(frozen=True)
class Reset:
    """Its vehicle restarted: forget the flight, keep the role."""
    OP: ClassVar[str] = "reset"


@dataclass(frozen=True)
class Formup:
    OP: ClassVar[str] = "formup"


@dataclass(frozen=True)
class Fly:
    OP: ClassVar[str] = "fly"


@dataclass(frozen=True)
class Hold:
    OP: ClassVar[str] = "hold"


@dataclass(frozen=True)
class Resume:
    OP: ClassVar[str] = "resume"


@dataclass(frozen=True)
class Land:
    OP: ClassVar[str] = "land"


@dataclass(frozen=True)
class Release:
    """The leader's vehicle to its operator (`fleet up --leader external`): Hold, no more setpoints."""
    OP: ClassVar[str] = "release"


@dataclass(frozen=True)
class ConfigureLeader:
    """Fly `trajectory` (a [trajectory] table) for duration_s, lifted by lift_m, yaw_rad turning at yaw_rate_rad_s."""
    OP: ClassVar[str] = "configure"
    trajectory: dict
    duration_s: float
    lift_m: tuple = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0    # absent from older managers' requests: a fixed yaw

    def __post_init__(self):
        if not isinstance(self.trajectory, dict):
            raise RequestError("trajectory: expected a table")
        object.__setattr__(self, "duration_s", number(self.duration_s, "duration_s", 0.0, MAX_MISSION_S))
        object.__setattr__(self, "lift_m", vector(self.lift_m, "lift_m", MAX_OFFSET_M))
        object.__setattr__(self, "yaw_rad", finite(self.yaw_rad, "yaw_rad"))
        object.__setattr__(self, "yaw_rate_rad_s", finite(self.yaw_rate_rad_s, "yaw_rate_rad_s", MAX_YAW_RATE_RAD_S))

    def wire(self) -> dict:
        """A fixed yaw is left off the wire: the request agents have always read."""
        out = {"role": "leader", **request_wire(self)}
        if self.yaw_rate_rad_s == 0.0:
            del out["yaw_rate_rad_s"]
        return out


@dataclass(frozen=True)
class ConfigureFollower:
    """Follow `leader` at offset_m (p = p_leader - d), d (and later SetOffsets) in `frame` (FRAMES),
    a heading frame's heading tracked at heading_bandwidth_rad_s (flightcore/heading_track.py)."""
    OP: ClassVar[str] = "configure"
    leader: str
    offset_m: tuple
    yaw_rad: float = 0.0
    frame: str = "world"           # absent from older managers' requests: the world frame
    heading_bandwidth_rad_s: float = BANDWIDTH_RAD_S

    def __post_init__(self):
        vehicle(self.leader, "leader")
        object.__setattr__(self, "offset_m", vector(self.offset_m, "offset_m", MAX_OFFSET_M))
        object.__setattr__(self, "yaw_rad", finite(self.yaw_rad, "yaw_rad"))
        if not isinstance(self.frame, str) or self.frame not in FRAMES:
            raise RequestError(f"frame: expected {' or '.join(FRAMES)}")
        object.__setattr__(self, "heading_bandwidth_rad_s", number(
            self.heading_bandwidth_rad_s, "heading_bandwidth_rad_s", *HEADING_W, lo_open=False))

    def wire(self) -> dict:
        """The world frame (and its unused w) is left off the wire: the request agents have always read."""
        out = {"role": "follower", **request_wire(self)}
        if self.frame == "world":
            del out["frame"], out["heading_bandwidth_rad_s"]
        return out


@dataclass(frozen=True)
class Takeoff:
    """Arm and climb to altitude_m above home (PX4's NAV_TAKEOFF)."""
    OP: ClassVar[str] = "takeoff"
    # the agent may first wait for its vehicle's home (over px4-zenoh two 0.5-Hz periods, 4 s), then
    # for two ACKs (arm, takeoff: 2 s each): the caller waits for all of it
    REPLY_S: ClassVar[float] = 10.0
    altitude_m: float

    def __post_init__(self):
        object.__setattr__(self, "altitude_m", number(self.altitude_m, "altitude_m", *TAKEOFF_ALTITUDE_M,
                                                       lo_open=False))


@dataclass(frozen=True)
class SetOffset:
    """A follower's new offset, reached by a minimum-jerk move (default duration from the distance)."""
    OP: ClassVar[str] = "offset"
    offset_m: tuple
    duration_s: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "offset_m", vector(self.offset_m, "offset_m", MAX_OFFSET_M))
        if self.duration_s is not None:
            object.__setattr__(self, "duration_s", number(self.duration_s, "duration_s", 0.0, MAX_TRANSITION_S))


@dataclass(frozen=True)
class StatusText:
    """A STATUSTEXT the vehicle forwards to its ground station."""
    OP: ClassVar[str] = "statustext"
    text: str
    severity: int = 4

    def __post_init__(self):
        if not isinstance(self.text, str) or len(self.text) > MAX_TEXT:
            raise RequestError(f"text: expected a string of at most {MAX_TEXT} characters")
        if isinstance(self.severity, bool) or self.severity not in range(8):
            raise RequestError("severity: expected 0..7 (MAV_SEVERITY)")
        object.__setattr__(self, "severity", int(self.severity))


@dataclass(frozen=True)
class ChangeTrajectory:
    """The leader's new reference, blended in over blend_s."""
    OP: ClassVar[str] = "trajectory"
    change: TrajectoryChange
    blend_s: float = DEFAULT_BLEND_S

    def __post_init__(self):
        object.__setattr__(self, "blend_s", number(self.blend_s, "blend_s", 0.0, MAX_BLEND_S))

    def wire(self) -> dict:
        return {"op": self.OP, "kind": self.change.kind, "params": self.change.params(), "blend_s": self.blend_s}


@dataclass(frozen=True)
class Metrics:
    """A benchmark's look at an agent (`fleet bench live`): its counters and CPU parts, and the
    leader-to-setpoint latencies it logged after the first `latencies_since` (a count it answered
    before; None: none of them), a page at a time (the reply's latencies_next is the next page's)."""
    OP: ClassVar[str] = "metrics"
    latencies_since: int | None = None

    def __post_init__(self):
        n = self.latencies_since
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 0):
            raise RequestError("latencies_since: expected a count (an integer >= 0) or null")


AgentRequest = (Status | Reset | Formup | Fly | Hold | Resume | Land | Release | ConfigureLeader | ConfigureFollower | Takeoff
                | SetOffset | StatusText | ChangeTrajectory | Metrics)
_SIMPLE = {c.OP: c for c in (Status, Reset, Formup, Fly, Hold, Resume, Land, Release)}


def decode_agent_request(d: dict) -> AgentRequest:
    op = d.get("op")
    if not isinstance(op, str):
        raise RequestError("op: expected a string")
    if op in _SIMPLE:
        return _SIMPLE[op]()
    try:
        if op == "configure":
            if d.get("role") == "leader":
                return ConfigureLeader(d.get("trajectory"), d.get("duration_s"), d.get("lift_m", (0.0, 0.0, 0.0)),
                                       d.get("yaw_rad", 0.0), d.get("yaw_rate_rad_s", 0.0))
            if d.get("role") == "follower":
                return ConfigureFollower(d.get("leader"), d.get("offset_m"), d.get("yaw_rad", 0.0),
                                         d.get("frame", "world"), d.get("heading_bandwidth_rad_s", BANDWIDTH_RAD_S))
            raise RequestError("role: expected leader or follower")
        if op == "takeoff":
            return Takeoff(d.get("altitude_m"))
        if op == "offset":
            return SetOffset(d.get("offset_m"), d.get("duration_s"))
        if op == "statustext":
            return StatusText(d.get("text"), d.get("severity", 4))
        if op == "metrics":
            return Metrics(d.get("latencies_since"))
        if op == "trajectory":
            return ChangeTrajectory(TrajectoryChange.from_wire(d.get("kind"), d.get("params")),
                                    d.get("blend_s", DEFAULT_BLEND_S))
    except TypeError as exc:                 # an unhashable or otherwise absurd value
        raise RequestError(f"{op}: {exc}") from None
    raise RequestError(f"unknown op {op[:40]!r}")


def agent_wire(req: AgentRequest) -> dict:
    return req.wire() if hasattr(req, "wire") else request_wire(req)


# -- the operator's requests to the manager ---------------------------------------------------------

@dataclass(frozen=True)
class OffsetGet:                          # fleet/<vid>/offset
    OP: ClassVar[str] = "get"


@dataclass(frozen=True)
class OffsetSet:                          # fleet/<vid>/offset
    OP: ClassVar[str] = "set"
    offset_m: tuple
    duration_s: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "offset_m", vector(self.offset_m, "offset", MAX_OFFSET_M))
        if self.duration_s is not None:
            object.__setattr__(self, "duration_s", number(self.duration_s, "duration", 0.0, MAX_TRANSITION_S))


@dataclass(frozen=True)
class FormationShow:                      # fleet/formation
    OP: ClassVar[str] = "show"


@dataclass(frozen=True)
class SetLeader:                          # fleet/formation
    OP: ClassVar[str] = "leader"
    vehicle: str

    def __post_init__(self):
        vehicle(self.vehicle, "leader")


@dataclass(frozen=True)
class Preset:                             # fleet/formation
    OP: ClassVar[str] = "preset"
    name: str
    spacing_m: float = DEFAULT_SPACING_M

    def __post_init__(self):
        if self.name not in PRESETS:
            raise RequestError(f"unknown preset {str(self.name)[:20]!r} (known: {', '.join(PRESETS)})")
        object.__setattr__(self, "spacing_m", number(self.spacing_m, "spacing", 0.0, MAX_SPACING_M))


@dataclass(frozen=True)
class LeaderTrajectory:                   # fleet/formation
    OP: ClassVar[str] = "trajectory"
    change: TrajectoryChange

    def wire(self) -> dict:
        return {"op": self.OP, "kind": self.change.kind, "params": self.change.params()}


def decode_offset_request(d: dict) -> OffsetGet | OffsetSet:
    op = d.get("op", "get")
    if op == "get":
        return OffsetGet()
    if op == "set":
        return OffsetSet(d.get("offset_m"), d.get("duration_s"))
    raise RequestError(f"unknown op {str(op)[:40]!r}")


def decode_formation_request(d: dict) -> FormationShow | SetLeader | Preset | LeaderTrajectory:
    op = d.get("op", "show")
    if op == "show":
        return FormationShow()
    if op == "leader":
        return SetLeader(d.get("vehicle"))
    if op == "preset":
        return Preset(d.get("name"), d.get("spacing_m", DEFAULT_SPACING_M))
    if op == "trajectory":
        return LeaderTrajectory(TrajectoryChange.from_wire(d.get("kind"), d.get("params")))
    raise RequestError(f"unknown op {str(op)[:40]!r}")


def operator_wire(req) -> dict:
    return req.wire() if hasattr(req, "wire") else request_wire(req)
