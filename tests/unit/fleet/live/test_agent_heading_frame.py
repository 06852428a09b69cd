"""A follower in the heading frame (AgentCore.frame): it flies d = Rz(psi_l) d_h, with psi_l and its
rate from the leader's VehicleState (Euler angles, body rates), on the Python path."""
import math

import pytest

from fleet.live.agent.core import AgentCore
from fleet.live.agent.estimate import OwnEstimate, leader_flat
from fleet.live.agent.leader_samples import leader_yaw
from flightcore.flat import Flat, flat_now
from flightcore.frames import heading_offset
from flightlink.wire import VehicleState

D_H = (2.0, 1.0, 0.3)          # d_h = p_l - p in the leader's heading frame: the follower 2 m behind, 1 m right


def numbers(x) -> list:
    """Every float of a (nested) NamedTuple, in order."""
    return [v for item in x for v in numbers(item)] if isinstance(x, tuple) else [float(x)]


def follower(frame: str, chi=(-2.0, 0.0, 0.0, 0.0, 2.0, 0.0) + (0.0,) * 6) -> AgentCore:
    core = AgentCore("uav1")
    core.configure_follower("uav0", D_H, frame)
    core.own = OwnEstimate(19.999, 100.0, chi, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 20.0)
    core.phase = "fly"
    return core


def leader(psi: float, yaw_rate: float, stamp: float = 20.0) -> VehicleState:
    z = (0.0, 0.0, 0.0)
    return VehicleState("uav0", 1, stamp, 100.0, (3.0, -1.0, 5.0), (1.2, 0.3, 0.0), (0.1, -0.7, 0.0), z, z,
                        (0.0, 0.0, psi), (0.0, 0.0, yaw_rate), True, "OFFBOARD", "leader")


def test_a_heading_follower_of_a_leader_facing_north_flies_the_slot_turned_by_90_degrees():
    """GIVEN a leader at psi = 90 deg (facing North), not turning WHEN a heading-frame follower with
    d_h = (2, 1, 0.3) commands THEN it steers to p_l - (-1, 2, 0.3) (Rz(90 deg) d_h, by hand); a
    world-frame follower to p_l - d_h. The heading frame flies the Python path (no C step)."""
    heading, world = follower("heading"), follower("world")
    for core in (heading, world):
        assert core.on_leader_state(leader(math.pi / 2, 0.0), 20.0)
        assert core.command(20.0) is not None
    assert not heading.in_c and heading.engine == "python"
    p_l = (3.0, -1.0, 5.0)
    assert heading.last_reference_pos == pytest.approx((p_l[0] + 1.0, p_l[1] - 2.0, p_l[2] - 0.3), abs=1e-9)
    assert world.last_reference_pos == pytest.approx(tuple(p - d for p, d in zip(p_l, D_H)), abs=1e-9)


def test_a_turning_leader_gives_the_law_the_rotating_offset_with_its_derivatives():
    """GIVEN a leader level at psi = 30 deg turning at 0.5 rad/s (body rate r = psi' when level), its
    sample 0.3 s old WHEN the heading-frame follower commands THEN psi is brought along its rate to
    30 deg + 0.15 rad, and the command is the law's on the offset heading_offset(d_h, (psi, 0.5)):
    d' = w S d, d'' = -w^2 d_xy (the same command as a world-frame follower handed that offset Flat)."""
    psi0, w, age = math.radians(30.0), 0.5, 0.3
    sample = leader(psi0, w)
    assert leader_yaw(sample, age) == pytest.approx((psi0 + w * age, w), abs=1e-15)
    offset = heading_offset(Flat(D_H), (psi0 + w * age, w))
    assert math.hypot(*offset.vel) == pytest.approx(w * math.hypot(2.0, 1.0))
    assert offset.acc[:2] == pytest.approx((-w * w * offset.pos[0], -w * w * offset.pos[1]))

    class Given:                         # d(t) already in ENU: what the heading follower should fly
        t0, duration = 0.0, 0.0

        @staticmethod
        def sample(t):
            return offset

    heading, world = follower("heading"), follower("world")
    world.native_follow = None                # both on the Python law, so the two commands compare exactly
    world.offset_path = Given()
    now = 20.0 + age
    for core in (heading, world):
        assert core.on_leader_state(sample, 20.0)
        core.own = core.own._replace(stamp_unix_s=now - 0.001, rx_unix_s=now)
        assert core.command(now) is not None
    assert numbers(heading.last_command) == pytest.approx(numbers(world.last_command), abs=1e-9)   # lt's last bits
    want = tuple(p - d for p, d in zip(flat_now(leader_flat(sample), age).pos, offset.pos))
    assert heading.last_reference_pos == pytest.approx(want, abs=1e-12)
    still = follower("heading")
    assert still.on_leader_state(leader(psi0 + w * age, 0.0), 20.0)
    still.own = still.own._replace(stamp_unix_s=now - 0.001, rx_unix_s=now)
    assert still.command(now).jerk_cmd != heading.last_command.jerk_cmd    # the rate's terms reach the law


