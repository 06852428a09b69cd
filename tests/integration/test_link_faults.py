"""Lossy links between agents and vehicles: a UDP fault proxy dropping 10 %, 20 %, 30 % of the
datagrams (both ways) and delaying the rest 20 ms +- 5 ms. The formation error at each level is
reported; at 10 % the offboard failsafe never triggers."""
import json
import subprocess
import time

from conftest import next_instance
from fleet.faultproxy import FaultProxy

AGENT_BASE = 24540


def gcs_status(env, ep):
    r = subprocess.run(["gcs", "status", "--json", "--zenoh", ep], capture_output=True, text=True, env=env, timeout=30)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)["vehicles"]


def test_formation_through_lossy_delayed_links(cli_env, tmp_path):
    ep = f"tcp/127.0.0.1:{17000 + next_instance()}"
    proxies = [FaultProxy(14540 + i, 14580 + i, AGENT_BASE + i, loss=0.0, delay_s=0.020, jitter_s=0.005, seed=i).start()
               for i in range(2)]
    try:
        r = subprocess.run(["fleet", "up", "--drones", "2", "--detach", "--router", ep, "--log-dir", str(tmp_path),
                            "--agent-port-base", str(AGENT_BASE)], capture_output=True, text=True, env=cli_env,
                           timeout=150)
        assert r.returncode == 0, r.stdout + r.stderr + (tmp_path / "fleet.log").read_text()
        report = {}
        for loss in (0.1, 0.2, 0.3):
            for p in proxies:
                p.loss = loss
            time.sleep(3.0)                                   # settle at this loss level
            errors, modes = [], set()
            t_end = time.monotonic() + 8.0
            while time.monotonic() < t_end:
                v = gcs_status(cli_env, ep)
                modes |= {x["mode"] for x in v.values()}
                if v["uav1"]["formation_error_m"] is not None:
                    errors.append(v["uav1"]["formation_error_m"])
                time.sleep(0.25)
            report[loss] = (max(errors) if errors else None, sorted(modes))
            if loss == 0.1:
                # no failsafe flapping at 10 %: both vehicles stay in OFFBOARD throughout
                assert modes == {"OFFBOARD"}, report
                assert errors and max(errors) < 0.1, report
        dropped = sum(p.counters["dropped"] for p in proxies)
        forwarded = sum(p.counters["forwarded"] for p in proxies)
        lines = [f"loss {int(k * 100)} %: max formation error {e * 1000:.1f} mm, modes {m}" if e is not None
                 else f"loss {int(k * 100)} %: no formation error (modes {m})" for k, (e, m) in report.items()]
        print("link faults (20 +- 5 ms):\n  " + "\n  ".join(lines) + f"\n  {dropped} dropped, {forwarded} forwarded")
        assert dropped > 0.1 * (dropped + forwarded)
    finally:
        subprocess.run(["fleet", "down", "--zenoh", ep], capture_output=True, env=cli_env, timeout=90)
        for p in proxies:
            p.close()
