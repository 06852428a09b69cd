"""The suite's harness: each test its own instance numbers and ports, and only the processes it started.

A test suite may run beside a developer's own fleet (`fleet up --drones 3` on instances 0..2,
UDP 14030-14032, 14280-14282, 14540-14582, 14550, 18570-18572, Zenoh 7447) and beside a second suite. So:

* every pytest process that runs tests claims a *slot* (an flock on a file in the run directory,
  held until it ends; at most SLOTS at once: each pytest-xdist worker is one, so two suites of
  `-n 2` fit) and every test a fresh block of BLOCK instance
  numbers, a Zenoh port and a GCS port inside its slot's ranges (`allocate_ports`, `TestPorts`;
  the `ports` fixture of tests/conftest.py);
* a test stops only what it started: processes it spawned (the `spawn` fixture, `Proc`), and the
  processes of a fleet it brought up, found by their ids in that fleet's run file and
  `fleet status` (`FleetProcesses`), never by a host-wide search.

Plain functions and classes, imported by tests and helpers (`from harness import ...`); the
fixtures built on them are in the conftest.py files, which no test imports.
"""
from __future__ import annotations

import fcntl
import itertools
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent

# Instances 0..11 stay free for a developer's fleet (PX4's numbering starts at 0), and so do
# 40..51: 14540+I (where a vehicle's API link sends, where MAVSDK listens) is 14580+(I-40), the
# port instance I-40's own API link binds. So the tests' instances are laid out in windows of 40:
# block b of slot s is 52 + 40 b + 10 s .. +9, and the instances 40 apart always belong to the same
# suite (one test at a time) or, in the first window, to nobody (12..51). The payload link's
# 14030+I (where the agents listen) is 14280+(I-250), instance I-250's own payload port: the tests'
# instances end below 250, so their payload ports (14082.. / 14332..) meet no other instance's.
FIRST_TEST_INSTANCE = 52
BLOCK = 10                      # instances per test: the largest fleet a test flies (the soak's 10)
SLOTS = 4                       # pytest processes side by side (two suites of -n 2): 4 x 10 = a window of 40
BLOCKS_PER_SLOT = 4             # windows; blocks are reused in turn (a test's processes stop at its teardown)
WINDOW = SLOTS * BLOCK          # 40: PX4's 14540+I / 14580+I overlap
PAYLOAD_OVERLAP = 250           # PX4's 14030+I / 14280+I overlap
assert FIRST_TEST_INSTANCE + WINDOW * BLOCKS_PER_SLOT - 1 < PAYLOAD_OVERLAP     # 211: the last test instance
ZENOH_BASE, GCS_BASE, AGENT_BASE = 21000, 25000, 29000     # + 1000 per slot; all below Linux's ephemeral 32768


def _claim_slot() -> tuple[int, object]:
    from fleet.live.processes import run_dir
    d = run_dir() / "test-slots"
    d.mkdir(exist_ok=True)
    for k in range(SLOTS):
        fh = open(d / f"slot-{k}.lock", "w")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        return k, fh                      # the lock lives as long as this pytest process
    raise RuntimeError(f"every one of the {SLOTS} test slots in {d} is taken: {SLOTS} suites already run here")


_claimed: list = []                   # (slot, its lock), claimed with the first test's ports
_counter = itertools.count()


def _slot() -> int:
    """This pytest process's slot, claimed when its first test asks for ports: with pytest-xdist
    (`-n 2`, pyproject.toml) each worker is a pytest process of its own and claims one, and the
    controller, which runs no test, none."""
    if not _claimed:
        _claimed.append(_claim_slot())
    return _claimed[0][0]


@dataclass(frozen=True)
class TestPorts:
    """Where one test's vehicles, router and GCS listener live; nothing else on the machine uses them."""

    __test__ = False                      # not a test class, whatever its name
    first_instance: int                   # the test may use first_instance .. first_instance + BLOCK - 1
    zenoh_port: int
    gcs_port: int                         # the vehicles' GCS links send here (PX4's 14550)
    agent_port_base: int                  # agents (or a proxy) on agent_port_base + I

    @property
    def router(self) -> str:
        return f"tcp/127.0.0.1:{self.zenoh_port}"

    def instance(self, k: int = 0) -> int:
        assert 0 <= k < BLOCK, f"a test has {BLOCK} instances, asked for #{k}"
        return self.first_instance + k

    def vid(self, k: int = 0) -> str:
        return f"uav{self.instance(k)}"

    def fleet_args(self) -> list[str]:
        """`fleet up` / `fleet bench live` arguments that put a fleet here."""
        return ["--first-instance", str(self.first_instance), "--gcs-port", str(self.gcs_port),
                "--router", self.router]

    def sitl_args(self, k: int = 0) -> list[str]:
        return ["--instance", str(self.instance(k)), "--gcs-port", str(self.gcs_port)]


