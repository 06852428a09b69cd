"""Which of a set of sockets have something to read: now, without waiting, as a sitl process asks
before its steps (sitl/loop/realtime.py), up to a thousand times a second; or within a timeout, as the
agents' hub waits for its next event (fleet/live/agent/hub.py).

epoll on Linux, registered once: select() rebuilds and scans its whole fd list at every call, 11.2
µs for the 60 sockets of 30 vehicles against 2.3 µs (a microbenchmark, 2026-12-22). Elsewhere
select(). Either way a socket with an error pending counts as readable (its read returns the error).
"""
from __future__ import annotations

import os
import select


class ReadySockets:
    def __init__(self, fds=()):
        self.fds: list = []
        self._epoll = select.epoll() if hasattr(select, "epoll") else None
        for fd in fds:
            self.add(fd)

    def add(self, fd: int) -> None:
        """One more socket (or pipe) to watch; one already watched is not added twice."""
        if fd in self.fds:
            return
        self.fds.append(fd)
        if self._epoll is not None:
            self._epoll.register(fd, select.EPOLLIN)

    def epoll_fd(self) -> int | None:
        """The epoll's own fd (the loop in C polls it, sitl/native/batch_loop.h), None with select()."""
        return None if self._epoll is None else self._epoll.fileno()

    def wait(self, timeout_s: float) -> list | None:
        """The fds readable within timeout_s; None when the wait failed or a signal interrupted it
        (a closed fd, EINTR): the caller skips this round and waits again."""
        try:
            if self._epoll is not None:
                return [fd for fd, _ in self._epoll.poll(timeout_s)]
            return select.select(self.fds, [], [], timeout_s)[0]
        except (InterruptedError, ValueError, OSError):
            return None

    def now(self) -> set:
        """The fds readable now; every fd when a signal interrupted the call (the reads then find out)."""
        try:
            if self._epoll is not None:
                return {fd for fd, _ in self._epoll.poll(0)}
            return set(select.select(self.fds, [], [], 0.0)[0])
        except InterruptedError:
            return set(self.fds)

    def close(self) -> None:
        if self._epoll is not None:
            self._epoll.close()


class WakePipe:
    """A pipe that wakes a waiting loop (its read end among the fds it waits on) from any thread,
    with one byte per wake-up however many signals came: signal() writes only while no byte is
    pending. The loop calls drain() when the read end is ready, before it reads the queue the
    signals were for: the flag is reset after the pipe is emptied, so a signal that saw it still
    set had queued its item before the reset and the read that follows serves it, and one after
    writes again. Reset before the drain, a signal in between had its byte drained and left the
    flag set with the pipe empty: no wake-up ever came again."""

    def __init__(self):
        self.r, self.w = os.pipe()
        os.set_blocking(self.r, False)
        os.set_blocking(self.w, False)
        self._signalled = False

    def signal(self) -> None:
        if not self._signalled:
            self._signalled = True
            try:
                os.write(self.w, b"x")
            except (BlockingIOError, OSError):
                pass

    def drain(self) -> None:
        try:
            while os.read(self.r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass
        self._signalled = False

    def close(self) -> None:
        for fd in (self.r, self.w):
            try:
                os.close(fd)
            except OSError:
                pass

