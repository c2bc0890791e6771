"""smqt's MCAP logs, read back by the independent `mcap` Python package.

Checks schemas, channels, message counts per topic, monotonic log times, that the protobuf
messages decode with their embedded schemas (mcap-protobuf-support), and that the tracking errors
recomputed from `/tool/tip` and `/tool/tip_reference` equal `smqt summary --json`'s. Also: a run
interrupted by SIGINT leaves a finished file that this reader opens.

The `smqt` binary comes from $SMQT_BIN, else target*/release/smqt or target*/debug/smqt (the
newest), else it is built with `cargo build -p smqt-cli`.

Install: pip install pytest mcap mcap-protobuf-support
"""

from __future__ import annotations

import glob
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

mcap_reader = pytest.importorskip("mcap.reader")
mcap_protobuf = pytest.importorskip("mcap_protobuf.decoder")
mcap_decoder = pytest.importorskip("mcap.decoder")

ROOT = Path(__file__).resolve().parents[2]


class JsonDecoderFactory(mcap_decoder.DecoderFactory):
    """Decodes the JSON telemetry channels."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding == "json":
            return lambda data: json.loads(data)
        return None


def decoders():
    return [mcap_protobuf.DecoderFactory(), JsonDecoderFactory()]

FOXGLOVE_TOPICS = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/tool/pose": "foxglove.PoseInFrame",
    "/tool/tip": "foxglove.PoseInFrame",
    "/tool/tip_reference": "foxglove.PoseInFrame",
    "/smqt/notes": "foxglove.Log",
}
TELEMETRY_TOPICS = [
    "/telemetry/tool",
    "/telemetry/errors",
    "/telemetry/wrench",
    "/telemetry/allocation",
    "/telemetry/quads",
    "/telemetry/external",
]


def smqt_bin() -> str:
    env = os.environ.get("SMQT_BIN")
    if env:
        return env
    candidates = [
        p
        for pattern in ("target*/release/smqt", "target*/debug/smqt")
        for p in glob.glob(str(ROOT / pattern))
        if os.access(p, os.X_OK)
    ]
    if candidates:
        return max(candidates, key=os.path.getmtime)
    subprocess.run(["cargo", "build", "-p", "smqt-cli"], cwd=ROOT, check=True)
    return str(ROOT / "target" / "debug" / "smqt")


@pytest.fixture(scope="module")
def smqt() -> str:
    return smqt_bin()


def run(smqt: str, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run([smqt, *args], capture_output=True, text=True, timeout=600)
    if check and p.returncode not in (0, 1):
        raise AssertionError(f"smqt {' '.join(args)} exited {p.returncode}:\n{p.stderr}")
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
        run(smqt, "run", "--builtin", name, "--duration", "3", "-o", str(path), "--quiet")
        summary = json.loads(run(smqt, "summary", str(path), "--json").stdout)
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
            for topic in TELEMETRY_TOPICS:
                ch = topics[topic]
                assert ch.message_encoding == "json"
                assert s.schemas[ch.schema_id].encoding == "jsonschema"
                json.loads(s.schemas[ch.schema_id].data)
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
                    assert abs(decoded["t"] * 1e9 - message.log_time) <= 1.0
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
        for (t1, y), (t2, yd) in zip(tip, ref):
            assert t1 == t2
            errs.append(math.dist(y, yd))
        rms = math.sqrt(sum(e * e for e in errs) / len(errs))
        assert math.isclose(rms, summary["tip_error_rms"], rel_tol=1e-9, abs_tol=1e-12), name
        assert math.isclose(max(errs), summary["tip_error_max"], rel_tol=1e-9, abs_tol=1e-12), name


def test_sigint_leaves_a_readable_log(smqt, tmp_path):
    path = tmp_path / "interrupted.mcap"
    p = subprocess.Popen(
        [smqt, "run", "--builtin", "s3qt-pose", "--duration", "600", "-o", str(path), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # let it get going: wait for the file to exist and hold some data
    deadline = time.time() + 60
    while time.time() < deadline and (not path.exists() or path.stat().st_size < 4096):
        time.sleep(0.1)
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


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-v"]))
