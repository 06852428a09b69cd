"""`gcs view [--port 8080] [--zenoh ENDPOINT] | gcs view --replay LOGDIR`: the subcommand's parser."""
from __future__ import annotations

import argparse

from flightcore.errors import UserError

DEFAULT_PORT = 8080


def port_number(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a TCP port 1..65535, got {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a TCP port 1..65535, got {port}")
    return port


def add_view_parser(sub, common) -> None:
    v = sub.add_parser("view", parents=[common], help="a live 3-D view of the fleet in a browser (or a replay)",
                       description="Serve a page on 127.0.0.1: every vehicle in 3-D with its attitude and "
                                   "trail, the leader's reference, each follower's slot and error, wind, "
                                   "separation alarms, and a table of the vehicles.")
    v.add_argument("--port", type=port_number, default=DEFAULT_PORT,
                   help=f"the page's TCP port on 127.0.0.1 (default {DEFAULT_PORT})")
    v.add_argument("--replay", metavar="LOGDIR", help="replay a `fleet up --log-dir` directory with a time slider")
    v.add_argument("--mission", metavar="VEHICLE",
                   help="show this vehicle's stored mission, fence and current item (uav<I> or I; "
                        "default: the formation's leader)")
    v.set_defaults(func=cmd_view)


def cmd_view(args) -> int:
    from gcs.vehicle_arg import vehicle_id
    from gcs.view.app import serve
    try:
        mission_of = None if args.mission is None else vehicle_id(args.mission)
    except UserError as exc:
        raise UserError(f"--mission: {str(exc).removeprefix('VEHICLE: ')}") from None
    if mission_of is not None and args.replay is not None:
        raise UserError("--mission: a live view's option, not a replay's")
    return serve(args.port, args.replay, args.zenoh, args.zenoh_config, mission_of=mission_of)
