"""PX4 SITL's MAVLink UDP ports, in one place.

PX4's `px4-rc.mavlink` (ROMFS/px4fmu_common/init.d-posix/) starts, for instance I: the GCS link
`mavlink start -x -u 18570+I -r 4000000 -f` (NORMAL mode, to 14550: QGroundControl and MAVProxy),
the API link `mavlink start -x -u 14580+I -r 4000000 -f -m onboard -o 14540+I` (MAVSDK and
offboard companions on 14540+I) and the payload link `mavlink start -x -u 14280+I -r 4000 -f -m
onboard -o 14030+I` (an onboard companion beside MAVSDK: the fleet's formation agents listen there,
so 14540+I stays free for a MAVSDK script). `-o` (the remote port) is the only one a user moves:
`sitl --gcs-port` is PX4's `-o` on the GCS link.
"""
from __future__ import annotations

GCS_REMOTE_PORT = 14550        # QGroundControl / MAVProxy (PX4: -o 14550)
GCS_LOCAL_BASE = 18570         # the vehicle's GCS link binds 18570+I
API_LOCAL_BASE = 14580         # the vehicle's API link binds 14580+I
API_REMOTE_BASE = 14540        # MAVSDK / companions listen on 14540+I
# PX4 px4-rc.mavlink: udp_onboard_payload_port_local=$((14280+px4_instance)),
# udp_onboard_payload_port_remote=$((14030+px4_instance))
PAYLOAD_LOCAL_BASE = 14280     # the vehicle's payload link binds 14280+I
PAYLOAD_REMOTE_BASE = 14030    # the onboard companion (the fleet's agent) listens on 14030+I

MAX_INSTANCE = 253             # system id I+1 must fit 1..254
# the links a formation agent may fly through (`sitl --agent-link`): a MAVLink link, or PX4's Zenoh
# interface (`fleet up --link px4-zenoh`: lockstep waits on its vehicle_odometry frames)
AGENT_LINKS = ("payload", "api", "px4-zenoh")
MAVLINK_AGENT_LINKS = AGENT_LINKS[:2]


def link_ports(instance: int, gcs_remote: int = GCS_REMOTE_PORT) -> dict:
    return {"gcs_local": GCS_LOCAL_BASE + instance, "gcs_remote": gcs_remote,
            "api_local": API_LOCAL_BASE + instance, "api_remote": API_REMOTE_BASE + instance,
            "payload_local": PAYLOAD_LOCAL_BASE + instance, "payload_remote": PAYLOAD_REMOTE_BASE + instance}


def agent_call_port(port_base: int, instance: int) -> int | None:
    """The vehicle link port an agent of `instance` listening on port_base+I must call instead, from
    an ephemeral port (MAVSDK's udpout), or None: it listens. PX4's remote ports run into its local
    ones: from I = 40 on, 14540+I is instance I-40's API port 14580+(I-40); from I = 250 on, 14030+I
    is instance I-250's payload port 14280+(I-250). Another base (a proxy in between) listens."""
    for remote, local in ((API_REMOTE_BASE, API_LOCAL_BASE), (PAYLOAD_REMOTE_BASE, PAYLOAD_LOCAL_BASE)):
        if port_base == remote and remote + instance >= local:
            return local + instance
    return None


def agent_link(port_base: int) -> str:
    """The vehicle link an agent listening on port_base+I flies through: the payload link on 14030+I,
    else the API link (on 14540+I, or through a proxy on another base that relays the API link, as
    fleet/live/faultproxy.py does)."""
    return "payload" if port_base == PAYLOAD_REMOTE_BASE else "api"


def check_port(name: str, port: int) -> int:
    """A UDP port the user chose: one line naming the argument when it is not one."""
    from flightcore.errors import UserError
    if not 1024 <= port <= 65535:
        raise UserError(f"{name}: must be a UDP port 1024..65535, got {port}")
    return port
