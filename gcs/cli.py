"""`gcs`: the operator's CLI for a flying fleet.

  gcs status [--watch] [--json]
  gcs offset get [VEHICLE] | gcs offset set VEHICLE DX DY DZ [--duration S]   (the formation's frame)
  gcs formation preset line|wedge|triangle|square|circle [--spacing M] | gcs formation show
  gcs wind pulse VEHICLE|all --force FX,FY,FZ --duration S
  gcs wind set VEHICLE|all --velocity VX,VY,VZ [--gust-amplitude A --gust-period T]
               [--turbulence none|light|moderate|severe [--seed N]]
  gcs wind clear [VEHICLE|all]
  gcs trajectory circle --radius R --period T [--climb-rate C] | hover [X Y Z] | goto X Y Z
  gcs leader get | gcs leader set VEHICLE
  gcs arm|disarm|takeoff|land|hold [VEHICLE|all] [--signing-key FILE]
  gcs view [--port 8080] | gcs view --replay LOGDIR     (a 3-D view in a browser)
  gcs mission upload [VEHICLE] PLAN | download [VEHICLE] [--type T] | clear [VEHICLE]   (.plan or .waypoints)
  gcs mission start|pause [VEHICLE]                       (AUTO.MISSION / AUTO.LOITER)
  gcs goto [VEHICLE] LAT,LON,ALT | orbit [VEHICLE] LAT,LON,ALT --radius R [--velocity V] | rtl [VEHICLE]

VEHICLE is the instance number or uav<I>; mission, goto, orbit and rtl without one fly the formation's
leader (asked of the fleet manager). ALT is metres AMSL, as PX4 takes it. Zenoh to the formation manager and the vehicles'
simulator plane; MAVLink to the vehicles' GCS links (never UDP 14550).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time

from flightcore.errors import UserError, run_cli
from flightlink import keys
from flightlink import requests as rq
from flightlink.requests import operator_wire as wire
from flightlink.wire import WindCommand, WireError, encode_json
from gcs.vehicle_arg import vehicle_id


class Parser(argparse.ArgumentParser):
    # a negative number, or a comma-separated list starting with one (`gcs goto -33.86,151.2,60`),
    # is a positional, not an unknown option (argparse's own test knows only single numbers)
    _negative_number_matcher = re.compile(r"^-\d+$|^-\d*\.\d+$|^-[\d.][^=]*,.*$")

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self._negative_number_matcher = Parser._negative_number_matcher

    def error(self, message):
        raise UserError(f"{self.prog}: {message}")


def floats(text: str, n: int, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise UserError(f"{what}: expected {n} finite comma-separated numbers, got {text!r}")
    return vals


def finite(value: float, what: str, positive: bool = False) -> float:
    if not math.isfinite(value) or (positive and value <= 0):
        raise UserError(f"{what}: expected a finite{' positive' if positive else ''} number, got {value}")
    return value


def emit(args, doc: dict, text: str) -> int:
    print(json.dumps(doc) if args.json else text)
    ok = doc.get("ok", True)
    if not ok and not args.json:
        raise UserError(doc.get("error") or "refused")
    return 0 if ok else 1


def targets(bus, which: str | None) -> list[str]:
    return bus.vehicles() if which in (None, "all") else [vehicle_id(which)]


# -- commands -------------------------------------------------------------------------------------

def cmd_status(args, bus) -> int:
    from gcs.render import status_doc, status_table
    while True:
        doc = status_doc(bus.query(keys.MANAGER_STATUS))
        if not args.watch:
            return emit(args, doc, status_table(doc))
        sys.stdout.write("\x1b[H\x1b[2J" + status_table(doc) + "\n")
        sys.stdout.flush()
        time.sleep(1.0)


# -- requests from arguments: built (and so checked, flightlink/requests.py) before any I/O ------

# the field a request or wind message names in its error -> the argument that set it
ARGUMENT = {"offset": "offset", "duration": "--duration", "spacing": "--spacing", "radius": "--radius",
            "period": "--period", "climb rate": "--climb-rate", "point": "point",
            "force_n": "--force", "duration_s": "--duration", "velocity_m_s": "--velocity",
            "gust_amplitude_m_s": "--gust-amplitude", "gust_period_s": "--gust-period",
            "turbulence": "--turbulence", "turbulence_seed": "--seed"}


def typed(make):
    """make() builds (and so checks) a request or message; its error becomes a UserError naming our argument."""
    try:
        return make()
    except (rq.RequestError, WireError) as exc:
        name, _, why = str(exc).partition(": ")
        raise UserError(f"{ARGUMENT.get(name, name)}: {why}") from None


def offset_request(args) -> tuple[str, rq.OffsetSet]:
    if args.vehicle is None or len(args.d) != 3:
        raise UserError("offset set: expected VEHICLE DX DY DZ")
    return vehicle_id(args.vehicle), typed(lambda: rq.OffsetSet(tuple(args.d), args.duration))


def preset_request(args) -> rq.Preset:
    if args.name not in rq.PRESETS:
        raise UserError(f"formation preset: expected one of {', '.join(rq.PRESETS)}, got {args.name!r}")
    return typed(lambda: rq.Preset(args.name, args.spacing))


def wind_message(args) -> dict:
    """The simulator-plane message, checked by the vehicle's own decoder (flightlink/wire.py)."""
    if args.action == "pulse":
        if args.force is None or args.duration is None:
            raise UserError("wind pulse: --force FX,FY,FZ and --duration S are required")
        msg = {"kind": "pulse", "force_n": floats(args.force, 3, "--force"),
               "duration_s": finite(args.duration, "--duration", positive=True)}
    elif args.action == "set":
        if args.velocity is None:
            raise UserError("wind set: --velocity VX,VY,VZ is required")
        msg = {"kind": "wind", "velocity_m_s": floats(args.velocity, 3, "--velocity"),
               "gust_amplitude_m_s": finite(args.gust_amplitude, "--gust-amplitude"),
               "gust_period_s": finite(args.gust_period, "--gust-period", positive=True),
               "turbulence": args.turbulence, "turbulence_seed": args.seed}
    else:
        msg = {"kind": "clear"}
    typed(lambda: WindCommand.decode(encode_json(msg)))
    return msg


