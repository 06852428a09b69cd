"""sitl/streams.py Scheduler's hand-over to the batch (sitl/batch_links.py): which streams share a
phase, the earliest of the others, and a phase taken back as due() itself would have left it."""
import math

import pytest

from sitl.streams import STREAM_NAMES, Scheduler

pytestmark = pytest.mark.unit
FRAMED = frozenset({"ODOMETRY", "HIGHRES_IMU"})


def agent_rates() -> dict:
    """What an agent asks for (fleet/live/agent/mavlink_io.py): both at 100 Hz, HEARTBEAT, nothing else."""
    rates = dict.fromkeys(STREAM_NAMES, 0.0)
    rates.update(HEARTBEAT=1.0, ODOMETRY=100.0, HIGHRES_IMU=100.0)
    return rates


def test_shared_phase_follows_the_rates_as_they_change():
    """GIVEN ODOMETRY and HIGHRES_IMU at 100 Hz WHEN HIGHRES_IMU is turned off, set to 50 Hz, back to
    100 Hz, and ODOMETRY is turned off THEN the group is both (in due()'s order), ODOMETRY alone, none
    (two rates), both again (the same phase), HIGHRES_IMU alone"""
    s = Scheduler(agent_rates())
    assert s.shared_phase(FRAMED) == (("HIGHRES_IMU", "ODOMETRY"), 100.0, 0)
    s.set_rate("HIGHRES_IMU", 0.0, 0.123)
    assert s.shared_phase(FRAMED) == (("ODOMETRY",), 100.0, 0)
    s.set_rate("HIGHRES_IMU", 50.0, 0.123)
    assert s.shared_phase(FRAMED) is None
    s.set_rate("HIGHRES_IMU", 100.0, 0.0)            # k = 0: ODOMETRY's phase
    assert s.shared_phase(FRAMED) == (("HIGHRES_IMU", "ODOMETRY"), 100.0, 0)
    s.set_rate("ODOMETRY", 0.0, 0.2)
    assert s.shared_phase(FRAMED) == (("HIGHRES_IMU",), 100.0, 0)


def test_a_phase_apart_is_not_shared():
    """GIVEN both at 100 Hz, ODOMETRY sent at 0 (next k = 1) and HIGHRES_IMU re-set at 0.0155 s (k = 2)
    THEN not shared until ODOMETRY's tick at 0.01 brings it to k = 2 too"""
    s = Scheduler(agent_rates())
    s.set_rate("HIGHRES_IMU", 0.0, 0.0)
    assert s.due(0.0) == ["HEARTBEAT", "ODOMETRY"]
    s.set_rate("HIGHRES_IMU", 100.0, 0.0155)
    assert s.shared_phase(FRAMED) is None
    assert s.due(0.01) == ["ODOMETRY"]
    assert s.shared_phase(FRAMED) == (("HIGHRES_IMU", "ODOMETRY"), 100.0, 2)
    assert s.due(0.02) == ["HIGHRES_IMU", "ODOMETRY"]


@pytest.mark.parametrize("tick_s", [0.001, 0.0133, 0.05], ids=["1 kHz", "75 Hz", "a stall of 5 periods"])
def test_take_phase_leaves_the_scheduler_as_due_does(tick_s):
    """GIVEN two schedulers with the agent's rates WHEN one runs due() at every tick and the other is
    told the group's new k by take_phase whenever the first sent the group alone THEN next_due and the
    earliest agree after every tick, and earliest_except is the other streams' earliest"""
    a, b = Scheduler(agent_rates()), Scheduler(agent_rates())
    group = ("HIGHRES_IMU", "ODOMETRY")
    for n in range(1, 400):
        now = n * tick_s
        names = a.due(now)
        if tuple(names) == group:
            b.take_phase(group, a.shared_phase(FRAMED)[2])
        else:
            assert b.due(now) == names, now
        assert b.next_due == a.next_due and b.earliest == a.earliest, now
        assert b.earliest_except(group) == a.next_due["HEARTBEAT"]
    s = Scheduler(dict.fromkeys(STREAM_NAMES, 0.0) | {"ODOMETRY": 100.0})
    assert s.earliest_except(("ODOMETRY",)) == math.inf
