"""How `gcs status` looks: the JSON other tools rely on, and a table for people."""
from __future__ import annotations


def status_doc(manager_status: dict) -> dict:
    """{"vehicles": {vid: {mode, armed, position_enu_m, offset_m, formation_error_m, wind_m_s, link}}}."""
    out = {}
    for vid, v in manager_status.get("vehicles", {}).items():
        link = v.get("link", {})
        healthy = bool(link.get("sitl_alive") and link.get("agent_alive")
                       and link.get("telemetry_age_s") is not None and link["telemetry_age_s"] < 1.0)
        out[vid] = {"mode": v.get("mode"), "armed": v.get("armed"), "position_enu_m": v.get("position_enu_m"),
                    "offset_m": v.get("offset_m"), "formation_error_m": v.get("formation_error_m"),
                    "wind_m_s": v.get("wind_m_s"), "pulse_active": v.get("pulse_active", False),
                    "separation_alarm": v.get("separation_alarm"), "lost": v.get("lost"),
                    "link": {"healthy": healthy, **link}}
    return {"vehicles": out, "phase": manager_status.get("phase"), "scenario": manager_status.get("scenario"),
            "leader": manager_status.get("leader"), "frame": manager_status.get("frame", "world")}


def _vec(v, fmt="{:6.2f}") -> str:
    return "-" if v is None else "(" + ", ".join(fmt.format(c) for c in v) + ")"


def status_table(doc: dict) -> str:
    lines = [f"fleet {doc.get('scenario')} ({doc.get('phase')}), leader {doc.get('leader')}, "
             f"offsets in the {doc.get('frame', 'world')} frame",
             f"{'vehicle':<8}{'mode':<13}{'armed':<7}{'position ENU (m)':<24}{'offset (m)':<22}"
             f"{'error (m)':>10}  {'wind (m/s)':<20}link"]
    for vid, v in doc["vehicles"].items():
        err = "-" if v["formation_error_m"] is None else f"{v['formation_error_m']:.3f}"
        wind = _vec(v["wind_m_s"], "{:.1f}") + (" +pulse" if v["pulse_active"] else "")
        alarm = v.get("separation_alarm")
        note = f"  SEPARATION {alarm['with']} {alarm['distance_m']:.2f} m" if alarm else ""
        lines.append(f"{vid:<8}{v['mode'] or '-':<13}{str(v['armed']):<7}{_vec(v['position_enu_m']):<24}"
                     f"{_vec(v['offset_m'], '{:5.2f}'):<22}{err:>10}  {wind:<20}"
                     f"{'ok' if v['link']['healthy'] else 'LOST'}{note}")
    return "\n".join(lines)
