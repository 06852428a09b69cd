"""The agents' C STT law (fleet/live/agent/native/stt.py) against flightcore/laws/stt.py, bit for bit."""
import math
import random

import pytest

from fleet.live.agent.core import AgentCore
from fleet.live.agent.native.stt import SOURCE, NativeStt
from flightcore.dynamics.model import Coefficients
from flightcore.flat import Flat
from flightcore.gains import BacksteppingGains
from flightcore.laws.stt import OwnState, stt_law
from flightcore.vehicle_params import ModelParams
from flightlink.native import build as native_build

pytestmark = [pytest.mark.unit, pytest.mark.native]


def _vec(rnd, scale):
    return tuple(rnd.uniform(-scale, scale) for _ in range(3))


def cases(rnd, n):
    """Inputs across the law's branches: the collective guard (the leader dropping away at more than
    g), the tilt limit on roll and pitch (past max_tilt both ways), yaw across +-pi, a leader at rest,
    zero and non-zero offsets with their derivatives."""
    for i in range(n):
        leader = Flat(_vec(rnd, 50.0), _vec(rnd, 5.0), _vec(rnd, 3.0), _vec(rnd, 2.0), _vec(rnd, 1.0))
        if i % 9 == 0:
            leader = Flat(leader.pos)                                   # at rest
        if i % 7 == 0:
            leader = leader._replace(acc=(leader.acc[0], leader.acc[1], -rnd.uniform(9.0, 30.0)))   # guard
        offset = Flat(_vec(rnd, 5.0)) if i % 2 else Flat(_vec(rnd, 5.0), _vec(rnd, 1.0), _vec(rnd, 0.5),
                                                         _vec(rnd, 0.2), _vec(rnd, 0.1))
        chi = [rnd.uniform(-50.0, 50.0) if k % 2 == 0 else rnd.uniform(-5.0, 5.0) for k in range(12)]
        chi[6], chi[8] = rnd.uniform(-1.5, 1.5), rnd.uniform(-1.5, 1.5)      # beyond 80 deg both ways
        chi[10] = rnd.choice((rnd.uniform(-math.pi, math.pi), math.pi - 1e-9, -math.pi + 1e-9))
        yaw = (rnd.uniform(-math.pi, math.pi), rnd.uniform(-1.0, 1.0), rnd.uniform(-2.0, 2.0))
        yield leader, offset, OwnState(tuple(chi), _vec(rnd, 4.0)), yaw


@pytest.mark.parametrize("gains", [BacksteppingGains(), BacksteppingGains(k1=3.0, k2=4.0, k3=0.7, k4=2.5,
                                                                          max_tilt_deg=20.0)],
                         ids=["default gains", "other gains and tilt limit"])
