"""`sitl --instance I [--count K]`: PX4-style simulated quadrotors with PX4 SITL's MAVLink links.

    GCS link  UDP 18570+I -> 127.0.0.1:14550     (QGroundControl, MAVProxy; --gcs-port moves 14550)
    API link  UDP 14580+I -> 127.0.0.1:14540+I   (MAVSDK, offboard companions)
    payload   UDP 14280+I -> 127.0.0.1:14030+I   (an onboard companion: the fleet's formation agent)
    each streams its mode's telemetry from boot to that partner, then to the first client that
    talks to it (PX4's rules: sitl/mav/link.py); --gcs-mode / --api-mode / --payload-mode: PX4's
    `mavlink start -m`; --agent-link: the link a formation agent flies through (its fast path)
    system id I+1, component 1, MAVLink 2; Zenoh simulator plane on fleet/uav<I>/sim/*
    PX4's own Zenoh interface (rmw_zenoh keys, px4_msgs CDR; --px4-zenoh, --ros-domain): ROS 2 nodes
    on rmw_zenoh see /fmu/out/* and command /fmu/in/* (namespace px4_I for I >= 1)
    --signing-key FILE: every link signs and verify MAVLink 2 (PX4's rules)
"""
from __future__ import annotations

import argparse
import math
import signal
from pathlib import Path

from flightcore.errors import UserError, run_cli
from flightcore.sensors import PROFILES
from flightcore.vehicle_params import AIRFRAMES, DEFAULT_AIRFRAME
from flightlink.keys import DEFAULT_ROUTER
from flightlink.native import build as native_build
from flightlink.ports import AGENT_LINKS, GCS_REMOTE_PORT, MAVLINK_AGENT_LINKS
from flightlink.px4_streams import DEFAULT_MODES, MODES
from sitl.native.step import ENGINES, SOURCE, NativeTick


def _floats(text: str, n: tuple[int, ...], what: str) -> tuple:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{what}: expected {' or '.join(map(str, n))} comma-separated numbers, got {text!r}") from None
    if len(vals) not in n or not all(math.isfinite(v) for v in vals):
        raise UserError(f"{what}: expected {' or '.join(map(str, n))} finite comma-separated numbers, got {text!r}")
    return vals


class Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UserError(message)


def engine_name(vehicle) -> str:
    """The start line's engine: `engine c` or `engine python` and, when auto chose Python, why."""
    if isinstance(vehicle.tick, NativeTick):
        return "engine c"
    realism = vehicle.config.realism
    if realism:
        return f"engine python ({realism}: the C kernel has neither)"
    if vehicle.engine == "python":
        return "engine python (--engine python)"
    return f"engine python (no C kernel: {native_build.unavailable_reason(SOURCE)})"


