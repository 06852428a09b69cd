"""gcs/flight_cli.py: LAT,LON,ALT parsed with one-line errors naming the argument, and the MAV_CMD
and params each command sends, as PX4's ground stations send them (MAVSDK action_impl.cpp, QGC
PX4FirmwarePlugin); gcs/vehicle_arg.py telling a VEHICLE from a file name."""
import math
from types import SimpleNamespace

import pytest

from flightcore.errors import UserError
from gcs.flight_cli import command_of, geo_point
from gcs.vehicle_arg import looks_like_vehicle, named_or_leader


def test_a_point_is_three_numbers_in_range():
    assert geo_point("-33.8568,151.2153,60", "gcs goto") == (-33.8568, 151.2153, 60.0)


@pytest.mark.parametrize("text,message", [
    ("47.39,8.54", r"^gcs goto: LAT,LON,ALT: expected three comma-separated numbers .* got '47.39,8.54'$"),
    ("47.39,east,500", r"^gcs goto: LAT,LON,ALT: longitude: expected a finite number, got 'east'$"),
    ("47.39,8.54,inf", r"^gcs goto: LAT,LON,ALT: altitude: expected a finite number, got 'inf'$"),
    ("91,8.54,500", r"^gcs goto: LAT,LON,ALT: latitude 91 outside \[-90, 90\]$"),
    ("47,180.5,500", r"^gcs goto: LAT,LON,ALT: longitude 180.5 outside \[-180, 180\]$"),
])
def test_a_bad_point_names_the_argument(text, message):
    with pytest.raises(UserError, match=message):
        geo_point(text, "gcs goto")


def test_goto_is_a_reposition_in_global_int_with_the_change_mode_flag():
    cmd, p, frame, shown = command_of("goto", SimpleNamespace(point="47.3978,8.5457,493"), "gcs goto")
    assert (cmd, frame) == (192, 5) and p[:3] == (-1.0, 1.0, 0.0) and math.isnan(p[3])
    assert p[4:] == (47.3978, 8.5457, 493.0) and shown["altitude_amsl_m"] == 493.0


def test_orbit_carries_radius_velocity_and_centre_and_checks_them():
    cmd, p, frame, _ = command_of("orbit", SimpleNamespace(point="47.3978,8.5457,493", radius=-4.0, velocity=2.0),
                                  "gcs orbit")
    assert (cmd, frame, p[:3], p[4:]) == (34, 5, (-4.0, 2.0, 0.0), (47.3978, 8.5457, 493.0))
    _, p, _, shown = command_of("orbit", SimpleNamespace(point="47,8,500", radius=3.0, velocity=None), "gcs orbit")
    assert math.isnan(p[1]) and shown["velocity_m_s"] is None      # NaN: the vehicle's own speed
    with pytest.raises(UserError, match=r"^gcs orbit: --radius: expected a finite non-zero number, got 0$"):
        command_of("orbit", SimpleNamespace(point="47,8,500", radius=0.0, velocity=None), "gcs orbit")


def test_rtl_start_and_pause_are_px4s_commands():
    assert command_of("rtl", None, "gcs rtl")[:3] == (20, (0.0,) * 7, None)
    cmd, p, frame, _ = command_of("start", None, "gcs mission start")
    assert (cmd, p[0], frame) == (300, -1.0, None)                 # -1: from the current item
    cmd, p, frame, _ = command_of("pause", None, "gcs mission pause")
    assert (cmd, p[:3], frame) == (192, (-1.0, 1.0, 0.0), None) and all(math.isnan(v) for v in p[3:])


def test_a_vehicle_is_told_from_a_file_and_all_is_refused():
    assert looks_like_vehicle("uav12") and looks_like_vehicle("3")
    assert not looks_like_vehicle("plan.plan") and not looks_like_vehicle("uav1.waypoints")
    assert named_or_leader("uav2", "gcs goto", "tcp/127.0.0.1:1") == "uav2"
    with pytest.raises(UserError, match=r"^gcs goto: VEHICLE: flies one vehicle, not all"):
        named_or_leader("all", "gcs goto", "tcp/127.0.0.1:1")
