"""The agents' latency samples (leader sample -> follower setpoint), kept bounded on a long flight."""
from __future__ import annotations

from array import array


class LatencyLog:
    """The latest latencies (ms) as 4-byte floats, at most `keep` of them (10 min at 100 Hz), with
    a running count, so a long flight holds a bounded, small buffer and a benchmark takes the
    samples since a count it noted."""

    def __init__(self, keep: int = 60_000):
        self.keep, self.count, self._a = keep, 0, array("f")

    def append(self, ms: float) -> None:
        self._a.append(ms)
        self.count += 1
        if len(self._a) >= 2 * self.keep:
            del self._a[:self.keep]

    def since(self, count: int) -> list:
        """Every sample after the first `count` still kept: one page without a limit."""
        return self.page(count, self.count)[0]

    def page(self, count: int, limit: int) -> tuple[list, int]:
        """At most `limit` of the samples after the first `count` (from the oldest kept, if those
        went), oldest first, and the count after the last one given: where the next page starts."""
        first = max(count, self.count - len(self._a))
        n = max(0, min(limit, self.count - first))
        at = first - (self.count - len(self._a))
        return self._a[at:at + n].tolist(), first + n
