"""The integration tests' fixtures: a vehicle on the test's ports (the `sitl` MAVLink tests), a lone
one for MAVSDK-Python's example scripts, the fleet's key files (the signing tests), and the secure
Zenoh configs with the sessions a test opens (the Zenoh security tests). What they build on is in
the *_helpers.py modules beside this file; the suite-wide fixtures (`ports`, `spawn`, `cli_env`,
`detached_fleet`) are in tests/conftest.py."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from mavclient import MavClient
from mavsdk_example_helpers import GRPC_PORT, wait_quiet_port
from signing_helpers import PASSPHRASE
from sitl_helpers import listening_client
from zenoh_helpers import CONFIG_FILES, CONFIGS, Opened


@pytest.fixture
def vehicle(spawn, ports):
    """vehicle(*extra, listen=False) -> (instance, sitl process, API-link client), on this test's
    ports. The client calls the API link (14580+I) from an ephemeral port, as MAVSDK's udpout mode
    does; listen=True: it listens where the API link sends by default (14540+I), as MAVSDK's udpin."""
    made = []

    def _make(*extra, listen=False):
        k = 0
        if listen:
            client, k = listening_client(ports)
        else:
            client = MavClient.calling(14580 + ports.instance(0), ports.instance(0) + 1)
        made.append(client)
        inst = ports.instance(k)
        proc = spawn("sitl", *ports.sitl_args(k), "--zenoh", "none", *extra)
        client.connect(30.0)
        return inst, proc, client
    yield _make
    for c in made:
        c.close()


@pytest.fixture
def keys(tmp_path):
    """(the fleet's key file, one with a wrong passphrase)."""
    good, wrong = tmp_path / "fleet.key", tmp_path / "wrong.key"
    good.write_text(PASSPHRASE + "\n")
    wrong.write_text("not the fleet's passphrase\n")
    return good, wrong


@pytest.fixture
def zdir(tmp_path) -> Path:
    """The repository's configs/zenoh, copied: the files under test, never edited."""
    d = tmp_path / "zenoh"
    d.mkdir()
    for f in CONFIG_FILES:
        shutil.copy(CONFIGS / f, d / f)
    return d


@pytest.fixture
def opened():
    """Every session a test opens with opened.open(config), closed at teardown."""
    o = Opened()
    yield o
    o.close()


@pytest.fixture
def lone(spawn, ports):
    """lone(*sitl_args) -> instance: a `sitl` on an instance of this test whose 14540+I is free
    (MAVSDK-Python's example scripts' udpin port), no Zenoh; MAVSDK's gRPC port free of the script
    before."""
    from mavsdk_helpers import api_instance

    def start(*extra) -> int:
        wait_quiet_port(GRPC_PORT)
        k = api_instance(ports)
        spawn("sitl", *ports.sitl_args(k), "--zenoh", "none", *extra)
        return ports.instance(k)
    return start