def px4_line(px4) -> str:
    """The start line's PX4 Zenoh part: domain and namespace (PX4's rule: none for instance 0)."""
    if px4 is None:
        return ""
    return f", px4-zenoh domain {px4.domain} namespace /{px4.namespace}"


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="sitl", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--instance", type=int, default=0, help="instance number I (default 0)")
    p.add_argument("--count", type=int, default=1,
                   help="host K vehicles, instances I..I+K-1, in this one process (each with its own "
                        "ports and system id); default 1")
    p.add_argument("--config", metavar="PATH", help="vehicle TOML ([model], [mixer], [attitude], [commander], ...)")
    p.add_argument("--speed", type=float, default=1.0, help="simulation speed factor (default 1.0 = real time)")
    p.add_argument("--rate", type=float, default=1000.0, help="physics rate in Hz (default 1000)")
    p.add_argument("--zenoh", default=DEFAULT_ROUTER, metavar="ENDPOINT",
                   help=f"Zenoh router for the simulator plane (default {DEFAULT_ROUTER}; 'none' to disable)")
    p.add_argument("--px4-zenoh", choices=("on", "off"), default="on",
                   help="PX4's own Zenoh interface beside MAVLink, as PX4's zenoh module (rmw_zenoh keys, px4_msgs "
                        "CDR, liveliness tokens; docs/reference/px4-zenoh.md): on (default, with a Zenoh session) or off")
    p.add_argument("--ros-domain", type=int, default=0, metavar="N",
                   help="the ROS 2 domain id of that interface's keys and tokens (ROS_DOMAIN_ID; default 0)")
    p.add_argument("--home", metavar="LAT,LON,ALT", help="local-frame origin (default PX4's 47.397742,8.545594,488)")
    p.add_argument("--spawn", metavar="X,Y,Z[,YAW]", action="append",
                   help="start position ENU (m) from the origin, optional yaw (deg, ENU); default 0,0,0; "
                        "give it once per vehicle with --count")
    p.add_argument("--mavlink-bind", default="0.0.0.0", metavar="HOST", help="address the links bind (default 0.0.0.0)")
    p.add_argument("--remote-host", default="127.0.0.1", metavar="HOST",
                   help="the links' default partner's host: they stream there until a client talks to them "
                        "(default 127.0.0.1)")
    p.add_argument("--gcs-port", type=int, default=GCS_REMOTE_PORT, metavar="PORT",
                   help=f"where the GCS link sends (PX4's `mavlink start -o`; default {GCS_REMOTE_PORT})")
    p.add_argument("--gcs-mode", choices=MODES, default=DEFAULT_MODES["gcs"], metavar="MODE",
                   help=f"the GCS link's PX4 mavlink mode (`mavlink start -m`): {', '.join(MODES)}; default "
                        f"{DEFAULT_MODES['gcs']} (with PX4 SITL's 50 Hz streams)")
    p.add_argument("--api-mode", choices=MODES, default=DEFAULT_MODES["api"], metavar="MODE",
                   help=f"the API link's PX4 mavlink mode; default {DEFAULT_MODES['api']}")
    p.add_argument("--payload-mode", choices=MODES, default=DEFAULT_MODES["payload"], metavar="MODE",
                   help=f"the payload link's PX4 mavlink mode; default {DEFAULT_MODES['payload']}")
    p.add_argument("--agent-link", choices=AGENT_LINKS, default=AGENT_LINKS[0],
                   help="the link a formation agent flies through: its setpoints and telemetry take the C fast "
                        "path, and --lockstep waits on its frames (default payload, where `fleet agent` listens; "
                        "px4-zenoh: PX4's Zenoh interface, `fleet agent --link px4-zenoh`)")
    p.add_argument("--stream-always", action="store_true",
                   help=argparse.SUPPRESS)   # before links streamed from boot as PX4's do; kept so old command lines run
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="Zenoh config for the simulator plane: credentials, TLS (docs/zenoh-security.md)")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing (PX4's rules): sign everything, refuse unsigned input except "
                        "HEARTBEAT, RADIO_STATUS, ADSB_VEHICLE, COLLISION. FILE: a passphrase (key = sha256 "
                        "of the stripped text, as MAVProxy's `signing setup`) or 64 hex digits (the key)")
    p.add_argument("--engine", choices=ENGINES, default="auto",
                   help="the attitude + plant tick: C (bit for bit the Python reference, ~5x cheaper), the Python "
                        "reference, or auto (C when a C compiler is there; default)")
    p.add_argument("--sensors", metavar="PROFILE", choices=PROFILES,
                   help=f"onboard sensors and estimator: {', '.join(PROFILES)} (default: [sensors] of --config, "
                        "else ideal = the truth); non-ideal: the vehicle reports and flies on its estimate")
    p.add_argument("--motor-tau", type=float, metavar="S",
                   help="rotor-speed time constant, s (PX4 SIH's SIH_T_TAU 0.05; default [motors] of --config, else 0); "
                        "> 0 turns the rotor mixer on")
    p.add_argument("--airframe", choices=sorted(AIRFRAMES), default=DEFAULT_AIRFRAME,
                   help="the airframe's model, rotors and SIM_THR_MAX_N (flightcore/vehicle_params.py): "
                        "stt-paper (the paper's, hover thrust 0.388) or px4-x500 (PX4 SITL's x500, hover 0.60); "
                        "--config tables override its keys")
    p.add_argument("--log-dir", metavar="DIR",
                   help="write a ULog per arming, DIR/uav<I>-vehicle-<NNN>.ulg (PX4's logger, SDLOG_MODE 0), and "
                        "serve them over MAVLink (LOG_REQUEST_LIST / LOG_REQUEST_DATA)")
    p.add_argument("--truth-dir", metavar="DIR",
                   help="with non-ideal sensors, write DIR/uav<I>-truth.csv: the truth beside the estimate")
    p.add_argument("--lockstep", action="store_true",
                   help="step on the fleet's lockstep clock over Zenoh (fleet up --lockstep, fleet clock) instead "
                        "of the wall clock: wait for the clock's grant and for each agent's setpoint of every "
                        "telemetry frame (flightlink/lockstep.py)")
    p.add_argument("--list-params", action="store_true", help="print every parameter with unit, range, default")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def list_params(airframe: str = DEFAULT_AIRFRAME) -> int:
    """Every parameter, by group: its MAVLink name (PARAM_* protocol), its --config key, default,
    unit, range, MAVLink type (PX4's: INT32 or REAL32) and meaning."""
    from dataclasses import fields

    from flightcore.paramspec import specs
    from sitl.vehicle.config import START_ONLY, load_vehicle_config
    cfg = load_vehicle_config(None, airframe=airframe)
    for f in fields(cfg):
        if f.name in START_ONLY:           # [motors], [sensors]: set at start, not MAVLink parameters
            continue
        print(f"[{f.name}]")
        group = getattr(cfg, f.name)
        for s in specs(group):         # the default: the airframe's where it has one, else the declaration's
            kind, value = "INT32" if s.integer else "REAL32", getattr(group, s.name)
            print(f"  {s.px4 or '-':<16} {s.name:<26} {value!s:>10} {s.unit:<8} [{s.lo}, {s.hi}]  {kind:<6}  {s.doc}")
    return 0