def trajectory_request(args) -> rq.LeaderTrajectory:
    if args.kind == "circle":          # a circle starts where the leader is; a stray point must still be a number
        for v in args.point or []:
            finite(v, "point")
        return typed(lambda: rq.LeaderTrajectory(rq.TrajectoryChange("circle", args.radius, args.period,
                                                                      args.climb_rate)))
    if args.kind == "hover" and args.point and len(args.point) != 3:
        raise UserError("trajectory hover: expected X Y Z or nothing (hover where the leader is)")
    if args.kind == "goto" and (not args.point or len(args.point) != 3):
        raise UserError("trajectory goto: expected X Y Z")
    point = tuple(args.point) if args.point else None
    return typed(lambda: rq.LeaderTrajectory(rq.TrajectoryChange(args.kind, point_enu_m=point)))


def leader_vehicle(args) -> str:
    if args.vehicle is None:
        raise UserError("leader set: expected VEHICLE")
    return vehicle_id(args.vehicle)


def precheck(args) -> None:
    """Every argument checked before any network I/O, so a typo is named even with no fleet up."""
    if getattr(args, "vehicle", None) not in (None, "all"):
        vehicle_id(args.vehicle)
    g, action = args.group, getattr(args, "action", None)
    if g == "offset" and action == "set":
        offset_request(args)
    elif g == "formation" and action == "preset":
        preset_request(args)
    elif g == "wind":
        wind_message(args)
    elif g == "trajectory":
        trajectory_request(args)
    elif g == "leader" and action == "set":
        leader_vehicle(args)


# -- commands ------------------------------------------------------------------------------------

def cmd_offset(args, bus) -> int:
    if args.action == "get":
        vids = [vehicle_id(args.vehicle)] if args.vehicle else [
            v for v in bus.query(keys.FORMATION, wire(rq.FormationShow())).get("offsets", {})]
        docs = {v: bus.query(keys.offset(v), wire(rq.OffsetGet())) for v in vids}
        bad = [d for d in docs.values() if not d.get("ok")]
        if bad:
            return emit(args, bad[0], "")
        text = "\n".join(f"{v}: offset {d['offset_m']} m (now {[round(c, 3) for c in d['current_m']]}), "
                         f"{d.get('frame', 'world')} frame" for v, d in docs.items())
        return emit(args, {"ok": True, "offsets": {v: d["offset_m"] for v, d in docs.items()}}, text)
    vid, req = offset_request(args)
    doc = bus.query(keys.offset(vid), wire(req), timeout=5.0)
    return emit(args, doc, f"{vid}: offset {doc.get('offset_m')} m accepted, moving over "
                           f"{doc.get('duration_s', 0):.1f} s" if doc.get("ok") else "")


