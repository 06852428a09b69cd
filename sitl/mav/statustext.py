"""STATUSTEXT as PX4 sends it: 50 bytes a message, a longer text in chunks (MAVLink 2 id / chunk_seq);
and as PX4 forwards another component's."""
from __future__ import annotations

MAX_STATUSTEXT = 50


def chunks(text: str, ids) -> list[tuple[int, int, bytes]]:
    """STATUSTEXT pieces (id, chunk_seq, bytes): a text over 50 bytes goes in chunks sharing a
    non-zero id (the next of the iterator `ids`), as PX4 sends long messages; id 0 otherwise."""
    data = text.encode()[:MAX_STATUSTEXT * 4]
    if len(data) <= MAX_STATUSTEXT:
        return [(0, 0, data)]
    text_id = next(ids) % 65535 + 1
    return [(text_id, k, data[i:i + MAX_STATUSTEXT]) for k, i in enumerate(range(0, len(data), MAX_STATUSTEXT))]


def forward(msg, sysid: int, from_companion: bool, other_link) -> None:
    """A STATUSTEXT not from the vehicle itself goes on to another link, as PX4 forwards what is
    not for it alone (PX4 mavlink_main.cpp Mavlink::forward_message -> pass_message).

    From a component of this system (a companion with our system id `sysid`, e.g. MAVSDK's
    `System(sysid=1)` in send_status_message.py): passed on as it came, its sender's ids and bytes
    kept, as PX4 passes it. From the fleet's agent (another system id) on the API or payload link: re-sent
    as the vehicle's own, so a ground station files it under this vehicle. (The vehicle's own,
    echoed back, never get here: the endpoint drops them first.)"""
    if msg.get_srcSystem() == sysid:
        other_link.send_datagram(bytes(msg.get_msgbuf()), 1)
    elif from_companion:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
        other_link.send(other_link.mav.statustext_encode(msg.severity, text[:MAX_STATUSTEXT].encode(), 0, 0))
