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
    `import mavsdk` is the gRPC wrapper, README.md); its mavsdk_server is its child, in its group."""

    def __init__(self, path: Path, env: dict):
        env = dict(env, PYTHONPATH=os.pathsep.join([str(EXAMPLES / "grpc_api"), env.get("PYTHONPATH", "")]),
                   PYTHONUNBUFFERED="1")
        self.log = path.with_suffix(".out")
        self._fh = self.log.open("w")
        self.p = subprocess.Popen([sys.executable, str(path)], stdout=self._fh, stderr=subprocess.STDOUT,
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
