"""Opening Zenoh sessions the way every process of the fleet does: client mode (or router for the
embedded router of `fleet up`), multicast scouting off, explicit endpoints. The only place that
builds a zenoh.Config.

A config file (`--zenoh-config`, e.g. configs/zenoh/*.json5) is read first and our settings go on
top. Two things differ from zenohd's reading of the same file: a relative file path in it
(credentials, certificates, keys) is taken relative to the file's own directory, not to the
working directory; and a client session never applies the file's `access_control` block, which is
the router's to enforce (a router's file handed to a client would otherwise filter the client's
own traffic). docs/zenoh-security.md.

A file that is missing or that Zenoh cannot read (bad JSON5, an unknown key, a wrong type) is a
ConfigError naming the file, one line (`check_config_file`), never a "no router" in disguise."""
from __future__ import annotations

import json
import os
import re
import threading
import time
from typing import Callable

import zenoh

from flightcore.errors import ConfigError
from flightlink import process_exit

# The config keys that name files.
PATH_KEYS = ("transport/auth/usrpwd/dictionary_file",
             "transport/auth/pubkey/public_key_file", "transport/auth/pubkey/private_key_file",
             "transport/auth/pubkey/known_keys_file",
             "transport/link/tls/root_ca_certificate",
             "transport/link/tls/listen_certificate", "transport/link/tls/listen_private_key",
             "transport/link/tls/connect_certificate", "transport/link/tls/connect_private_key")


def undeclare_all(entities) -> None:
    """Undeclare Zenoh entities (subscribers, publishers, queryables, tokens), skipping None; one
    that fails (its session already closed) does not stop the others."""
    for e in entities:
        if e is None:
            continue
        try:
            e.undeclare()
        except Exception:
            pass


def close_all(sessions) -> None:
    """Close Zenoh sessions, skipping None; one that fails (closing already) does not stop the others."""
    for z in sessions:
        if z is not None:
            try:
                z.close()
            except Exception:
                pass


def _reason(exc: Exception) -> str:
    """Zenoh's complaint about a config file, on one line: where and what, no Rust source path."""
    text = str(exc).split(" at /")[0]
    pest = re.search(r"-->\s*(\d+):(\d+)", text)            # a JSON5 syntax error
    what = re.search(r"^\s*=\s*(.+)$", text, re.M)
    if pest and what:
        return f"line {pest[1]}, column {pest[2]}: {what[1].strip()}"
    serde = re.search(r'msg: "(.*?)", location: Some\(Location \{ line: (\d+), column: (\d+)', text)
    if serde:                                                 # valid JSON5, not a Zenoh config
        return f"line {serde[2]}, column {serde[3]}: {serde[1].split(', expected one of')[0]}"[:300]
    return " ".join(text.split())[:300]


# The lockstep clock's messages (flightlink/lockstep.py) are on every frame's critical path: sent
# at once (express: not held for batching), ahead of bulk traffic, and never dropped (BLOCK).
CLOCK_QOS = {"express": True, "priority": zenoh.Priority.REAL_TIME, "congestion_control": zenoh.CongestionControl.BLOCK}


def check_config_file(config_file: str) -> None:
    """ConfigError (one line naming the file) unless `config_file` is a Zenoh config we can use."""
    if not os.path.isfile(config_file):
        raise ConfigError(f"--zenoh-config: {config_file}: no such file")
    _from_file(config_file)


def _from_file(config_file: str) -> zenoh.Config:
    try:
        c = zenoh.Config.from_file(config_file)
    except Exception as exc:          # zenoh.ZError, or an OSError for a file it cannot read
        if not os.path.isfile(config_file):
            raise ConfigError(f"--zenoh-config: {config_file}: no such file") from None
        raise ConfigError(f"--zenoh-config: {config_file}: not a valid Zenoh config ({_reason(exc)})") from None
    base = os.path.dirname(os.path.abspath(config_file))
    for key in PATH_KEYS:
        value = json.loads(c.get_json(key))
        if isinstance(value, str) and value and not os.path.isabs(value):
            c.insert_json5(key, json.dumps(os.path.join(base, value)))
    return c


def config(mode: str = "client", connect: list[str] | None = None, listen: list[str] | None = None,
           config_file: str | None = None) -> zenoh.Config:
    c = _from_file(config_file) if config_file else zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    if mode == "client":
        c.insert_json5("access_control/enabled", "false")
    c.insert_json5("scouting/multicast/enabled", "false")
    if connect:
        c.insert_json5("connect/endpoints", json.dumps(connect))
    if listen:
        c.insert_json5("listen/endpoints", json.dumps(listen))
    return c


def _opened(session: zenoh.Session) -> zenoh.Session:
    process_exit.track(session)          # closed by end_process before the process ends
    return session


def open_client(endpoint: str, config_file: str | None = None) -> zenoh.Session:
    """A client session to the router at `endpoint`; raises zenoh.ZError when it is unreachable."""
    return _opened(zenoh.open(config("client", connect=[endpoint], config_file=config_file)))


def open_router(listen: str, config_file: str | None = None) -> zenoh.Session:
    return _opened(zenoh.open(config("router", listen=[listen], config_file=config_file)))


class BackgroundClient:
    """Keeps trying to open a client session in a thread; `on_open(session)` runs once it is up.
    For processes that must work without a router (a lone sitl flies over MAVLink alone)."""

    def __init__(self, endpoint: str, on_open: Callable[[zenoh.Session], None], retry_s: float = 2.0,
                 config_file: str | None = None):
        self.endpoint, self.on_open, self.retry_s, self.config_file = endpoint, on_open, retry_s, config_file
        self.session: zenoh.Session | None = None
        self.error: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="zenoh-connect", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                session = open_client(self.endpoint, self.config_file)
            except Exception as exc:     # unreachable router, bad config: retry, remember why
                self.error = str(exc).split(" at ")[0]
                self._stop.wait(self.retry_s)
                continue
            if self._stop.is_set():
                session.close()
                return
            self.session, self.error = session, None
            self.on_open(session)
            return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        if self.session is not None:
            try:
                self.session.close()
            except Exception:
                pass
            self.session = None


def wait_until(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.02) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(poll_s)
    return predicate()