def cmd_formation(args, bus) -> int:
    if args.action == "show":
        doc = bus.query(keys.FORMATION, wire(rq.FormationShow()))
        text = "\n".join([f"leader {doc.get('leader')}, trajectory {doc.get('trajectory')}, "
                          f"minimum separation {doc.get('min_separation_m')} m, "
                          f"offsets in the {doc.get('frame', 'world')} frame"] +
                         [f"{v}: d = {d}" for v, d in doc.get("offsets", {}).items()])
        return emit(args, doc, text)
    doc = bus.query(keys.FORMATION, wire(preset_request(args)), timeout=10.0)
    text = "\n".join(f"{v}: offset {a['offset_m']} m over {a['duration_s']:.1f} s"
                     for v, a in doc.get("vehicles", {}).items()) if doc.get("ok") else ""
    return emit(args, doc, f"preset {args.name} accepted\n{text}".rstrip())


def cmd_wind(args, bus) -> int:
    msg = wind_message(args)
    vids = targets(bus, args.vehicle)
    for vid in vids:
        bus.put(keys.wind(vid), msg)
    return emit(args, {"ok": True, "vehicles": vids, "command": msg}, f"wind {args.action} sent to {', '.join(vids)}")


def cmd_trajectory(args, bus) -> int:
    req = trajectory_request(args)
    doc = bus.query(keys.FORMATION, wire(req), timeout=5.0)
    return emit(args, doc, f"leader: {args.kind} {req.change.params()} accepted" if doc.get("ok") else "")


def cmd_leader(args, bus) -> int:
    if args.action == "get":
        doc = bus.query(keys.FORMATION, wire(rq.FormationShow()))
        return emit(args, {"ok": True, "leader": doc.get("leader")}, f"leader {doc.get('leader')}")
    doc = bus.query(keys.FORMATION, wire(rq.SetLeader(leader_vehicle(args))), timeout=10.0)
    text = "\n".join([f"{doc.get('leader')} leads now"] + [f"{v}: offset {d} m" for v, d in
                                                          (doc.get("offsets") or {}).items()])
    return emit(args, doc, text if doc.get("ok") else "")


def cmd_vehicle(args, bus_factory) -> int:
    from flightlink.signing import load_key
    from gcs.vehicle_commands import result_name, send_command
    key = load_key(args.signing_key) if args.signing_key else None     # a bad file fails before any I/O
    if args.vehicle in (None, "all"):
        bus = bus_factory()
        vids = bus.vehicles()
    else:
        vids = [vehicle_id(args.vehicle)]
    results = {vid: send_command(keys.instance_of(vid), args.command, force=args.force, signing_key=key)
               for vid in vids}
    doc = {"ok": all(r == 0 for r in results.values()), "command": args.command,
           "acks": {v: result_name(r) for v, r in results.items()}}
    text = "\n".join(f"{v}: {args.command} -> {result_name(r)}" for v, r in results.items())
    if all(r is None for r in results.values()):
        hint = ("is the key the vehicle's?" if key else "if the vehicle signs MAVLink, give --signing-key FILE") + \
            "; or start a fleet with `fleet up --drones 3`"
        from gcs.bus import NoFleet
        raise NoFleet(f"no vehicle answered {args.command} on its GCS link (UDP 18570+I) within 2 s; {hint}")
    print(json.dumps(doc) if args.json else text)
    return 0 if doc["ok"] else 1


