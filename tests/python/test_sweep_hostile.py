"""Issue #24, studies and sweeps: hostile inputs to `smqt sweep` and `smqt sweep-plot`, through
the CLI as a user runs it (no wheel needed). Each case once panicked, aborted, hung, wrote
outside the study's folder, replaced a device node or gave a raw error."""
import os
import stat
import subprocess
import time

import pytest

from conftest import smqt_bin

BASE = '[study]\nbase = "builtin:s2qt-rectangle"\nkeep_logs = "none"\n'
SET = '[study.set]\nduration = 0.05\n'


def sweep(*args, timeout=60):
    """`smqt sweep ARGS`, or `smqt sweep-plot …` when the first argument says so."""
    if args[0] != "sweep-plot":
        args = ("sweep", *args)
    t = time.time()
    r = subprocess.run([smqt_bin(), *args], capture_output=True, text=True, timeout=timeout)
    return r, time.time() - t


def study(tmp_path, name, text):
    p = tmp_path / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize(
    "extra, axes, key",
    [
        ("samples = 4611686018427387904\n", "", "study.samples"),
        ("", '[[axis]]\nkey = "sensors.latency"\nlinspace = { start = 0.0, stop = 0.01, num = 1000000 }\n'
             '[[axis]]\nkey = "seed"\nlinspace = { start = 0.0, stop = 1.0, num = 1000000 }\n', "axis[0].linspace.num"),
        ("", '[[axis]]\nkey = "sensors.latency"\nlinspace = { start = 0.0, stop = 0.01, num = 1000000 }\n', "axis[0].linspace.num"),
    ],
)
def test_astronomical_run_counts_are_refused_before_anything(tmp_path, extra, axes, key):
    p = study(tmp_path, "s.toml", BASE + extra + SET + axes)
    for args in (["--check"], ["-o", str(tmp_path / "r.parquet")]):
        r, secs = sweep(p, *args)
        assert r.returncode == 2, r.stderr
        assert key in r.stderr and "max_runs = 100000" in r.stderr, r.stderr
        assert "panicked" not in r.stderr and secs < 30
    assert not (tmp_path / "r.parquet").exists()


@pytest.mark.parametrize(
    "line, key",
    [('name = "../escaped"', "study.name"), ('name = "/tmp/abs"', "study.name"),
     ('log_dir = "../../outside"', "study.log_dir"), ('log_dir = "/tmp/smqt-abs-logs"', "study.log_dir")],
)
def test_a_study_never_writes_outside_its_folder(tmp_path, line, key):
    p = study(tmp_path, "sub/deeper/s.toml", BASE.replace('"none"', '"all"') + line + "\n" + SET)
    r, _ = sweep(p, "-o", str(tmp_path / "r.parquet"))
    assert r.returncode == 2 and f"s.toml:4:" in r.stderr and key in r.stderr, r.stderr
    assert sorted(os.listdir(tmp_path)) == ["sub"]
    assert sorted(os.listdir(tmp_path / "sub")) == ["deeper"]


def test_every_output_place_is_checked_before_the_first_run(tmp_path):
    (tmp_path / "afile").write_text("x")
    p = study(tmp_path, "s.toml", BASE.replace('"none"', '"all"') + 'log_dir = "afile/logs"\n' + SET)
    for args in (["-o", str(tmp_path / "r.parquet")], ["--check"]):
        r, _ = sweep(p, *args)
        assert r.returncode == 2 and "afile" in r.stderr and "not a folder" in r.stderr, r.stderr
    q = study(tmp_path, "q.toml", BASE + SET + '[[axis]]\nkey = "seed"\nvalues = [1, 2, 3]\n')
    (tmp_path / "adir").mkdir()
    for out in ["adir", "newdir/", "newdir/.", "afile/x.parquet", "nofolder/x.parquet"]:
        r, secs = sweep(q, "-o", str(tmp_path / out) if not out.startswith("newdir/") else out)
        assert r.returncode == 2, (out, r.stderr)
        assert out.split("/")[0] in r.stderr and "rows ->" not in r.stdout, (out, r.stderr)
    assert not (tmp_path / "nofolder").exists()


