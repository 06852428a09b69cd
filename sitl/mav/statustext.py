"""STATUSTEXT as PX4 sends it: 50 bytes a message, a longer text in chunks (MAVLink 2 id / chunk_seq)."""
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
