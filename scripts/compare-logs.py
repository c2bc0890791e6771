#!/usr/bin/env python3
"""Compare two smqt MCAP logs message by message (a refactor must not change a run's output).

    scripts/compare-logs.py BEFORE.mcap AFTER.mcap

Every channel's messages must be byte-identical, in order, except the wall-clock fields: the
allocation's solve time (protobuf fields `solve_time_ns`, `solve_time_us`, decoded with the
schema stored in the log) and, on the notes channel, lines that state wall time or a real-time
factor. Exit 0 when equal, 1 with the first differences otherwise. Needs the `mcap` and
`protobuf` packages (tests/python/requirements.txt).
"""
import sys

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

WALL_CLOCK_FIELDS = ("solve_time_ns", "solve_time_us")
WALL_CLOCK_WORDS = ("wall", "real-time", "real time", "x real")


def message_classes(reader):
    """Protobuf classes by schema id, from the FileDescriptorSets stored in the log."""
    classes = {}
    summary = reader.get_summary()
    for sid, schema in summary.schemas.items():
        if schema.encoding != "protobuf":
            continue
        fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        pool = descriptor_pool.DescriptorPool()
        for f in fds.file:
            pool.Add(f)
        classes[sid] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    return classes


def normalised(reader):
    """(topic, log_time, payload) per message, wall-clock fields cleared."""
    classes = message_classes(reader)
    out = []
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        data = message.data
        cls = classes.get(schema.id) if schema is not None else None
        if cls is not None:
            m = cls.FromString(data)
            fields = {f.name for f in m.DESCRIPTOR.fields}
            if any(f in fields for f in WALL_CLOCK_FIELDS):
                for f in WALL_CLOCK_FIELDS:
                    if f in fields:
                        m.ClearField(f)
                data = m.SerializeToString(deterministic=True)
        if channel.topic == "/smqt/notes":
            text = data.decode("utf-8", "replace").lower()
            if any(w in text for w in WALL_CLOCK_WORDS):
                data = b"<wall clock>"
        out.append((channel.topic, message.log_time, data))
    return out


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    with open(sys.argv[1], "rb") as a, open(sys.argv[2], "rb") as b:
        ma, mb = normalised(make_reader(a)), normalised(make_reader(b))
    diffs = [i for i, (x, y) in enumerate(zip(ma, mb)) if x != y]
    if len(ma) != len(mb) or diffs:
        print(f"DIFFER: {len(ma)} vs {len(mb)} messages, {len(diffs)} differ")
        for i in diffs[:5]:
            print(f"  #{i}: {ma[i][0]} t={ma[i][1]} vs {mb[i][0]} t={mb[i][1]}")
        sys.exit(1)
    print(f"equal: {len(ma)} messages")


if __name__ == "__main__":
    main()
