"""`fleet up | down | status | agent`: fly a live SITL fleet in formation."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

from fleet.cli.agent_args import add_agent_processes, add_link, agent_processes, check_link_rate
from fleet.cli.clock import lockstep_speed
from fleet.cli.instance_args import add_instances, check_instances
from fleet.live import processes as procs
from fleet.live.errors import FleetError
from fleet.live.manager import FleetSettings, Manager
from fleet.live.monitor import FORMED_M
from fleet.planning.scenario import AGENT_RATE_HZ, LIVE_SCENARIO, load_scenario
from fleet.sim.user_law import ExternalLaw, law_choices, law_params
from flightcore.errors import UserError
from flightcore.laws.registry import LAW_NAMES
from flightcore.sensors import PROFILES
from flightlink import keys
from flightlink.lockstep import DEFAULT_LINK_DELAY_MS
from flightlink.ports import API_REMOTE_BASE, GCS_REMOTE_PORT, PAYLOAD_REMOTE_BASE, check_port
from flightlink.px4_streams import MODES

DEFAULT_SCENARIO = LIVE_SCENARIO


NOISY_FORMED_M = 0.5          # form-up tolerance with non-ideal sensors (px4-sih: 0.1-0.5 m of formation error)

def add_law(p) -> None:
    p.add_argument("--law", default="stt", metavar="LAW",
                   help=f"the followers' law: {', '.join(LAW_NAMES)} (default stt), or a law of your own "
                   "(FILE.py:ATTR, module:ATTR, an installed name), which the agents fly in Python; the leader "
                   "flies STT, or STT-DOB with stt-dob")
    p.add_argument("--agent-engine", choices=("auto", "python"), default="auto",
                   help="auto (default): the built-in STT in C where it builds; python: every law on the Python "
                   "path (for equality tests; `fleet status` shows each agent's engine)")


def check_motor_tau(tau: float | None) -> None:
    if tau is not None and not (math.isfinite(tau) and 0.0 <= tau <= 1.0):
        raise UserError(f"--motor-tau: must be 0..1 s, got {tau}")


def check_law(law: str, scenario=None) -> str:
    """One law, loaded (a user law's file imports, its [laws.<name>.params] in `scenario` are valid);
    returns what the agents are given: a built-in name, module:ATTR, or the file's absolute path:ATTR."""
    choices = law_choices(law, "--law")
    if len(choices) != 1:
        raise UserError(f"--law: one law flies a live fleet's followers, got {len(choices)} ({law})")
    choice = choices[0]
    if not isinstance(choice, ExternalLaw):
        return choice
    if scenario is not None:
        law_params(choice, scenario.law_params, scenario.source)
    ref = choice.ref
    return f"{ref.path}:{ref.attr}" if ref.path else ref.text


def parse_law_params(text: str | None) -> dict:
    if not text:
        return {}
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise UserError(f"--law-params: not JSON ({exc})") from None
    if not isinstance(doc, dict) or not all(isinstance(v, dict) for v in doc.values()):
        raise UserError("--law-params: expected {\"name\": {\"param\": value}}")
    return doc


def add_up(p) -> None:
    p.add_argument("--drones", type=int, default=3, help="number of vehicles N (uav0 leads); default 3")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, metavar="NAME|PATH",
                   help=f"formation and trajectory (default {DEFAULT_SCENARIO})")
    p.add_argument("--duration", type=float, metavar="S", help="fly S seconds of the trajectory, then land")
    p.add_argument("--leader", choices=("scenario", "external"), default="scenario",
                   help="scenario (default): the leader's agent flies the scenario's trajectory; external: the fleet "
                   "forms up around the hovering leader, then leaves it to you (QGroundControl, MAVSDK on its "
                   "PX4 port 14540+I, gcs goto/orbit/mission) while the followers hold the formation on it; "
                   "landing or disarming it lands the fleet")
    add_law(p)
    p.add_argument("--log-dir", metavar="DIR", help="write a tlog and a CSV per vehicle here")
    p.add_argument("--detach", action="store_true", help="run in the background; stop it with `fleet down`")
    p.add_argument("--zenoh", metavar="ENDPOINT", help="join this Zenoh router instead of embedding one")
    p.add_argument("--router", default=keys.DEFAULT_ROUTER, metavar="ENDPOINT",
                   help=f"where the embedded router listens (default {keys.DEFAULT_ROUTER})")
    p.add_argument("--rate", type=float, default=AGENT_RATE_HZ,
                   help=f"telemetry and setpoint rate, Hz (default {AGENT_RATE_HZ:g})")
    add_agent_processes(p)
    p.add_argument("--vehicles-per-sitl", type=int, metavar="K",
                   help="vehicles per sitl process (default: 1 up to 4 drones, else one process per core)")
    p.add_argument("--restart-crashed", action="store_true",
                   help="restart a vehicle process that dies in flight and bring its vehicles back into formation")
    p.add_argument("--successor", choices=("hold", "next"), default="hold",
                   help="when the leader is lost: hold (default) until `gcs leader set`; next: the first follower "
                        "still flying, in instance order, leads on (an external leader's mission carried on)")
    p.add_argument("--agent-port-base", type=int, default=PAYLOAD_REMOTE_BASE, metavar="PORT",
                   help=f"agents listen on PORT+I (default {PAYLOAD_REMOTE_BASE}+I: the vehicles' payload link, PX4's "
                        f"onboard companion link, so MAVSDK has {API_REMOTE_BASE}+I; {API_REMOTE_BASE}: the API link; "
                        "another: a proxy in front of the API link)")
    p.add_argument("--gcs-mode", choices=MODES, metavar="MODE",
                   help="every vehicle's GCS link mode, PX4's `mavlink start -m` (default: normal up to "
                        f"{procs.SMALL_FLEET} drones, else minimal)")
    p.add_argument("--api-mode", choices=MODES, metavar="MODE",
                   help="every vehicle's API link mode, MAVSDK's (default: onboard up to "
                        f"{procs.SMALL_FLEET} drones, else minimal); the agents fly the payload link, in onboard, and "
                        "set the rates they read")
    p.add_argument("--sensors", choices=PROFILES, metavar="PROFILE",
                   help=f"every vehicle's sensors: {', '.join(PROFILES)} (default ideal: the truth); non-ideal: "
                        "each vehicle reports and flies on its estimator's output, its truth in LOGDIR/uav<I>-truth.csv")
    p.add_argument("--motor-tau", type=float, metavar="S",
                   help="every vehicle's rotor-speed time constant, s (PX4 SIH: 0.05; default 0); turns the mixer on")
    p.add_argument("--lockstep", action="store_true",
                   help="one simulation clock for every vehicle and agent (over Zenoh): deterministic, and as "
                        "fast as --speed allows (flightlink/lockstep.py)")
    p.add_argument("--speed", default=None, metavar="F|max",
                   help="with --lockstep: F x wall clock, or max (as fast as the slowest participant; default)")
    p.add_argument("--link-delay-ms", type=int, default=None, metavar="MS",
                   help="with --lockstep: the modelled leader-sample-to-setpoint delay, whole ms "
                        f"(default {DEFAULT_LINK_DELAY_MS}, the real-time path's p50)")
    p.add_argument("--formup-tolerance", type=float, metavar="M",
                   help="form-up ends once every formation error is below M (default 0.05 m; 0.5 m with non-ideal "
                        "--sensors, whose estimates are centimetres off)")
    add_link(p)
    add_instances(p)
    add_zenoh_config(p, signing=True)
    p.set_defaults(func=run_up)


