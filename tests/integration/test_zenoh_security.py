"""The secure Zenoh configs of configs/zenoh/ with real sessions on loopback (docs/zenoh-security.md).

Every test copies the repository's files (router-secure.json5, client-*.json5, credentials.txt)
into a temporary directory and opens them through fleet.zsession, as `fleet up`, `sitl` and `gcs`
do with --zenoh-config. The certificates the files name (certs/*.pem, beside them) are made here
with openssl for the TLS test. The usrpwd and ACL tests run over tcp, so they need no openssl:
they lift the files' `protocols: ["tls"]` restriction on the zenoh.Config fleet.zsession built.
127.0.0.1 only, multicast scouting off (fleet.zsession), each test its own ports (7801..).
"""
from __future__ import annotations

import json
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest
import zenoh

from fleet import keys, zsession
from fleet.operator import STATUS_KEY

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs" / "zenoh"
CREDENTIALS = {"fleet": "fleet-change-me", "operator": "operator-change-me"}   # credentials.txt

DELIVERY_S = 3.0      # an allowed sample or reply arrives well within this on loopback
SILENCE_S = 0.5       # after the barrier, how long a denied message gets to show up anyway
DENIED_QUERY_S = 0.8  # the timeout of a query the router drops (nobody answers it)


@pytest.fixture
def zdir(tmp_path) -> Path:
    """The repository's configs/zenoh, copied: the files under test, never edited."""
    d = tmp_path / "zenoh"
    d.mkdir()
    for f in ["router-secure.json5", "client-fleet.json5", "client-operator.json5", "credentials.txt"]:
        shutil.copy(CONFIGS / f, d / f)
    return d


class Opened:
    """Every session a test opens, closed at teardown (clients first, the router last)."""

    def __init__(self):
        self.sessions: list[zenoh.Session] = []

    def open(self, c: zenoh.Config) -> zenoh.Session:
        s = zenoh.open(c)
        self.sessions.append(s)
        return s

    def close(self):
        for s in reversed(self.sessions):
            try:
                s.close()
            except Exception:
                pass


@pytest.fixture
def opened():
    o = Opened()
    yield o
    o.close()


def cfg(mode: str, file: Path | None, endpoint: str, tcp: bool = False, **overrides) -> zenoh.Config:
    """fleet.zsession's config for `file` (router: listen on endpoint, client: connect to it)."""
    c = (zsession.config("router", listen=[endpoint], config_file=str(file) if file else None) if mode == "router"
         else zsession.config("client", connect=[endpoint], config_file=str(file) if file else None))
    if tcp:
        c.insert_json5("transport/link/protocols", json.dumps(["tcp"]))
    for key, value in overrides.items():
        c.insert_json5(key.replace("__", "/"), json.dumps(value))
    return c


