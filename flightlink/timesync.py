"""PX4's MAVLink time synchroniser, as a pure function: PX4 src/lib/timesync/Timesync.{hpp,cpp}.

PX4 streams TIMESYNC requests (tc1 = 0, ts1 = its boot time in ns) at 10 Hz on its onboard links
(mavlink_main.cpp configure_streams_to_default: ONBOARD, ONBOARD_LOW_BANDWIDTH, EXTVISION, CONFIG);
a companion answers with its own clock in tc1 and PX4's ts1 mirrored (MAVSDK and MAVROS do). Each
answer gives

    offset = (ts1 + now - 2 tc1) / 2      (us: PX4's clock minus the companion's, a symmetric path)
    rtt    = now - ts1

and, when the round trip is short (< MAX_RTT_SAMPLE), updates a double exponential smoothing of
the offset and its skew whose gains go from the INITIAL to the FINAL ones over the first
CONVERGENCE_WINDOW samples (a sigmoid); a converged filter ignores a sample more than
MAX_DEVIATION_SAMPLE off its estimate, and resets after more than MAX_CONSECUTIVE_HIGH_DEVIATION
of them in a row (a time jump on the companion). Every answer is reported as timesync_status
(PX4 publishes it per answer, used or not).
"""
from __future__ import annotations

import math
from typing import NamedTuple

# Timesync.hpp
ALPHA_GAIN_INITIAL, BETA_GAIN_INITIAL = 0.05, 0.05
ALPHA_GAIN_FINAL, BETA_GAIN_FINAL = 0.003, 0.003
CONVERGENCE_WINDOW = 500
MAX_RTT_SAMPLE_US = 10_000
MAX_DEVIATION_SAMPLE_US = 100_000
MAX_CONSECUTIVE_HIGH_RTT = 10
MAX_CONSECUTIVE_HIGH_DEVIATION = 10


class TimesyncState(NamedTuple):
    sequence: int = 0                # samples taken into the filter
    offset_us: float = 0.0           # _time_offset
    skew_us: float = 0.0             # _time_skew (per sample)
    high_deviation_count: int = 0
    high_rtt_count: int = 0

    @property
    def converged(self) -> bool:
        return self.sequence >= CONVERGENCE_WINDOW


class TimesyncSample(NamedTuple):
    """One answer, as PX4's timesync_status says it (us)."""
    remote_timestamp_us: int
    observed_offset_us: int
    estimated_offset_us: int
    round_trip_time_us: int


def _gains(sequence: int) -> tuple[float, float]:
    """Gain scheduling (PX4's _filter_alpha, _filter_beta, which follow from the sample count): a
    sigmoid from the initial to the final gains over the convergence window, the final ones after."""
    if sequence >= CONVERGENCE_WINDOW:
        return ALPHA_GAIN_FINAL, BETA_GAIN_FINAL
    progress = sequence / CONVERGENCE_WINDOW
    p = 1.0 - math.exp(0.5 * (1.0 - 1.0 / (1.0 - progress)))
    return (p * ALPHA_GAIN_FINAL + (1.0 - p) * ALPHA_GAIN_INITIAL,
            p * BETA_GAIN_FINAL + (1.0 - p) * BETA_GAIN_INITIAL)


def _add_sample(s: TimesyncState, offset_us: int, alpha: float, beta: float) -> TimesyncState:
    if s.sequence == 0:                                # the first sample is the estimate
        return s._replace(offset_us=float(offset_us))
    offset = alpha * offset_us + (1.0 - alpha) * (s.offset_us + s.skew_us)
    skew = beta * (offset - s.offset_us) + (1.0 - beta) * s.skew_us
    return s._replace(offset_us=offset, skew_us=skew)


def _halved(x: int) -> int:
    """C's int64 / 2 (rounds toward zero)."""
    return x // 2 if x >= 0 else -((-x) // 2)


def update(s: TimesyncState, now_us: int, remote_ns: int, originate_ns: int) -> tuple[TimesyncState, TimesyncSample | None]:
    """An answer (tc1 = remote_ns > 0, ts1 = originate_ns, our request's stamp) at our time now_us:
    the new state and the sample to report; (s, None) for tc1 <= 0 (a request, not an answer) or a
    negative ts1 (no stamp of ours)."""
    if remote_ns <= 0 or originate_ns < 0:
        return s, None
    originate_us, remote_us = originate_ns // 1000, remote_ns // 1000
    offset_us = _halved(originate_us + now_us - remote_us * 2)
    rtt_us = now_us - originate_us
    deviation = abs(int(s.offset_us) - offset_us)
    if 0 <= rtt_us < MAX_RTT_SAMPLE_US:         # PX4's unsigned rtt: a stamp from the future is no short one
        if s.converged and deviation > MAX_DEVIATION_SAMPLE_US:
            s = s._replace(high_deviation_count=s.high_deviation_count + 1)
            if s.high_deviation_count > MAX_CONSECUTIVE_HIGH_DEVIATION:
                s = TimesyncState()                    # a time jump on the companion: start again
        else:
            s = _add_sample(s, offset_us, *_gains(s.sequence))
            s = s._replace(sequence=s.sequence + 1, high_deviation_count=0, high_rtt_count=0)
    else:
        # PX4 warns "RTT too high for timesync" after MAX_CONSECUTIVE_HIGH_RTT of them and counts again
        count = s.high_rtt_count + 1
        s = s._replace(high_rtt_count=0 if count > MAX_CONSECUTIVE_HIGH_RTT else count)
    return s, TimesyncSample(remote_us, offset_us, int(s.offset_us), rtt_us & 0xFFFFFFFF)    # uint32 in the message