def run(args) -> int:
    from dataclasses import replace

    from flightlink import gc_freeze as gcpause
    from flightlink.native.build import KernelUnavailable
    from flightlink.ports import MAX_INSTANCE, check_port, link_ports
    from flightlink.signing import load_key
    from sitl.loop.realtime import RealTimeLoop, Unit
    from sitl.mav.endpoint import VehicleMavlink
    from sitl.native.step import NeedsPython
    from sitl.vehicle.config import load_vehicle_config
    from sitl.vehicle.params import HomeParams
    from sitl.vehicle.truth_log import TruthLog, truth_path
    from sitl.vehicle.vehicle import Vehicle
    from sitl.zenoh.px4_plane import MAX_DOMAIN, Px4Plane
    from sitl.zenoh.vehicle_plane import SharedSession

    if args.instance < 0 or args.instance > MAX_INSTANCE:
        raise UserError(f"--instance: must be 0..{MAX_INSTANCE} (system id I+1), got {args.instance}")
    if args.count < 1 or args.instance + args.count > MAX_INSTANCE + 1:
        raise UserError(f"--count: instances {args.instance}..{args.instance + args.count - 1} exceed 0..{MAX_INSTANCE}")
    check_port("--gcs-port", args.gcs_port)
    spawns = args.spawn or ["0,0,0"]
    if len(spawns) not in (1, args.count):
        raise UserError(f"--spawn: give one, or one per vehicle ({args.count}), got {len(spawns)}")
    if not (0.01 <= args.speed <= 100.0):
        raise UserError(f"--speed: must be within 0.01..100, got {args.speed}")
    if not (50.0 <= args.rate <= 10000.0):
        raise UserError(f"--rate: must be within 50..10000 Hz, got {args.rate}")
    if args.lockstep and args.zenoh.lower() == "none":
        raise UserError("--lockstep: the clock comes over Zenoh; give --zenoh ENDPOINT, not none")
    if not 0 <= args.ros_domain <= MAX_DOMAIN:
        raise UserError(f"--ros-domain: must be 0..{MAX_DOMAIN} (ROS_DOMAIN_ID), got {args.ros_domain}")
    if args.agent_link == "px4-zenoh" and (args.px4_zenoh == "off" or args.zenoh.lower() == "none"):
        raise UserError("--agent-link px4-zenoh: needs PX4's Zenoh interface (a --zenoh session, --px4-zenoh on)")
    if args.lockstep and args.speed != 1.0:
        raise UserError("--speed: a lockstep vehicle runs at the clock's speed (fleet up --lockstep --speed F|max)")
    key = load_key(args.signing_key) if args.signing_key else None    # before binding anything
    if args.log_dir:
        try:
            Path(args.log_dir).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--log-dir: {exc.strerror}: {args.log_dir}") from None
    cfg = load_vehicle_config(args.config, args.sensors, args.motor_tau, args.airframe)
    if args.home:
        lat, lon, alt = _floats(args.home, (3,), "--home")
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise UserError(f"--home: latitude/longitude out of range: {args.home}")
        cfg = replace(cfg, home=HomeParams(lat, lon, alt))
    if args.zenoh_config:                 # missing or unreadable: one line naming the file, not silent retries
        from flightlink.zsession import check_config_file
        check_config_file(args.zenoh_config)
    shared = None if args.zenoh.lower() == "none" else SharedSession(args.zenoh, args.zenoh_config)
    units = []
    try:
        for k in range(args.count):
            inst = args.instance + k
            spawn = _floats(spawns[k if len(spawns) > 1 else 0], (3, 4), "--spawn")
            try:
                vehicle = Vehicle(inst, cfg, spawn[:3], math.radians(spawn[3]) if len(spawn) == 4 else 0.0,
                                  args.engine)
            except NeedsPython as exc:
                raise UserError(f"--engine c: {exc}") from None
            except (KernelUnavailable, OSError) as exc:
                raise UserError(f"--engine c: the C tick is unavailable: {exc}") from None
            try:
                mav = VehicleMavlink(vehicle, args.mavlink_bind, args.remote_host, key, args.gcs_port,
                                     args.gcs_mode, args.api_mode, args.log_dir, args.payload_mode,
                                     args.agent_link if args.agent_link in MAVLINK_AGENT_LINKS else "payload")
            except OSError as exc:
                raise UserError(f"{exc.strerror} (is another sitl --instance {inst} running?)") from None
            truth = None
            if args.truth_dir and vehicle.onboard is not None:
                try:
                    truth = TruthLog(truth_path(args.truth_dir, inst))
                except OSError as exc:
                    mav.close()
                    raise UserError(f"--truth-dir: {exc.strerror}: {args.truth_dir}") from None
            px4 = Px4Plane(inst, vehicle.sysid, args.ros_domain, agent_frames=args.agent_link == "px4-zenoh",
                           lockstep=args.lockstep) if shared and args.px4_zenoh == "on" else None
            units.append(Unit(vehicle, mav, shared.plane(inst, px4) if shared else None, truth, px4=px4))
    except BaseException:
        for u in units:
            u.mavlink.close()
            if u.truth is not None:
                u.truth.close()
        if shared is not None:
            shared.close()
        raise
    if args.lockstep:
        from sitl.loop.lockstep import LockstepLoop
        from sitl.zenoh.clock_plane import ClockPlane
        clock = shared.add(ClockPlane([f"uav{u.vehicle.instance}" for u in units]))
        loop = LockstepLoop(units, args.rate, clock)
    else:
        loop = RealTimeLoop(units, args.rate, args.speed)

    def stop(signum, frame):
        loop.stop.set()
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    for u in units:
        ports = link_ports(u.vehicle.instance, args.gcs_port)
        print(f"sitl uav{u.vehicle.instance}: sysid {u.vehicle.sysid}, GCS {ports['gcs_local']}->{ports['gcs_remote']}, "
              f"API {ports['api_local']}->{ports['api_remote']}, "
              f"payload {ports['payload_local']}->{ports['payload_remote']} (agent link {args.agent_link}), "
              f"modes {args.gcs_mode}/{args.api_mode}/{args.payload_mode}, "
              f"{args.rate:g} Hz {'lockstep' if args.lockstep else f'x{args.speed:g}'}, "
              f"zenoh {args.zenoh}{', MAVLink signed' if key else ''}, {engine_name(u.vehicle)}"
              f"{px4_line(u.px4)}", flush=True)
    gcpause.settle()
    try:
        loop.run()
    finally:
        for u in units:
            u.mavlink.close()
            if u.truth is not None:
                u.truth.close()
        if shared is not None:
            shared.close()
    names = ", ".join(f"uav{u.vehicle.instance}" for u in units)
    print(f"sitl {names}: stopped at t = {units[0].vehicle.t:.1f} s, rtf {loop.rtf:.3f}, stalls {loop.stalls}, "
          f"wake-ups >5 ms late {loop.late_over_5ms}", flush=True)
    return 0


def main(argv=None) -> int:
    def _main(args_list):
        args = build_parser().parse_args(args_list)
        if args.list_params:
            return list_params(args.airframe)
        return run(args)
    return run_cli("sitl", _main, argv)


def console() -> None:
    """The `sitl` console script (pyproject.toml): main(), ended by flightlink/process_exit.py."""
    from flightlink.process_exit import console as end_with
    end_with(main)


if __name__ == "__main__":
    console()
