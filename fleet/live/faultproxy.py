"""A UDP fault proxy for MAVLink links: drops a fraction of the datagrams and delays the rest by a
fixed latency plus uniform jitter, independently in each direction. For testing what a lossy radio
link does to the formation (`fleet up --agent-port-base` moves the agents out of its way; on a base
other than the payload link's 14030 the agents fly the API link, and the vehicles fast-path it).

    vehicle API link (14580+I)  <->  proxy on 14540+I  <->  agent on BASE+I

It forwards the vehicle's datagrams to the agent and the agent's to the vehicle, from the port the
vehicle expects (14540+I), so neither end knows it is there.
"""
from __future__ import annotations

import heapq
import random
import select
import socket
import threading
import time


class FaultProxy:
    def __init__(self, listen_port: int, vehicle_port: int, agent_port: int, loss: float = 0.0,
                 delay_s: float = 0.0, jitter_s: float = 0.0, seed: int = 0, host: str = "127.0.0.1"):
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"loss must be within [0, 1), got {loss}")
        self.vehicle, self.agent = (host, vehicle_port), (host, agent_port)
        self.loss, self.delay_s, self.jitter_s = loss, delay_s, jitter_s
        self.rng = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, listen_port))
        self.sock.setblocking(False)
        self.queue: list = []               # (due time, seq, data, destination)
        self.counters = {"forwarded": 0, "dropped": 0}
        self._seq = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"faultproxy-{listen_port}", daemon=True)

    def start(self) -> "FaultProxy":
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _route(self, data: bytes, src) -> None:
        dest = self.agent if src[1] == self.vehicle[1] else self.vehicle
        if self.rng.random() < self.loss:
            self.counters["dropped"] += 1
            return
        due = time.monotonic() + self.delay_s + self.rng.uniform(-self.jitter_s, self.jitter_s)
        self._seq += 1
        heapq.heappush(self.queue, (due, self._seq, data, dest))

    def _run(self) -> None:
        while not self._stop.is_set():
            timeout = 0.01
            if self.queue:
                timeout = max(0.0, min(timeout, self.queue[0][0] - time.monotonic()))
            try:
                ready = select.select([self.sock], [], [], timeout)[0]
            except (OSError, ValueError):
                return
            if ready:
                for _ in range(256):
                    try:
                        data, src = self.sock.recvfrom(65536)
                    except (BlockingIOError, OSError):
                        break
                    self._route(data, src)
            now = time.monotonic()
            while self.queue and self.queue[0][0] <= now:
                _, _, data, dest = heapq.heappop(self.queue)
                try:
                    self.sock.sendto(data, dest)
                    self.counters["forwarded"] += 1
                except OSError:
                    self.counters["dropped"] += 1
