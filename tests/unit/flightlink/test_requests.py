"""Control requests (flightlink/requests.py): one definition, one validation, the same limits for
`gcs`, the manager and the agents."""
import math

import pytest

from flightlink import requests as rq
from flightlink.wire import decode_json_object, encode_json

LEADER_TABLE = {"kind": "ascending_circle", "radius_m": 2.0, "period_s": 10.0}

AGENT_REQUESTS = [
    rq.Status(), rq.Reset(), rq.Formup(), rq.Fly(), rq.Hold(), rq.Resume(), rq.Land(),
    rq.ConfigureLeader(LEADER_TABLE, 20.0, (0.0, 0.0, 2.0), 0.5),
    rq.ConfigureLeader(LEADER_TABLE, 20.0, (0.0, 0.0, 2.0), 0.5, -0.6),
    rq.ConfigureFollower("uav0", (1.0, 1.0, 0.4), 0.0),
    rq.ConfigureFollower("uav0", (1.0, 1.0, 0.4), 0.5, "heading"),
    rq.ConfigureFollower("uav0", (1.0, 1.0, 0.4), 0.5, "heading", 4.0),
    rq.Takeoff(2.4), rq.SetOffset((1.0, -1.0, 0.2), 3.0), rq.SetOffset((1.0, -1.0, 0.2)),
    rq.StatusText("Separation: uav2 0.42 m", 2),
    rq.ChangeTrajectory(rq.TrajectoryChange("circle", 3.0, 12.0, 0.1)),
    rq.ChangeTrajectory(rq.TrajectoryChange("hover"), 1.5),
    rq.ChangeTrajectory(rq.TrajectoryChange("goto", point_enu_m=(1.0, 2.0, 3.0))),
]


@pytest.mark.parametrize("req", AGENT_REQUESTS, ids=lambda r: type(r).__name__)
def test_every_agent_request_survives_the_wire(req):
    """GIVEN a typed request WHEN it is encoded as the manager sends it and decoded as the agent
    reads it THEN the agent has the same request."""
    wire = decode_json_object(encode_json(rq.agent_wire(req)))
    assert wire["op"] == req.OP
    assert rq.decode_agent_request(wire) == req


def test_the_wire_shape_is_what_agents_have_always_read():
    assert rq.agent_wire(rq.ConfigureFollower("uav0", (1.0, 1.0, 0.4))) == {
        "op": "configure", "role": "follower", "leader": "uav0", "offset_m": [1.0, 1.0, 0.4], "yaw_rad": 0.0}
    assert rq.agent_wire(rq.ConfigureFollower("uav0", (1.0, 1.0, 0.4), 0.0, "heading"))["frame"] == "heading"
    assert "heading_bandwidth_rad_s" not in rq.agent_wire(rq.ConfigureFollower("uav0", (1.0, 1.0, 0.4), 0.0, "world", 4.0))
    assert "yaw_rate_rad_s" not in rq.agent_wire(rq.ConfigureLeader(LEADER_TABLE, 20.0))
    assert rq.agent_wire(rq.ConfigureLeader(LEADER_TABLE, 20.0, yaw_rate_rad_s=0.3))["yaw_rate_rad_s"] == 0.3
    assert rq.decode_agent_request({"op": "configure", "role": "follower", "leader": "uav0",
                                    "offset_m": [1, 1, 0]}).frame == "world"      # an older manager's request
    assert rq.agent_wire(rq.ChangeTrajectory(rq.TrajectoryChange("circle", 2.0, 10.0))) == {
        "op": "trajectory", "kind": "circle", "params": {"radius": 2.0, "period": 10.0, "climb_rate": 0.0},
        "blend_s": 3.0}
    assert rq.operator_wire(rq.OffsetSet((1.0, 0.0, 0.0), 2.0)) == {"op": "set", "offset_m": [1.0, 0.0, 0.0],
                                                                     "duration_s": 2.0}


