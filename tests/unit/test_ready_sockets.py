"""ReadySockets (sitl/ready_sockets.py): epoll and its select() fallback say the same sockets are
readable, over real loopback UDP."""
import socket

import pytest

from sitl.ready_sockets import ReadySockets

pytestmark = pytest.mark.unit


def test_epoll_and_select_name_the_same_readable_sockets():
    """GIVEN 12 sockets (one listed twice) watched by epoll and by select() WHEN datagrams wait on
    some, are read, and one socket holds two THEN both name exactly the sockets with a datagram
    waiting, each once, and nothing once all are read."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(12)]
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fds = [s.fileno() for s in socks]
    by_epoll, by_select = ReadySockets(fds + fds[:1]), ReadySockets(fds)
    by_select._epoll = None
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
        assert by_epoll.now() == by_select.now() == set()
        for rnd in range(5):
            chosen = socks[rnd::3]
            for s in chosen:
                tx.sendto(b"x", s.getsockname())
            tx.sendto(b"y", chosen[0].getsockname())
            want = {s.fileno() for s in chosen}
            assert by_epoll.now() == by_select.now() == want
            chosen[0].recv(10)                                 # one of its two read: still readable
            assert by_epoll.now() == by_select.now() == want
            for s in chosen:
                while True:
                    try:
                        s.recv(10)
                    except BlockingIOError:
                        break
            assert by_epoll.now() == by_select.now() == set()
        assert by_epoll.fds == fds
    finally:
        by_epoll.close()
        tx.close()
        for s in socks:
            s.close()
