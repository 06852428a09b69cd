"""A vehicle's three MAVLink links, opened as PX4 SITL's px4-rc.mavlink starts them
(ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink; ports: flightlink/ports.py):

    GCS      `mavlink start -x -u 18570+I -r 4000000 -f`                      -> 127.0.0.1:14550
    API      `mavlink start -x -u 14580+I -r 4000000 -f -m onboard -o 14540+I` (MAVSDK)
    PAYLOAD  `mavlink start -x -u 14280+I -r 4000 -f -m onboard -o 14030+I`    (onboard companion)

PX4 caps the payload link at 4000 bytes/s (`-r 4000`), which would starve a 100 Hz formation agent;
our links enforce no data rate (`-r`) on any link, so the payload link streams at whatever rates its
mode and its client set, as the API link does (docs/reference/sitl.md). Signing link ids 0, 1, 2 keep
the links' signing streams apart for a client that hears more than one.
"""
from __future__ import annotations

from flightlink.ports import link_ports
from sitl.mav.link import UdpLink

LINK_NAMES = ("gcs", "api", "payload")     # in link id order


def open_links(instance: int, sysid: int, bind_host: str, remote_host: str, signing_key: bytes | None,
               gcs_remote_port: int) -> dict[str, UdpLink]:
    """The links by name, each bound to its local port and streaming to its remote one; none left
    open when one cannot bind (its OSError names the link and the port)."""
    p = link_ports(instance, gcs_remote_port)
    opened: dict[str, UdpLink] = {}
    try:
        for link_id, which in enumerate(LINK_NAMES):
            opened[which] = UdpLink(which.upper(), (bind_host, p[f"{which}_local"]),
                                    (remote_host, p[f"{which}_remote"]), sysid, signing_key=signing_key,
                                    link_id=link_id)
    except OSError:
        for link in opened.values():
            link.close()
        raise
    return opened