def test_the_c_law_is_the_python_law(gains):
    """GIVEN 20,000 random leader states, offsets, own states and yaw references (see cases) WHEN
    both laws compute the Command THEN every field is identical, and the guard and the tilt limit
    were both exercised."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    c = Coefficients.from_params(ModelParams())
    native = NativeStt(gains, c)
    guarded = tilted = 0
    for leader, offset, own, yaw in cases(random.Random(3), 20000):
        want = stt_law(leader, offset, own, yaw, gains, c)
        assert native(leader, offset, own, yaw) == want, (leader, offset, own, yaw)
        guarded += want.acc_cmd[2] + c.gravity < gains.min_collective_m_s2
        tilted += max(abs(own.chi[6]), abs(own.chi[8])) > math.radians(gains.max_tilt_deg)
    assert guarded > 500 and tilted > 1000, (guarded, tilted)


def test_agents_fly_the_c_law_when_there_is_one():
    """GIVEN an agent core with the stt law WHEN it is made here THEN its "stt" law is the kernel's
    (the leader's too); stt-dob and the others keep their Python laws."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    core = AgentCore("uav0", law="stt")
    assert core.laws["stt"].step.__module__ == "fleet.live.agent.native.stt"
    dob = AgentCore("uav0", law="stt-dob")
    assert dob.laws["stt-dob"].step.__module__ == "flightcore.laws.registry"


def _pair_of_followers():
    """Two follower cores alike, one flying the C step (native_follow), the other the Python one."""
    c, py = AgentCore("uav1"), AgentCore("uav1")
    py.native_follow = None
    for core in (c, py):
        core.configure_follower("uav0", (-2.0, 1.0, 0.0))
    return c, py


def test_a_followers_c_step_is_its_python_step():
    """GIVEN two followers alike, one flying the C step (own state and leader state brought to the
    present, the law, the setpoint's frames in one call) and one the Python step, and 10,000 random
    own samples, leader samples (older and newer than the vehicle's instant, beyond the
    extrapolation limit both ways), offsets (moving, settled), yaw references and the jerk carried
    from the last command WHEN both command THEN Command, reference flown, latency and the
    SET_ATTITUDE_TARGET fields (attitude_target) are identical, the C one made without Python's frames."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    from fleet.live.agent.estimate import OwnEstimate
    from fleet.live.agent.setpoint import attitude_target
    from flightlink.wire import VehicleState
    rnd = random.Random(11)
    native, python = _pair_of_followers()
    assert native.native_follow is not None
    extrapolated = {"ahead": 0, "behind": 0, "clipped": 0}
    moving = 0
    for i in range(10000):
        t = 1000.0 + 0.01 * i
        chi = [rnd.uniform(-50.0, 50.0) if k % 2 == 0 else rnd.uniform(-5.0, 5.0) for k in range(12)]
        chi[6], chi[8], chi[10] = rnd.uniform(-1.5, 1.5), rnd.uniform(-1.5, 1.5), rnd.uniform(-math.pi, math.pi)
        rx = t + rnd.choice((0.0, rnd.uniform(0.0, 0.004)))
        own = OwnEstimate(t, t - 900.0, tuple(chi), _vec(rnd, 4.0), _vec(rnd, 2.0), rx)
        lead_stamp = t + rnd.choice((rnd.uniform(-0.02, 0.02), rnd.uniform(-0.6, 0.6)))
        leader = VehicleState("uav0", i, lead_stamp, lead_stamp - 900.0, _vec(rnd, 50.0), _vec(rnd, 5.0),
                              _vec(rnd, 3.0), _vec(rnd, 2.0), _vec(rnd, 1.0), _vec(rnd, 1.0), _vec(rnd, 1.0),
                              True, "OFFBOARD", "leader")
        now = rx + rnd.uniform(0.0, 0.05)
        yaw = rnd.uniform(-math.pi, math.pi)
        settle = i % 3 == 0
        slot, since = (rnd.uniform(-5, 5), 0.5, 0.0), rnd.uniform(0.0, 6.0)
        for core in (native, python):
            core.own, core.leader_state, core.leader_rx_wall, core.yaw_rad = own, leader, now, yaw
            core.phase = "formup" if i % 2 else "fly"
            if settle:                        # a re-forming offset, moving now or already settled
                core.set_offset(slot, now - since, start_from_current=True)
        want, got = python.command(now), native.command(now)
        assert got == want, i
        assert native.last_reference_pos == python.last_reference_pos, i
        assert native.last_latency_s == python.last_latency_s and native.law_t == python.law_t, i
        assert native.last_frd is not None and python.last_frd is None
        thrust = rnd.uniform(10.0, 40.0)
        assert attitude_target(got, thrust, native.last_frd) == attitude_target(want, thrust), i
        lt = native.own.stamp_at(now) - lead_stamp
        extrapolated["ahead" if 0 < lt < 0.25 else "behind" if -0.25 < lt <= 0 else "clipped"] += 1
        moving += settle and native.offset_path.t0 + native.offset_path.duration > now
    assert min(extrapolated.values()) > 500 and moving > 300, (extrapolated, moving)


def test_the_follow_call_is_the_python_composition_with_any_yaw_reference():
    """GIVEN 5,000 random cases (see cases) with yaw rates and accelerations (a follower's core
    sends zero ones), extrapolation times tau and lt of either sign for the leader WHEN the kernel's
    follow runs THEN it is own_now, flat_now, stt_law and attitude_target's frames composed in Python."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    from fleet.live.agent.estimate import OwnEstimate, own_now
    from fleet.live.agent.setpoint import attitude_target
    from flightcore.flat import flat_now
    gains, c = BacksteppingGains(), Coefficients.from_params(ModelParams())
    native, rnd = NativeStt(gains, c), random.Random(5)
    for leader, offset, own, yaw in cases(rnd, 5000):
        tau, lt, jerk = rnd.uniform(0.0, 0.25), rnd.uniform(-0.25, 0.25), _vec(rnd, 3.0)
        est = OwnEstimate(0.0, 0.0, own.chi, own.acc, (0.0, 0.0, 0.0), 0.0)
        lead = flat_now(leader, lt)
        want = stt_law(lead, offset, OwnState(*own_now(est, tau, jerk)), yaw, gains, c)
        got = native.follow(own.chi, own.acc, jerk, tau, leader, lt, offset, yaw)
        assert got.command == want
        assert got.reference_pos == tuple(p - d for p, d in zip(lead.pos, offset.pos))
        target = attitude_target(want, 30.0)
        assert (got.q_ned_frd, got.body_rates_frd) == (target.q_ned_frd, target.body_rates_frd)
