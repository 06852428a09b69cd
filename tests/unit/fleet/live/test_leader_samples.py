"""A follower whose own vehicle runs behind after a freeze of its own flies the leader's kept sample
from its vehicle's instant (fleet/live/agent/leader_samples.py), not the newest one brought back."""
import re
from pathlib import Path

import pytest

from fleet.live.agent import core as agent_core
from fleet.live.agent.core import AgentCore
from fleet.live.agent.estimate import OwnEstimate
from fleet.live.agent.leader_samples import AHEAD_FROM_HISTORY_S, HISTORY_S, LeaderSamples
from flightlink.wire import VehicleState

pytestmark = pytest.mark.unit

SPEED = 1.25                    # m/s along x: the leader's speed on the fuzz and live circles
D = (1.0, 1.0, 0.2)
Z = (0.0, 0.0, 0.0)


def leader(t: float, vid: str = "uav0") -> VehicleState:
    """The leader flying x = SPEED t (no acceleration), sampled at stamp t."""
    return VehicleState(vid, int(t * 100), t, t, (SPEED * t, 0.0, 3.0), (SPEED, 0.0, 0.0), Z, Z, Z, Z, Z, True,
                        "OFFBOARD", "leader")


def follower_at(t_vehicle: float) -> AgentCore:
    """A flying follower whose last own sample is stamped t_vehicle and just arrived."""
    core = AgentCore("uav1", engine_choice="python")
    core.configure_follower("uav0", D, "world")
    core.own = OwnEstimate(t_vehicle, t_vehicle, (SPEED * t_vehicle - D[0], SPEED, -D[1], 0.0, 3.0 - D[2], 0.0)
                           + (0.0,) * 6, Z, Z, t_vehicle)
    core.phase = "fly"
    return core


def test_a_follower_behind_after_its_own_freeze_flies_the_leaders_sample_from_its_instant():
    """GIVEN a leader sampled every 10 ms up to t = 20.40 s, and a follower whose vehicle, frozen
    300 ms, is at t = 20.10 s and exactly in its slot
    WHEN it commands THEN its reference is p_l(20.10) - d (the kept sample of 20.10, brought 0), its
    error 0, where the newest sample brought back at most MAX_LEADER_AHEAD_S (0.25 s) missed by
    0.05 s x 1.25 m/s = 62.5 mm (what a follower's sitl frozen 300 ms alone showed: 59 mm)."""
    t_behind = 20.10
    core = follower_at(t_behind)
    for k in range(1941, 2041):
        assert core.on_leader_state(leader(k / 100), 20.40)
    cmd = core.command(core.own.rx_unix_s)
    assert core.last_reference_pos == pytest.approx((SPEED * t_behind - D[0], -D[1], 3.0 - D[2]), abs=1e-9)
    assert max(abs(e) for e in cmd.e1) < 1e-9
    assert core.last_latency_s == pytest.approx(0.0, abs=1e-9)
    newest, lt = core.leader_state, max(t_behind - 20.40, -agent_core.MAX_LEADER_AHEAD_S)
    assert SPEED * (newest.stamp_unix_s + lt - t_behind) == pytest.approx(0.0625)


def test_the_newest_sample_within_a_telemetry_period_ahead_is_flown_as_before():
    """GIVEN the newest leader sample 5 ms ahead of the follower's vehicle (two clocks' jitter, not a
    freeze) WHEN it commands THEN it flies that newest sample brought back 5 ms (lt = -0.005)."""
    samples = LeaderSamples()
    for k in range(1990, 2001):
        samples.add(leader(k / 100))
    chosen, lt = samples.at(leader(20.0), 20.0 - 0.005, 0.25, 0.6)
    assert chosen.stamp_unix_s == 20.0 and lt == pytest.approx(-0.005)
    assert 0.005 < AHEAD_FROM_HISTORY_S


def test_samples_are_kept_for_history_s_and_forgotten_on_a_new_leader_or_its_loss():
    """GIVEN 3 s of samples WHEN asked for an instant 2.5 s back THEN the oldest kept (HISTORY_S = 2 s)
    is brought back to it within the limit; WHEN another vehicle leads THEN only its samples count;
    WHEN the leader is lost THEN nothing is kept."""
    samples = LeaderSamples()
    for k in range(1700, 2001):
        samples.add(leader(k / 100))
    chosen, lt = samples.at(leader(20.0), 17.5, 0.25, 0.6)
    assert chosen.stamp_unix_s == pytest.approx(20.0 - HISTORY_S) and lt == -0.25
    samples.add(leader(20.01, "uav2"))
    chosen, lt = samples.at(leader(20.01, "uav2"), 19.9, 0.25, 0.6)
    assert chosen.vehicle == "uav2" and lt == pytest.approx(-0.11)
    core = follower_at(19.0)
    core.on_leader_state(leader(20.0), 20.0)
    core.on_leader_lost(20.1)
    assert core.leader_samples.at(leader(20.0), 19.0, 0.25, 0.6)[0].stamp_unix_s == 20.0


def test_the_c_cycle_hands_a_sample_from_ahead_to_python_at_the_same_bound():
    """The C follower cycle leaves a sample further ahead than AHEAD_FROM_HISTORY_S to Python (which
    keeps the samples): the bound is the same number on both sides."""
    header = Path(agent_core.__file__).parent / "native" / "follower_cycle.h"
    c_value = float(re.search(r"#define AHEAD_FROM_HISTORY_S ([0-9.]+)", header.read_text()).group(1))
    assert c_value == AHEAD_FROM_HISTORY_S
