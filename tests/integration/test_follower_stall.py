"""A follower that stalls: its own sitl process frozen (SIGSTOP / SIGCONT) mid-circle, in real time.

After the freeze the follower's vehicle runs behind the wall clock while it catches up
(sitl/loop/pacing.py, at 2x), so the newest leader sample is from ahead of it by the lag left. The
follower flies the leader's kept sample from its own instant (fleet/live/agent/leader_samples.py),
and its telemetry clock keeps the pre-freeze offset until it has caught up (CLOCK_WINDOW_S). Before
either, a 300 ms freeze cost 59 mm and a longer one in CI 238 mm (the newest sample was brought
back at most 250 ms; the 1-s clock window let the stamps jump ahead mid catch-up).
Errors are judged in the world as test_leader_stall.py does, and as the follower saw them.
"""
import numpy as np
import pytest

from faults_helpers import fly_rows, foreground, freeze_in_turn, sitl_pid, wait_flying, world_error

pytestmark = pytest.mark.integration

FREEZES_MS = (300, 800)
GAP_S = 4.0
LIMIT_M = 0.005


def test_a_follower_flies_on_through_a_freeze_of_its_own_vehicle(cli_env, tmp_path, ports):
    """GIVEN a fleet of 3 flying live-circle in real time, logging
    WHEN one follower's sitl process is frozen 300 ms and then 800 ms, 4 s apart
    THEN it stays in the fly phase, its rows show it ran behind by most of each freeze (it caught up),
    and its error stays under 5 mm around each freeze, in the world and as it saw it; the other
    follower is unaffected."""
    ep = ports.router
    args = ["fleet", "up", "--drones", "3", "--duration", "16", "--log-dir", tmp_path, *ports.fleet_args()]
    vids = [ports.vid(k) for k in range(3)]
    with foreground(args, cli_env, ep) as fleet:
        doc = wait_flying(fleet, ep)
        pid = sitl_pid(doc, vids[1])
        frozen_at = freeze_in_turn(pid, FREEZES_MS, GAP_S)
        r, fp = fleet.result(timeout=200)
    assert r.returncode == 0, r.stdout + r.stderr
    assert fp.alive() == [], fp.alive()
    leader = fly_rows(tmp_path / f"{vids[0]}.csv")
    for vid in vids[1:]:
        follower = fly_rows(tmp_path / f"{vid}.csv")
        t, err = world_error(leader, follower)
        lag = follower["wall_s"] - follower["t"]          # how far its vehicle ran behind the wall
        seen = np.linalg.norm(np.stack([follower[c] for c in ("ex", "ey", "ez")], axis=1), axis=1)
        for ms, t0 in zip(FREEZES_MS, frozen_at):
            rows = (follower["wall_s"] >= t0 - 0.5) & (follower["wall_s"] <= t0 + GAP_S - 0.5)
            window = (t >= t0 - 0.5) & (t <= t0 + GAP_S - 0.5)
            assert rows.sum() > 200, f"{vid}: {rows.sum()} fly rows around the {ms} ms freeze"
            worst, worst_seen, behind = err[window].max(), seen[rows].max(), lag[rows].max()
            print(f"{vid}: follower {vids[1]} frozen {ms} ms: ran behind up to {behind * 1e3:.0f} ms, error max "
                  f"{worst * 1e3:.2f} mm in the world, {worst_seen * 1e3:.2f} mm as it saw it")
            if vid == vids[1]:
                assert behind >= 0.8 * ms / 1000, f"{vid}: the {ms} ms freeze did not show ({behind * 1e3:.0f} ms)"
            assert worst < LIMIT_M, f"{vid}: {worst * 1e3:.2f} mm off its slot in the world around the {ms} ms freeze"
            assert worst_seen < LIMIT_M, f"{vid}: its error reached {worst_seen * 1e3:.2f} mm around the {ms} ms freeze"