def add_zenoh_config(p, signing: bool = False) -> None:
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="Zenoh config for every session: credentials, TLS, ACL (docs/zenoh-security.md)")
    if signing:
        p.add_argument("--signing-key", metavar="FILE",
                       help="MAVLink 2 signing key file for every vehicle and agent (as `sitl --signing-key`)")


def add_resume(p) -> None:
    p.add_argument("--zenoh", default=keys.DEFAULT_ROUTER, metavar="ENDPOINT",
                   help="the router of the fleet whose manager died (its run file is found by it)")
    p.add_argument("--duration", type=float, metavar="S", help="fly S seconds, then land")
    p.add_argument("--restart-crashed", action="store_true", help="as for fleet up")
    add_zenoh_config(p)
    p.set_defaults(func=run_resume)


def add_down(p) -> None:
    add_zenoh_config(p)
    p.add_argument("--zenoh", default=keys.DEFAULT_ROUTER, metavar="ENDPOINT", help="the fleet's router")
    p.set_defaults(func=run_down)


def add_status(p) -> None:
    add_zenoh_config(p)
    p.add_argument("--zenoh", default=keys.DEFAULT_ROUTER, metavar="ENDPOINT", help="the fleet's router")
    p.add_argument("--json", action="store_true", help="one JSON document")
    p.set_defaults(func=run_status)


