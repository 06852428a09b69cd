"""`gcs` against one live fleet on loopback, shared by this module's tests: status, offsets,
presets, wind, trajectory, the separation alarm, and every refusal as one line with a non-zero exit.

The tests share one fleet (`shared`, three vehicles of `live-circle`, brought up once for the
module). They never rely on what an earlier test did: the `fleet` fixture puts the formation back
to the scenario's (wind cleared, the scenario's offsets) and waits until every vehicle is in
OFFBOARD, in its slot and settled before the test starts; a test that changes the leader's
trajectory sets a 2 m / 10 s circle again when it ends. Tests whose changes cannot be undone
(a vehicle switched to Hold) or that need another scenario bring up their own fleet, in
test_gcs_own_fleet.py: a test with a port block of its own does not belong here (`shared` checks
that this module has fewer of them than conftest's BLOCKS_PER_SLOT). Every wait is on a condition
with a generous timeout; what is asserted is behaviour, never the host's speed. The bounds
(SETTLED_M, IN_FORMATION_M): gcs_helpers.py.
"""
from __future__ import annotations

import json
import math
import os
import re
import socket
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gcs_helpers import (
    IN_FORMATION_M,
    MIN_SEPARATION_M,
    SCENARIO_OFFSETS,
    SETTLED_M,
    Fleet,
    bring_up,
    ok_json,
    refused,
    summary,
    take_down,
)
from harness import BIN, BLOCKS_PER_SLOT, FleetProcesses, allocate_ports
from waiting import WAIT_S


@pytest.fixture(scope="module")
def shared(request, tmp_path_factory):
    """One three-vehicle live-circle fleet for the tests that can put back what they change.
    Its ports are allocated as a test's are; conftest hands blocks out in turn and reuses one after
    BLOCKS_PER_SLOT, so the module's tests with blocks of their own must be fewer than that."""
    own = [i.name for i in request.session.items if i.module is request.module and "ports" in i.fixturenames]
    assert len(own) < BLOCKS_PER_SLOT, f"{own}: the shared fleet's block would be handed to one of them"
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONWARNINGS", None)
    ports = allocate_ports()
    log_dir = tmp_path_factory.mktemp("gcs-fleet")
    fp = FleetProcesses(ports.router)
    try:
        bring_up(env, ports, log_dir, fp)
        yield Fleet(env, ports.router, ports, log_dir)
    finally:
        take_down(env, fp)


@pytest.fixture
def fleet(shared) -> Fleet:
    """The shared fleet as the scenario has it, whatever ran before: wind cleared, the scenario's
    offsets, every vehicle settled."""
    f = shared
    ok_json(f.gcs("wind", "clear", "all", "--json"))
    shown = ok_json(f.gcs("formation", "show", "--json"))
    assert shown["leader"] == f.leader, f"the shared fleet's leader changed: {shown}"
    for vid, d in zip(f.followers, SCENARIO_OFFSETS):
        if max(abs(a - b) for a, b in zip(shown["offsets"][vid], d)) > 1e-9:
            ok_json(f.gcs("offset", "set", vid, *d, "--json"))
    f.wait_settled()
    return f


def read_csv(path: Path) -> list[dict]:
    """An agent's CSV log (a row per setpoint), complete lines only: it is being written."""
    text = path.read_text()
    lines = text.split("\n")
    header, body = lines[0].split(","), lines[1:-1]          # the last piece is "" or a partial line
    rows = []
    for line in body:
        parts = line.split(",")
        if len(parts) == len(header):
            rows.append({k: (v if k in ("phase", "role") else float(v)) for k, v in zip(header, parts)})
    return rows


