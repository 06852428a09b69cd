"""The lockstep clock as a sitl process sees it, over Zenoh (flightlink/lockstep.py has the rules):
the clock's grant in, each vehicle's agent's FrameDone and liveliness in, Reached out.

Zenoh callbacks only queue and write a byte to a wake pipe; the lockstep loop (sitl/loop/lockstep.py)
drains the queue on its own thread, so a bad payload is counted and dropped, never fatal.
"""
from __future__ import annotations

import os
from collections import deque

from flightlink import keys
from flightlink.wire import ClockGrant, FrameDone, Reached, WireError, encode
from flightlink.zsession import CLOCK_QOS, undeclare_all


class ClockPlane:
    def __init__(self, vids: list[str]):
        self.vids = list(vids)
        self.events: deque = deque()
        self.wake_r, self.wake_w = os.pipe()
        os.set_blocking(self.wake_r, False)
        os.set_blocking(self.wake_w, False)
        self.counters = {"clock_bad_payloads": 0}
        self.session = None
        self._entities: list = []
        self._reached: dict = {}

    # -- Zenoh side (its threads) ----------------------------------------------------------------

    def attach(self, session) -> None:
        self.session = session
        ent = self._entities
        ent.append(session.declare_subscriber(keys.CLOCK_GRANT, lambda s: self._queue("grant", s)))
        for vid in self.vids:
            ent.append(session.declare_subscriber(keys.clock_agent(vid), lambda s: self._queue("done", s)))
            ent.append(session.liveliness().declare_subscriber(
                keys.alive("agent", vid), lambda s, v=vid: self._alive(v, s), history=True))
            self._reached[vid] = session.declare_publisher(keys.clock_sitl(vid), **CLOCK_QOS)
        ent.extend(self._reached.values())
        self.wake()

    def _queue(self, kind: str, sample) -> None:
        self.events.append((kind, sample.payload.to_bytes()))
        self.wake()

    def _alive(self, vid: str, sample) -> None:
        self.events.append(("alive", (vid, str(sample.kind).endswith("PUT"))))
        self.wake()

    def wake(self) -> None:
        try:
            os.write(self.wake_w, b"x")
        except (BlockingIOError, OSError):
            pass

    # -- the loop's side ---------------------------------------------------------------------------

    def drain(self) -> list:
        """Decoded events since the last call: ("grant", ClockGrant), ("done", FrameDone),
        ("alive", (vid, bool)). Bad payloads are counted and dropped."""
        try:
            while os.read(self.wake_r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass
        out = []
        while self.events:
            kind, body = self.events.popleft()
            try:
                if kind == "grant":
                    out.append((kind, ClockGrant.decode(body)))
                elif kind == "done":
                    out.append((kind, FrameDone.decode(body)))
                else:
                    out.append((kind, body))
            except WireError:
                self.counters["clock_bad_payloads"] += 1
        return out

    def reached(self, vid: str, t_us: int, grant_seq: int, waiting_on: str | None) -> None:
        pub = self._reached.get(vid)
        if pub is not None:
            try:
                pub.put(encode(Reached(vid, t_us, grant_seq, waiting_on)))
            except Exception:
                pass

    def close(self) -> None:
        undeclare_all(self._entities)
        self._entities.clear()
        self._reached.clear()
        for fd in (self.wake_r, self.wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