def instance_list(text: str) -> list[int]:
    """`--vehicle 3` or `--vehicle 3,4,5`: instance numbers, each at most once."""
    out = [int(x) for x in text.split(",")]
    if len(set(out)) != len(out) or min(out) < 0:
        raise ValueError(text)
    return out


def add_agent(p) -> None:
    add_zenoh_config(p, signing=True)
    p.add_argument("--port-base", type=int, default=PAYLOAD_REMOTE_BASE, metavar="PORT",
                   help=f"listen on PORT+I (default {PAYLOAD_REMOTE_BASE}+I, where the vehicle's payload link sends; "
                        f"{API_REMOTE_BASE}: its API link)")
    p.add_argument("--vehicle", type=instance_list, required=True, metavar="I[,I...]",
                   help="the vehicle's instance number; several: their agents share this process's one thread")
    p.add_argument("--zenoh", default=keys.DEFAULT_ROUTER, metavar="ENDPOINT", help="the fleet's router")
    p.add_argument("--rate", type=float, default=AGENT_RATE_HZ,
                   help=f"telemetry and setpoint rate, Hz (default {AGENT_RATE_HZ:g})")
    p.add_argument("--log-dir", metavar="DIR", help="write the vehicle's tlog and CSV here")
    add_law(p)
    p.add_argument("--motor-tau", type=float, default=0.0, metavar="S",
                   help="the vehicle's rotor lag, s, which stt-dob's observer models (default 0)")
    p.add_argument("--sensors", choices=PROFILES, metavar="PROFILE",
                   help="the vehicle's sensors profile (as `sitl --sensors`; default ideal): a noisy accelerometer "
                        "is not differenced into an external leader's jerk")
    p.add_argument("--lockstep", action="store_true", help="answer every telemetry frame on the lockstep clock")
    add_link(p)
    p.add_argument("--law-params", metavar="JSON", help="a user law's parameters, {name: {param: value}} "
                   "(a scenario's [laws.<name>.params]; `fleet up` passes them)")
    p.set_defaults(func=run_agent)


def run_up(args) -> int:
    if args.drones < 1 or args.drones > 200:
        raise UserError(f"--drones: must be 1..200, got {args.drones}")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be positive, got {args.duration}")
    if not 10.0 <= args.rate <= 1000.0:
        raise UserError(f"--rate: must be 10..1000 Hz, got {args.rate}")
    check_link_rate(args.link, args.rate)
    if not 1024 <= args.agent_port_base <= 65000:
        raise UserError(f"--agent-port-base: must be 1024..65000, got {args.agent_port_base}")
    check_motor_tau(args.motor_tau)
    scenario = load_scenario(args.scenario)
    args.law = check_law(args.law, scenario)
    check_zenoh_config(args.zenoh_config)
    if args.signing_key:                       # a bad key file fails here, in the foreground
        from flightlink.signing import load_key
        args.signing_key = os.path.abspath(args.signing_key)
        load_key(args.signing_key)
    if args.log_dir:
        os.makedirs(args.log_dir, exist_ok=True)
    check_instances(args.first_instance, args.drones)
    check_port("--gcs-port", args.gcs_port)
    if args.vehicles_per_sitl is not None and args.vehicles_per_sitl < 1:
        raise UserError(f"--vehicles-per-sitl: must be at least 1, got {args.vehicles_per_sitl}")
    tol = args.formup_tolerance
    if tol is None:
        tol = FORMED_M if args.sensors in (None, "ideal") else NOISY_FORMED_M
    if not (math.isfinite(tol) and 0.01 <= tol <= 5.0):
        raise UserError(f"--formup-tolerance: must be 0.01..5 m, got {tol}")
    speed = lockstep_speed(args)
    if args.detach:                            # every check above runs here, in the foreground
        return _detach(args)
    settings = FleetSettings(scenario, args.drones, args.duration, args.log_dir, args.zenoh, args.router,
                             args.rate, agent_processes(args.agent_processes, args.drones),
                             vehicles_per_sitl=args.vehicles_per_sitl,
                             restart_crashed=args.restart_crashed, successor=args.successor,
                             zenoh_config=args.zenoh_config, signing_key=args.signing_key, agent_port_base=args.agent_port_base,
                             first_instance=args.first_instance, gcs_port=args.gcs_port,
                             gcs_mode=args.gcs_mode, api_mode=args.api_mode, law=args.law,
                             agent_engine=args.agent_engine,
                             sensors=args.sensors, motor_tau_s=args.motor_tau, formed_tol_m=tol,
                             lockstep=args.lockstep, speed=speed, leader_mode=args.leader, link=args.link,
                             link_delay_ms=DEFAULT_LINK_DELAY_MS if args.link_delay_ms is None else args.link_delay_ms)
    return Manager(settings).run()


