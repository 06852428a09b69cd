"""The agent's pure core: how it takes its leader's samples."""
from fleet.agent.core import AgentCore
from fleet.wire import VehicleState


def test_a_sample_from_before_the_leaders_loss_does_not_revive_it():
    """GIVEN a follower whose leader's liveliness went at t = 10.0 s WHEN that leader's last sample
    (stamped 9.99 s) arrives after the loss THEN the leader stays lost; a sample stamped after the
    loss (a restarted leader) is taken and makes it fresh again."""
    core = AgentCore("uav1")
    core.configure_follower("uav0", (-2.0, 0.0, 0.0))
    z = (0.0, 0.0, 0.0)

    def sample(stamp):
        return VehicleState("uav0", 1, stamp, stamp, (0.0, 0.0, 2.0), z, z, z, z, z, z, True, "OFFBOARD", "leader")

    assert core.on_leader_state(sample(9.98), 9.981) and core.leader_fresh(9.99)
    core.on_leader_lost(10.0)
    assert not core.leader_fresh(10.0)
    assert not core.on_leader_state(sample(9.99), 10.01) and not core.leader_fresh(10.02)
    assert core.on_leader_state(sample(12.0), 12.001) and core.leader_fresh(12.01)
