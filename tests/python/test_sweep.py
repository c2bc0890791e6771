"""smqt.sweep: a study's table is the same, bit for bit except the wall time, from the local
executor (all cores), a local Ray cluster of 2 CPUs, and the runs one at a time
(``Study.run_batch([i])``); the CLI's Parquet file has the Python table's schema and rows; each
row's metrics equal an independent ``smqt.run`` of the base scenario with the row's values
substituted in a dict; bad studies raise ConfigError with file:line:column before any run; a
run that fails is a row with its outcome; the shipped studies parse and their quick variants run.

Every test is bounded in time (``deadline``); the Ray cluster must start within 30 s.
"""

from __future__ import annotations

import contextlib
import copy
import glob
import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

smqt = pytest.importorskip("smqt")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
if not hasattr(smqt._native, "Study"):
    pytest.skip("the installed smqt wheel has no Study class (rebuild it)", allow_module_level=True)

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "studies"
SWEEP = sys.modules["smqt.sweep"]  # the module (smqt.sweep is the function)

# 5 gust peaks x 2 latencies x 2 draws = 20 runs of a 2-s S2QT hover through a gust, with a
# random gain (k_r ~ U(8, 12)) and a noise seed per draw: every kind of value a row can hold.
STUDY_20 = """
[study]
name = "twenty"
base = "builtin:s2qt-gust"
seed = 42
samples = 2
vary_noise = true
metrics = ["tip_rms", "tip_max", "tool_tilt_max", "swing_max", "infeasible_ticks"]
keep_logs = "none"

[study.set]
duration = 2.0

[study.set.disturbances.wind]
gusts = [{ start = 0.5, duration = 1.0, peak = [0.0, 6.0, 0.0] }]

[study.pass]
max_tip_rms = 0.02

[[axis]]
key = "disturbances.wind.gusts[0].peak[1]"
values = [0.0, 3.0, 6.0, 9.0, 12.0]

[[axis]]
key = "sensors.latency"
values = [0.0, 0.01]

[[axis]]
key = "controller.gains.k_r"
uniform = [8.0, 12.0]
"""
AXES_20 = ["disturbances.wind.gusts[0].peak[1]", "sensors.latency", "controller.gains.k_r"]
METRICS_20 = ["tip_rms", "tip_max", "tool_tilt_max", "swing_max", "infeasible_ticks"]


@contextlib.contextmanager
def deadline(seconds: float):
    """Fail (TimeoutError) when the block takes longer than `seconds` (main thread only)."""

    def boom(signum, frame):
        raise TimeoutError(f"the test took longer than {seconds} s")

    old = signal.signal(signal.SIGALRM, boom)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def smqt_bin():
    env = os.environ.get("SMQT_BIN")
    if env and os.access(env, os.X_OK):
        return env
    found = [p for p in glob.glob(str(ROOT / "target" / "release" / "smqt")) if os.access(p, os.X_OK)]
    return found[0] if found else None


def bits(col):
    """A column's values, floats as their IEEE-754 bits (so that NaN = NaN and 0.0 ≠ -0.0)."""
    out = []
    for v in col.to_pylist():
        out.append(struct.pack("<d", v) if isinstance(v, float) else v)
    return out


def assert_same_rows(a, b, what):
    assert a.schema.equals(b.schema), f"{what}: schemas differ\n{a.schema}\n{b.schema}"
    assert a.num_rows == b.num_rows, what
    for name in a.column_names:
        if name in SWEEP.WALL_TIME_COLUMNS:
            continue
        assert bits(a.column(name)) == bits(b.column(name)), f"{what}: column {name} differs"


@pytest.fixture(scope="module")
def study20_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("study") / "twenty.toml"
    p.write_text(STUDY_20)
    return p


@pytest.fixture(scope="module")
def local20(study20_path):
    with deadline(120):
        return smqt.sweep(study20_path, progress=False)


# ---------------------------------------------------------------------------------------------
# the table