def run_resume(args) -> int:
    """A new manager for the vehicles of one that died: same router, same scenario, same processes."""
    info = procs.read_run_file(args.zenoh)
    if info is None or "children" not in info:
        raise UserError(f"no fleet run file for {args.zenoh} in {procs.run_dir()}: nothing to resume")
    if procs.pid_alive(info["pid"]):
        raise UserError(f"the fleet's manager (pid {info['pid']}) is still running; use `fleet status`")
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be positive, got {args.duration}")
    scenario = load_scenario(info["scenario"])
    embedded = info.get("embedded_router", True)
    check_zenoh_config(args.zenoh_config)
    settings = FleetSettings(scenario, info["drones"], args.duration, info.get("log_dir"),
                             None if embedded else info["endpoint"], info["endpoint"], info.get("rate_hz", 100.0),
                             restart_crashed=args.restart_crashed, resume=info,
                             zenoh_config=args.zenoh_config or info.get("zenoh_config"),
                             signing_key=info.get("signing_key"), first_instance=info.get("first_instance", 0),
                             gcs_port=info.get("gcs_port", GCS_REMOTE_PORT), lockstep=bool(info.get("lockstep")),
                             **({"speed": info["lockstep"]["speed"], "link_delay_ms": info["lockstep"]["link_delay_ms"]}
                                if info.get("lockstep") else {}))
    return Manager(settings).run()


def _detach(args) -> int:
    argv = [a for a in sys.argv[1:] if a != "--detach"]
    log = os.path.join(args.log_dir, "fleet.log") if args.log_dir else str(procs.run_dir() / "fleet.log")
    with open(log, "w") as out:
        p = subprocess.Popen([sys.executable, "-m", "fleet.cli"] + argv, stdout=out, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, start_new_session=True)
    endpoint = args.zenoh or args.router
    end = time.monotonic() + 60.0
    while time.monotonic() < end:
        if p.poll() is not None:
            raise FleetError(f"the fleet stopped while starting (exit {p.returncode}); see {log}")
        doc = query_status(endpoint, timeout=1.0, config_file=args.zenoh_config)
        if doc and doc.get("phase") == "fly":
            print(f"fleet: flying in the background (pid {p.pid}, log {log}); stop it with `fleet down`")
            return 0
        time.sleep(0.5)
    print(f"fleet: started in the background (pid {p.pid}, log {log}); not flying yet", file=sys.stderr)
    return 0


def check_zenoh_config(path: str | None) -> None:
    """A missing or unreadable Zenoh config: one line naming the file, before anything starts."""
    if path is not None:
        from flightlink.zsession import check_config_file
        check_config_file(path)


def query_status(endpoint: str, timeout: float = 2.0, config_file: str | None = None) -> dict | None:
    from flightlink.zsession import open_client
    try:
        session = open_client(endpoint, config_file)
    except Exception:
        return None
    try:
        for r in session.get(keys.MANAGER_STATUS, timeout=timeout):
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())
    except Exception:
        return None
    finally:
        session.close()
    return None


