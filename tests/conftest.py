"""Shared fixtures and the markers by folder; the plain code they use is in tests/harness.py.

`ports` gives each test its own instance numbers and ports, `spawn` and `detached_fleet` stop, at
teardown, only the processes the test started (tests/harness.py says how). The integration
tests' own fixtures (a vehicle, key files, Zenoh configs and sessions) are in
tests/integration/conftest.py. No test imports a conftest: plain helpers are imported from
harness.py, mavclient.py, waiting.py and tests/integration/*_helpers.py.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flightlink.native import build as native_build  # noqa: E402
from harness import BIN, FleetProcesses, HostShare, Proc, TestPorts, allocate_ports, fleet_status  # noqa: E402

native_build.CHECK_CALLS = True     # in this process, every C kernel call converted by its argtypes


def pytest_collection_modifyitems(items):
    for item in items:
        parts = Path(str(item.fspath)).parts
        if "unit" in parts:
            item.add_marker(pytest.mark.unit)
        elif "integration" in parts:
            item.add_marker(pytest.mark.integration)


@pytest.fixture(scope="module", autouse=True)
def host_share(request, tmp_path_factory):
    """With pytest-xdist, a module marked `exclusive` (a browser's software WebGL, a flood of
    malformed input, a real-time fleet whose figures a neighbour's load would move) has the host to
    itself, the run's other modules share it (tests/harness.py HostShare). Without xdist (`-n 0`)
    modules run one at a time anyway."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        yield
        return
    exclusive = request.node.get_closest_marker("exclusive") is not None
    with HostShare(tmp_path_factory.getbasetemp().parent, exclusive):
        yield


@pytest.fixture
def ports() -> TestPorts:
    return allocate_ports()


@pytest.fixture
def cli_env():
    """Environment for running the console scripts of this venv."""
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONWARNINGS", None)
    return env


@pytest.fixture
def spawn(cli_env, tmp_path):
    """spawn(args...) starts a console script; every process is stopped when the test ends."""
    procs = []

    def _spawn(*args, name=None, env=None):
        log = tmp_path / f"{name or args[0]}-{len(procs)}.log"
        proc = Proc([str(a) for a in args], {**cli_env, **(env or {})}, log)
        procs.append(proc)
        return proc
    yield _spawn
    for p in procs:
        p.stop()


@pytest.fixture
def detached_fleet(cli_env, tmp_path, ports):
    """start(*extra) brings up a detached fleet on this test's ports and returns its endpoint; at
    teardown `fleet down`, then SIGKILL for any of its recorded processes still alive."""
    fp = FleetProcesses(ports.router)
    holder = {}

    def start(*extra, drones: int = 3):
        args = ["fleet", "up", "--drones", str(drones), "--detach", *ports.fleet_args(),
                "--log-dir", str(tmp_path), *map(str, extra)]
        r = subprocess.run(args, capture_output=True, text=True, env=cli_env, timeout=150)
        fp.record()
        log = tmp_path / "fleet.log"
        assert r.returncode == 0, r.stdout + r.stderr + (log.read_text() if log.exists() else "")
        fp.record(fleet_status(cli_env, ports.router))
        holder["started"] = True
        return ports.router
    start.processes = fp
    start.ports = ports
    yield start
    fp.record()
    subprocess.run(["fleet", "down", "--zenoh", ports.router], capture_output=True, text=True, env=cli_env,
                   timeout=90)
    for _ in range(50):
        if not fp.alive():
            break
        time.sleep(0.1)
    fp.kill()


@pytest.fixture(scope="session")
def px4_typestore():
    """rosbags' ROS 2 type store with the px4_msgs types we ship (flightlink/px4zenoh/msg/), as a
    ROS 2 tool would build it from the same .msg texts: the independent decoder/encoder/hasher."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from flightlink.px4zenoh.msgdef import load, msg_text
    from flightlink.px4zenoh.topics import ALL
    store = get_typestore(Stores.EMPTY)
    names = {t.type for t in ALL} | {"VehicleCommandAck"}
    for name in sorted(names | {n for m in names for n in load(m).nested}):    # nested types first is not needed
        store.register(get_types_from_msg(msg_text(name), f"px4_msgs/msg/{name}"))
    return store
