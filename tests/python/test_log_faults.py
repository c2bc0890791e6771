"""Fault tests of `smqt run`'s log (issue #12), each followed by independent readers.

The readers: the Python `mcap` package (`make_reader(...).iter_messages()`, which needs the
summary section or falls back to a linear scan, and `NonSeekingReader`, which reads records in
file order up to the footer) and the project's own `smqt summary`.

- SIGINT, SIGTERM, SIGHUP at seeded random times: exit 128 + signal, the summary printed, the
  log complete for both readers (footer, summary section, statistics = messages read);
- SIGKILL after about 1 s: no file under the log's name, the `NAME.XXXXXX.partial` left beside
  it reads back with both readers up to its last complete chunk, and `smqt recover` makes a
  finished log whose `smqt summary` works without a warning;
- a full disk (a 1 MiB tmpfs; `/dev/full` where mounting is not permitted): the cause and the
  path named, exit 2 or 3, no file under the log's name and no temporary file left;
- two concurrent writers of one path: the final file is one whole log;
- an unwritable directory (a read-only tmpfs, a path under a regular file — root ignores
  permission bits): exit 2 before the run, the cause and the path named;
- `smqt.run(log=...)` from Python under SIGINT (KeyboardInterrupt), SIGTERM (the default action
  after the log is finished) and a caller's own handler (restored, then run);
- memory flat in the duration: peak RSS (GNU time's %M) of a 600-s run within 1.2x of a 60-s
  run's, with and without the log.

The `smqt` binary is $SMQT_BIN (scripts/test.sh builds the release one). Every subprocess has a
timeout and every wait loop a deadline.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import smqt_bin

mcap_reader = pytest.importorskip("mcap.reader")
mcap_stream = pytest.importorskip("mcap.stream_reader")
mcap_records = pytest.importorskip("mcap.records")

SEED = 20261216
TIMEOUT = 300


@pytest.fixture(scope="module")
def smqt() -> str:
    return smqt_bin()


def run(*args: str, timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


def wait_for(pred, timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step)
    return pred()


def partials(target: Path) -> list[Path]:
    return sorted(target.parent.glob(target.name + ".*.partial"))


def read_all(path: Path) -> dict:
    """Messages per topic by make_reader (summary section required) and NonSeekingReader."""
    out = {}
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        out["summary"] = summary
        counts: dict[str, int] = {}
        for _schema, channel, _msg in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        out["seeking"] = counts
    with open(path, "rb") as f:
        counts = {}
        footer = False
        channels = {}
        for rec in mcap_stream.StreamReader(f, skip_magic=False).records:
            if isinstance(rec, mcap_records.Channel):
                channels[rec.id] = rec.topic
            elif isinstance(rec, mcap_records.Message):
                t = channels[rec.channel_id]
                counts[t] = counts.get(t, 0) + 1
            elif isinstance(rec, mcap_records.Footer):
                footer = True
        out["footer"] = footer
    with open(path, "rb") as f:
        counts2: dict[str, int] = {}
        for _schema, channel, _msg in mcap_reader.NonSeekingReader(f).iter_messages():
            counts2[channel.topic] = counts2.get(channel.topic, 0) + 1
        out["nonseeking"] = counts2
    out["stream"] = counts
    return out


def assert_complete_log(smqt: str, path: Path) -> dict:
    """A finished log: footer, summary section whose statistics equal what both readers read,
    and `smqt summary` without a warning."""
    r = read_all(path)
    assert r["footer"], path
    s = r["summary"]
    assert s is not None and s.statistics is not None, f"{path}: no summary section"
    stats = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
    stats = {k: v for k, v in stats.items() if v > 0}
    assert r["seeking"] == stats, path
    assert r["nonseeking"] == stats, path
    assert stats.get("/tool/tip", 0) > 0, path
    p = run(smqt, "summary", str(path), "--json")
    # the run's status: 0/1 completed or interrupted, 3 for a copy recovered from a killed run
    assert p.returncode in (0, 1, 3), p.stderr
    assert "warning" not in p.stderr, p.stderr
    js = json.loads(p.stdout)
    assert js["frames"] == stats["/tool/tip"]
    return js


# ----------------------------------------------------------------------------- signals


@pytest.mark.parametrize(
    "sig,code",
    [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)],
    ids=["SIGINT", "SIGTERM", "SIGHUP"],
)
def test_stop_signal_finishes_the_log(smqt, tmp_path, sig, code):
    rng = random.Random(SEED + int(sig))
    for k in range(2):
        path = tmp_path / f"sig{k}.mcap"
        p = subprocess.Popen(
            [smqt, "run", "--builtin", "s3qt-pose", "--duration", "600", "-o", str(path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            # running: its temporary file exists; then a seeded random moment
            assert wait_for(lambda: bool(partials(path)), 60), "the run never started its log"
            assert not path.exists(), "a log under the final name before it is finished"
            time.sleep(rng.uniform(0.05, 2.0))
            p.send_signal(sig)
            out, err = p.communicate(timeout=120)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
        assert p.returncode == code, err
        assert "interrupted" in err, err
        assert "interrupted" in out, out  # the summary table was printed
        assert partials(path) == [], "temporary file left"
        js = assert_complete_log(smqt, path)
        assert 0 < js["sim_time"] < 600
        assert "interrupted" in js["outcome"]


# ----------------------------------------------------------------------------- SIGKILL


def test_sigkill_leaves_a_partial_log_that_readers_and_recover_handle(smqt, tmp_path):
    path = tmp_path / "killed.mcap"
    p = subprocess.Popen(
        [smqt, "run", "--builtin", "s3qt-pose", "--duration", "600", "-q", "-o", str(path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert wait_for(lambda: bool(partials(path)), 60)
        # at least one chunk committed (chunks end at 1 MiB or 1 s of simulated time)
        assert wait_for(lambda: partials(path)[0].stat().st_size > 64 * 1024, 60)
        time.sleep(1.0)
        p.kill()
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=30)
    assert p.returncode == -signal.SIGKILL
    assert not path.exists(), "a killed run put a log under the final name"
    (partial,) = partials(path)
    r = read_all(partial)
    # every complete chunk reads back with both readers (no summary section: a linear scan)
    assert r["seeking"].get("/tool/tip", 0) > 0, "make_reader read nothing from the partial log"
    assert r["nonseeking"] == r["seeking"]
    assert r["stream"] == r["seeking"]
    tips = r["seeking"]["/tool/tip"]
    out = tmp_path / "recovered.mcap"
    rc = run(smqt, "recover", str(partial), "-o", str(out))
    assert rc.returncode == 0, rc.stderr
    assert "recomputed" in rc.stdout, rc.stdout
    js = assert_complete_log(smqt, out)
    # the recovered log holds every message read from the partial one
    assert read_all(out)["seeking"] == r["seeking"]
    assert js["frames"] == tips
    assert "recovered" in js["outcome"]


# ----------------------------------------------------------------------------- disk full


def try_mount(where: Path, opts: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    try:
        m = run("mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where), timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    return m.returncode == 0


def umount(where: Path) -> None:
    try:
        run("umount", str(where), timeout=30)
    except (OSError, subprocess.SubprocessError):
        pass


def test_disk_full_names_the_cause_and_leaves_no_file(smqt, tmp_path):
    mnt = tmp_path / "tiny"
    if not try_mount(mnt, "size=1m"):
        pytest.skip("mount -t tmpfs not permitted here; test_dev_full covers /dev/full")
    try:
        path = mnt / "full.mcap"
        p = run(smqt, "run", "--builtin", "s3qt-pose", "--duration", "60", "-q", "-o", str(path))
        assert p.returncode in (2, 3), p.stderr
        assert "no space left on device" in p.stderr.lower(), p.stderr
        assert str(path) in p.stderr, p.stderr
        assert "attempted another write" not in p.stderr
        assert list(mnt.iterdir()) == [], f"left behind: {list(mnt.iterdir())}"
        # an existing log is not replaced by a failed one
        small = mnt / "small.mcap"
        ok = run(smqt, "run", "--builtin", "s2qt-gust", "--duration", "0.2", "-q", "-o", str(small))
        assert ok.returncode == 0, ok.stderr  # s2qt-gust has no pass criteria
        before = small.read_bytes()
        p = run(smqt, "run", "--builtin", "s3qt-pose", "--duration", "60", "-q", "-o", str(small))
        assert p.returncode in (2, 3), p.stderr
        assert small.read_bytes() == before
        assert partials(small) == []
        # a figure too
        fig = mnt / "fig.png"
        filler = mnt / "filler"
        with open(filler, "wb") as f:
            try:
                f.write(b"\0" * (1 << 20))
            except OSError:
                pass
        p = run(smqt, "plot", str(small), "-o", str(fig))
        assert p.returncode in (2, 3), p.stderr
        assert "no space left on device" in p.stderr.lower(), p.stderr
        assert not fig.exists()
    finally:
        umount(mnt)


def test_dev_full(smqt, tmp_path):
    p = run(smqt, "run", "--builtin", "s2qt-gust", "--duration", "2", "-q", "-o", "/dev/full")
    assert p.returncode in (2, 3), p.stderr
    assert "no space left on device" in p.stderr.lower(), p.stderr
    assert "/dev/full" in p.stderr
    assert os.path.exists("/dev/full") and not os.path.isfile("/dev/full")
    log = tmp_path / "x.mcap"
    assert run(smqt, "run", "--builtin", "s2qt-gust", "--duration", "0.2", "-q", "-o", str(log)).returncode == 0
    p = run(smqt, "plot", str(log), "-o", "/dev/full")
    assert p.returncode in (2, 3), p.stderr


def test_devices_and_fifos_are_written_in_place_and_folders_refused(smqt, tmp_path):
    """`-o` a device or a FIFO writes it in place as a stream (smqt_sim::output_file): /dev/null
    takes the whole log (exit 0, still a device); a FIFO with a reader delivers a log that the
    independent reader reads whole and equal to a file run's; a FIFO no process reads is refused
    at once (exit 2, no wait); `-o new/` (a folder) is refused before the run, nothing created."""
    args = ("--builtin", "s2qt-gust", "--duration", "0.5", "--seed", "3", "-q")
    p = run(smqt, "run", *args, "-o", "/dev/null")
    assert p.returncode == 0, p.stderr
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    p = run(smqt, "run", *args, "-o", str(fifo), timeout=60)
    assert p.returncode == 2, p.stderr
    assert "no process reads" in p.stderr, p.stderr
    assert time.monotonic() - t0 < 30

    through = tmp_path / "through.mcap"
    with open(through, "wb") as sink:
        reader = subprocess.Popen(["cat", str(fifo)], stdout=sink)
        try:
            # the reader's open returns when the writer's does: retry while it is not there yet
            deadline = time.monotonic() + 30
            while True:
                p = run(smqt, "run", *args, "-o", str(fifo), timeout=120)
                if p.returncode != 2 or time.monotonic() > deadline:
                    break
                time.sleep(0.05)
            assert p.returncode == 0, p.stderr
        finally:
            reader.wait(timeout=60)
    direct = tmp_path / "direct.mcap"
    assert run(smqt, "run", *args, "-o", str(direct)).returncode == 0
    a, b = read_all(through), read_all(direct)
    assert a["seeking"] == b["seeking"] and a["seeking"].get("/tool/tip", 0) > 0
    assert a["stream"] == b["stream"] and a["footer"]
    p = run(smqt, "recover", str(direct), "-o", "/dev/null")
    assert p.returncode == 0, p.stderr

    for target in ("newdir/", "newdir/.", "newdir/.."):
        p = run(smqt, "run", *args, "-o", f"{tmp_path}/x/{target}")  # Path drops the "/"
        assert p.returncode == 2, p.stderr
        assert "names a folder" in p.stderr, p.stderr
    assert not (tmp_path / "x").exists()


# ----------------------------------------------------------------------------- concurrency


def test_two_concurrent_writers_leave_one_whole_log(smqt, tmp_path):
    path = tmp_path / "shared.mcap"
    procs = [
        subprocess.Popen(
            [smqt, "run", "--builtin", "s2qt-gust", "--seed", str(seed), "-q", "-o", str(path)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (1, 2)
    ]
    for p in procs:
        _out, err = p.communicate(timeout=TIMEOUT)
        assert p.returncode == 0, err  # both runs complete (s2qt-gust has no pass criteria)
    assert partials(path) == []
    js = assert_complete_log(smqt, path)
    assert js["outcome"] == "completed"
    # one run's log, not a mix: every message of one seed (the frame count of a whole run)
    whole = tmp_path / "alone.mcap"
    assert run(smqt, "run", "--builtin", "s2qt-gust", "--seed", "1", "-q", "-o", str(whole)).returncode == 0
    assert read_all(path)["seeking"] == read_all(whole)["seeking"]


# ----------------------------------------------------------------------------- unwritable


def test_unwritable_directory_fails_before_the_run(smqt, tmp_path):
    regular = tmp_path / "afile"
    regular.write_bytes(b"")
    cases = [(regular / "x.mcap", "is a file, not a folder")]
    ro = tmp_path / "ro"
    mounted = try_mount(ro, "size=1m,ro")
    if mounted:
        cases.append((ro / "x.mcap", "read-only file system"))
    try:
        for path, why in cases:
            t0 = time.monotonic()
            p = run(smqt, "run", "--builtin", "s2qt-rectangle", "-o", str(path))
            assert p.returncode == 2, p.stderr
            assert why in p.stderr.lower(), p.stderr
            assert str(path) in p.stderr, p.stderr
            assert time.monotonic() - t0 < 10, "the 24-s scenario ran"
            log = tmp_path / "ok.mcap"
            if not log.exists():
                assert run(smqt, "run", "--builtin", "s2qt-gust", "--duration", "0.2", "-q", "-o", str(log)).returncode == 0
            fig = path.with_suffix(".png")
            p = run(smqt, "plot", str(log), "-o", str(fig))
            assert p.returncode == 2, p.stderr
            assert why in p.stderr.lower(), p.stderr
            assert "ImageError" not in p.stderr
    finally:
        if mounted:
            umount(ro)
    if not mounted:
        pytest.skip("read-only tmpfs not mountable here; only the path under a regular file was tried")


# ----------------------------------------------------------------------------- Python smqt.run

PY_RUN = """
import signal, sys, smqt
# Python's own SIGINT handler, as an interactive Python has: a process started as a background job
# of a non-interactive shell inherits SIGINT ignored, and smqt.run rightly leaves an ignored
# signal ignored (the run would then complete: "returned completed")
signal.signal(signal.SIGINT, signal.default_int_handler)
if sys.argv[3] == "handler":
    signal.signal(int(sys.argv[4]), lambda s, f: print("own handler", s, flush=True))
