"""The VEHICLE argument of the gcs commands: an instance number or uav<I>, as its vehicle id; and,
for the commands that fly one vehicle, the formation's leader when none is named (the fleet
manager's answer on `fleet/formation`, as `gcs leader get` asks it)."""
from __future__ import annotations

import re

from flightcore.errors import UserError
from flightlink import keys


def vehicle_id(text: str) -> str:
    i = keys.instance_of(text) if text.startswith("uav") else (int(text) if text.isdigit() else None)
    if i is None:
        raise UserError(f"VEHICLE: expected an instance number or uav<I>, got {text!r}")
    return keys.vid(i)


def looks_like_vehicle(text: str | None) -> bool:
    """`3` or `uav3`: what a VEHICLE positional is, told from a file name beside it."""
    return text is not None and re.fullmatch(r"(uav)?\d+", text) is not None


def named_or_leader(text: str | None, prog: str, endpoint: str, config_file: str | None = None) -> str:
    """The vehicle named, or (none named) the one the running fleet manager says leads."""
    if text is not None:
        if text == "all":
            raise UserError(f"{prog}: VEHICLE: flies one vehicle, not all (name one: uav<I> or I)")
        return vehicle_id(text)
    from flightlink.requests import FormationShow, operator_wire
    from gcs.bus import FleetBus, NoFleet
    try:
        bus = FleetBus(endpoint, config_file)
    except NoFleet:
        bus = None
    if bus is not None:
        try:
            leader = bus.query(keys.FORMATION, operator_wire(FormationShow())).get("leader")
        except NoFleet:
            leader = None
        finally:
            bus.close()
        if isinstance(leader, str) and looks_like_vehicle(leader):
            return vehicle_id(leader)
    raise NoFleet(f"{prog}: no vehicle named and no fleet manager answered on {endpoint} (name one: uav<I> or I)")