def test_forming_up_from_the_slot_starts_the_heading_offset_where_the_follower_is():
    """GIVEN a leader at psi = 90 deg turning at 0.4 rad/s and a follower exactly at p_l - Rz d_h,
    moving with it (v = v_l - d', d' = w S d) WHEN it forms up THEN the measured offset is brought into
    the heading frame: the path starts at d_h at rest (no step in d or d'), in its slot."""
    w, psi = 0.4, math.pi / 2
    d = heading_offset(Flat(D_H), (psi, w))
    sample = leader(psi, w)
    p = tuple(a - b for a, b in zip(sample.pos_enu_m, d.pos))
    v = tuple(a - b for a, b in zip(sample.vel_enu_m_s, d.vel))
    a = tuple(x - y for x, y in zip(sample.acc_enu_m_s2, d.acc))
    core = follower("heading", (p[0], v[0], p[1], v[1], p[2], v[2]) + (0.0,) * 6)
    core.own = core.own._replace(acc=a)
    assert core.on_leader_state(sample, 20.0)
    core.formup(20.0)
    path = core.offset_path
    assert core.phase == "formup"
    assert path.p0 == pytest.approx(D_H, abs=1e-12) and path.v0 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert path.a0 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_a_leaders_yaw_reference_turns_from_the_missions_start_and_holds_where_it_got():
    """GIVEN a leader configured with yaw 30 deg turning at 0.5 rad/s WHEN it forms up, flies from sim
    time 100 s, commands at 102 s, holds, and resumes at 110 s THEN its yaw reference is 30 deg with no
    rate before the mission, 30 deg + 1 rad (rate 0.5) at 102 s and in its command's attitude, that
    angle held in the hold, and turning on from it after the resume."""
    from fleet.planning.trajectories import Hover
    core = AgentCore("uav0")
    core.configure_leader(Hover((0.0, 0.0, 3.0)))
    core.yaw_rad, core.yaw_rate_rad_s = math.radians(30.0), 0.5
    chi = (0.0, 0.0, 0.0, 0.0, 3.0, 0.0) + (0.0,) * 6
    core.own = OwnEstimate(19.999, 100.0, chi, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 20.0)
    core.formup(20.0)
    assert core.yaw_reference(100.0) == (math.radians(30.0), 0.0, 0.0)
    core.fly()
    assert core.yaw_reference(102.0) == pytest.approx((math.radians(30.0) + 1.0, 0.5, 0.0))
    core.own = core.own._replace(sim_time_s=102.0)
    cmd = core.command(20.0)       # for 1 ms past its sample (stamped 19.999 s): sim time 102.001 s
    assert cmd.attitude.angles[2] == pytest.approx(math.radians(30.0) + 1.0 + 0.5 * 0.001, abs=1e-9)
    core.hold_here()
    assert core.yaw_reference(105.0) == (cmd.attitude.angles[2], 0.0, 0.0)          # the last angle flown
    core.own = core.own._replace(sim_time_s=110.0)
    core.fly()
    assert core.yaw_reference(111.0) == pytest.approx((cmd.attitude.angles[2] + 0.5, 0.5, 0.0))


def test_the_heading_is_tracked_at_the_bandwidth_the_follower_was_configured_with():
    """GIVEN two heading-frame followers configured at w = 3 and 12 rad/s (the scenario's
    [formation] heading_bandwidth_rad_s, through ConfigureFollower) WHEN the leader, level at
    psi = 0, turns to 60 deg and each follower commands 0.2 s later THEN each formation heading is
    flightcore/heading_track.py's at its own w, by hand, so the slower one has turned less."""
    from flightcore import heading_track as ht
    turned = {}
    for w in (3.0, 12.0):
        core = AgentCore("uav1")
        core.configure_follower("uav0", D_H, "heading", w)
        core.own = OwnEstimate(19.999, 100.0, (-2.0, 0.0, 0.0, 0.0, 2.0, 0.0) + (0.0,) * 6, (0.0,) * 3, (0.0,) * 3,
                               20.0)
        core.phase = "fly"
        for t, psi in ((20.0, 0.0), (20.2, math.radians(60.0))):
            assert core.on_leader_state(leader(psi, 0.0, t), t)
            core.own = core.own._replace(stamp_unix_s=t - 0.001, rx_unix_s=t)
            assert core.command(t) is not None
        track = ht.advance(ht.start(0.0, 0.0, 20.0), math.radians(60.0), 0.0, 20.2, w)
        assert core.heading.w == w and core.heading.track.psi == pytest.approx(track.psi, abs=1e-12)
        turned[w] = core.heading.track.psi[0]
    assert 0.0 < turned[3.0] < turned[12.0] < math.radians(60.0)
