"""`gcs goto|orbit|rtl [VEHICLE] ...` (and the commands of `gcs mission start|pause`): one vehicle
flown the way a ground station flies PX4, over its GCS link (UDP 18570+I) from an ephemeral port,
each answered with the vehicle's COMMAND_ACK. No VEHICLE: the formation's leader, asked of the
running fleet manager (gcs/vehicle_arg.py).

    goto LAT,LON,ALT     DO_REPOSITION as COMMAND_INT (GLOBAL_INT, degE7), ALT AMSL, param2
                         MAV_DO_REPOSITION_FLAGS_CHANGE_MODE: MAVSDK src/mavsdk/plugins/action/
                         action_impl.cpp goto_location_async; QGC PX4FirmwarePlugin guidedModeGotoLocation
    orbit LAT,LON,ALT    DO_ORBIT as COMMAND_INT: radius, velocity, yaw behaviour, centre (MAVSDK
                         action_impl.cpp do_orbit_async); PX4 enters POSCTL.ORBIT
    rtl                  NAV_RETURN_TO_LAUNCH; PX4 commander/Commander.cpp handle_command -> AUTO.RTL
    mission start        MISSION_START, param1 -1: PX4 Commander.cpp accepts first_item in
                         [-1, seq_total) and switches to AUTO.MISSION (arming if need be);
                         navigator_main.cpp moves the current item only for param1 >= 0, so -1
                         goes on from the current item, as QGC's and MAVSDK's start_mission (a
                         switch to AUTO.MISSION) do
    mission pause        DO_REPOSITION, param1 -1, param2 CHANGE_MODE, position NaN (here): QGC
                         PX4FirmwarePlugin::pauseVehicle. PX4's commander has no case for
                         DO_PAUSE_CONTINUE (it answers UNSUPPORTED), so that is not what pauses PX4
"""
from __future__ import annotations

import json
import math

from flightcore.errors import UserError

NAN = float("nan")
MAV_FRAME_GLOBAL_INT = 5
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE = 1
MAV_CMD = {"goto": 192, "orbit": 34, "rtl": 20, "start": 300, "pause": 192}   # common.xml MAV_CMD


def geo_point(text: str, prog: str) -> tuple[float, float, float]:
    """LAT,LON,ALT (degrees, degrees, m AMSL): three finite numbers, latitude and longitude in range."""
    what = f"{prog}: LAT,LON,ALT"
    cells = text.split(",")
    if len(cells) != 3:
        raise UserError(f"{what}: expected three comma-separated numbers (degrees, degrees, m AMSL), got {text!r}")
    vals = []
    for name, cell in zip(("latitude", "longitude", "altitude"), cells):
        try:
            v = float(cell)
        except ValueError:
            v = NAN
        if not math.isfinite(v):
            raise UserError(f"{what}: {name}: expected a finite number, got {cell.strip()!r}")
        vals.append(v)
    lat, lon, alt = vals
    if not -90.0 <= lat <= 90.0:
        raise UserError(f"{what}: latitude {lat:g} outside [-90, 90]")
    if not -180.0 <= lon <= 180.0:
        raise UserError(f"{what}: longitude {lon:g} outside [-180, 180]")
    return lat, lon, alt


def command_of(name: str, args, prog: str) -> tuple[int, tuple, int | None, dict]:
    """(MAV_CMD, its seven params, COMMAND_INT frame or None for COMMAND_LONG, what to report)."""
    if name in ("goto", "orbit"):
        lat, lon, alt = geo_point(args.point, prog)
        shown = {"latitude_deg": lat, "longitude_deg": lon, "altitude_amsl_m": alt}
        if name == "goto":       # param1 -1: cruise speed; param4 NaN: keep the heading
            return MAV_CMD[name], (-1.0, MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, NAN, lat, lon, alt), \
                MAV_FRAME_GLOBAL_INT, shown
        radius = _finite(args.radius, f"{prog}: --radius", nonzero=True)
        velocity = NAN if args.velocity is None else _finite(args.velocity, f"{prog}: --velocity", nonzero=True)
        shown.update(radius_m=radius, velocity_m_s=None if args.velocity is None else velocity)
        # param3 0: ORBIT_YAW_BEHAVIOUR_HOLD_FRONT_TO_CIRCLE_CENTER; param4 NaN: orbit for ever
        return MAV_CMD[name], (radius, velocity, 0.0, NAN, lat, lon, alt), MAV_FRAME_GLOBAL_INT, shown
    if name == "rtl":
        return MAV_CMD[name], (0.0,) * 7, None, {}
    if name == "start":          # param1 -1: from the current item; param2 0: to the end
        return MAV_CMD[name], (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), None, {}
    if name == "pause":
        return MAV_CMD[name], (-1.0, MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, NAN, NAN, NAN, NAN), None, {}
    raise ValueError(name)


