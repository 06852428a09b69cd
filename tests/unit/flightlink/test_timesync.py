"""PX4's MAVLink time synchroniser (flightlink/timesync.py) against hand-worked answers."""
import math

import pytest

from flightlink import timesync as ts

pytestmark = pytest.mark.unit


def test_a_request_and_a_stampless_answer_change_nothing():
    s = ts.TimesyncState()
    assert ts.update(s, 1_000, 0, 5_000) == (s, None)            # tc1 = 0: a request, answered elsewhere
    assert ts.update(s, 1_000, 7_000, -1) == (s, None)           # no stamp of ours


def test_the_first_answer_is_the_estimate():
    """GIVEN our request stamped 1 s (ns), answered with the companion's 5 s, back at our 1.004 s
    THEN offset = (1 000 000 + 1 004 000 - 2 * 5 000 000) / 2 = -3 998 000 us, rtt 4 000 us."""
    s, sample = ts.update(ts.TimesyncState(), 1_004_000, 5_000_000_000, 1_000_000_000)
    assert sample == ts.TimesyncSample(5_000_000, -3_998_000, -3_998_000, 4_000)
    assert (s.sequence, s.offset_us, s.skew_us) == (1, -3_998_000.0, 0.0)


def test_the_second_answer_is_smoothed_with_the_scheduled_gains():
    """GIVEN one sample in the filter WHEN an answer 1 ms further off comes THEN the gains are the
    sigmoid's at progress 1/500, offset = a x + (1 - a)(offset + skew), skew = b (new - old)."""
    s, _ = ts.update(ts.TimesyncState(), 1_004_000, 5_000_000_000, 1_000_000_000)
    s2, sample = ts.update(s, 1_104_000, 5_099_000_000, 1_100_000_000)
    observed = (1_100_000 + 1_104_000 - 2 * 5_099_000) // 2          # -3 997 000: even, so exact
    assert sample.observed_offset_us == observed == -3_997_000
    p = 1.0 - math.exp(0.5 * (1.0 - 1.0 / (1.0 - 1 / 500)))
    alpha = p * 0.003 + (1 - p) * 0.05
    offset = alpha * observed + (1 - alpha) * (-3_998_000.0 + 0.0)
    assert s2.offset_us == pytest.approx(offset, abs=1e-6) and s2.sequence == 2
    beta = alpha                                                     # the same gains in PX4
    assert s2.skew_us == pytest.approx(beta * (offset + 3_998_000.0) + (1 - beta) * 0.0, abs=1e-9)
    assert sample.estimated_offset_us == int(offset)                 # (int64_t) truncates
    assert -3_998_000 < offset < -3_997_900                          # about 5 % of the way


def test_a_slow_round_trip_is_reported_but_not_used():
    s, _ = ts.update(ts.TimesyncState(), 1_004_000, 5_000_000_000, 1_000_000_000)
    s2, sample = ts.update(s, 1_110_000, 5_099_000_000, 1_100_000_000)     # rtt 10 ms: not < 10 ms
    assert sample.round_trip_time_us == 10_000 and sample.estimated_offset_us == -3_998_000
    assert (s2.sequence, s2.offset_us, s2.high_rtt_count) == (1, -3_998_000.0, 1)
    s3, _ = ts.update(s, 1_000_000, 5_000_000_000, 2_000_000_000)          # stamped in our future
    assert s3.sequence == 1 and s3.high_rtt_count == 1


def test_a_converged_filter_ignores_a_jump_then_starts_again_after_eleven():
    """GIVEN a converged filter at offset 0 WHEN answers 200 ms off come THEN the first ten are
    ignored (MAX_CONSECUTIVE_HIGH_DEVIATION 10) and the eleventh resets it; a good one between
    them clears the count."""
    s = ts.TimesyncState(sequence=ts.CONVERGENCE_WINDOW)
    assert s.converged

    def jump(state, k):          # our 1 s + k * 0.1 s, the companion 200 ms behind, rtt 2 ms
        t0 = 1_000_000 + k * 100_000
        return ts.update(state, t0 + 2_000, (t0 + 1_000 - 200_000) * 1000, t0 * 1000)

    for k in range(10):
        s, sample = jump(s, k)
        assert sample.observed_offset_us == 200_000 and s.offset_us == 0.0
        assert (s.sequence, s.high_deviation_count) == (ts.CONVERGENCE_WINDOW, k + 1)
    s, _ = jump(s, 10)
    assert s == ts.TimesyncState()
    s, _ = ts.update(s, 1_002_000, 1_001_000 * 1000, 1_000_000 * 1000)
    assert (s.sequence, s.offset_us) == (1, 0.0)


def test_the_halving_rounds_toward_zero_as_cs_int64_division():
    _, sample = ts.update(ts.TimesyncState(), 1, 1_000, 0)          # (0 + 1 - 2) / 2 = -0 in C
    assert sample.observed_offset_us == 0
    _, sample = ts.update(ts.TimesyncState(), 0, 1_000, 1_000)      # (1 + 0 - 2) / 2
    assert sample.observed_offset_us == 0
    _, sample = ts.update(ts.TimesyncState(), 3, 1_000, 0)          # (0 + 3 - 2) / 2 = 0
    assert sample.observed_offset_us == 0
    _, sample = ts.update(ts.TimesyncState(), 0, 3_000, 0)          # -6 / 2
    assert sample.observed_offset_us == -3


def test_the_gains_go_from_the_initial_to_the_final_ones():
    assert ts._gains(0) == pytest.approx((0.05, 0.05))
    a, b = ts._gains(250)
    assert 0.003 < a < 0.05 and a == b
    assert ts._gains(499)[0] == pytest.approx(0.003, abs=1e-3)
