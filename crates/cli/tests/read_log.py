#!/usr/bin/env python3
"""Reads a softtouch MCAP log with the `mcap` package (for a later pytest).

    python3 read_log.py FILE.mcap            # summary as JSON on stdout
    python3 read_log.py FILE.mcap.part       # a killed run's .part: non-seeking read

Prints {"topics": {topic: {"schema": name, "count": n, "first_ns": t0, "last_ns": t1}},
"metadata": {name: {...}}, "complete": bool}. Exit 1 if the file is unreadable.
"""
import json
import sys

from mcap.reader import NonSeekingReader, make_reader


def read(path):
    topics = {}
    metadata = {}
    complete = not path.endswith(".part")
    with open(path, "rb") as f:
        if complete:
            reader = make_reader(f)
            messages = reader.iter_messages(log_time_order=False)
            for m in reader.iter_metadata():
                metadata[m.name] = dict(m.metadata)
        else:
            messages = NonSeekingReader(f).iter_messages(log_time_order=False)
        try:
            for schema, channel, message in messages:
                t = topics.setdefault(
                    channel.topic,
                    {"schema": schema.name if schema else None, "count": 0,
                     "first_ns": message.log_time, "last_ns": message.log_time},
                )
                json.loads(message.data)  # every channel is JSON
                t["count"] += 1
                t["last_ns"] = message.log_time
        except Exception:  # a killed run's damaged tail: keep what was read
            if complete:
                raise
    return {"topics": topics, "metadata": metadata, "complete": complete}


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    try:
        print(json.dumps(read(sys.argv[1]), indent=2))
    except Exception as e:  # noqa: BLE001
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
