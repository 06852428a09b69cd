"""`fleet up --successor next`: the leader lost, the first follower still flying leads on by itself
(no `gcs leader set`), and the others re-form around it with the same geometry."""
import os
import signal

import pytest

from faults_helpers import run, sitl_pid, status, wait_converged
from waiting import wait_for

pytestmark = pytest.mark.integration


def test_the_next_follower_takes_the_lead_when_the_leader_is_lost(cli_env, detached_fleet, tmp_path):
    """GIVEN a 3-drone fleet on the circle with --successor next, formed
    WHEN the leader's sitl is SIGKILLed THEN the manager makes the first follower the leader by
    itself (fleet status: leader uav<I+1>, the old one lost), says so, and the other follower
    re-forms around the new leader at d2 - d1; with the default (--successor hold) the followers
    hold instead (test_faults_vehicles.py)."""
    ports = detached_fleet.ports
    ep = detached_fleet("--successor", "next")
    leader, f1, f2 = (ports.vid(k) for k in range(3))
    doc = wait_converged(ep, [f1, f2])
    os.kill(sitl_pid(doc, leader), signal.SIGKILL)
    st = wait_for(f"{f1} to lead", lambda: (d := status(ep)) and d["leader"] == f1 and d, 60, poll_s=0.2)
    assert st["vehicles"][leader]["lost"], st["vehicles"][leader]
    re_formed = wait_for(f"{f2} at d2 - d1 from {f1}", lambda: (d := status(ep)) and (v := d["vehicles"][f2])
                         ["offset_m"] == pytest.approx([-2.0, -2.0, 0.2], abs=1e-3) and v, 60, poll_s=0.2)
    assert re_formed["role"] == "follower" and re_formed["mode"] == "OFFBOARD", re_formed
    wait_converged(ep, [f2])
    down = run(cli_env, "fleet", "down", "--zenoh", ep, timeout=90)
    assert down.returncode == 0, down.stderr
    log = (tmp_path / "fleet.log").read_text()
    assert f"fleet: {leader} lost (sitl exited" in log and f"; {f1} leads on (--successor next)" in log, log
    assert f"fleet: {f1} leads now ({leader} was lost)" in log, log