BAD_AGENT = [
    ({"op": 5}, "op: expected a string"),
    ({"op": "dance"}, "unknown op 'dance'"),
    ({"op": "configure", "role": "pilot"}, "role: expected leader or follower"),
    ({"op": "configure", "role": "follower", "leader": "bob", "offset_m": [1, 1, 0]}, "leader: expected a vehicle id"),
    ({"op": "configure", "role": "follower", "leader": "uav0", "offset_m": [1, 1]}, "offset_m: expected three"),
    ({"op": "configure", "role": "follower", "leader": "uav0", "offset_m": [1e4, 0, 0]}, "within +-1000"),
    ({"op": "configure", "role": "follower", "leader": "uav0", "offset_m": [1, 1, 0], "frame": "body"},
     "frame: expected world or heading"),
    ({"op": "configure", "role": "follower", "leader": "uav0", "offset_m": [1, 1, 0], "frame": ["world"]},
     "frame: expected world or heading"),
    ({"op": "configure", "role": "follower", "leader": "uav0", "offset_m": [1, 1, 0], "frame": "heading",
      "heading_bandwidth_rad_s": 40.0}, "heading_bandwidth_rad_s: expected a number in [1, 30]"),
    ({"op": "configure", "role": "leader", "trajectory": [], "duration_s": 1}, "trajectory: expected a table"),
    ({"op": "configure", "role": "leader", "trajectory": {}, "duration_s": 0}, "duration_s: expected a number in (0"),
    ({"op": "configure", "role": "leader", "trajectory": {}, "duration_s": 5, "yaw_rad": "x"}, "yaw_rad"),
    ({"op": "configure", "role": "leader", "trajectory": {}, "duration_s": 5, "yaw_rate_rad_s": 7},
     "yaw_rate_rad_s: expected a finite number within +-6.28319"),
    ({"op": "takeoff", "altitude_m": 0.4}, "altitude_m: expected a number in [0.5, 500]"),
    ({"op": "takeoff", "altitude_m": True}, "altitude_m"),
    ({"op": "offset", "offset_m": [0, 0, math.nan]}, "offset_m"),
    ({"op": "offset", "offset_m": [0, 0, 0], "duration_s": 601}, "duration_s: expected a number in (0, 600]"),
    ({"op": "statustext", "text": "x" * 201}, "text: expected a string of at most 200"),
    ({"op": "statustext", "text": "hi", "severity": 9}, "severity: expected 0..7"),
    ({"op": "trajectory", "kind": "spiral", "params": {}}, "trajectory: expected kind circle, hover, goto"),
    ({"op": "trajectory", "kind": "circle", "params": {"radius": 0, "period": 10}}, "radius: expected a number"),
    ({"op": "trajectory", "kind": "circle", "params": {"radius": 1, "period": 10, "climb_rate": 11}},
     "climb rate: expected a finite number within +-10"),
    ({"op": "trajectory", "kind": "circle", "params": []}, "params: expected an object"),
    ({"op": "trajectory", "kind": "goto", "params": {}}, "point: expected three finite numbers"),
    ({"op": "trajectory", "kind": "goto", "params": {"point": [0, 0, 2e5]}}, "point"),
    ({"op": "trajectory", "kind": "hover", "params": {}, "blend_s": 0}, "blend_s: expected a number in (0, 60]"),
]


@pytest.mark.parametrize("wire,why", BAD_AGENT, ids=[w[1][:30] for w in BAD_AGENT])
def test_a_malformed_agent_request_is_refused_naming_the_field(wire, why):
    with pytest.raises(rq.RequestError) as exc:
        rq.decode_agent_request(wire)
    assert why in str(exc.value)


def test_operator_requests_decode_and_refuse_with_the_same_limits():
    assert rq.decode_offset_request({}) == rq.OffsetGet()
    assert rq.decode_offset_request({"op": "set", "offset_m": [1, 2, 0.5]}) == rq.OffsetSet((1.0, 2.0, 0.5))
    assert rq.decode_formation_request({}) == rq.FormationShow()
    assert rq.decode_formation_request({"op": "preset", "name": "wedge"}) == rq.Preset("wedge", 1.5)
    assert rq.decode_formation_request({"op": "leader", "vehicle": "uav3"}) == rq.SetLeader("uav3")
    traj = rq.decode_formation_request({"op": "trajectory", "kind": "goto", "params": {"point": [1, 2, 3]}})
    assert traj == rq.LeaderTrajectory(rq.TrajectoryChange("goto", point_enu_m=(1.0, 2.0, 3.0)))
    for wire, why in [({"op": "set", "offset_m": [1, 2]}, "offset: expected three"),
                      ({"op": "set", "offset_m": [1, 2, 3], "duration_s": 0}, "duration: expected a number in (0, 600]"),
                      ({"op": "move"}, "unknown op 'move'")]:
        with pytest.raises(rq.RequestError, match=why.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
            rq.decode_offset_request(wire)
    for wire, why in [({"op": "preset", "name": "blob"}, "unknown preset 'blob'"),
                      ({"op": "preset", "name": "line", "spacing_m": 101}, "spacing: expected a number in (0, 100]"),
                      ({"op": "leader", "vehicle": 3}, "leader: expected a vehicle id"),
                      ({"op": "trajectory", "kind": "circle", "params": {"radius": 2, "period": 4000}},
                       "period: expected a number in (0, 3600]")]:
        with pytest.raises(rq.RequestError) as exc:
            rq.decode_formation_request(wire)
        assert why in str(exc.value)


def test_building_a_request_checks_it_as_decoding_does():
    """gcs builds the typed request from its arguments: the same check, before anything is sent."""
    with pytest.raises(rq.RequestError, match="radius"):
        rq.TrajectoryChange("circle", 0.0, 10.0)
    with pytest.raises(rq.RequestError, match="altitude_m"):
        rq.Takeoff(1000.0)
    with pytest.raises(rq.RequestError, match="spacing"):
        rq.Preset("line", -1.0)

