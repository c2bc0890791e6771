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
    for out in ["adir", "newdir/", "afile/x.parquet", "nofolder/x.parquet"]:
        r, secs = sweep(q, "-o", str(tmp_path / out) if out != "newdir/" else "newdir/")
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
