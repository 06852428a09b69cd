"""The agent's pure core: how it takes its leader's samples."""
from fleet.live.agent.core import AgentCore
from flightlink.wire import VehicleState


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


def test_a_sample_no_newer_than_the_one_held_is_refused():
    """GIVEN a follower holding its leader's sample stamped 5.00 s
    WHEN the same leader's sample stamped 4.90 s (a replay) or 5.00 s (a duplicate) arrives
    THEN it is refused and the held one stays; a newer one, or the first of a new leader after
    a handover (stamped earlier than the old leader's), is taken."""
    core = AgentCore("uav1")
    core.configure_follower("uav0", (-2.0, 0.0, 0.0))
    z = (0.0, 0.0, 0.0)

    def sample(vid, stamp, x):
        return VehicleState(vid, 1, stamp, stamp, (x, 0.0, 2.0), z, z, z, z, z, z, True, "OFFBOARD", "leader")

    assert core.on_leader_state(sample("uav0", 5.00, 1.0), 5.001)
    assert not core.on_leader_state(sample("uav0", 4.90, 9.0), 5.002)
    assert not core.on_leader_state(sample("uav0", 5.00, 9.0), 5.003)
    assert core.leader_state.pos_enu_m == (1.0, 0.0, 2.0)
    assert core.on_leader_state(sample("uav0", 5.01, 1.1), 5.011)
    core.configure_follower("uav2", (-1.0, 0.0, 0.0))
    assert core.on_leader_state(sample("uav2", 5.005, 3.0), 5.012)
    assert core.leader_state.vehicle == "uav2"


def _flying_follower(vehicle_lag_s: float = 0.0):
    """A follower in formation flight at 2 m, its own sample read at 20.000 s; its vehicle runs
    vehicle_lag_s behind the wall clock (as after a host freeze: OwnEstimate.stamp_at)."""
    from fleet.live.agent.estimate import OwnEstimate
    core = AgentCore("uav1")
    core.configure_follower("uav0", (-2.0, 0.0, 0.0))
    chi = (-2.0, 0.0, 0.0, 0.0, 2.0, 0.0) + (0.0,) * 6
    stamp = 20.0 - vehicle_lag_s - 0.001
    core.own = OwnEstimate(stamp, 100.0, chi, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 20.0)
    core.phase = "fly"
    return core