class GroundStation:
    """A ground station on the fleet's GCS port, where every vehicle's GCS link streams from boot
    (PX4's default partner): it reads all the time, as QGroundControl does (a socket left unread
    fills with telemetry within seconds and drops what comes next), and keeps every STATUSTEXT
    by the system id that sent it."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.texts: list[tuple[int, str]] = []
        self.running = True
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        while self.running:
            try:
                data = self.sock.recv(65536)
            except socket.timeout:
                continue
            except OSError:
                return
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == "STATUSTEXT":
                    text = m.text if isinstance(m.text, str) else m.text.decode("utf-8", "replace")
                    self.texts.append((m.get_srcSystem(), text))

    def wait_text(self, sysid: int, pattern: str, timeout: float = WAIT_S) -> str:
        end = time.monotonic() + timeout
        while True:
            for s, t in list(self.texts):
                if s == sysid and re.search(pattern, t):
                    return t
            if time.monotonic() > end:
                raise AssertionError(f"no STATUSTEXT matching {pattern!r} from system {sysid} within {timeout:g} s; "
                                     f"got {self.texts}")
            time.sleep(0.2)

    def close(self) -> None:
        self.running = False
        self.reader.join(2.0)
        self.sock.close()


# -- the shared fleet -----------------------------------------------------------------------------

def test_status_json_shape(fleet):
    v = fleet.status()
    lead, (f1, f2) = fleet.leader, fleet.followers
    assert set(v) == set(fleet.vids)
    assert v[lead]["mode"] == "OFFBOARD" and v[lead]["armed"] is True and v[lead]["offset_m"] is None
    assert v[lead]["formation_error_m"] is None and len(v[lead]["position_enu_m"]) == 3
    for f, d in zip((f1, f2), SCENARIO_OFFSETS):
        assert v[f]["offset_m"] == pytest.approx(d, abs=1e-3), (f, v[f])
        assert v[f]["formation_error_m"] < SETTLED_M, (f, v[f])
        # the follower sits at its slot: p_f = p_leader - d (the error above says so, the positions too)
        slot = [a - b for a, b in zip(v[lead]["position_enu_m"], d)]
        # (each position as of its own last sample: 10 ms apart at 100 Hz are 1.3 cm on this circle)
        assert math.dist(v[f]["position_enu_m"], slot) < 0.1, (f, v[f]["position_enu_m"], slot)
    assert all(x["link"]["healthy"] and x["wind_m_s"] is None and not x["pulse_active"] for x in v.values())
    doc = ok_json(fleet.gcs("status", "--json"))
    assert doc["leader"] == lead and doc["phase"] == "fly" and doc["scenario"] == "live-circle"
    table = fleet.gcs("status").stdout.splitlines()
    for vid in fleet.vids:
        row = [line for line in table if line.startswith(vid + " ")]
        assert len(row) == 1 and "OFFBOARD" in row[0] and row[0].rstrip().endswith("ok"), (vid, table)


def test_offset_set_moves_the_follower_smoothly(fleet):
    """GIVEN follower 1 settled at d = (1, 1, 0.2)
    WHEN the operator sets d = (1.5, 1.5, 0.2) over 2 s
    THEN the manager answers with the offset and the duration, the follower's d(t) moves there
         without a jump (never faster than the README's 1 m/s peak) in 2 s, and with d' and d''
         fed forward the follower stays in formation (error under the manager's 5 cm) all along,
         every setpoint counted (the agent's CSV log). (Measured: 2-21 mm; a jump would be the
         whole 0.71 m.) d(t) runs on the agents' wall clock (fleet/live/agent/core.py: offsets and
         staleness on the wall clock), so its duration and speed are read in wall_s, the instant
         each row's d was sampled at: in sim time they depend on the host keeping the vehicles at
         rtf 1 (a clean-clone CI run under load read 1.733 s of vehicle time for the 2 s)."""
    f1 = fleet.followers[0]
    old, new = SCENARIO_OFFSETS[0], [1.5, 1.5, 0.2]
    got = ok_json(fleet.gcs("offset", "get", f1, "--json"))
    assert got["offsets"] == {f1: old}
    doc = ok_json(fleet.gcs("offset", "set", f1, *new, "--duration", "2", "--json"))
    assert doc["ok"] and doc["vehicle"] == f1 and doc["offset_m"] == new and doc["duration_s"] == 2.0, doc
    fleet.wait_settled({f1: new, fleet.followers[1]: SCENARIO_OFFSETS[1]})
    assert ok_json(fleet.gcs("offset", "get", "--json"))["offsets"] == {f1: new, fleet.followers[1]: SCENARIO_OFFSETS[1]}

    # the agent's CSV (6 significant digits): d(t) leaves `old` at row `first`, reaches `new` at `last`
    csv = fleet.log_dir / f"{f1}.csv"
    d_of = lambda r: [r["dx"], r["dy"], r["dz"]]
    at = lambda r, d: max(abs(a - b) for a, b in zip(d_of(r), d)) < 1e-5
    deadline = time.monotonic() + WAIT_S
    while True:                                    # the CSV is buffered: wait until 1 s past the transition
        rows = [r for r in read_csv(csv) if r["phase"] == "fly"]
        last = next((i for i, r in enumerate(rows) if at(r, new)), None)
        if last is not None and rows[-1]["sim_s"] > rows[last]["sim_s"] + 1.0:
            break
        assert time.monotonic() < deadline, f"{csv}: d(t) never reached {new} within {WAIT_S:g} s"
        time.sleep(0.5)
    first = max(i for i in range(last) if at(rows[i], old)) + 1
    assert all(not at(r, old) and not at(r, new) for r in rows[first:last]), "d(t) went back and forth"
    w0, w1 = rows[first - 1]["wall_s"], rows[last]["wall_s"]
    assert 1.9 <= w1 - w0 <= 2.1, f"the 2 s transition took {w1 - w0:.3f} s of the agent's clock"
    t0, t1 = rows[first - 1]["sim_s"], rows[last]["sim_s"]
    window = [r for r in rows if t0 - 0.5 <= r["sim_s"] <= t1 + 2.0]
    worst = max(math.sqrt(r["ex"] ** 2 + r["ey"] ** 2 + r["ez"] ** 2) for r in window)
    assert worst < IN_FORMATION_M, f"formation error reached {worst * 1000:.1f} mm during the offset change"
    # no jump: over every 5 setpoints (50 ms) d(t) moves at most at the README's 1 m/s peak (this
    # 0.71 m in 2 s peaks at 0.66 m/s), and always towards `new`
    path = rows[first - 1:last + 1]
    speeds = [math.dist(d_of(b), d_of(a)) / (b["wall_s"] - a["wall_s"]) for a, b in zip(path, path[5:])]
    assert len(path) > 150 and max(speeds) <= 1.0, f"d(t) moved at up to {max(speeds):.2f} m/s ({len(path)} rows)"
    # d is sampled at the instant each setpoint is for (AgentCore.vehicle_now: the vehicle's time,
    # which a newer sample sets back when it shows the vehicle behind the agent's estimate, as
    # after a freeze of the host); rows are in the order written, so the way d went is read in
    # the order of those instants (sim_s), not of the rows
    remaining = [math.dist(d_of(r), new) for r in sorted(path, key=lambda r: r["sim_s"])]
    assert all(b <= a + 1e-5 for a, b in zip(remaining, remaining[1:])), "d(t) turned back on its way"


def test_offset_refusals(fleet):
    lead, f2 = fleet.leader, fleet.followers[1]
    n = fleet.ports.instance(7)                          # in this test's block, but no vehicle of the fleet
    refused(fleet.gcs("offset", "set", lead, "1", "1", "1"), f"{lead} is the leader", code=2)
    refused(fleet.gcs("offset", "set", str(n), "1", "1", "1"), f"uav{n}: no such vehicle", code=2)
    refused(fleet.gcs("offset", "set", f2, "30", "0", "0"), "beyond the 20 m maximum", code=2)
    refused(fleet.gcs("offset", "set", f2, "0", "0", "0.1"), f"its slot comes within 0.10 m of {lead}", code=2)
    cur = ok_json(fleet.gcs("offset", "get", f2, "--json"))["offsets"][f2]
    mirror = (-cur[0], -cur[1], cur[2])                 # its straight path crosses the leader
    refused(fleet.gcs("offset", "set", f2, *mirror), "its path comes within", code=2)
    refused(fleet.gcs("offset", "set", f2, "nan", "0", "0"), "finite", code=2)
    refused(fleet.gcs("offset", "set", f2, "x", "0", "0"), "invalid float value", code=2)
    r = fleet.gcs("offset", "set", f2, "0", "0", "0.1", "--json")
    assert r.returncode == 1 and json.loads(r.stdout)["ok"] is False, r
    # nothing refused moved anything
    assert ok_json(fleet.gcs("formation", "show", "--json"))["offsets"] == dict(zip(fleet.followers, SCENARIO_OFFSETS))


def test_formation_preset_and_show(fleet):
    """GIVEN the scenario's slots d_1 = (1, 1, 0.2), d_2 = (-1, -1, 0.4)
    WHEN the operator asks for a wedge with 2 m spacing (slots d = (2, +-2, 0))
    THEN each follower takes the slot of least total travel (d_1 -> (2, 2, 0), d_2 -> (2, -2, 0)),
         `formation show` says so, both fly there and settle; bad presets are refused."""
    f1, f2 = fleet.followers
    doc = ok_json(fleet.gcs("formation", "preset", "wedge", "--spacing", "2", "--json"))
    assert doc["ok"] and set(doc["vehicles"]) == {f1, f2}, doc
    wedge = {f1: [2.0, 2.0, 0.0], f2: [2.0, -2.0, 0.0]}
    assert {v: a["offset_m"] for v, a in doc["vehicles"].items()} == wedge
    shown = ok_json(fleet.gcs("formation", "show", "--json"))
    assert shown["offsets"] == wedge and shown["leader"] == fleet.leader
    assert shown["min_separation_m"] == MIN_SEPARATION_M and shown["max_offset_m"] == 20.0
    refused(fleet.gcs("formation", "preset", "wedge", "--spacing", "0.2"), "minimum separation")
    refused(fleet.gcs("formation", "preset", "blob"), "expected one of line, wedge")
    fleet.wait_settled(wedge)


def test_wind_pulse_set_clear(fleet):
    """GIVEN the settled fleet
    WHEN a long pulse goes to `all`, a gusty wind to follower 1, then `wind clear` (no vehicle: all)
    THEN every vehicle shows the pulse, only follower 1 the wind, and after the clear no vehicle
         shows either (clear ends a pulse too) and every follower settles back under SETTLED_M."""
    f1 = fleet.followers[0]
    doc = ok_json(fleet.gcs("wind", "pulse", "all", "--force", "0.5,0.5,0", "--duration", "60", "--json"))
    assert doc["vehicles"] == fleet.vids and doc["command"]["kind"] == "pulse", doc
    fleet.wait("every vehicle shows the pulse", lambda v: all(x["pulse_active"] for x in v.values()))
    ok_json(fleet.gcs("wind", "set", f1, "--velocity", "2,0,0", "--gust-amplitude", "1", "--gust-period", "3",
                      "--json"))
    v = fleet.wait(f"{f1} shows its wind", lambda v: v[f1]["wind_m_s"] == [2.0, 0.0, 0.0])
    assert all(v[x]["wind_m_s"] is None for x in fleet.vids if x != f1), summary(v)
    assert all(x["pulse_active"] for x in v.values()), summary(v)
    doc = ok_json(fleet.gcs("wind", "clear", "--json"))
    assert doc["vehicles"] == fleet.vids, doc
    fleet.wait_settled()
    refused(fleet.gcs("wind", "pulse", f1, "--force", "3,3", "--duration", "1"), "--force")


def test_leader_trajectory_changes(fleet):
    """GIVEN the fleet on its circle
    WHEN the operator asks for a hover, then a goto (1, 1, 3), then a circle
    THEN a point that would put a follower under 2 m is refused; the leader reaches the goto point
         and holds it, the followers settled in their slots; each change is accepted."""
    lead = fleet.leader
    try:
        refused(fleet.gcs("trajectory", "goto", "0", "0", "0.5"), "below")
        assert ok_json(fleet.gcs("trajectory", "hover", "--json"))["ok"]
        assert ok_json(fleet.gcs("trajectory", "goto", "1", "1", "3", "--json"))["ok"]
        fleet.wait("the leader at (1, 1, 3), the followers settled", lambda v: (
            math.dist(v[lead]["position_enu_m"], (1, 1, 3)) < SETTLED_M and
            all(v[f]["formation_error_m"] is not None and v[f]["formation_error_m"] < SETTLED_M
                for f in fleet.followers)))
        shown = ok_json(fleet.gcs("formation", "show", "--json"))
        assert shown["trajectory"]["kind"] == "goto" and shown["trajectory"]["point"] == [1.0, 1.0, 3.0], shown
        assert ok_json(fleet.gcs("trajectory", "circle", "--radius", "1.5", "--period", "12", "--json"))["ok"]
        assert ok_json(fleet.gcs("formation", "show", "--json"))["trajectory"]["radius"] == 1.5
    finally:                                           # the scenario's shape again, for whoever comes next
        ok_json(fleet.gcs("trajectory", "circle", "--radius", "2", "--period", "10", "--json"))


def test_separation_alarm_when_wind_pushes_two_vehicles_together(fleet):
    """GIVEN the formation hovering, follower 1 at d = (1, 1, 0.2) from the leader (1.43 m away),
         min_separation_m 0.5 m, and a ground station listening on the fleet's GCS port
    WHEN a steady 10 m/s wind from the south-west pushes follower 1 towards the leader (drag
         0.25 N s/m: 3.5 N; measured: it settles about 0.4 m from the leader)
    THEN the manager prints a separation alarm naming the pair, `gcs status` shows
         `SEPARATION <other> 0.xx m` on both rows (and the JSON says the same, under 0.5 m), both
         vehicles send their ground station a STATUSTEXT naming the other, and the third vehicle
         has no alarm; after `wind clear` the alarm goes and the follower settles back."""
    lead, f1 = fleet.leader, fleet.followers[0]
    sysid = {v: fleet.ports.instance(k) + 1 for k, v in enumerate(fleet.vids)}
    station = GroundStation(fleet.ports.gcs_port)
    try:
        assert ok_json(fleet.gcs("trajectory", "hover", "--json"))["ok"]
        fleet.wait_settled()
        ok_json(fleet.gcs("wind", "set", f1, "--velocity", "10,10,0", "--json"))

        def alarmed(v):                                # raised at 0.5 m, then follows the distance down
            a, b = v[lead]["separation_alarm"], v[f1]["separation_alarm"]
            return a is not None and b is not None and a["with"] == f1 and b["with"] == lead and \
                a["distance_m"] < 0.45
        v = fleet.wait(f"a separation alarm on {lead} and {f1}, under 0.45 m", alarmed)
        dist = v[lead]["separation_alarm"]["distance_m"]
        assert v[f1]["separation_alarm"]["distance_m"] == dist, summary(v)
        assert math.dist(v[lead]["position_enu_m"], v[f1]["position_enu_m"]) < MIN_SEPARATION_M, summary(v)
        assert v[fleet.followers[1]]["separation_alarm"] is None, summary(v)

        table = fleet.gcs("status").stdout.splitlines()
        row = lambda vid: next(line for line in table if line.startswith(vid + " "))
        assert re.search(rf"SEPARATION {f1} 0\.\d\d m$", row(lead)), table
        assert re.search(rf"SEPARATION {lead} 0\.\d\d m$", row(f1)), table
        assert "SEPARATION" not in row(fleet.followers[1]), table

        station.wait_text(sysid[lead], rf"^Separation: {f1} 0\.\d\d m")
        station.wait_text(sysid[f1], rf"^Separation: {lead} 0\.\d\d m")
        log = fleet.log_dir / "fleet.log"
        alarm = re.compile(rf"^fleet: separation alarm: {lead} and {f1} 0\.\d\d m apart \(minimum 0\.5 m\)$", re.M)
        end = time.monotonic() + WAIT_S
        while not alarm.search(log.read_text()):
            assert time.monotonic() < end, f"no separation alarm line in {log}:\n{log.read_text()[-2000:]}"
            time.sleep(0.3)

        ok_json(fleet.gcs("wind", "clear", f1, "--json"))
        fleet.wait_settled()                           # includes: no vehicle has an alarm any more
    finally:
        station.close()
        ok_json(fleet.gcs("wind", "clear", "all", "--json"))
        ok_json(fleet.gcs("trajectory", "circle", "--radius", "2", "--period", "10", "--json"))
