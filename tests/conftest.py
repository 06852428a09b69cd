import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def pytest_collection_modifyitems(items):
    for item in items:
        parts = Path(str(item.fspath)).parts
        if "unit" in parts:
            item.add_marker(pytest.mark.unit)
        elif "integration" in parts:
            item.add_marker(pytest.mark.integration)


@pytest.fixture
def cli_env():
    """Environment for running the console scripts of this venv."""
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONWARNINGS", None)
    return env


import itertools
import signal
import subprocess

_instances = itertools.count(11)


def next_instance() -> int:
    """A fresh instance number per test, so no two tests share ports."""
    return next(_instances)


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


@pytest.fixture
def spawn(cli_env, tmp_path):
    """spawn(args...) starts a console script; every process is stopped when the test ends."""
    procs = []

    def _spawn(*args, name=None):
        log = tmp_path / f"{name or args[0]}-{len(procs)}.log"
        proc = Proc([str(a) for a in args], cli_env, log)
        procs.append(proc)
        return proc
    yield _spawn
    for p in procs:
        p.stop()