def allocate_ports() -> TestPorts:
    n, slot = next(_counter), _slot()
    block = n % BLOCKS_PER_SLOT           # blocks are reused in turn: the test before has stopped its processes
    first = FIRST_TEST_INSTANCE + WINDOW * block + BLOCK * slot
    serial = n % 1000
    return TestPorts(first, ZENOH_BASE + 1000 * slot + serial, GCS_BASE + 1000 * slot + serial,
                     AGENT_BASE + 1000 * slot)


def next_instance() -> int:
    """A fresh instance number (with its own ports) for a test that needs a single vehicle."""
    return allocate_ports().first_instance


class HostShare:
    """A module's share of the host among the workers of one run: shared by default, the whole host
    for a module marked `exclusive` (it waits for the modules running beside it to end, and none
    starts beside it until it ends). A readers-writer lock on two flocks in the run's directory: an
    exclusive module holds the turnstile while it waits, so shared ones cannot keep it out."""

    def __init__(self, run_dir: Path, exclusive: bool):
        self.run_dir, self.exclusive = run_dir, exclusive
        self._files: list = []

    def __enter__(self) -> HostShare:
        turnstile = open(self.run_dir / "host-turnstile.lock", "w")
        host = open(self.run_dir / "host-share.lock", "w")
        self._files = [host, turnstile]
        fcntl.flock(turnstile, fcntl.LOCK_EX)
        fcntl.flock(host, fcntl.LOCK_EX if self.exclusive else fcntl.LOCK_SH)
        fcntl.flock(turnstile, fcntl.LOCK_UN)
        return self

    def __exit__(self, *exc) -> None:
        for fh in self._files:
            fh.close()                    # closing the file releases its flock
        self._files = []


def pid_alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def kill_group(pid: int, sig=signal.SIGKILL) -> None:
    for target in (lambda: os.killpg(pid, sig), lambda: os.kill(pid, sig)):
        try:
            target()
            return
        except (ProcessLookupError, PermissionError):
            continue


class Proc:
    """A process the test started; stopped (SIGTERM, then SIGKILL) at teardown, group and all."""

    def __init__(self, args, env, log_path):
        self.args = args
        self.log_path = log_path
        self.log = open(log_path, "w")
        self.p = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT, env=env, start_new_session=True)

    def output(self) -> str:
        self.log.flush()
        return open(self.log_path).read()

    def stop(self, timeout=3.0) -> int | None:
        if self.p.poll() is None:
            try:
                os.killpg(self.p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                self.p.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(5)
        self.log.close()
        return self.p.returncode


class FleetProcesses:
    """The processes of one fleet a test brought up, known by id: the manager and every child it
    wrote into its run file (keyed by the test's own router endpoint) or listed in `fleet status`."""

    def __init__(self, endpoint: str):
        self.endpoint = endpoint
        self.pids: set[int] = set()

    def record(self, status_doc: dict | None = None) -> set[int]:
        from fleet.live.processes import read_run_file
        info = read_run_file(self.endpoint) or {}
        if info.get("endpoint") == self.endpoint:
            self.pids |= {info["pid"], *info.get("pids", ()), *(c["pid"] for c in info.get("children", ()))}
        if status_doc:
            self.pids |= {p["pid"] for p in status_doc.get("processes", ())}
        self.pids.discard(os.getpid())
        return self.pids

    def alive(self) -> list[int]:
        return sorted(p for p in self.pids if pid_alive(p))

    def kill(self) -> None:
        for pid in self.alive():
            kill_group(pid)


def run_fleet(args, env, timeout: float, endpoint: str) -> tuple[subprocess.CompletedProcess, FleetProcesses]:
    """Run a foreground `fleet up` (or `fleet bench live`) to its end, recording the ids of every
    process it starts from its run file meanwhile; whatever happens, none is left running."""
    fp = FleetProcesses(endpoint)
    with tempfile.TemporaryFile("w+") as so, tempfile.TemporaryFile("w+") as se:
        p = subprocess.Popen([str(a) for a in args], stdout=so, stderr=se, env=env, start_new_session=True)
        fp.pids.add(p.pid)
        end = time.monotonic() + timeout
        try:
            while p.poll() is None:
                fp.record()
                if time.monotonic() > end:
                    raise subprocess.TimeoutExpired(args, timeout)
                time.sleep(0.2)
        finally:
            if p.poll() is None:
                kill_group(p.pid, signal.SIGTERM)
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    kill_group(p.pid)
                    p.wait(5)
            for _ in range(50):            # children are stopped by the manager; give it a moment
                if not fp.alive():
                    break
                time.sleep(0.1)
            leftovers = fp.alive()
            fp.kill()
            so.seek(0), se.seek(0)
            result = subprocess.CompletedProcess(args, p.returncode, so.read(), se.read())
        result.leftovers = leftovers
    return result, fp


def fleet_status(env, endpoint: str, timeout: float = 30) -> dict:
    r = subprocess.run(["fleet", "status", "--json", "--zenoh", endpoint], capture_output=True, text=True,
                       env=env, timeout=timeout)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)