def _no_fleet(endpoint: str) -> UserError:
    return UserError(f"no fleet answers on {endpoint}; start one with `fleet up --drones 3`")


def run_down(args) -> int:
    check_zenoh_config(args.zenoh_config)
    doc = query_status(args.zenoh, config_file=args.zenoh_config)
    info = procs.read_run_file(args.zenoh)
    pid = doc["manager_pid"] if doc else (info or {}).get("pid")
    if not pid or not procs.pid_alive(pid):
        raise _no_fleet(args.zenoh)
    os.kill(pid, signal.SIGTERM)
    end = time.monotonic() + 60.0
    while procs.pid_alive(pid) and time.monotonic() < end:
        time.sleep(0.2)
    if procs.pid_alive(pid):
        raise FleetError(f"the fleet manager (pid {pid}) did not stop within 60 s")
    print(f"fleet: stopped (manager pid {pid})")
    return 0


def run_status(args) -> int:
    check_zenoh_config(args.zenoh_config)
    doc = query_status(args.zenoh, config_file=args.zenoh_config)
    if doc is None:
        raise _no_fleet(args.zenoh)
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"fleet {doc['scenario']} ({doc['phase']}), router {doc['router']}, manager pid {doc['manager_pid']}, "
          f"offsets in the {doc.get('frame', 'world')} frame")
    print(f"{'vehicle':<8}{'sysid':>6}  {'ports gcs/api/payload':<22}{'mode':<13}{'armed':<6}{'position ENU (m)':<26}"
          f"{'error (m)':>10}  link  law engine")
    for vid, v in doc["vehicles"].items():
        pos = "-" if v["position_enu_m"] is None else "(" + ", ".join(f"{c:6.2f}" for c in v["position_enu_m"]) + ")"
        err = "-" if v["formation_error_m"] is None else f"{v['formation_error_m']:.3f}"
        link = v["link"]
        age = link["telemetry_age_s"]
        health = "ok" if link["sitl_alive"] and link["agent_alive"] and age is not None and age < 1 else "LOST"
        local = "/".join(str(v["ports"].get(k, ["-"])[0]) for k in ("gcs", "api", "payload"))
        print(f"{vid:<8}{v['sysid']:>6}  {local:<22}{v['mode'] or '-':<13}"
              f"{str(v['armed']):<6}{pos:<26}{err:>10}  {health:<4}  {(v.get('engine') or {}).get('agent') or '-'}")
    ls = doc.get("lockstep")
    if ls:
        print(f"lockstep: sim time {ls['sim_time_s']:.2f} s, speed {ls['speed']}, link delay {ls['link_delay_ms']:g} ms"
              + (f"; waiting on {'; '.join(ls['stuck'])}" if ls["stuck"] else ""))
    return 0


def run_agent(args) -> int:
    from fleet.live.agent.runner import Agent, AgentHub
    from flightlink.zsession import open_client
    check_zenoh_config(args.zenoh_config)
    args.law = check_law(args.law)
    check_link_rate(args.link, args.rate)
    law_params_table = parse_law_params(args.law_params)
    check_motor_tau(args.motor_tau)
    from flightlink.signing import load_key
    key = load_key(args.signing_key) if args.signing_key else None
    try:
        session = open_client(args.zenoh, args.zenoh_config)
    except Exception as exc:
        raise FleetError(f"cannot reach the Zenoh router {args.zenoh}: {str(exc).split(' at ')[0]}") from None
    hub = AgentHub()
    try:
        for i in args.vehicle:
            Agent(i, session, args.rate, args.log_dir, hub=hub, signing_key=key, port_base=args.port_base,
                  law=args.law, motor_tau_s=args.motor_tau, lockstep=args.lockstep,
                  law_params=law_params_table, engine=args.agent_engine, sensors=args.sensors, link=args.link)
    except OSError as exc:
        hub.close()
        session.close()
        raise FleetError(f"{exc.strerror} (is another fleet running?)") from None
    signal.signal(signal.SIGTERM, lambda *a: hub.stop.set())
    signal.signal(signal.SIGINT, lambda *a: hub.stop.set())
    try:
        hub.run()
    finally:
        hub.close()
        session.close()
    return 0
