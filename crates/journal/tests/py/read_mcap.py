"""Reads an MCAP file with the `mcap` package (PyPI, Foxglove's own reader) and prints what the Rust
test checks, as JSON: per topic its schema, encodings, message count, first message decoded, log
times, and every message field its schema does not declare. Usage: read_mcap.py FILE.mcap"""

import base64
import json
import struct
import sys

from mcap.reader import make_reader


def undeclared(value, schema, where):
    """Fields of `value` that `schema` (a JSON schema object) does not declare, as dotted paths."""
    if not isinstance(value, dict) or "properties" not in schema:
        return []
    found = []
    for key, inner in value.items():
        if key not in schema["properties"]:
            found.append(f"{where}.{key}")
        else:
            found.extend(undeclared(inner, schema["properties"][key], f"{where}.{key}"))
    return found


def main(path):
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = topics.setdefault(
                channel.topic,
                {
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "count": 0,
                    "log_times_ns": [],
                    "undeclared": [],
                    "first": None,
                },
            )
            decoded = json.loads(message.data)
            t["count"] += 1
            t["log_times_ns"].append(message.log_time)
            t["undeclared"].extend(undeclared(decoded, json.loads(schema.data), channel.topic))
            if t["first"] is None:
                t["first"] = decoded
                if schema.name == "foxglove.Grid":
                    raw = base64.b64decode(decoded["data"])
                    masses = struct.unpack(f"<{len(raw) // 4}f", raw)
                    t["grid_cells"] = len(masses)
                    t["grid_mass_sum"] = sum(masses)
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    print(json.dumps({"profile": header.profile, "library": header.library, "topics": topics,
                      "summary_counts": counts, "metadata": metadata}))


if __name__ == "__main__":
    main(sys.argv[1])
