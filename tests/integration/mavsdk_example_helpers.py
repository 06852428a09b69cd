"""MAVSDK-Python's own example scripts (tests/integration/mavsdk_examples/, unmodified) on one vehicle:
a copy whose connection string names the vehicle's API port, run in its own process group with the
gRPC API on its path, its output kept; and `fleet status` read for the leader's mode."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

EXAMPLES = Path(__file__).parent / "mavsdk_examples"
CONNECTION = b"udpin://0.0.0.0:14540"
GRPC_PORT = 50051                   # the scripts' System() starts mavsdk_server there


def example_copy(name: str, tmp_path: Path, instance: int) -> Path:
    """tmp_path/name: the vendored script with only its connection string changed to udpin on
    loopback, port 14540 + instance (asserted to occur exactly once)."""
    text = (EXAMPLES / name).read_bytes()
    assert text.count(CONNECTION) == 1, f"{name}: {text.count(CONNECTION)} connection strings"
    out = tmp_path / name
    out.write_bytes(text.replace(CONNECTION, f"udpin://127.0.0.1:{14540 + instance}".encode()))
    return out


class Script:
    """One example script running: `python script` with grpc_api first on PYTHONPATH (the scripts'
    `import mavsdk` is the gRPC wrapper, README.md); its mavsdk_server is its child, in its group.
    python: another interpreter (mavsdk3_python's), whose `import mavsdk` is the gRPC package itself."""

    def __init__(self, path: Path, env: dict, python: str | None = None):
        if python is None:
            env = dict(env, PYTHONPATH=os.pathsep.join([str(EXAMPLES / "grpc_api"), env.get("PYTHONPATH", "")]))
        env = dict(env, PYTHONUNBUFFERED="1")
        self.log = path.with_suffix(".out")
        self._fh = self.log.open("w")
        self.p = subprocess.Popen([python or sys.executable, str(path)], stdout=self._fh, stderr=subprocess.STDOUT,
                                  env=env, cwd=path.parent, start_new_session=True)

    def output(self) -> str:
        return self.log.read_text()

    def wait(self, timeout: float) -> tuple[int, str]:
        """Its exit code and output; stopped (and the test failed) if it outlives timeout."""
        try:
            rc = self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"{self.log.name}: still running after {timeout:g} s:\n{self.output()}")
        self._reap()
        return rc, self.output()

    def stop(self) -> str:
        """Ctrl-C, as its own loop asks ("press Ctrl-C to exit"), then its group is ended."""
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGINT)
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(5)
        self._reap()
        return self.output()

    def _reap(self) -> None:
        """Its mavsdk_server (same process group) ends with it; whatever is left is killed."""
        try:
            os.killpg(self.p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self._fh.close()

    def running(self) -> bool:
        return self.p.poll() is None


def run_example(name: str, tmp_path: Path, instance: int, env: dict, timeout: float) -> str:
    """The vendored script `name` run to its end against instance's API port: its output (exit 0 asserted)."""
    rc, out = Script(example_copy(name, tmp_path, instance), env).wait(timeout)
    assert rc == 0, f"{name} exited {rc}:\n{out}"
    return out


def lines_in(out: str, *lines: str) -> None:
    for line in lines:
        assert line in out, f"{line!r} not in the script's output:\n{out}"


def download_items(instance: int, mission_type: int) -> list:
    """The vehicle's stored items of mission_type, downloaded over its GCS link."""
    from flightlink import mission_client as mc
    link = mc.MissionLink(instance)
    items = mc.download(link, mission_type)
    link.close()
    assert items is not None, f"no download of mission type {mission_type} from instance {instance}"
    return items


def fleet_status(env: dict, router: str) -> dict | None:
    r = subprocess.run(["fleet", "status", "--json", "--zenoh", router], capture_output=True, text=True,
                       env=env, timeout=30)
    return json.loads(r.stdout) if r.returncode == 0 else None


def leader_mode(env: dict, router: str) -> str | None:
    doc = fleet_status(env, router)
    return None if doc is None else doc["vehicles"][doc["leader"]]["mode"]


def wait_quiet_port(port: int, timeout: float = 20.0) -> None:
    """mavsdk_server's gRPC port (50051, fixed by the scripts' System()) free again before the next."""
    import socket
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) != 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"TCP {port} still taken after {timeout:g} s")


MAVSDK3 = "mavsdk==3.17.4"
MAVSDK3_ENV = "STT_FLEET_MAVSDK3_PYTHON"


def mavsdk3_python() -> str:
    """The python of a venv holding MAVSDK-Python 3.17.4 (the gRPC package under its old name, with
    MAVSDK v3.17.4's mavsdk_server), which pip cannot install beside the clients extra's mavsdk 4.1:
    $STT_FLEET_MAVSDK3_PYTHON (.ci/run builds one), else a venv built once in the kernels' cache
    (flightlink/native/build.py cache_dir; under a lock, so two suites build it once). Skips the
    test, naming pip's answer, when pip cannot install it here (no package index)."""
    import fcntl

    import pytest

    from flightlink.native.build import cache_dir
    given = os.environ.get(MAVSDK3_ENV)
    if given:
        assert Path(given).is_file(), f"${MAVSDK3_ENV} names no file: {given}"
        return given
    base = cache_dir()
    venv = base / "mavsdk-3.17.4-venv"
    python = venv / "bin" / "python"
    with open(base / "mavsdk-3.17.4-venv.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = venv / "installed"           # written last: a build cut short is built again
        if not done.is_file():
            subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True, timeout=120)
            r = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", MAVSDK3], capture_output=True,
                               text=True, timeout=600)
            if r.returncode != 0:
                lines = (r.stderr or r.stdout).strip().splitlines()
                pytest.skip(f"pip could not install {MAVSDK3}: {lines[-1] if lines else r.returncode}")
            done.write_text(MAVSDK3 + "\n")
        return str(python)
