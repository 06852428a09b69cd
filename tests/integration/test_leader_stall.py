"""A leader that stalls: its sitl process frozen (SIGSTOP / SIGCONT) mid-circle, in real time.

The followers' error is measured as the fleet's world has it, not as the followers saw it: each
vehicle's logged states are put on the wall clock by its own clock offset (the least-delayed
row's wall - sim, as the agents stamp samples), the leader's position interpolated at each
follower row's instant, e = p_leader - p_follower - d. A frozen leader process stops its clock
and catches up after the freeze, so its rows cover the stalled interval with their true states.
"""
import csv

import pytest

from faults_helpers import fly_rows, foreground, freeze_in_turn, sitl_pid, wait_flying, world_error

pytestmark = pytest.mark.integration

FREEZES_MS = (100, 300, 500)
GAP_S = 4.0                     # between freezes: each one's transient is over before the next
LIMIT_M = {100: 0.05, 300: 0.05, 500: 0.10}
# a freeze this long is within core.LEADER_TIMEOUT_S (0.6 s) by a telemetry period and some jitter:
# a host stall on top may still take it past, and then the followers hold and re-form, and must
# be back in formation by the next freeze (the bound then is not asserted for that freeze)
LOST_MS = 500


def test_followers_hold_formation_through_a_frozen_leader(cli_env, tmp_path, ports):
    """GIVEN a fleet of 3 flying live-circle in real time, logging
    WHEN the leader's sitl process is frozen 100, 300 and 500 ms, 4 s apart
    THEN the followers stay in the fly phase (at 500 ms a host stall on top may reach the 0.6 s leader
    timeout: then they hold, re-form and are back in fly 3.5 s later), each freeze shows in the leader-sample age at their
    setpoints (they flew on through it, extrapolating the leader), and their error in the world
    stays under 5 cm around the 100 and 300 ms freezes and under 10 cm around the 500 ms one."""
    ep = ports.router
    args = ["fleet", "up", "--drones", "3", "--duration", "26", "--log-dir", tmp_path, *ports.fleet_args()]
    with foreground(args, cli_env, ep) as fleet:
        doc = wait_flying(fleet, ep)
        pid = sitl_pid(doc, doc["leader"])
        frozen_at = freeze_in_turn(pid, FREEZES_MS, GAP_S)
        r, fp = fleet.result(timeout=200)
    assert r.returncode == 0, r.stdout + r.stderr
    assert fp.alive() == [], fp.alive()
    vids = [ports.vid(k) for k in range(3)]
    leader = fly_rows(tmp_path / f"{vids[0]}.csv")
    for vid in vids[1:]:
        rows = list(csv.DictReader(open(tmp_path / f"{vid}.csv")))
        follower = fly_rows(tmp_path / f"{vid}.csv")
        t, err = world_error(leader, follower)
        for ms, t0 in zip(FREEZES_MS, frozen_at):
            window = (t >= t0 - 0.5) & (t <= t0 + GAP_S - 0.5)
            phases = {row["phase"] for row in rows if t0 - 0.5 <= float(row["wall_s"]) <= t0 + GAP_S - 0.5}
            back = [row["phase"] for row in rows if float(row["wall_s"]) <= t0 + GAP_S - 0.5][-1]
            if ms < LOST_MS:          # within the horizon the follower flies on
                assert phases == {"fly"}, f"{vid} left the fly phase around the {ms} ms freeze: {phases}"
            assert back == "fly", f"{vid}: not back in the fly phase {GAP_S - 0.5} s after the {ms} ms freeze"
            if phases != {"fly"}:     # a host stall on top took it past the timeout: it held, re-formed
                print(f"{vid}: held and re-formed around the {ms} ms freeze (phases {sorted(phases)})")
                continue
            on_rows = (follower["wall_s"] >= t0 - 0.5) & (follower["wall_s"] <= t0 + GAP_S - 0.5)
            age_ms = follower["latency_ms"][on_rows].max()
            worst = err[window].max()
            print(f"{vid}: leader frozen {ms} ms: world error max {worst * 100:.2f} cm, "
                  f"leader-sample age at a setpoint up to {age_ms:.0f} ms")
            assert age_ms >= 0.8 * ms, f"{vid}: the {ms} ms freeze did not show in the setpoints ({age_ms:.0f} ms)"
            assert worst < LIMIT_M[ms], f"{vid}: {worst * 100:.2f} cm off its slot around the {ms} ms freeze"
