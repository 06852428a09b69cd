"""fleet.mcap read back as a ROS 2 tool reads it: mcap's reader with mcap-ros2-support's decoder
(Foxglove's ros2msg/CDR implementation, nobody's on this project), every message decoded."""
from __future__ import annotations

from collections import defaultdict


def decode_all(path) -> dict:
    """{topic: (schema name, [decoded messages in file order])}; raises on any undecodable message."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out: dict = defaultdict(lambda: [None, []])
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2", header
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr", (schema, channel)
            entry = out[channel.topic]
            entry[0] = schema.name
            entry[1].append(decoded)
    return {k: (v[0], v[1]) for k, v in out.items()}
