"""`fleet clock`: the lockstep clock on its own, for vehicles started by hand (`sitl --lockstep`)
flown by any MAVLink client (MAVSDK, MAVProxy, QGroundControl) at --speed F x wall clock, or as
fast as they go (max). It embeds a Zenoh router (or joins one with --zenoh) and waits for every
lockstep vehicle that reports to it; `fleet up --lockstep` runs the same clock in its manager."""
from __future__ import annotations

import math
import signal
import threading
import time

from fleet.live.errors import FleetError
from flightcore.errors import UserError
from flightlink import keys
from flightlink.lockstep import DEFAULT_LINK_DELAY_MS


def add_arguments(p) -> None:
    p.add_argument("--speed", default="1", metavar="F|max", help="F x wall clock, or max (default 1)")
    p.add_argument("--link-delay-ms", type=int, default=DEFAULT_LINK_DELAY_MS, metavar="MS",
                   help=f"the modelled delay from a telemetry frame to its agent's setpoint (default {DEFAULT_LINK_DELAY_MS})")
    p.add_argument("--router", default=keys.DEFAULT_ROUTER, metavar="ENDPOINT",
                   help=f"where the embedded Zenoh router listens (default {keys.DEFAULT_ROUTER})")
    p.add_argument("--zenoh", metavar="ENDPOINT", help="join this router instead of embedding one")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds of sim time")
    p.add_argument("--quiet", action="store_true", help="no status line")
    p.set_defaults(func=run)


def check_link_delay(ms: int) -> None:
    if not 0 <= ms <= 100:
        raise UserError(f"--link-delay-ms: must be 0..100, got {ms}")


class _Stopped(Exception):
    """SIGTERM or Ctrl-C while the clock waited."""


def parse_speed(text: str) -> float:
    """--speed F|max of every lockstep command: F x wall clock, 0.0 for max."""
    if text == "max":
        return 0.0
    try:
        f = float(text)
    except ValueError:
        raise UserError(f"--speed: expected a number or max, got {text!r}") from None
    if not (math.isfinite(f) and 0.01 <= f <= 1000.0):
        raise UserError(f"--speed: must be 0.01..1000 or max, got {text}")
    return f


def lockstep_speed(args) -> float:
    """--speed / --link-delay-ms checked: the clock's speed (0: max). Both need --lockstep."""
    if not args.lockstep:
        for flag, v in (("--speed", args.speed), ("--link-delay-ms", args.link_delay_ms)):
            if v is not None:
                raise UserError(f"{flag}: only with --lockstep (real time runs at the wall clock)")
        return 0.0
    if args.restart_crashed:
        raise UserError("--restart-crashed: not with --lockstep (a restarted vehicle's clock starts at 0)")
    if args.link_delay_ms is not None:
        check_link_delay(args.link_delay_ms)
    return 0.0 if args.speed is None else parse_speed(args.speed)


def run(args) -> int:
    from fleet.live.clock import ClockError, LockstepClock
    from flightlink.zsession import open_client, open_router
    speed = parse_speed(args.speed)
    check_link_delay(args.link_delay_ms)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be positive, got {args.duration}")
    router = None
    if args.zenoh is None:
        try:
            router = open_router(args.router)
        except Exception as exc:
            raise FleetError(f"cannot start the Zenoh router on {args.router}: {str(exc).split(' at ')[0]}") from None
    endpoint = args.zenoh or args.router
    try:
        session = open_client(endpoint)
    except Exception as exc:
        raise FleetError(f"cannot reach the Zenoh router {endpoint}: {str(exc).split(' at ')[0]}") from None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    signal.signal(signal.SIGINT, lambda *a: stop.set())
    clock = LockstepClock(session, None, speed, args.link_delay_ms)
    print(f"fleet clock: speed {args.speed}, link delay {args.link_delay_ms} ms, Zenoh {endpoint}", flush=True)
    next_line = time.monotonic()

    def serve():                       # called while the clock waits: SIGTERM / Ctrl-C ends the wait
        if stop.is_set():
            raise _Stopped

    try:
        while not stop.is_set() and (args.duration is None or clock.now_s < args.duration - 1e-9):
            try:
                clock.advance(0.1, serve=serve, wall_timeout_s=3600.0)
            except ClockError as exc:
                raise FleetError(str(exc)) from None
            except _Stopped:
                break
            if not args.quiet and time.monotonic() >= next_line:
                next_line += 1.0
                st = clock.status()
                print(f"t {st['sim_time_s']:8.2f} s  vehicles {len(st['members'])}"
                      + (f"  waiting on {'; '.join(st['stuck'])}" if st["stuck"] else ""), flush=True)
    finally:
        clock.close()
        session.close()
        if router is not None:
            router.close()
    return 0