def test_a_late_leader_is_flown_on_along_its_derivatives_up_to_its_timeout():
    """GIVEN a follower whose leader's last sample (stamped 20.000 s, on a turn: velocity,
    acceleration, jerk and snap) is all it has
    WHEN it commands 1 ms, 300 ms and 800 ms later (its own telemetry goes on)
    THEN the leader it flies on is that sample advanced along its Taylor series by the sample's age
         at the command's instant, up to LEADER_TIMEOUT_S and no further; the leader counts as
         late after LEADER_STALE_S, lost after LEADER_TIMEOUT_S"""
    from fleet.live.agent import core as core_mod
    from fleet.live.agent.estimate import OwnEstimate, leader_flat
    from flightcore.flat import flat_now
    core = _flying_follower()
    leader = VehicleState("uav0", 1, 20.0, 100.0, (0.0, 0.0, 2.0), (1.2, 0.3, 0.0), (0.1, -0.7, 0.0),
                          (-0.2, 0.05, 0.0), (0.01, 0.02, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True, "OFFBOARD",
                          "leader")
    assert core.on_leader_state(leader, 20.0005)
    for age, flown in ((0.001, 0.001), (0.3, 0.3), (0.8, core_mod.LEADER_TIMEOUT_S)):
        now = 20.0 + age
        own = core.own
        core.own = OwnEstimate(now - 0.001, own.sim_time_s, own.chi, own.acc, own.rates_flu, now)
        assert core.command(now) is not None
        want = flat_now(leader_flat(leader), flown).pos
        got = core.last_reference_pos        # the C law's Taylor sums in its own order: to 1e-12
        assert all(abs(g - (w + 2.0 * (i == 0))) < 1e-12 for i, (g, w) in enumerate(zip(got, want))), (age, got)
        assert abs(core.last_latency_s - age) < 1e-9
    assert not core.leader_stale(20.0005 + core_mod.LEADER_STALE_S) and core.leader_stale(20.0215)
    lost = 20.0005 + core_mod.LEADER_TIMEOUT_S
    assert core.leader_fresh(20.5) and core.leader_fresh(lost - 1e-6) and not core.leader_fresh(lost + 1e-4)


def test_the_offset_runs_on_the_vehicles_clock():
    """GIVEN a follower whose vehicle runs 40 ms behind the wall clock
    WHEN its offset changes at wall time 20.0 s and it commands 0.5 s later
    THEN d(t) starts at the vehicle's instant (19.96 s), and the command flies d at the instant the
         states are brought to (the vehicle's), not at the wall's"""
    core = _flying_follower(vehicle_lag_s=0.04)
    t_vehicle = core.vehicle_now(20.0)
    assert abs(t_vehicle - (20.0 - 0.041 + 0.002)) < 1e-9     # its stamp, plus at most 2 ms of transport
    core.set_offset((-2.0, 0.0, 0.0), 10.0)                   # in its slot since long ago
    duration = core.set_offset((-2.0, 1.5, 0.0), 20.0)
    assert core.offset_path.t0 == t_vehicle and duration > 1.0
    leader = VehicleState("uav0", 1, 20.45, 100.0, (0.0, 0.0, 2.0), (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3,
                          (0.0,) * 3, (0.0,) * 3, True, "OFFBOARD", "leader")
    assert core.on_leader_state(leader, 20.4501)
    own = core.own
    core.own = own._replace(stamp_unix_s=own.stamp_unix_s + 0.5, rx_unix_s=20.5)    # its next sample, as late
    assert core.command(20.5) is not None
    d = core.current_offset(core.vehicle_now(20.5)).pos
    assert all(abs(r - w) < 1e-12 for r, w in zip(core.last_reference_pos, (0.0 - d[0], 0.0 - d[1], 2.0 - d[2])))
    assert d != core.current_offset(20.5).pos                 # the wall's instant would fly another d


def test_after_a_hiccup_the_follower_flies_on_once_back_in_its_slot():
    """GIVEN a follower flying the mission that held while its leader was lost
    WHEN the leader is heard again
    THEN it re-forms (formup) from where it is and, once d(t) has settled, is back in phase fly;
         a follower that never flew (formed up, waiting for the mission) stays in formup"""
    core = _flying_follower()
    z = (0.0,) * 3
    assert not core.track_phase(20.0) and core.flew
    core.hold_here()                                      # the leader lost (runner.watch_leader)
    leader = VehicleState("uav0", 1, 21.0, 101.0, (0.0, 0.0, 2.0), z, z, z, z, z, z, True, "OFFBOARD", "leader")
    own = core.own
    core.own = own._replace(stamp_unix_s=20.999, rx_unix_s=21.0)
    assert core.on_leader_state(leader, 21.0)
    core.leader_back(21.0)
    assert core.phase == "formup" and core.resume_fly
    end = core.offset_path.t0 + core.offset_path.duration
    core.own = core.own._replace(stamp_unix_s=end - 0.01, rx_unix_s=end - 0.009)
    assert not core.track_phase(end - 0.009) and core.phase == "formup"
    core.own = core.own._replace(stamp_unix_s=end + 0.01, rx_unix_s=end + 0.011)
    assert core.track_phase(end + 0.011) and core.phase == "fly" and not core.resume_fly

    never = _flying_follower()
    never.phase = "formup"                                # formed up, the mission not started
    never.hold_here()
    never.own = never.own._replace(stamp_unix_s=20.999, rx_unix_s=21.0)
    assert never.on_leader_state(leader, 21.0)
    never.leader_back(21.0)
    assert not never.resume_fly and not never.track_phase(30.0) and never.phase == "formup"
