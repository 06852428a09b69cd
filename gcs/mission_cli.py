"""`gcs mission upload [VEHICLE] PLAN | download [VEHICLE] [--type T] | clear [VEHICLE] [--type T] |
start [VEHICLE] | pause [VEHICLE]`: a QGroundControl .plan's mission, geofence and rally points (or
a QGC WPL 110 .waypoints file's mission) to a vehicle over its GCS link with PX4's mission protocol
(flightlink/mission_client.py), what it stores read back, or cleared; the stored mission started
(AUTO.MISSION) or paused (AUTO.LOITER) with the commands gcs/flight_cli.py sends. No VEHICLE: the
formation's leader, asked of the fleet manager; otherwise no Zenoh."""
from __future__ import annotations

import json
import math

from flightcore.errors import UserError
from flightcore.mission.items import FENCE, MISSION, RALLY

TYPES = {"mission": MISSION, "fence": FENCE, "rally": RALLY}
MISSION_TYPE_ALL = 255


def add_mission_parser(sub, common) -> None:
    m = sub.add_parser("mission", parents=[common],
                       help="upload a .plan or .waypoints, download, clear, start or pause the mission",
                       description="PX4's MAVLink mission protocol to one vehicle's GCS link (UDP 18570+I): "
                                   "upload a QGroundControl .plan (mission, geofence, rally points) or a QGC WPL "
                                   "110 .waypoints file (mission), download what the vehicle stores, or clear "
                                   "it; start the stored mission (MISSION_START: AUTO.MISSION) or pause it "
                                   "(DO_REPOSITION here: AUTO.LOITER). No VEHICLE: the formation's leader.")
    m.add_argument("action", choices=("upload", "download", "clear", "start", "pause"))
    m.add_argument("vehicle", nargs="?", metavar="VEHICLE", help="uav<I> or I (default: the formation's leader)")
    m.add_argument("plan", nargs="?", metavar="PLAN", help="upload: the .plan or QGC WPL 110 .waypoints file")
    m.add_argument("--type", choices=(*TYPES, "all"), default=None,
                   help="download/clear: mission, fence, rally or all (default: mission for download, all for clear)")
    m.add_argument("--signing-key", metavar="FILE", help="the vehicle's MAVLink signing key file (as `sitl --signing-key`)")
    m.set_defaults(func=cmd_mission)


def cmd_mission(args) -> int:
    from flightcore.mission.waypoints_file import read_mission_file
    from flightlink import keys
    from flightlink import mission_client as mt
    from flightlink.signing import load_key
    from gcs.vehicle_arg import looks_like_vehicle, named_or_leader, vehicle_id
    prog = f"gcs mission {args.action}"
    if args.action == "upload" and args.plan is None and args.vehicle is not None \
            and not looks_like_vehicle(args.vehicle):
        args.vehicle, args.plan = None, args.vehicle      # `gcs mission upload FILE`: the leader
    if args.action == "upload":
        if args.plan is None:
            raise UserError(f"{prog}: PLAN: the .plan file to upload is missing (a .plan or a .waypoints file)")
        plan = read_mission_file(args.plan)           # a bad file fails before any I/O
    elif args.plan is not None:
        raise UserError(f"{prog}: PLAN: only `upload` takes a file")
    if args.vehicle is not None and args.vehicle != "all":
        vehicle_id(args.vehicle)                      # a bad VEHICLE named before any I/O
    if args.action in ("start", "pause"):
        if args.type is not None:
            raise UserError(f"{prog}: --type: only download and clear take it")
        from gcs.flight_cli import fly
        return fly(args, args.action, prog)
    key = load_key(args.signing_key) if args.signing_key else None
    vid = named_or_leader(args.vehicle, prog, args.zenoh, args.zenoh_config)
    link = mt.MissionLink(keys.instance_of(vid), signing_key=key)
    try:
        if args.action == "upload":
            results = {}
            for name, t in TYPES.items():       # a vehicle that does not answer the first is not asked again
                if t not in plan.types:
                    continue                    # a .waypoints file carries no fence or rally points: left alone
                silent = results and all(r is None for r in results.values())
                results[name] = None if silent else mt.upload(link, plan.items(t), t)
            counts = {name: len(plan.items(t)) for name, t in TYPES.items() if t in plan.types}
            doc = {"ok": all(r == 0 for r in results.values()), "vehicle": vid,
                   "results": {n: mt.result_name(r) for n, r in results.items()}, "items": counts}
            text = "\n".join(f"{vid}: {n} ({counts[n]} items) -> {mt.result_name(r)}" for n, r in results.items())
        elif args.action == "download":
            which = [args.type or "mission"] if args.type != "all" else list(TYPES)
            got = {n: mt.download(link, TYPES[n]) for n in which}
            doc = {"ok": all(g is not None for g in got.values()), "vehicle": vid,
                   "items": {n: None if g is None else [_fields(m) for m in g] for n, g in got.items()}}
            text = "\n".join(_listing(vid, n, g) for n, g in got.items())
        else:
            t = MISSION_TYPE_ALL if args.type in (None, "all") else TYPES[args.type]
            r = mt.clear(link, t)
            doc = {"ok": r == 0, "vehicle": vid, "result": mt.result_name(r)}
            text = f"{vid}: clear {args.type or 'all'} -> {mt.result_name(r)}"
    finally:
        link.close()
    print(json.dumps(doc) if args.json else text)
    if not doc["ok"] and "NO ANSWER" in json.dumps(doc):
        raise UserError(f"{vid} did not answer on its GCS link (UDP 18570+I); is it running? "
                        "(if it signs MAVLink, give --signing-key FILE)")
    return 0 if doc["ok"] else 1


FIELDS = ("seq", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z", "autocontinue")


def _fields(m) -> dict:
    values = {f: getattr(m, f) for f in FIELDS}
    return {f: None if isinstance(v, float) and math.isnan(v) else v for f, v in values.items()}   # JSON null


def _listing(vid: str, name: str, got) -> str:
    if got is None:
        return f"{vid}: {name}: NO ANSWER"
    rows = [f"{vid}: {name}: {len(got)} items"]
    rows += [f"  {m.seq:3d} cmd {m.command:<5d} frame {m.frame} p1..4 {m.param1:g} {m.param2:g} {m.param3:g} "
             f"{m.param4:g}  x {m.x} y {m.y} z {m.z:g}" for m in got]
    return "\n".join(rows)