def test_table_columns_and_order(local20):
    t = local20
    assert t.num_rows == 20
    assert t.column("run").to_pylist() == list(range(20))
    names = t.column_names
    assert names[:3] == ["run", "grid_point", "sample"]
    assert names[3:6] == AXES_20
    assert names[6:9] == ["seed", "outcome", "pass"]
    assert names[9 : 9 + len(METRICS_20)] == METRICS_20
    assert names[-4:] == ["simulated_time", "wall_time", "message", "log_path"]
    # grid: last axis fastest; two draws per grid point
    g = t.column("grid_point").to_pylist()
    assert g == [i // 2 for i in range(20)]
    assert t.column("sample").to_pylist() == [i % 2 for i in range(20)]
    gust = t.column(AXES_20[0]).to_pylist()
    lat = t.column(AXES_20[1]).to_pylist()
    assert gust == [[0.0, 3.0, 6.0, 9.0, 12.0][i // 4] for i in range(20)]
    assert lat == [[0.0, 0.01][(i // 2) % 2] for i in range(20)]
    # common random numbers: sample k draws the same k_r (and seed) at every grid point
    kr = t.column(AXES_20[2]).to_pylist()
    seeds = t.column("seed").to_pylist()
    for i in range(20):
        assert kr[i] == kr[i % 2] and seeds[i] == seeds[i % 2]
        assert 8.0 <= kr[i] < 12.0
    assert kr[0] != kr[1] and seeds[0] != seeds[1]
    assert set(t.column("outcome").to_pylist()) == {"completed"}
    # the pass column is the criterion on the kept metric
    for rms, ok in zip(t.column("tip_rms").to_pylist(), t.column("pass").to_pylist()):
        assert ok == (rms <= 0.02)
    assert 0 < sum(t.column("pass").to_pylist()) < 20  # the grid crosses the criterion
    assert t.column("simulated_time").to_pylist() == pytest.approx([2.0] * 20, abs=0.01)


def test_to_pandas(local20):
    pd = pytest.importorskip("pandas")
    df = local20.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 20
    assert list(df.columns) == local20.column_names


def test_local_equals_serial_runs_and_other_worker_counts(study20_path, local20):
    st = smqt._native.Study(str(study20_path))
    assert st.n_runs == 20
    with deadline(120):
        one_by_one = pa.concat_tables(
            [pa.ipc.open_stream(st.run_batch([i])).read_all() for i in range(st.n_runs)]
        )
        one_worker = smqt.sweep(study20_path, workers=1, progress=False)
        backwards = pa.concat_tables(
            [pa.ipc.open_stream(st.run_batch([i])).read_all() for i in reversed(range(20))]
        )
    assert_same_rows(local20, one_by_one, "run_all vs run_batch([i])")
    assert_same_rows(local20, one_worker, "all cores vs 1 worker")
    # a run does not depend on the runs before it in its batch
    assert_same_rows(local20, backwards.sort_by("run"), "reversed order")


def test_dict_and_text_studies_equal_the_file(study20_path, local20):
    import tomllib

    d = tomllib.loads(STUDY_20)
    with deadline(120):
        from_dict = smqt.sweep(d, progress=False)
        from_text = smqt.sweep(STUDY_20, progress=False)
    # the metadata holds the study's text, which differs in form: compare the columns
    for t in (from_dict, from_text):
        assert t.schema.equals(local20.schema, check_metadata=False)
        for name in local20.column_names:
            if name not in SWEEP.WALL_TIME_COLUMNS:
                assert bits(t.column(name)) == bits(local20.column(name)), name


def test_rows_equal_independent_runs(local20):
    """Each row's metrics = smqt.run of the base scenario as a dict with the row's values set
    by hand (no study code on this path) and the row's seed."""
    base = smqt.scenario_dict("s2qt-gust")
    base["duration"] = 2.0
    base["disturbances"]["wind"]["gusts"] = [{"start": 0.5, "duration": 1.0, "peak": [0.0, 6.0, 0.0]}]
    rows = local20.to_pylist()
    with deadline(120):
        for row in rows[::3] + [rows[-1]]:
            d = copy.deepcopy(base)
            d["disturbances"]["wind"]["gusts"][0]["peak"][1] = row[AXES_20[0]]
            d["sensors"]["latency"] = row[AXES_20[1]]
            d["controller"]["gains"]["k_r"] = row[AXES_20[2]]
            d["seed"] = row["seed"]
            m = smqt.run(d).metrics
            for name in METRICS_20:
                assert m[name] == row[name], (row["run"], name, m[name], row[name])


# ---------------------------------------------------------------------------------------------
# Ray


@pytest.fixture(scope="module")
def ray_cluster():
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        ray.shutdown()
    t0 = time.perf_counter()
    with deadline(60):
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    started = time.perf_counter() - t0
    assert started < 30, f"Ray took {started:.1f} s to start"
    try:
        yield ray
    finally:
        ray.shutdown()


def test_ray_equals_local_and_serial(ray_cluster, study20_path, local20):
    assert int(ray_cluster.cluster_resources()["CPU"]) == 2
    with deadline(120):
        default = smqt.sweep(study20_path, executor="ray", progress=False)
        # batches of 3: 7 tasks, the last one short; at most one task at a time
        small = smqt.sweep(study20_path, executor="ray", batch_size=3, progress=False)
        single = smqt.sweep(study20_path, executor="ray", batch_size=1, workers=1, progress=False)
    assert_same_rows(local20, default, "ray vs local")
    assert_same_rows(local20, small, "ray (batch 3) vs local")
    assert_same_rows(local20, single, "ray (batch 1, 1 worker) vs local")
    # the schema (metadata included: the study text) is the local one
    assert default.schema.equals(local20.schema, check_metadata=True)


def test_ray_with_a_base_file_relative_to_the_study(ray_cluster, tmp_path, monkeypatch):
    """A study given by a relative path whose base scenario is a file beside it: the Ray
    workers, started in another working directory, find it; the table equals the local one."""
    (tmp_path / "sub").mkdir()
    base = smqt.scenario_dict("s3qt-gust")
    base["duration"] = 1.0
    (tmp_path / "sub" / "base.toml").write_text(smqt.scenario_toml(base))
    study = tmp_path / "sub" / "rel.toml"
    study.write_text(
        '[study]\nbase = "base.toml"\nkeep_logs = "none"\n'
        '[[axis]]\nkey = "sensors.latency"\nvalues = [0.0, 0.005, 0.01]\n'
    )
    monkeypatch.chdir(tmp_path)  # the cluster's workers stay where the cluster started
    study = Path("sub") / "rel.toml"
    with deadline(120):
        local = smqt.sweep(study, progress=False)
        ray_t = smqt.sweep(study, executor="ray", batch_size=1, progress=False)
    assert_same_rows(local, ray_t, "relative base, ray vs local")
    assert set(local.column("outcome").to_pylist()) == {"completed"}


def test_ray_missing_names_the_extra(monkeypatch, study20_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(ImportError, match=r"pip install smqt\[ray\]"):
        smqt.sweep(study20_path, executor="ray")


def test_smqt_imports_without_pyarrow_and_ray():
    """`import smqt` needs neither; smqt.sweep names the package it lacks."""
    code = (
        "import sys; sys.modules['pyarrow'] = None; sys.modules['ray'] = None\n"
        "import smqt\n"
        "try:\n"
        "    smqt.sweep('[study]\\nbase = \"builtin:s2qt-gust\"\\n')\n"
        "except ImportError as e:\n"
        "    print('ImportError:', e)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "ImportError:" in r.stdout and "pip install pyarrow" in r.stdout, r.stdout


def test_bad_arguments(study20_path):
    with pytest.raises(ValueError, match="executor"):
        smqt.sweep(study20_path, executor="dask")
    with pytest.raises(ValueError, match="workers"):
        smqt.sweep(study20_path, workers=0)


def test_default_batch_size():
    # load balance: 4 batches per worker, at least 4 runs (task overhead), at most MAX_BATCH
    assert SWEEP.default_batch_size(200, 2) == 25
    assert SWEEP.default_batch_size(20, 2) == 4
    assert SWEEP.default_batch_size(6, 2) == 3
    assert SWEEP.default_batch_size(3, 8) == 1
    assert SWEEP.default_batch_size(10**6, 2) == SWEEP.MAX_BATCH


# ---------------------------------------------------------------------------------------------
# the CLI's Parquet file


def test_parquet_from_the_cli_has_the_python_schema(study20_path, local20, tmp_path):
    exe = smqt_bin()
    if exe is None:
        pytest.skip("no smqt binary (set SMQT_BIN or cargo build --release -p smqt-cli)")
    out = tmp_path / "twenty.parquet"
    with deadline(120):
        r = subprocess.run(
            [exe, "sweep", str(study20_path), "-o", str(out), "--workers", "2"],
            capture_output=True,
            text=True,
            timeout=110,
        )
    # a finished sweep exits 0, also when some of its runs fail their criteria (here the gusts
    # of 6 m/s and more): those are rows of the table (`pass` false), not an error of the command
    # (crates/smqt-cli/src/sweep.rs)
    assert r.returncode == 0, r.stderr
    table = pq.read_table(out)
    passed = table.column("pass").to_pylist()
    assert any(passed) and not all(passed), passed
    assert pq.read_schema(out).equals(local20.schema, check_metadata=True)
    assert_same_rows(local20, table, "CLI parquet vs smqt.sweep")


def test_parquet_round_trips_between_the_rust_and_pyarrow(study20_path, local20, tmp_path):
    """The Rust Parquet writer's file read by pyarrow, and pyarrow's file read by the Rust
    reader: same schema (metadata included) and rows."""
    st = smqt._native.Study(str(study20_path))
    ipc = [st.run_batch(list(range(0, 10))), st.run_batch(list(range(10, 20)))]
    rust_file = tmp_path / "rust.parquet"
    assert st.write_parquet(ipc, rust_file) == 20
    by_pyarrow = pq.read_table(rust_file)
    assert by_pyarrow.schema.equals(local20.schema, check_metadata=True)
    assert_same_rows(local20, by_pyarrow, "Rust writer -> pyarrow")
    py_file = tmp_path / "py.parquet"
    pq.write_table(local20, py_file)
    by_rust = pa.ipc.open_stream(smqt._native.Study.read_parquet(py_file)).read_all()
    assert by_rust.schema.equals(local20.schema, check_metadata=True)
    assert_same_rows(local20, by_rust, "pyarrow writer -> Rust reader")


# ---------------------------------------------------------------------------------------------
# bad studies: ConfigError with file:line:column before any run


def _located(msg: str, path: Path, line: int):
    m = re.search(re.escape(str(path)) + r":(\d+):(\d+)", msg)
    assert m, f"no {path}:line:column in {msg!r}"
    assert int(m.group(1)) == line, msg


def _line_of(text: str, needle: str) -> int:
    for i, l in enumerate(text.splitlines(), 1):
        if needle in l:
            return i
    raise AssertionError(needle)


HEAD = '[study]\nbase = "builtin:s2qt-gust"\nkeep_logs = "all"\n'


@pytest.mark.parametrize(
    "axis, needle, message",
    [
        ('key = "sensors.latencyy"\nvalues = [0.0]\n', "latencyy", r"latencyy"),
        ('key = "sensors.no_such_thing.x"\nvalues = [1.0]\n', "no_such", r"no_such_thing"),
        ('key = "sensors.latency"\nvalues = []\n', "values", r"empty"),
        ('key = "sensors.latency"\nlinspace = { start = 0.0, stop = 1.0, num = 0 }\n', "linspace", r"num"),
        ('key = "sensors.latency"\nvalues = [0.0, -0.01]\n', "values", r"latency"),
        ('key = "controller.gains.k_r"\nvalues = [10.0, -1.0]\n', "values", r"k_r"),
        ('key = "model.attachments[*].phi_deg"\nvalues = [30.0]\n', "attachments", r"not in the base"),
        ('key = "sensors.latency"\nnormal = [0.01, -1.0]\n', "normal", r"sigma"),
        ('key = "sensors.latency"\nuniform = [0.02, 0.01]\n', "uniform", r"a < b"),
        ('key = "sensors.latency"\nlog_uniform = [0.0, 0.01]\n', "log_uniform", r"0 < a < b"),
        ('key = "sensors.latency"\nlogspace = { start = 0.0, stop = 0.01, num = 3 }\n', "logspace", r"start > 0"),
        ('key = "sensors.latency"\nvalues = [0.0]\nuniform = [0.0, 1.0]\n', "[[axis]]", r"exactly one"),
    ],
)
def test_bad_study_is_located_before_any_run(tmp_path, axis, needle, message):
    text = HEAD + "samples = 2\n[[axis]]\n" + axis
    p = tmp_path / "bad.toml"
    p.write_text(text)
    logs = tmp_path / "bad-logs"
    t0 = time.perf_counter()
    with deadline(30), pytest.raises(smqt.ConfigError, match=message) as e:
        smqt.sweep(p, progress=False)
    msg = str(e.value)
    _located(msg, p, _line_of(text, needle))
    # nothing ran: keep_logs = "all" would have written a log of every finished run
    assert not logs.exists()
    assert time.perf_counter() - t0 < 10
    # the same from text (the native class raises it as an smqt error of its own)
    with pytest.raises(smqt.SmqtError, match=message):
        smqt._native.Study(text)


def test_bad_study_keys_and_metrics(tmp_path):
    for text, message in [
        (HEAD + "sample = 3\n", r"sample"),
        (HEAD + 'metrics = ["tip_rsm"]\n', r"tip_rms"),
        ('[study]\nbase = "builtin:s2qt-gsut"\n', r"s2qt-gust"),
        (HEAD + '[[axis]]\nkey = "sensors.latency"\nuniform = [0.0, 0.01]\n', r"samples"),
    ]:
        p = tmp_path / "bad.toml"
        p.write_text(text)
        with pytest.raises(smqt.ConfigError, match=message) as e:
            smqt.sweep(p, progress=False)
        assert re.search(re.escape(str(p)) + r":\d+:\d+", str(e.value)), str(e.value)


# ---------------------------------------------------------------------------------------------
# a run that fails is a row


def test_a_failing_run_is_a_row(tmp_path):
    text = """
[study]
base = "builtin:s2qt-gust"
keep_logs = "none"
metrics = ["tip_rms", "infeasible_ticks"]
[study.set]
duration = 1.0
[[axis]]
key = "plant.max_tip_error"
values = [5.0, 1e-5, 5.0]
"""
    with deadline(60):
        t = smqt.sweep(text, progress=False)
    rows = t.to_pylist()
    assert [r["outcome"] for r in rows] == ["completed", "diverged", "completed"]
    bad = rows[1]
    assert bad["pass"] is False
    assert bad["tip_rms"] is None and bad["infeasible_ticks"] is None  # no metrics: not completed
    assert "diverged" in bad["message"] and "max_tip_error" in bad["message"]
    assert bad["simulated_time"] < 1.0
    assert rows[0]["tip_rms"] == rows[2]["tip_rms"]  # the failure did not disturb the next run
    # the same run alone raises the same divergence
    d = smqt.scenario_dict("s2qt-gust")
    d["duration"] = 1.0
    d["plant"]["max_tip_error"] = 1e-5
    with pytest.raises(smqt.SimulationError, match="diverged"):
        smqt.run(d)


# ---------------------------------------------------------------------------------------------
# the shipped studies


SHIPPED = {
    "s2qt-robustness.toml": 13 * 13 * 5,
    "cone-angle-load.toml": 7 * 5 * 41,
    "model-mismatch-s2qt.toml": 2 * 13 * 7,
    "model-mismatch-s3qt.toml": 13 * 7,
    # the robust twins (issue #22): the same grids and seeds, [controller.robust] added
    "s2qt-robustness-robust.toml": 13 * 13 * 5,
    "s2qt-robustness-robust2.toml": 13 * 13 * 5,  # the second-order observer
    "cone-angle-load-robust.toml": 7 * 5 * 41,
    "model-mismatch-s2qt-robust.toml": 2 * 13 * 7,
    "model-mismatch-s3qt-robust.toml": 13 * 7,
    "model-mismatch-s2qt-robust-noise.toml": 3 * 2 * 2,
    "model-mismatch-s3qt-robust-noise.toml": 3 * 2 * 2,
}


@pytest.mark.parametrize("name, n", sorted(SHIPPED.items()))
def test_shipped_studies_parse(name, n):
    with deadline(60):
        st = smqt._native.Study(str(STUDIES / name))
    assert st.n_runs == n


@pytest.mark.parametrize("path", sorted(glob.glob(str(STUDIES / "quick" / "*.toml"))))
def test_quick_studies_run(path):
    with deadline(240):
        t = smqt.sweep(path, progress=False)
    assert t.num_rows > 0
    outcomes = set(t.column("outcome").to_pylist())
    assert outcomes <= {"completed", "diverged"}, outcomes
