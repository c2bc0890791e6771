"""smqt's MCAP logs, read back by the independent `mcap` Python package.

Checks schemas, channels, message counts per topic, monotonic log times, that every message of
every channel decodes with its embedded protobuf schema (mcap-protobuf-support) and every field
is finite, that the tracking errors recomputed from `/tool/tip` and `/tool/tip_reference` equal
`smqt summary --json`'s, that every topic and message path of `scenarios/foxglove-layout.json`
exists in a log, and that two runs with one seed give identical payloads except the wall-clock
solve times (`/telemetry/allocation.solve_time_ns`, `.solve_time_us`). Killed runs: a log cut at
arbitrary offsets reads every complete chunk with `NonSeekingReader`, `smqt recover` finishes it;
a `kill -9` leaves a file that `make_reader` and `NonSeekingReader` both read. A run interrupted
by SIGINT leaves a finished file. `smqt summary` refuses what is not an smqt log (exit 2).

The `smqt` binary comes from $SMQT_BIN, else target*/release/smqt or target*/debug/smqt (the
newest), else it is built with `cargo build -p smqt-cli`.

Install: pip install pytest mcap mcap-protobuf-support
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import smqt_bin

mcap_reader = pytest.importorskip("mcap.reader")
mcap_protobuf = pytest.importorskip("mcap_protobuf.decoder")
mcap_decoder = pytest.importorskip("mcap.decoder")

ROOT = Path(__file__).resolve().parents[2]


def decoders():
    return [mcap_protobuf.DecoderFactory()]

FOXGLOVE_TOPICS = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/tool/pose": "foxglove.PoseInFrame",
    "/tool/tip": "foxglove.PoseInFrame",
    "/tool/tip_reference": "foxglove.PoseInFrame",
    "/smqt/notes": "foxglove.Log",
}
TELEMETRY_TOPICS = {
    "/telemetry/tool": "smqt.telemetry.Tool",
    "/telemetry/errors": "smqt.telemetry.Errors",
    "/telemetry/wrench": "smqt.telemetry.Wrench",
    "/telemetry/allocation": "smqt.telemetry.Allocation",
    "/telemetry/quads": "smqt.telemetry.Quads",
    "/telemetry/external": "smqt.telemetry.External",
}


@pytest.fixture(scope="module")
def smqt() -> str:
    return smqt_bin(build=True)


# The exit code of `smqt run` (and of `smqt summary` on its log) for a built-in's first seconds:
# s3qt-pose's pass criteria apply from t = 22 s, so no frame is evaluated and they fail (1); the
# others' pass (the rectangle's and the impedance's apply from t = 0) or they have none (0).
RUN_CODE = {"s3qt-pose": 1}


def run(smqt: str, *args: str, code: int | None = 0) -> subprocess.CompletedProcess:
    """`smqt ARGS`; its exit code must be `code` (None: the caller checks it)."""
    p = subprocess.run([smqt, *args], capture_output=True, text=True, timeout=600)
    if code is not None and p.returncode != code:
        raise AssertionError(f"smqt {' '.join(args)} exited {p.returncode}, not {code}:\n{p.stderr}")
    return p


def builtin_names(smqt: str) -> list[str]:
    out = run(smqt, "scenarios", "--json").stdout
    return [s["name"] for s in json.loads(out)]


@pytest.fixture(scope="module")
def logs(smqt, tmp_path_factory):
    """One short log per built-in, with its `smqt summary --json`."""
    d = tmp_path_factory.mktemp("logs")
    out = {}
    for name in builtin_names(smqt):
        path = d / f"{name}.mcap"
        code = RUN_CODE.get(name, 0)
        run(smqt, "run", "--builtin", name, "--duration", "3", "-o", str(path), "--quiet", code=code)
        summary = json.loads(run(smqt, "summary", str(path), "--json", code=code).stdout)
        out[name] = (path, summary)
    return out


def test_builtins_exist(smqt):
    names = builtin_names(smqt)
    for expected in ("s2qt-rectangle", "s2qt-impedance", "s3qt-pose", "s2qt-gust", "s3qt-gust"):
        assert expected in names


def test_schemas_channels_and_counts(logs):
    for name, (path, summary) in logs.items():
        with open(path, "rb") as f:
            reader = mcap_reader.make_reader(f)
            s = reader.get_summary()
            assert s is not None, f"{name}: no summary section"
            topics = {c.topic: c for c in s.channels.values()}
            for topic, schema in FOXGLOVE_TOPICS.items():
                assert topic in topics, f"{name}: missing {topic}"
                ch = topics[topic]
                assert ch.message_encoding == "protobuf"
                assert s.schemas[ch.schema_id].name == schema
                assert s.schemas[ch.schema_id].encoding == "protobuf"
            for topic, schema in TELEMETRY_TOPICS.items():
                ch = topics[topic]
                assert ch.message_encoding == "protobuf"
                assert s.schemas[ch.schema_id].encoding == "protobuf"
                assert s.schemas[ch.schema_id].name == schema
            counts = {topics_by_id: n for topics_by_id, n in s.statistics.channel_message_counts.items()}
            by_topic = {s.channels[cid].topic: n for cid, n in counts.items()}
            frames = summary["frames"]
            assert frames > 10
            for topic in ["/tool/pose", "/tool/tip", "/tool/tip_reference", *TELEMETRY_TOPICS]:
                assert by_topic[topic] == frames, f"{name}: {topic} has {by_topic[topic]} messages, {frames} frames"
            # /tf and /scene are rate-limited for display, but present throughout
            assert 0 < by_topic["/tf"] <= frames
            assert by_topic["/scene"] == by_topic["/tf"]
            # metadata: scenario and version
            md = {m.name: m.metadata for m in reader.iter_metadata()}
            assert md["smqt"]["scenario_name"] == name
            assert md["smqt"]["smqt_version"]
            assert "scenario_toml" in md["smqt"]
            assert "smqt.summary" in md


def test_log_times_monotonic_and_decodable(logs):
    for name, (path, _summary) in logs.items():
        with open(path, "rb") as f:
            reader = mcap_reader.make_reader(f, decoder_factories=decoders())
            last = {}
            last_any = -1
            n = 0
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                assert message.log_time >= last.get(channel.topic, -1), f"{name}: {channel.topic} goes back"
                assert message.log_time >= last_any, f"{name}: log time goes back in file order"
                last[channel.topic] = message.log_time
                last_any = message.log_time
                if channel.topic == "/tf":
                    frames = {t.child_frame_id: t.parent_frame_id for t in decoded.transforms}
                    assert frames["ned"] == "world"
                    assert frames["tool"] == "ned"
                    assert frames["quad_1"] == "ned"
                    ned = next(t for t in decoded.transforms if t.child_frame_id == "ned")
                    # NED -> Z-up: half turn about X
                    assert (ned.rotation.x, ned.rotation.w) == (1.0, 0.0)
                elif channel.topic.startswith("/telemetry/"):
                    # log time = simulation time
                    assert abs(decoded.t * 1e9 - message.log_time) <= 1.0
                n += 1
            assert n > 0


def poses(reader, topic):
    out = []
    for _schema, _channel, message, decoded in reader.iter_decoded_messages(topics=[topic]):
        p = decoded.pose.position
        out.append((message.log_time, (p.x, p.y, p.z)))
    return out


def test_tracking_errors_match_summary(logs):
    for name, (path, summary) in logs.items():
        with open(path, "rb") as f:
            reader = mcap_reader.make_reader(f, decoder_factories=[mcap_protobuf.DecoderFactory()])
            tip = poses(reader, "/tool/tip")
        with open(path, "rb") as f:
            reader = mcap_reader.make_reader(f, decoder_factories=[mcap_protobuf.DecoderFactory()])
            ref = poses(reader, "/tool/tip_reference")
        assert len(tip) == len(ref) == summary["frames"]
        errs = []
        # The poses are written at f32 precision (scene.rs, `f32_precision`): each component is
        # within 2^-24 |x| of the value the summary used (f64), so each distance is within
        # b_k = 2^-24 (|y|_1 + |y_d|_1) of the summary's, and the RMS and the maximum of the
        # distances within max_k b_k (both are 1-Lipschitz in the max norm); 1e-9 relative is
        # the f64 arithmetic of the two sums.
        bound = 0.0
        for (t1, y), (t2, yd) in zip(tip, ref):
            assert t1 == t2
            errs.append(math.dist(y, yd))
            bound = max(bound, 2.0**-24 * (sum(map(abs, y)) + sum(map(abs, yd))))
        rms = math.sqrt(sum(e * e for e in errs) / len(errs))
        for got, want in ((rms, summary["tip_error_rms"]), (max(errs), summary["tip_error_max"])):
            assert abs(got - want) <= bound + 1e-9 * abs(want), (name, got, want, bound)


def test_sigint_leaves_a_readable_log(smqt, tmp_path):
    path = tmp_path / "interrupted.mcap"
    p = subprocess.Popen(
        [smqt, "run", "--builtin", "s3qt-pose", "--duration", "600", "-o", str(path), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # let it get going: wait for its file (under a temporary name until finished) to hold data
    deadline = time.time() + 60
    while time.time() < deadline and sum(f.stat().st_size for f in tmp_path.iterdir()) < 4096:
        time.sleep(0.05)
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    _out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted" in err.lower()
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        s = reader.get_summary()
        assert s is not None
        counts = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
        assert counts["/tool/tip"] > 0



# --- every field, the Foxglove layout, determinism -------------------------------------------

def walk_fields(msg, path=""):
    """(path, value) of every scalar field set in a protobuf message (repeated included)."""
    for field, value in msg.ListFields():
        name = f"{path}.{field.name}" if path else field.name
        # protobuf >= 5 has is_repeated (label is gone in 7)
        repeated = field.is_repeated if hasattr(field, "is_repeated") else field.label == 3
        if field.type == field.TYPE_MESSAGE:
            items = value if repeated else [value]
            for k, item in enumerate(items):
                yield from walk_fields(item, f"{name}[{k}]")
        elif repeated:
            for k, item in enumerate(value):
                yield f"{name}[{k}]", item
        else:
            yield name, value


def test_every_channel_decodes_and_every_field_is_finite(logs):
    for name, (path, summary) in logs.items():
        counts = {}
        with open(path, "rb") as f:
            reader = mcap_reader.make_reader(f, decoder_factories=decoders())
            for schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=False):
                assert decoded is not None, f"{name}: {channel.topic} did not decode"
                assert type(decoded).DESCRIPTOR.full_name == schema.name
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                for field, value in walk_fields(decoded):
                    if isinstance(value, float):
                        assert math.isfinite(value), f"{name}: {channel.topic}.{field} = {value}"
        for topic in ["/tool/pose", "/tool/tip", "/tool/tip_reference", *TELEMETRY_TOPICS]:
            assert counts[topic] == summary["frames"], f"{name}: {topic}"


def layout_references():
    """Topics and message paths the shipped Foxglove layout reads (its `publish` settings are
    topics the panel would publish to, not read from, and are left out)."""
    layout = json.loads((ROOT / "scenarios" / "foxglove-layout.json").read_text())
    topics, paths = set(), set()

    def visit(node, key=""):
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "publish":
                    continue
                if k == "topics" and isinstance(v, dict):
                    topics.update(t for t in v if t.startswith("/"))
                visit(v, k)
        elif isinstance(node, list):
            for v in node:
                visit(v, key)
        elif isinstance(node, str) and node.startswith("/") and key in ("value", "topicPath", "topic"):
            if "." in node:
                paths.add(node)
            else:
                topics.add(node)

    visit(layout)
    return topics, paths


def resolve(msg, field_path):
    """Resolves `a.b[2].c` in a decoded protobuf message; raises if any step is missing."""
    import re

    for token in field_path.split("."):
        m = re.fullmatch(r"(\w+)((?:\[\d+\])*)", token)
        assert m, token
        assert any(f.name == m.group(1) for f in msg.DESCRIPTOR.fields), f"no field {m.group(1)}"
        msg = getattr(msg, m.group(1))
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            msg = msg[int(idx)]
    return msg


def test_layout_topics_and_paths_exist(logs):
    topics, paths = layout_references()
    assert len(paths) >= 10 and "/scene" in topics
    # a three-quadrotor log (the layout plots quads[0..2])
    name = "s3qt-pose"
    path, _ = logs[name]
    first = {}
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=decoders())
        log_topics = {c.topic for c in reader.get_summary().channels.values()}
        for _s, channel, _m, decoded in reader.iter_decoded_messages(log_time_order=False):
            first.setdefault(channel.topic, decoded)
    for t in topics:
        assert t in log_topics, f"layout topic {t} not in the log"
    for p in paths:
        topic, field = p.split(".", 1)
        assert topic in first, f"layout path {p}: no message on {topic}"
        value = resolve(first[topic], field)
        assert isinstance(value, (float, int)), f"{p} is not a number: {value!r}"


#: The only fields that differ between two runs with one seed: wall-clock solve times.
WALL_CLOCK_FIELDS = {"/telemetry/allocation": ("solve_time_ns", "solve_time_us")}


def payloads(path):
    out = {}
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=decoders())
        for _s, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            data = message.data
            if channel.topic in WALL_CLOCK_FIELDS:
                for field in WALL_CLOCK_FIELDS[channel.topic]:
                    decoded.ClearField(field)
                data = decoded.SerializeToString(deterministic=True)
            out.setdefault(channel.topic, []).append((message.log_time, data))
    return out


def test_two_runs_with_one_seed_give_identical_payloads(smqt, tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    for p in (a, b):
        run(smqt, "run", "--builtin", "s3qt-gust", "--duration", "2", "--seed", "11", "-o", str(p), "--quiet")
    pa, pb = payloads(a), payloads(b)
    assert pa.keys() == pb.keys()
    for topic in pa:
        assert pa[topic] == pb[topic], f"{topic} differs between two runs with one seed"
    # the wall-clock fields do exist (so the exclusion above is not vacuous)
    with open(a, "rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=decoders())
        _s, _c, _m, alloc = next(reader.iter_decoded_messages(topics=["/telemetry/allocation"]))
        assert alloc.solve_time_ns > 0


# --- killed runs: truncated files, kill -9 --------------------------------------------------

def file_order_messages(data):
    """(topic, log_time, payload) of every message of a finished log, in file order, and the
    chunks (end offset of the chunk record, message count)."""
    import io

    from mcap.reader import NonSeekingReader

    msgs = [
        (c.topic, m.log_time, m.data)
        for _s, c, m in NonSeekingReader(io.BytesIO(data)).iter_messages(log_time_order=False)
    ]
    reader = mcap_reader.make_reader(io.BytesIO(data))
    s = reader.get_summary()
    chunks = sorted(
        (ci.chunk_start_offset + ci.chunk_length, ci.message_index_offsets) for ci in s.chunk_indexes
    )
    return msgs, s, chunks


def read_until_error(make):
    """Messages a reader yields before it raises (a cut file ends in a broken record)."""
    out = []
    try:
        for _s, c, m in make().iter_messages(log_time_order=False):
            out.append((c.topic, m.log_time, m.data))
    except Exception:  # noqa: BLE001 - the standard readers raise various errors at a cut
        pass
    return out


@pytest.fixture(scope="module")
def long_log(smqt, tmp_path_factory):
    path = tmp_path_factory.mktemp("long") / "pose.mcap"
    run(smqt, "run", "--builtin", "s3qt-pose", "--duration", "8", "-o", str(path), "--quiet", code=RUN_CODE["s3qt-pose"])
    return path


def test_truncated_log_reads_every_complete_chunk(smqt, long_log, tmp_path):
    import io
    import random

    from mcap.reader import NonSeekingReader

    data = long_log.read_bytes()
    msgs, summary, chunks = file_order_messages(data)
    assert len(chunks) >= 8, "expected about one chunk per simulated second"
    # messages per chunk, in file order (from the chunks' message indexes in the summary)
    per_chunk = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        f = io.BytesIO(data)
        f.seek(ci.chunk_start_offset + 1 + 8)
        from mcap.records import Chunk
        from mcap.data_stream import ReadDataStream
        from mcap.reader import breakup_chunk

        chunk = Chunk.read(ReadDataStream(f))
        per_chunk.append((ci.chunk_start_offset + ci.chunk_length,
                          sum(1 for r in breakup_chunk(chunk) if type(r).__name__ == "Message")))
    assert sum(n for _e, n in per_chunk) == len(msgs)
    rng = random.Random(12)
    cuts = sorted({rng.randrange(64, len(data)) for _ in range(25)} | {e for e, _n in per_chunk})
    for cut in cuts:
        expected = sum(n for end, n in per_chunk if end <= cut)
        got = read_until_error(lambda: NonSeekingReader(io.BytesIO(data[:cut])))
        assert got == msgs[: len(got)], f"cut at {cut}: messages differ"
        assert len(got) >= expected, f"cut at {cut}: {len(got)} of {expected} messages"
    # make_reader needs a footer (it seeks to the end first): a file cut at an arbitrary offset
    # has none, so the writer leaves a provisional footer after every chunk (the kill -9 test
    # below); `smqt recover` finishes any cut file, which make_reader then reads whole
    cut = per_chunk[len(per_chunk) // 2][0] + 5
    cut_path = tmp_path / "cut.mcap"
    cut_path.write_bytes(data[:cut])
    out = tmp_path / "recovered.mcap"
    p = run(smqt, "recover", str(cut_path), "-o", str(out), code=None)
    assert p.returncode == 0, p.stderr
    expected = sum(n for end, n in per_chunk if end <= cut)
    with open(out, "rb") as f:
        got = [(c.topic, m.log_time, m.data) for _s, c, m in mcap_reader.make_reader(f).iter_messages(log_time_order=False)]
    assert got == msgs[:expected]


# The footer the log writer leaves after every commit (crates/smqt-sim/src/mcap_log/sink.rs
# PROVISIONAL_FOOTER): opcode 0x02, record length 20, no summary (0, 0, CRC 0), the magic.
PROVISIONAL_FOOTER = bytes([0x02]) + (20).to_bytes(8, "little") + bytes(20) + b"\x89MCAP0\r\n"


def test_kill_9_leaves_a_log_every_reader_reads(smqt, tmp_path):
    """`kill -9` of a logging run: the file ends in the provisional footer of its last commit, and
    every reader reads it whole — unless the kill landed inside a commit (one positioned write of
    one chunk and its footer, which Linux stops part-way for a fatal signal; sink.rs's module doc
    names this window), seen once in CI rehearsals; then the file holds every earlier chunk whole
    and `smqt recover` finishes it. Both cases end in the recovered log's check below."""
    import io

    from mcap.reader import NonSeekingReader

    target = tmp_path / "killed.mcap"
    p = subprocess.Popen(
        [smqt, "run", "--builtin", "s3qt-pose", "--duration", "600", "-o", str(target), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 60
    while time.time() < deadline and sum(f.stat().st_size for f in tmp_path.iterdir()) < 64 << 10:
        time.sleep(0.05)
    time.sleep(1.0)
    p.kill()
    p.wait(timeout=30)
    files = [f for f in tmp_path.iterdir() if f.is_file()]
    assert len(files) == 1, files  # the run's file (under a temporary name until finished)
    data = files[0].read_bytes()
    linear = read_until_error(lambda: NonSeekingReader(io.BytesIO(data)))
    between_commits = data.endswith(PROVISIONAL_FOOTER)
    if between_commits:
        with open(files[0], "rb") as f:
            seeking = [(c.topic, m.log_time, m.data)
                       for _s, c, m in mcap_reader.make_reader(f).iter_messages(log_time_order=False)]
        assert seeking == linear
    else:
        print("\nkill -9 landed inside a commit: the file does not end in a footer; smqt recover finishes it")
    assert len(linear) > 0
    counts = {}
    for topic, _t, _d in linear:
        counts[topic] = counts.get(topic, 0) + 1
    frames = counts["/tool/tip"]
    assert frames >= 100, counts
    for topic in TELEMETRY_TOPICS:
        assert counts[topic] == frames, f"{topic}: whole frames only"
    # smqt recover restores a finished log and a summary of those frames
    out = tmp_path / "out" / "recovered.mcap"
    out.parent.mkdir()
    r = run(smqt, "recover", str(files[0]), "-o", str(out), code=None)
    assert r.returncode == 0, r.stderr
    summary = json.loads(run(smqt, "summary", str(out), "--json", code=None).stdout)
    assert summary["frames"] == frames
    with open(out, "rb") as f:
        s = mcap_reader.make_reader(f).get_summary()
        assert s is not None and s.statistics.message_count == len(linear)


@pytest.mark.parametrize(
    "content",
    [b"", b"\x00" * 100, b"name = 'x'\nduration = 1.0\n", bytes(range(256)) * 40],
    ids=["empty", "zeros", "toml", "random"],
)
def test_summary_refuses_what_is_not_an_mcap_file(smqt, tmp_path, content):
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    p = run(smqt, "summary", str(path), code=None)
    assert p.returncode == 2, p
    assert "not an MCAP file" in p.stderr


def test_summary_refuses_a_foreign_mcap_file(smqt, tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel(topic="/chatter", message_encoding="json", schema_id=0)
        w.add_message(channel_id=cid, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    p = run(smqt, "summary", str(path), code=None)
    assert p.returncode == 2, p
    assert "not an smqt log" in p.stderr


def test_summary_quiet_prints_nothing(smqt, logs):
    path, _ = logs["s3qt-pose"]
    p = run(smqt, "summary", str(path), "-q", code=None)
    assert p.returncode == RUN_CODE["s3qt-pose"] == 1, p.stderr
    assert p.stdout == ""
    # errors are still printed
    assert p.stderr == "error: the run's pass criteria failed\n", p.stderr


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-v"]))


def test_the_robust_layer_is_logged_and_read_back_independently(tmp_path):
    """Issue #22: a run with `[controller.robust]` logs the layer on `/telemetry/robust`
    (`proto/smqt/robust.proto`): read with the `mcap` package and its protobuf decoder, every
    tick's estimate and predicted tip equal the run's own arrays (`smqt.run`) rounded to float32,
    the log's precision. The paper's law logs no such channel."""
    np = pytest.importorskip("numpy")
    smqt_py = pytest.importorskip("smqt")
    d = smqt_py.scenario_dict("s2qt-gust")
    d["duration"] = 4.0  # into the gust (3 s to 5 s, 6 m/s peak)
    d["controller"]["robust"] = {"predict": True, "observer_gain": 5.0}
    log = tmp_path / "robust.mcap"
    r = smqt_py.run(d, log=str(log))
    got = {"estimate_force_world": [], "predicted_tip_world": [], "horizon": []}
    with open(log, "rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=decoders())
        for schema, channel, message, proto in reader.iter_decoded_messages(topics=["/telemetry/robust"]):
            assert schema.name == "smqt.telemetry.Robust"
            got["estimate_force_world"].append(list(proto.estimate_force_world))
            got["predicted_tip_world"].append(list(proto.predicted_tip_world))
            got["horizon"].append(proto.horizon)
    assert len(got["horizon"]) == len(r.t) > 500
    f32 = lambda a: np.asarray(a, dtype=np.float32).astype(np.float64)  # noqa: E731
    assert np.array_equal(np.asarray(got["estimate_force_world"]), f32(r.robust_force_estimate))
    assert np.array_equal(np.asarray(got["predicted_tip_world"]), f32(r.robust_predicted_tip))
    assert np.array_equal(np.asarray(got["horizon"]), f32(r.robust_horizon))
    # the gust is estimated: a force of at least 1 N at some tick
    assert np.linalg.norm(r.robust_force_estimate, axis=1).max() > 1.0
    paper = tmp_path / "paper.mcap"
    d["controller"].pop("robust")
    plain = smqt_py.run(d, log=str(paper))
    assert "robust_force_estimate" not in plain
    with open(paper, "rb") as f:
        topics = {c.topic for c in mcap_reader.make_reader(f).get_summary().channels.values()}
    assert "/telemetry/robust" not in topics and "/telemetry/tool" in topics