try:
    r = smqt.run("s3qt-pose", log=sys.argv[1], duration=float(sys.argv[2]))
    print("returned", r.outcome, flush=True)
except KeyboardInterrupt:
    print("KeyboardInterrupt", flush=True)
own = sys.argv[3] == "handler" and callable(signal.getsignal(int(sys.argv[4])))
print("after", signal.getsignal(signal.SIGTERM) == signal.SIG_DFL, own, flush=True)
"""


def py_run(tmp_path: Path, path: Path, sig: int, mode: str = "default"):
    pytest.importorskip("smqt")
    # 3600 s (the longest run a scenario may ask for without `max_duration`): the signal comes
    # about a second after the log appears, and a 600-s run of a release build, with this process
    # starved on a loaded machine, once finished first ("returned completed")
    p = subprocess.Popen(
        [sys.executable, "-c", PY_RUN, str(path), "3600", mode, str(int(sig))],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert wait_for(lambda: bool(partials(path)), 60), "smqt.run never started its log"
        time.sleep(1.0)
        p.send_signal(sig)
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=30)
    return p.returncode, out, err


def test_python_run_sigint_raises_keyboardinterrupt_after_finishing_the_log(smqt, tmp_path):
    path = tmp_path / "py_int.mcap"
    code, out, err = py_run(tmp_path, path, signal.SIGINT)
    assert code == 0, err
    assert "KeyboardInterrupt" in out, out
    assert partials(path) == []
    r = read_all(path)
    assert r["footer"] and r["summary"] is not None
    assert r["seeking"]["/tool/tip"] > 0


def test_python_run_sigterm_finishes_the_log_then_terminates(smqt, tmp_path):
    path = tmp_path / "py_term.mcap"
    code, out, err = py_run(tmp_path, path, signal.SIGTERM)
    # the default action of SIGTERM, re-raised once the log was finished and renamed
    assert code == -signal.SIGTERM, (out, err)
    assert partials(path) == []
    r = read_all(path)
    assert r["footer"] and r["summary"] is not None
    assert r["seeking"]["/tool/tip"] > 0


def test_python_run_restores_the_callers_handler(smqt, tmp_path):
    path = tmp_path / "py_hup.mcap"
    code, out, err = py_run(tmp_path, path, signal.SIGHUP, mode="handler")
    assert code == 0, err
    # the caller's handler ran (after the log was finished) and the run returned, cancelled
    assert f"own handler {int(signal.SIGHUP)}" in out, out
    assert "returned cancelled" in out, out
    # SIGTERM's default and the caller's SIGHUP handler are back
    assert "after True True" in out, out
    r = read_all(path)
    assert r["footer"] and r["seeking"]["/tool/tip"] > 0


# ----------------------------------------------------------------------------- memory


TIME = "/usr/bin/time"


def peak_rss_kib(args: list[str]) -> int:
    """Peak RSS (KiB) of one child, by GNU time's %M (its own small process forks and execs the
    child: the rusage of a child forked from this Python process would start at this process's
    RSS, which Linux keeps as the child's maxrss across exec)."""
    p = subprocess.run([TIME, "-f", "%M", *args], capture_output=True, text=True, timeout=TIMEOUT)
    # the runs measured (s3qt-pose for 60 and 600 s) complete and pass their criteria
    assert p.returncode == 0, p.stderr
    return int(p.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("with_log", [False, True], ids=["no-log", "log"])
def test_peak_memory_does_not_grow_with_duration(smqt, tmp_path, with_log):
    if not os.access(TIME, os.X_OK):
        pytest.skip(f"{TIME} (GNU time) not installed: apt-get install time")
    def rss(duration: int) -> int:
        out = ["-o", str(tmp_path / f"m{duration}.mcap")] if with_log else ["--no-log"]
        return peak_rss_kib([smqt, "run", "--builtin", "s3qt-pose", "--duration", str(duration), "-q", *out])

    short, long = rss(60), rss(600)
    print(f"peak RSS s3qt-pose {'with' if with_log else 'without'} log: 60 s {short} KiB, 600 s {long} KiB")
    assert long <= 1.2 * short, f"60 s: {short} KiB, 600 s: {long} KiB"


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-v"]))
