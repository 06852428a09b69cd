"""Lockstep (sitl/loop/lockstep.py): a setpoint stamped for a later instant, within the modelled
link delay, waits for that instant, so a run's numbers do not depend on when the host delivered
it. Another client's time_boot_ms (MAVSDK's own boot clock) is outside the window and flies at once.
The same for PX4's Zenoh interface (sitl/zenoh/px4_plane.py: a setpoint's timestamp)."""
from __future__ import annotations

from collections import deque


class Deferral:
    def __init__(self, window_ms: int = 0):
        self.window_ms = window_ms
        self.queue: deque = deque()

    def hold(self, msg, t_ms: int, at_ms: int | None = None) -> bool:
        """Keep msg for its instant at_ms (a SET_ATTITUDE_TARGET's time_boot_ms by default) if it is
        a later one; True if kept."""
        at = msg.time_boot_ms if at_ms is None else at_ms
        if t_ms < at <= t_ms + self.window_ms:
            self.queue.append((at, msg))
            return True
        return False

    def due(self, t_ms: int):
        """The kept setpoints whose instant has come, in order."""
        q = self.queue
        while q and q[0][0] <= t_ms:
            yield q.popleft()[1]
