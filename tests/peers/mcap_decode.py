#!/usr/bin/env python3
"""Reads an MCAP file with the official `mcap` reader and its ROS 1 decoder
(`mcap-ros1-support`), and MAVLink channels with pymavlink, independently
of our code; JSON channels with Python's json. Prints JSON: per channel its
message encoding, schema, count and how many decoded (for MAVLink: the
frames parsed by type, and bad data);
the metadata names. Usage: mcap_decode.py FILE"""
import json
import sys

from mcap.reader import make_reader
from mcap_ros1.decoder import DecoderFactory
from pymavlink.dialects.v20 import common as mavlink2


def main(path):
    channels = {}
    factory, decoders, parsers = DecoderFactory(), {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[factory])
        summary = reader.get_summary()
        metadata = [m.name for m in reader.iter_metadata()]
        for schema, channel, message in reader.iter_messages():
            c = channels.setdefault(channel.topic, {
                "encoding": channel.message_encoding,
                "schema": schema.name if schema else None,
                "count": 0, "decoded": 0, "error": None})
            c["count"] += 1
            if channel.message_encoding == "mavlink":
                mav = parsers.setdefault(channel.topic, mavlink2.MAVLink(None))
                mav.robust_parsing = True
                for m in mav.parse_buffer(message.data) or []:
                    t = m.get_type()
                    key = "bad_data" if t == "BAD_DATA" else "frames"
                    c[key] = c.get(key, 0) + 1
                    types = c.setdefault("types", {})
                    types[t] = types.get(t, 0) + 1
                c["decoded"] += 1
                continue
            if channel.message_encoding == "json":
                # Our own records with no ROS type: JSON with a JSON Schema.
                c["schema_encoding"] = schema.encoding if schema else None
                try:
                    json.loads(schema.data)
                    json.loads(message.data)
                    c["decoded"] += 1
                except Exception as e:
                    c["error"] = repr(e)
                continue
            if channel.message_encoding != "ros1":
                continue
            try:
                if schema.id not in decoders:
                    decoders[schema.id] = factory.decoder_for(channel.message_encoding, schema)
                decoders[schema.id](message.data)
                c["decoded"] += 1
            except Exception as e:  # reported, not raised: the test judges
                c["error"] = repr(e)
    print(json.dumps({"channels": channels, "metadata": metadata,
                      "messages": summary.statistics.message_count if summary else None}))


if __name__ == "__main__":
    main(sys.argv[1])