def collect(session: zenoh.Session, key: str) -> list:
    got: list = []
    session.declare_subscriber(key, lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
    return got


def wait_for(got: list, n: int = 1, timeout: float = DELIVERY_S) -> list:
    zsession.wait_until(lambda: len(got) >= n, timeout)
    return got


def make_certs(certs: Path, name: str = "fleet-test-ca") -> None:
    """A throwaway CA and a router certificate for 127.0.0.1 / localhost, as docs/zenoh-security.md."""
    certs.mkdir(parents=True, exist_ok=True)
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    (certs / "router-ext.cnf").write_text("basicConstraints=critical,CA:FALSE\n"
                                          "keyUsage=critical,digitalSignature,keyEncipherment\n"
                                          "extendedKeyUsage=serverAuth\n"
                                          "subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    for args in (["req", "-x509", *ec, "-days", "2", "-subj", f"/CN={name}", "-keyout", "ca-key.pem", "-out", "ca.pem"],
                 ["req", *ec, "-subj", "/CN=fleet-router", "-keyout", "router-key.pem", "-out", "router.csr"],
                 ["x509", "-req", "-in", "router.csr", "-CA", "ca.pem", "-CAkey", "ca-key.pem", "-CAcreateserial",
                  "-days", "2", "-extfile", "router-ext.cnf", "-out", "router.pem"]):
        subprocess.run(["openssl", *args], cwd=certs, check=True, capture_output=True, timeout=30)


# -- (a) user/password authentication ---------------------------------------------------------

def test_the_client_files_carry_the_passwords_of_credentials_txt(zdir):
    users = dict(line.split(":", 1) for line in (zdir / "credentials.txt").read_text().split())
    assert users == CREDENTIALS
    for user in users:
        c = zsession.config("client", connect=["tls/127.0.0.1:7447"], config_file=str(zdir / f"client-{user}.json5"))
        got = {k: json.loads(c.get_json(f"transport/auth/usrpwd/{k}")) for k in ("user", "password")}
        assert got == {"user": user, "password": users[user]}
        # relative paths are the file's own directory's (fleet.zsession), not the working directory's
        assert json.loads(c.get_json("transport/link/tls/root_ca_certificate")) == str(zdir / "certs" / "ca.pem")
    r = zsession.config("router", listen=["tls/127.0.0.1:7447"], config_file=str(zdir / "router-secure.json5"))
    assert json.loads(r.get_json("transport/auth/usrpwd/dictionary_file")) == str(zdir / "credentials.txt")
    assert json.loads(r.get_json("access_control/enabled")) is True
    assert json.loads(r.get_json("transport/link/protocols")) == ["tls"]
    # the router's file handed to a client session (the manager's, inside `fleet up`): the
    # fleet's identity, no ACL of its own (the router enforces it)
    c = zsession.config("client", connect=["tls/127.0.0.1:7447"], config_file=str(zdir / "router-secure.json5"))
    assert json.loads(c.get_json("transport/auth/usrpwd/user")) == "fleet"
    assert json.loads(c.get_json("access_control/enabled")) is False


def test_usrpwd_only_clients_with_the_right_password_join(zdir, opened):
    ep = "tcp/127.0.0.1:7801"
    opened.open(cfg("router", zdir / "router-secure.json5", ep, tcp=True))
    listener = opened.open(cfg("client", zdir / "client-operator.json5", ep, tcp=True))
    got = collect(listener, "fleet/*/state")
    time.sleep(0.2)

    # the fleet's own way in, without a config file: refused at once
    t0 = time.monotonic()
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        opened.sessions.append(zsession.open_client(ep))
    assert time.monotonic() - t0 < 2.0
    refused = {
        "wrong password": cfg("client", zdir / "client-fleet.json5", ep, tcp=True,
                              transport__auth__usrpwd__password="fleet-guess"),
        "unknown user": cfg("client", zdir / "client-fleet.json5", ep, tcp=True,
                            transport__auth__usrpwd__user="intruder"),
        "the operator's user with the fleet's password": cfg("client", zdir / "client-operator.json5", ep, tcp=True,
                                                             transport__auth__usrpwd__password=CREDENTIALS["fleet"]),
        "a user without a password": cfg("client", zdir / "client-fleet.json5", ep, tcp=True,
                                         transport__auth__usrpwd__password=None),
    }
    for why, c in refused.items():
        t0 = time.monotonic()
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            opened.open(c)
            pytest.fail(f"{why}: joined")
        assert time.monotonic() - t0 < 2.0, f"{why}: refused, but only after {time.monotonic() - t0:.1f} s"

    # the same file with the password of credentials.txt joins, publishes, is received
    vehicle = opened.open(cfg("client", zdir / "client-fleet.json5", ep, tcp=True))
    vehicle.put(keys.state("uav7"), b"from fleet")
    assert wait_for(got) == [("fleet/uav7/state", b"from fleet")]


# -- (b) TLS ----------------------------------------------------------------------------------

@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is not installed: cannot make the test's certificates")
def test_tls_clients_need_the_fleet_ca(zdir, opened, tmp_path):
    make_certs(zdir / "certs")                    # where the configs look: certs/ beside them
    make_certs(tmp_path / "other", name="someone-else-ca")
    ep = "tls/127.0.0.1:7802"
    opened.open(cfg("router", zdir / "router-secure.json5", ep))
    with pytest.raises(zenoh.ZError, match="(?i)unsupported protocol"):     # TLS only: no clear-text listener
        opened.open(cfg("router", zdir / "router-secure.json5", "tcp/127.0.0.1:7803"))

    # with the CA (and the passwords) the fleet and the operator connect and exchange data
    vehicle = opened.open(cfg("client", zdir / "client-fleet.json5", ep))
    operator = opened.open(cfg("client", zdir / "client-operator.json5", ep))
    wind, state = collect(vehicle, keys.wind("uav0")), collect(operator, keys.state("uav0"))
    time.sleep(0.2)
    operator.put(keys.wind("uav0"), b'{"kind": "clear"}')
    vehicle.put(keys.state("uav0"), b"state over tls")
    assert wait_for(wind) == [("fleet/uav0/sim/wind", b'{"kind": "clear"}')]
    assert wait_for(state) == [("fleet/uav0/state", b"state over tls")]

    refused = {
        "no CA (the system's roots)": cfg("client", zdir / "client-fleet.json5", ep,
                                          transport__link__tls__root_ca_certificate=None),
        "another CA": cfg("client", zdir / "client-fleet.json5", ep,
                          transport__link__tls__root_ca_certificate=str(tmp_path / "other" / "ca.pem")),
        "no config file at all": cfg("client", None, ep),
        "clear tcp to the TLS port": cfg("client", None, ep.replace("tls/", "tcp/")),
        "the fleet file on a tcp endpoint": cfg("client", zdir / "client-fleet.json5", ep.replace("tls/", "tcp/")),
    }
    for why, c in refused.items():
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            opened.open(c)
            pytest.fail(f"{why}: connected")


# -- (c) access control -------------------------------------------------------------------------

class Manager:
    """The manager's queryables (fleet/*/offset, fleet/formation, fleet/manager/status) and an
    agent's (fleet/<vid>/agent), on `fleet` sessions: each remembers the queries that reached it."""

    def __init__(self, session: zenoh.Session, agent: zenoh.Session):
        self.seen: list[str] = []
        self.lock = threading.Lock()
        for s, key in ((session, "fleet/*/offset"), (session, keys.FORMATION), (session, STATUS_KEY),
                       (agent, "fleet/uav1/agent")):
            s.declare_queryable(key, self._answer)

    def _answer(self, query) -> None:
        with self.lock:
            self.seen.append(str(query.key_expr))
        query.reply(query.key_expr, json.dumps({"ok": True, "key": str(query.key_expr)}))

    def take(self) -> list[str]:
        with self.lock:
            seen, self.seen = self.seen, []
        return seen


def ask(session: zenoh.Session, key: str, timeout: float) -> list[dict]:
    return [json.loads(r.ok.payload.to_bytes()) for r in session.get(key, payload=b"{}", timeout=timeout)
            if r.ok is not None]


def test_acl_only_the_operator_commands_the_fleet(zdir, opened):
    ep = "tcp/127.0.0.1:7804"
    opened.open(cfg("router", zdir / "router-secure.json5", ep, tcp=True))
    fleet = lambda: opened.open(cfg("client", zdir / "client-fleet.json5", ep, tcp=True))
    sitl, agent, mgr_session, intruder = fleet(), fleet(), fleet(), fleet()
    operator = opened.open(cfg("client", zdir / "client-operator.json5", ep, tcp=True))
    manager = Manager(mgr_session, agent)
    wind = collect(sitl, "fleet/uav0/sim/wind")
    states = collect(mgr_session, "fleet/*/state")      # the manager's view (and the barrier's)
    time.sleep(0.3)

    def barrier(session, key: str, got: list, tag: str) -> None:
        """`session` sends an allowed sample after the messages under test; once it has arrived, the
        router has handled everything that session sent before it (one link, in order)."""
        n = len(got)
        session.put(key, tag.encode())
        assert wait_for(got, n + 1)[-1] == (key, tag.encode()), f"barrier {tag!r} lost"
        del got[n]
        time.sleep(SILENCE_S)

    # wind: the operator's reaches the vehicle ...
    operator.put(keys.wind("uav0"), b"operator pulse")
    assert wait_for(wind) == [("fleet/uav0/sim/wind", b"operator pulse")]
    wind.clear()
    # ... the fleet user's does not, on the key or on any wildcard that would reach the vehicle
    for key in ["fleet/uav0/sim/wind", "fleet/*/sim/wind", "fleet/uav0/sim/*", "fleet/uav0/**", "fleet/**"]:
        intruder.put(key, b"fleet pulse")
    intruder.delete("fleet/uav0/sim/wind")
    barrier(intruder, keys.state("uav9"), states, "after the fleet's wind")
    assert wind == []
    # nor may the operator spoof the fleet's telemetry
    operator.put(keys.state("uav0"), b"spoofed")
    barrier(operator, keys.wind("uav0"), wind, "after the operator's state")
    assert states == [] and wind == []

    # queries: the operator's reach the manager and are answered ...
    for key in [keys.offset("uav1"), keys.FORMATION, STATUS_KEY]:
        assert ask(operator, key, DELIVERY_S) == [{"ok": True, "key": key}], key
        assert manager.take() == [key]
    # ... the fleet user's (and wildcards reaching the same queryables) never reach them
    for key in [keys.offset("uav1"), "fleet/*/offset", "fleet/uav1/*", "fleet/formation", "fleet/**"]:
        t0 = time.monotonic()
        assert ask(intruder, key, DENIED_QUERY_S) == [], key
        assert time.monotonic() - t0 < DENIED_QUERY_S + 1.0
    assert manager.take() == []
    # the operator cannot go around the manager to a vehicle's agent
    assert ask(operator, "fleet/uav1/agent", DENIED_QUERY_S) == []
    assert manager.take() == []

    # the fleet's own traffic is allowed: the manager calls its agents, asks the status, sees
    # telemetry and the simulator's status, and liveliness works for everyone
    assert ask(mgr_session, "fleet/uav1/agent", DELIVERY_S) == [{"ok": True, "key": "fleet/uav1/agent"}]
    assert ask(intruder, STATUS_KEY, DELIVERY_S) == [{"ok": True, "key": STATUS_KEY}]
    assert manager.take() == ["fleet/uav1/agent", STATUS_KEY]
    sim = collect(mgr_session, "fleet/*/sim/status")
    alive: list = []
    mgr_session.liveliness().declare_subscriber(keys.ALIVE_ALL, lambda s: alive.append(str(s.key_expr)))
    time.sleep(0.2)
    sitl.put(keys.sim_status("uav0"), b"rtf 1.0")
    token = sitl.liveliness().declare_token(keys.alive("sitl", "uav0"))
    assert wait_for(sim) == [("fleet/uav0/sim/status", b"rtf 1.0")]
    assert zsession.wait_until(lambda: alive == ["fleet/alive/sitl/uav0"], DELIVERY_S), alive
    found = [str(r.ok.key_expr) for r in operator.liveliness().get("fleet/alive/sitl/*", timeout=DELIVERY_S)
             if r.ok is not None]
    assert found == ["fleet/alive/sitl/uav0"]
    token.undeclare()