def _finite(value: float, what: str, nonzero: bool = False) -> float:
    if not math.isfinite(value) or (nonzero and value == 0.0):
        raise UserError(f"{what}: expected a finite{' non-zero' if nonzero else ''} number, got {value:g}")
    return value


def fly(args, name: str, prog: str) -> int:
    """Check the arguments, find the vehicle, send the command, print its COMMAND_ACK."""
    from flightlink import keys
    from flightlink.signing import load_key
    from gcs.bus import NoFleet
    from gcs.vehicle_arg import named_or_leader
    from gcs.vehicle_commands import command_ack, result_name
    command, params, frame, shown = command_of(name, args, prog)          # bad input fails before any I/O
    key = load_key(args.signing_key) if args.signing_key else None
    vid = named_or_leader(args.vehicle, prog, args.zenoh, args.zenoh_config)
    result = command_ack(keys.instance_of(vid), command, params, frame=frame, signing_key=key)
    if result is None:
        hint = "is the key the vehicle's?" if key else "if the vehicle signs MAVLink, give --signing-key FILE"
        raise NoFleet(f"{prog}: {vid} did not answer on its GCS link (UDP 18570+I) within 2 s; is it running? "
                      f"({hint})")
    label = prog.removeprefix("gcs ")                                    # goto, ..., mission start
    doc = {"ok": result == 0, "vehicle": vid, "command": label, "ack": result_name(result), **shown}
    where = f" {args.point}" if name in ("goto", "orbit") else ""
    extra = f" radius {shown['radius_m']:g} m" if name == "orbit" else ""
    print(json.dumps(doc) if args.json else f"{vid}: {label}{where}{extra} -> {result_name(result)}")
    return 0 if doc["ok"] else 1


def cmd_flight(args) -> int:
    return fly(args, args.command, f"gcs {args.command}")


HELP = {"goto": "fly to LAT,LON,ALT (AMSL) and hold there (DO_REPOSITION, AUTO.LOITER)",
        "orbit": "circle LAT,LON,ALT (AMSL) at --radius (DO_ORBIT, POSCTL.ORBIT)",
        "rtl": "return to launch and land (NAV_RETURN_TO_LAUNCH, AUTO.RTL)"}


def add_flight_parsers(sub, common) -> None:
    for name, help_text in HELP.items():
        p = sub.add_parser(name, parents=[common], help=help_text,
                           description=f"{help_text[0].upper()}{help_text[1:]}, over the vehicle's GCS link "
                                       "(UDP 18570+I); no VEHICLE: the formation's leader (the fleet manager's "
                                       "answer). Prints the COMMAND_ACK; exit 1 when refused, 3 when no answer.")
        p.add_argument("vehicle", nargs="?", metavar="VEHICLE", help="uav<I> or I (default: the formation's leader)")
        if name in ("goto", "orbit"):
            p.add_argument("point", metavar="LAT,LON,ALT", help="degrees, degrees, m AMSL (the vehicle's home "
                                                                "altitude + the height above it)")
        if name == "orbit":
            p.add_argument("--radius", type=float, required=True, metavar="R",
                           help="m; the sign is the direction (> 0 clockwise seen from above)")
            p.add_argument("--velocity", type=float, metavar="V", help="m/s along the circle (default the vehicle's)")
        p.add_argument("--signing-key", metavar="FILE",
                       help="the vehicle's MAVLink signing key file (as `sitl --signing-key`)")
        p.set_defaults(func=cmd_flight, command=name)