# -- parser ---------------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    # --json and --zenoh work before or after the subcommand (SUPPRESS: the subparser does not
    # overwrite a value given before it)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", default=argparse.SUPPRESS, help="print one JSON document")
    common.add_argument("--zenoh", default=argparse.SUPPRESS, metavar="ENDPOINT",
                        help=f"the fleet's Zenoh router (default {keys.DEFAULT_ROUTER})")
    common.add_argument("--zenoh-config", default=argparse.SUPPRESS, metavar="FILE",
                        help="Zenoh config: the operator's credentials, TLS (docs/zenoh-security.md)")
    common.add_argument("--debug", action="store_true", help="show tracebacks")
    p = Parser(prog="gcs", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
               parents=[common])
    sub = p.add_subparsers(dest="group", required=True, parser_class=Parser)
    s = sub.add_parser("status", parents=[common], help="vehicles, offsets, errors, wind, links")
    s.add_argument("--watch", action="store_true", help="redraw every second")
    s.set_defaults(func=cmd_status)
    o = sub.add_parser("offset", parents=[common], help="get or set a follower's offset d_i")
    o.add_argument("action", choices=("get", "set"))
    o.add_argument("vehicle", nargs="?")
    o.add_argument("d", nargs="*", type=float, metavar="D", help="DX DY DZ (m)")
    o.add_argument("--duration", type=float, metavar="S", help="transition time (default from the distance)")
    o.set_defaults(func=cmd_offset)
    f = sub.add_parser("formation", parents=[common], help="presets for all followers, or show")
    f.add_argument("action", choices=("preset", "show"))
    f.add_argument("name", nargs="?")
    f.add_argument("--spacing", type=float, default=rq.DEFAULT_SPACING_M, metavar="M",
                   help=f"spacing (m, default {rq.DEFAULT_SPACING_M:g})")
    f.set_defaults(func=cmd_formation)
    w = sub.add_parser("wind", parents=[common], help="disturbances: pulse, steady wind and gusts, clear")
    w.add_argument("action", choices=("pulse", "set", "clear"))
    w.add_argument("vehicle", nargs="?", help="VEHICLE or all (default all)")
    w.add_argument("--force", metavar="FX,FY,FZ", help="pulse force, N, world ENU")
    w.add_argument("--duration", type=float, metavar="S", help="pulse duration, s")
    w.add_argument("--velocity", metavar="VX,VY,VZ", help="wind velocity, m/s, world ENU")
    w.add_argument("--gust-amplitude", type=float, default=0.0, metavar="A", help="gust amplitude, m/s")
    w.add_argument("--gust-period", type=float, default=1.0, metavar="T", help="gust period, s")
    w.add_argument("--turbulence", default="none", metavar="LEVEL",
                   help="Dryden turbulence (MIL-F-8785C): none (default), light, moderate, severe")
    w.add_argument("--seed", type=int, default=0, metavar="N", help="turbulence seed (each vehicle its own stream)")
    w.set_defaults(func=cmd_wind)
    t = sub.add_parser("trajectory", parents=[common], help="change the leader's reference, smoothly")
    t.add_argument("kind", choices=("circle", "hover", "goto"))
    t.add_argument("point", nargs="*", type=float, metavar="X Y Z")
    t.add_argument("--radius", type=float, default=2.0, help="circle radius, m")
    t.add_argument("--period", type=float, default=10.0, help="circle period, s")
    t.add_argument("--climb-rate", type=float, default=0.0, help="circle climb rate, m/s")
    t.set_defaults(func=cmd_trajectory)
    ld = sub.add_parser("leader", parents=[common], help="get or set the formation's leader")
    ld.add_argument("action", choices=("get", "set"))
    ld.add_argument("vehicle", nargs="?")
    ld.set_defaults(func=cmd_leader)
    for name in ("arm", "disarm", "takeoff", "land", "hold"):
        v = sub.add_parser(name, parents=[common], help=f"{name} over MAVLink, reporting each COMMAND_ACK")
        v.add_argument("vehicle", nargs="?", help="VEHICLE or all (default all)")
        v.add_argument("--force", action="store_true", help="arm/disarm with PX4's force code (21196)")
        v.add_argument("--signing-key", metavar="FILE",
                       help="the vehicles' MAVLink signing key file (as `sitl --signing-key`)")
        v.set_defaults(func=cmd_vehicle, command=name)
    from gcs.view.cli import add_view_parser
    add_view_parser(sub, common)
    from gcs.mission_cli import add_mission_parser
    add_mission_parser(sub, common)
    from gcs.flight_cli import add_flight_parsers
    add_flight_parsers(sub, common)
    return p


def main(argv=None) -> int:
    def _main(args_list):
        args = build_parser().parse_args(args_list)
        args.json = getattr(args, "json", False)
        args.zenoh = getattr(args, "zenoh", keys.DEFAULT_ROUTER)
        args.zenoh_config = getattr(args, "zenoh_config", None)
        if args.zenoh_config is not None:      # a missing or unreadable file: one line naming it
            from flightlink.zsession import check_config_file
            check_config_file(args.zenoh_config)
        if args.group in ("view", "mission", "goto", "orbit", "rtl"):   # a server of its own / one vehicle's
            # GCS link (a FleetBus only to ask who leads)
            return args.func(args)
        precheck(args)
        from gcs.bus import FleetBus
        if args.func is cmd_vehicle:
            made = []

            def factory():
                made.append(FleetBus(args.zenoh, args.zenoh_config))
                return made[-1]
            try:
                return cmd_vehicle(args, factory)
            finally:
                for b in made:
                    b.close()
        bus = FleetBus(args.zenoh, args.zenoh_config)
        try:
            return args.func(args, bus)
        except KeyboardInterrupt:
            return 0
        finally:
            bus.close()
    return run_cli("gcs", _main, argv)


def console() -> None:
    """The `gcs` console script (pyproject.toml): main(), ended by flightlink/process_exit.py."""
    from flightlink.process_exit import console as end_with
    end_with(main)


if __name__ == "__main__":
    console()
