"""The verdicts of the fleet fuzz: pure functions of what the run recorded (sim statuses' counters,
setpoints sent and obeyed, state samples, agents' answers, logged exceptions) that list what went
wrong."""
import re
from collections import Counter

SETPOINTS_OBEYED_MIN = 0.95  # accepted / sent, both per simulated second, over the window
SETPOINTS_OBEYED_MAX = 1.05  # more than its agent sent: a malformed setpoint was obeyed
FORMATION_ERROR_MAX_M = 0.2


def _exceptions(log: str, limit: int = 12) -> list[str]:
    """The distinct exceptions of a log (each traceback's last line and where it was raised), and
    any `internal error` line."""
    out = []
    lines = log.splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"(\w+(Error|Exception|Exit)\b.*)", line)
        if m or "internal error" in line or "panicked" in line:
            where = next((lines[j].strip() for j in range(i - 1, max(-1, i - 30), -1)     # the nearest own frame
                          if lines[j].lstrip().startswith('File "') and "/lib/python" not in lines[j]), "")
            entry = f"{line.strip()[:200]}" + (f"  [{where[:120]}]" if m and where else "")
            if entry not in out:
                out.append(entry)
    return out[:limit] + ([f"... {len(out) - limit} more"] if len(out) > limit else [])


# -- the verdicts: pure functions of what was recorded, so each can be checked on made-up records ------

# counters of a vehicle's sim status that the fuzz must make grow: else it did not reach the vehicle
FUZZ_REACHED = ("gcs_rx_bad", "api_rx_bad", "payload_rx_bad", "setpoints_rejected", "wind_rejected")


def counter_deltas(first, last) -> dict:
    """last - first of every numeric counter of two SimStatus."""
    out = {}
    for k, v in last.counters.items():
        a = first.counters.get(k, 0)
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (v, a)):
            out[k] = v - a
    return out


def vehicle_problems(vid: str, statuses: list, agent_before: dict | None, agent_after: dict | None) -> tuple:
    """What went wrong for one vehicle over the window, from its sim statuses (SimStatus, in order of
    arrival) and its agent's status before and after: (problems, a line of figures).

    Host speed never enters: sim time must advance between every two statuses, and the setpoints
    its agent sent and it accepted are compared per simulated second."""
    problems = []
    if len(statuses) < 2:
        return [f"{vid}: {len(statuses)} sim status message(s) in the window (need two to compare)"], f"{vid} -"
    for a, b in zip(statuses, statuses[1:]):
        if not b.sim_time_s > a.sim_time_s:
            problems.append(f"{vid}: sim time did not advance between two sim statuses "
                            f"({a.sim_time_s:.3f} s -> {b.sim_time_s:.3f} s)")
    first, last = statuses[0], statuses[-1]
    sim_s = last.sim_time_s - first.sim_time_s
    d = counter_deltas(first, last)
    if d.get("wind_accepted", 0):
        problems.append(f"{vid}: accepted {d['wind_accepted']} malformed wind command(s)")
    for k in FUZZ_REACHED:
        if not d.get(k, 0) > 0:
            problems.append(f"{vid}: counter {k} did not grow ({first.counters.get(k)} -> {last.counters.get(k)}): "
                            f"the fuzz did not reach this vehicle, or the vehicle no longer counts it")
    accepted = d.get("setpoints_accepted", 0)
    obeyed = None
    sent = [a.get("setpoints") if a else None for a in (agent_before, agent_after)]
    agent_sim = [a.get("sim_time_s") if a else None for a in (agent_before, agent_after)]
    if None in sent or None in agent_sim:
        problems.append(f"{vid}: no setpoint count or sim time from its agent (before {agent_before}, "
                        f"after {agent_after})")
    elif not sent[1] > sent[0] or not agent_sim[1] > agent_sim[0]:
        problems.append(f"{vid}: its agent's setpoint counter or sim time did not grow over the window "
                        f"(setpoints {sent[0]} -> {sent[1]}, sim time {agent_sim[0]} -> {agent_sim[1]} s)")
    elif not accepted > 0 or not sim_s > 0:
        problems.append(f"{vid}: accepted {accepted} setpoint(s) in {sim_s:.3f} simulated s of the window")
    else:
        sent_per_sim_s = (sent[1] - sent[0]) / (agent_sim[1] - agent_sim[0])
        obeyed = accepted / sim_s / sent_per_sim_s
        if not SETPOINTS_OBEYED_MIN <= obeyed <= SETPOINTS_OBEYED_MAX:
            problems.append(f"{vid}: accepted {obeyed:.1%} of its agent's setpoints ({accepted / sim_s:.1f} per "
                            f"simulated s of {sent_per_sim_s:.1f} sent), expected {SETPOINTS_OBEYED_MIN:.0%}.."
                            f"{SETPOINTS_OBEYED_MAX:.0%} (more: a malformed setpoint was obeyed)")
    line = (f"{vid} sim {sim_s:.2f} s over {len(statuses)} statuses, reported rtf {min(s.rtf for s in statuses):.3f}"
            f"..{max(s.rtf for s in statuses):.3f} (not checked), setpoints obeyed "
            f"{'-' if obeyed is None else f'{obeyed:.1%}'}")
    return problems, line


def state_problems(vid: str, leader: str, states: list) -> tuple:
    """Every state sample the vehicle's agent published in the window (VehicleState): OFFBOARD,
    armed, and a follower within FORMATION_ERROR_MAX_M of its slot. (problems, a line of figures)."""
    if not states:
        return [f"{vid}: its agent published no state in the window"], f"{vid} no state"
    problems = []
    off = [s for s in states if s.mode != "OFFBOARD" or s.armed is not True]
    if off:
        problems.append(f"{vid}: {len(off)} of {len(states)} state samples not OFFBOARD and armed, the first "
                        f"{off[0].mode} armed={off[0].armed} at sim {off[0].sim_time_s:.3f} s")
    worst = None
    if vid != leader:
        errs = [s.formation_error_m for s in states]
        missing = sum(e is None for e in errs)
        if missing:
            problems.append(f"{vid}: {missing} of {len(states)} state samples carry no formation error")
        worst = max((e for e in errs if e is not None), default=None)
        if worst is not None and not worst < FORMATION_ERROR_MAX_M:
            problems.append(f"{vid}: formation error reached {worst:.3f} m in the window "
                            f"(expected < {FORMATION_ERROR_MAX_M} m at every sample)")
    return problems, f"{vid} {len(states)} states, max error {'-' if worst is None else f'{worst * 1e3:.1f} mm'}"


def agent_reach_problems(vid: str, leader: str, before: dict | None, after: dict | None, replies: Counter) -> list:
    """Did the Zenoh fuzz reach this vehicle's agent? Its queryable answered fuzzed requests, and a
    follower (which reads the leader's state) counted the malformed states put on the leader's key."""
    problems = []
    if not replies[f"fleet/{vid}/agent"] > 0:
        problems.append(f"{vid}: its agent answered none of the fuzzed requests on fleet/{vid}/agent")
    if vid != leader:
        bad = [(a or {}).get("bad_payloads") for a in (before, after)]
        if None in bad or not bad[1] > bad[0]:
            problems.append(f"{vid}: its agent's bad_payloads counter did not grow ({bad[0]} -> {bad[1]}) while "
                            f"malformed states were put on fleet/{leader}/state")
    return problems