@pytest.mark.skipif(os.geteuid() != 0, reason="mknod needs root")
def test_a_device_is_written_in_place_never_replaced(tmp_path):
    q = study(tmp_path, "q.toml", BASE + SET + '[[axis]]\nkey = "seed"\nvalues = [1, 2]\n')
    null, full = tmp_path / "null", tmp_path / "full"
    os.mknod(null, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    os.mknod(full, 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    r, _ = sweep(q, "-o", str(null))
    assert r.returncode == 0, r.stderr
    r, _ = sweep(q, "-o", str(full))
    assert r.returncode == 3 and str(full) in r.stderr and "space" in r.stderr, r.stderr
    for dev in (null, full):
        assert stat.S_ISCHR(os.stat(dev).st_mode), f"{dev} was replaced"
    assert sorted(os.listdir(tmp_path)) == ["full", "null", "q.toml"]


pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


@pytest.mark.parametrize(
    "xs",
    [[-1e308, 1e308], [0.0, float("inf")], [float("nan"), 1.0], [1e16, 1e16 + 2, 1e16 + 4], [0.0, 5e-324]],
)
@pytest.mark.parametrize("heat", [False, True])
def test_sweep_plot_draws_any_axis_values_in_bounded_time(tmp_path, xs, heat):
    t = pa.table({"x": pa.array(xs, pa.float64()), "y": pa.array(xs[::-1], pa.float64()),
                  "m": pa.array([-1e308 if i % 2 else 1e308 for i in range(len(xs))], pa.float64())})
    pq.write_table(t, tmp_path / "r.parquet")
    args = [str(tmp_path / "r.parquet"), "-o", str(tmp_path / "f.png"), "--x", "x", "--metric", "m"]
    r, secs = sweep("sweep-plot", *args, *(["--y", "y"] if heat else []), timeout=60)
    assert secs < 30 and "panicked" not in r.stderr
    if heat and not all(x == x and abs(x) != float("inf") for x in xs):
        # x and y reversed: every row has a non-finite coordinate, each left out
        assert r.returncode == 2 and "no row has a finite value" in r.stderr, r.stderr
        return
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "f.png").stat().st_size > 1000


def test_sweep_plot_output_errors_name_the_path(tmp_path):
    pq.write_table(pa.table({"x": [0.0, 1.0], "m": [1.0, 2.0]}), tmp_path / "r.parquet")
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "x.png"
    r, _ = sweep("sweep-plot", str(tmp_path / "r.parquet"), "-o", str(out), "--x", "x", "--metric", "m")
    assert r.returncode == 2 and str(out) in r.stderr, r.stderr
    assert "ImageError" not in r.stderr and "IoError" not in r.stderr


ODD = "ctl\x1b[31m\nname\u202e"


def raw_control(text):
    """True when `text` holds a path's control characters printed raw (an escape, a
    right-to-left override, or the name's newline splitting a line)."""
    return "\x1b" in text or "\u202e" in text or "\nname" in text


def test_paths_in_messages_escape_control_characters(tmp_path):
    # the study, the results and the table target, each named with an escape sequence, a
    # newline and a right-to-left override (class: paths echoed raw)
    q = study(tmp_path, "q.toml", BASE + SET)
    cases = [
        (str(tmp_path / (ODD + ".toml")), "--check"),
        ("sweep-plot", str(tmp_path / (ODD + ".parquet")), "-o", str(tmp_path / "q.png"),
         "--x", "seed", "--metric", "pass"),
        (q, "-o", str(tmp_path / "nofolder" / (ODD + ".parquet"))),
        (q, "-o", str(tmp_path / ("nofolder" + ODD) / "r.parquet")),
    ]
    for args in cases:
        r, _ = sweep(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert "\\u{1b}" in r.stderr and "\\u{202e}" in r.stderr, (args, r.stderr)
        assert not raw_control(r.stderr + r.stdout), (args, r.stderr)


def fifo(tmp_path, name):
    p = tmp_path / name
    os.mkfifo(p)
    return p


def test_a_fifo_without_its_other_end_is_refused_at_once(tmp_path):
    q = study(tmp_path, "q.toml", BASE + SET)
    f = fifo(tmp_path, "out.parquet")
    (tmp_path / "link.parquet").symlink_to(f)
    for target in (f, tmp_path / "link.parquet"):
        for extra in ([], ["--check"]):
            r, secs = sweep(q, "-o", str(target), *extra, timeout=20)
            assert r.returncode == 2 and "no process reads" in r.stderr, r.stderr
            assert secs < 10
    # reading: a Parquet table is read from its end, so a FIFO is refused, never waited on
    r, secs = sweep("sweep-plot", str(fifo(tmp_path, "in.parquet")), "-o", str(tmp_path / "p.png"),
                    "--x", "seed", "--metric", "pass", timeout=20)
    assert r.returncode == 2 and "in.parquet" in r.stderr and "not a regular file" in r.stderr, r.stderr
    assert secs < 10


def write_to_read_fifo(fifo_path, args, timeout=120):
    """Runs `smqt ARGS` writing FIFO `fifo_path` while a reader reads it as `cat` does, until
    the first end-of-file (a writer that opens, closes and opens again loses it); returns
    (completed process, bytes read). A second, idle read end is opened before smqt starts so
    that the reader is certainly there when smqt looks for one."""
    import threading

    idle = os.open(fifo_path, os.O_RDONLY | os.O_NONBLOCK)
    got = bytearray()

    def read_like_cat():
        with open(fifo_path, "rb") as f:
            while chunk := f.read(65536):
                got.extend(chunk)

    reader = threading.Thread(target=read_like_cat, daemon=True)
    reader.start()
    try:
        proc = subprocess.Popen([smqt_bin(), *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        reader.join(timeout)
    finally:
        # a writer still going now writes to nobody: EPIPE, not a hang
        os.close(idle)
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), bytes(got)


def test_a_fifo_with_a_reader_gets_the_whole_table_and_figure(tmp_path):
    q = study(tmp_path, "q.toml", BASE + SET + '[[axis]]\nkey = "seed"\nvalues = [1, 2]\n')
    f = fifo(tmp_path, "out.parquet")
    r, got = write_to_read_fifo(f, ["sweep", q, "-o", str(f), "-q"])
    assert r.returncode == 0, r.stderr
    assert got[:4] == b"PAR1" and got[-4:] == b"PAR1", got[:16]
    table = tmp_path / "got.parquet"
    table.write_bytes(got)
    for name, magic in (("fig.png", b"\x89PNG"), ("fig.svg", b"<svg")):
        out = fifo(tmp_path, name)
        r, got = write_to_read_fifo(out, ["sweep-plot", str(table), "-o", str(out), "--x", "seed",
                                          "--metric", "pass", "-q"])
        assert r.returncode == 0, r.stderr
        assert magic in got[:200], (name, len(got))


@pytest.mark.parametrize("where", ["/dev/null", "fifo", "fifo/sub"])
def test_a_log_folder_that_is_a_device_or_fifo_is_refused_before_the_first_run(tmp_path, where):
    fifo(tmp_path, "fifo")
    log_dir = where if where.startswith("/") else str(tmp_path / where)
    q = study(tmp_path, "q.toml", BASE.replace('"none"', '"all"') + SET)
    for extra in ([], ["--check"]):
        r, _ = sweep(q, "-o", str(tmp_path / "r.parquet"), "--log-dir", log_dir, *extra)
        assert r.returncode == 2, r.stderr
        named = "/dev/null" if where == "/dev/null" else str(tmp_path / "fifo")
        assert f"{named} is a " in r.stderr and "not a folder" in r.stderr, r.stderr
    assert not (tmp_path / "r.parquet").exists()


def test_plot_to_a_fifo_with_a_reader_gets_the_whole_figure(tmp_path):
    # `smqt plot` prepared its output, dropped it (closing the FIFO: the reader saw end-of-file
    # and 0 bytes) and prepared it again
    scenario = os.path.join(os.path.dirname(__file__), "..", "..", "scenarios", "s2qt-gust.toml")
    log = tmp_path / "l.mcap"
    r = subprocess.run([smqt_bin(), "run", scenario, "--duration", "0.2", "-o", str(log), "-q"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = fifo(tmp_path, "fig.png")
    r, got = write_to_read_fifo(out, ["plot", str(log), "-o", str(out), "-q"])
    assert r.returncode == 0, r.stderr
    assert got[:4] == b"\x89PNG" and got[-8:-4] == b"IEND", len(got)


def test_a_disk_that_fills_while_logs_are_kept_fails_the_sweep(tmp_path):
    """A sweep keeping every log on a disk that fills: it exited 0 with the logs cut short under
    their final names. Now the table is written whole, each row whose log could not be written
    says why (the OS's words) and what is left of the file, and the sweep exits 3 naming the
    count. The full disk is a file-size limit (RLIMIT_FSIZE, 64 KiB: a 0.5-s log is larger, the
    3-row table is not); writes past it fail with EFBIG as ENOSPC would (SIGXFSZ ignored)."""
    import resource
    import signal

    q = study(tmp_path, "q.toml", BASE.replace('"none"', '"all"') + '[study.set]\nduration = 0.5\n'
              + '[[axis]]\nkey = "seed"\nvalues = [1, 2, 3]\n')

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 << 10, 64 << 10))

    out = tmp_path / "r.parquet"
    r = subprocess.run([smqt_bin(), "sweep", q, "-o", str(out), "-q"], capture_output=True,
                       text=True, timeout=120, preexec_fn=limit)
    assert r.returncode == 3, r.stderr
    assert "3 of 3 runs could not write their logs" in r.stderr, r.stderr
    rows = pq.read_table(out).to_pylist()
    assert len(rows) == 3
    for row in rows:
        assert row["outcome"] == "error", row
        assert "File too large" in row["message"] and "smqt recover" in row["message"], row
    # without the limit the same sweep keeps its logs and exits 0
    r = subprocess.run([smqt_bin(), "sweep", q, "-o", str(out), "-q"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert all(row["outcome"] == "completed" for row in pq.read_table(out).to_pylist())
