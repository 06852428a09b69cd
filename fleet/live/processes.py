"""Child processes of a fleet (sitl vehicles, separate agents) and the run file that lets
`fleet down` / `fleet status` find a detached fleet."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Child:
    role: str
    vehicle: str | None          # the vehicle, or "uav0-uav7" for a process hosting several
    popen: subprocess.Popen
    log_path: Path | None
    vehicles: tuple = ()         # every vehicle this process hosts

    argv: tuple = ()

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self):
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def wait(self, timeout: float) -> None:
        self.popen.wait(timeout)


@dataclass
class ForeignChild:
    """A process another manager started (found in its run file by `fleet resume`): known by pid."""

    role: str
    vehicle: str | None
    pid: int
    log_path: Path | None
    vehicles: tuple = ()
    argv: tuple = ()
    returncode = None

    def alive(self) -> bool:
        return pid_alive(self.pid) and not _zombie(self.pid)

    def wait(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while self.alive():
            if time.monotonic() > end:
                raise subprocess.TimeoutExpired(str(self.pid), timeout)
            time.sleep(0.05)


def _zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return False


SMALL_FLEET = 4        # up to this many vehicles, every link runs PX4 SITL's own modes


def sitl_link_modes(drones: int, gcs_mode: str | None = None, api_mode: str | None = None) -> list[str]:
    """The `sitl` arguments that pick each link's PX4 mavlink mode (`mavlink start -m`) for a fleet.

    Every link streams from boot, as PX4's do, and in a fleet nobody may listen on the GCS port or on
    the API link's 14540+I (MAVSDK's, kept free for the user: the agents fly the payload link): a
    small fleet keeps PX4 SITL's NORMAL on the GCS link (50 Hz streams, about 260 messages a second
    per vehicle) and ONBOARD on the API link (about 370), a larger one runs MINIMAL on both (about
    18), the way PX4 saves a constrained link. A client that wants more asks for it with
    SET_MESSAGE_INTERVAL, in any mode. The payload link stays ONBOARD (sitl's default): its agent
    sets the rates it reads and turns the rest off (fleet/live/agent/mavlink_io.py), as it does on
    the API link when it flies that one (`fleet up --agent-port-base 14540`)."""
    small = drones <= SMALL_FLEET
    gcs = gcs_mode or ("normal" if small else "minimal")
    return ["--gcs-mode", gcs, "--api-mode", api_mode or ("onboard" if small else "minimal")]


def sitl_realism_args(sensors: str | None = None, motor_tau_s: float | None = None,
                      log_dir: str | None = None) -> list[str]:
    """The `sitl` arguments of `fleet up --sensors / --motor-tau`: each vehicle's sensors profile
    (its estimator then replaces the truth in everything it reports) and rotor lag; with a log
    directory and non-ideal sensors, each vehicle writes its truth there (uav<I>-truth.csv)."""
    out = []
    if sensors is not None:
        out += ["--sensors", sensors]
        if sensors != "ideal" and log_dir:
            out += ["--truth-dir", str(log_dir)]
    if motor_tau_s is not None:
        out += ["--motor-tau", repr(float(motor_tau_s))]
    return out


def python_module(module: str, *args) -> list[str]:
    return [sys.executable, "-m", module, *map(str, args)]


def start(role: str, vehicle: str | None, argv: list[str], log_path: Path | None, vehicles: tuple = ()) -> Child:
    out = open(log_path, "w") if log_path else subprocess.DEVNULL
    try:
        p = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             start_new_session=True)
    finally:
        if log_path:
            out.close()
    return Child(role, vehicle, p, log_path, tuple(vehicles) or ((vehicle,) if vehicle else ()), tuple(argv))


def stop_all(children: list[Child], timeout_s: float = 3.0) -> None:
    """SIGTERM every child's process group, then SIGKILL what is left: no orphans."""
    for c in children:
        if c.alive():
            _signal(c, signal.SIGTERM)
    end = time.monotonic() + timeout_s
    for c in children:
        try:
            c.wait(max(0.05, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            _signal(c, signal.SIGKILL)
            try:
                c.wait(5)
            except subprocess.TimeoutExpired:
                pass


def _signal(c, sig) -> None:
    try:
        os.killpg(c.pid, sig)        # every child leads its own session (start_new_session)
    except (ProcessLookupError, PermissionError):
        try:
            os.kill(c.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


def run_dir() -> Path:
    d = Path(os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()) / f"stt-fleet-{os.getuid()}"
    d.mkdir(parents=True, exist_ok=True)
    return d


def run_file(endpoint: str) -> Path:
    safe = "".join(ch if ch.isalnum() else "_" for ch in endpoint)
    return run_dir() / f"fleet-{safe}.json"


def write_run_file(endpoint: str, info: dict) -> Path:
    path = run_file(endpoint)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(info))
    tmp.replace(path)
    return path


def read_run_file(endpoint: str) -> dict | None:
    try:
        return json.loads(run_file(endpoint).read_text())
    except (OSError, ValueError):
        return None


def remove_run_file(endpoint: str, pid: int) -> None:
    info = read_run_file(endpoint)
    if info is not None and info.get("pid") == pid:
        run_file(endpoint).unlink(missing_ok=True)


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
