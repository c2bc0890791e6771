"""smqt.run and smqt.Simulation: arrays and metrics of a closed-loop run, the same metrics as the
CLI (`smqt run --builtin NAME --json`) on the same scenario, MCAP logs via `log=`, the GIL
released during a run, scenario dicts and errors; and the installed package is the wheel."""

from __future__ import annotations

import glob
import json
import math
import os
import subprocess
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

smqt = pytest.importorskip("smqt")

ROOT = Path(__file__).resolve().parents[2]
SHORT = 2.0  # s of simulated time per test run


def smqt_bin():
    env = os.environ.get("SMQT_BIN")
    if env and os.access(env, os.X_OK):
        return env
    found = [
        p
        for pattern in ("target/release/smqt", "target/debug/smqt", "target*/release/smqt", "target*/debug/smqt")
        for p in glob.glob(str(ROOT / pattern))
        if os.access(p, os.X_OK)
    ]
    if not found:
        return None
    exe = max(found, key=os.path.getmtime)
    # a binary older than the simulator's sources would compare two different simulators
    newest_src = max(os.path.getmtime(p) for p in glob.glob(str(ROOT / "crates" / "smqt-*" / "src" / "**" / "*.rs"), recursive=True))
    return exe if os.path.getmtime(exe) >= newest_src else None


@pytest.fixture(scope="module")
def rect():
    return smqt.run("s2qt-rectangle", duration=SHORT)


def test_builtins_listed():
    names = smqt.scenarios()
    assert "s2qt-rectangle" in names and "s3qt-pose" in names


def test_run_arrays(rect):
    k = len(rect)
    assert k > 10
    n = 2
    shapes = {
        "t": (k,),
        "tool_position": (k, 3),
        "tool_quaternion": (k, 4),
        "tip_position": (k, 3),
        "tip_reference": (k, 3),
        "tip_error": (k, 3),
        "gammas": (k, n, 3),
        "swing": (k, n),
        "cone_margin": (k, n),
        "thrust": (k, n),
        "rotor_thrusts": (k, n, 4),
        "wrench_desired": (k, 6),
        "quad_quaternion": (k, n, 4),
    }
    for name, shape in shapes.items():
        a = rect[name]
        assert a.shape == shape, name
        assert a.dtype == np.float64, name
        assert np.all(np.isfinite(a)), name
    assert np.all(np.diff(rect.t) > 0)
    assert np.allclose(np.linalg.norm(rect.tool_quaternion, axis=1), 1.0)
    assert np.allclose(rect.tip_error, rect.tip_position - rect.tip_reference, atol=1e-9)
    assert rect.alloc_status.shape == (k,)
    assert rect.outcome == "completed"
    assert rect.simulated_time == pytest.approx(SHORT)
    assert rect.n == 2 and rect.name == "s2qt-rectangle"
    m = rect.metrics
    assert {"tip_rms", "tip_max", "swing_max", "cone_margin_min"} <= set(m)
    assert m["tip_rms"] == pytest.approx(np.sqrt(np.mean(rect.tip_error_norm**2)), rel=1e-6)
    assert m["tip_max"] == pytest.approx(rect.tip_error_norm.max(), rel=1e-9)
    assert "RunResult" in repr(rect)


def test_run_is_deterministic(rect):
    again = smqt.run("s2qt-rectangle", duration=SHORT)
    assert np.array_equal(again.tip_position, rect.tip_position)
    assert np.array_equal(again.gammas, rect.gammas)


IGNORED = {"real_time_factor", "wall_time", "solve_p50_ns", "solve_p99_ns", "solve_max_ns",
           "solve_mean_ns", "solve_time_p50_us", "solve_time_p99_us"}


def numeric_items(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from numeric_items(v, prefix + k + ".")
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            yield prefix + k, float(v)


@pytest.mark.parametrize("name", ["s2qt-rectangle", "s3qt-pose"])
def test_same_metrics_as_the_cli(name):
    exe = smqt_bin()
    if exe is None:
        pytest.skip("no up-to-date smqt CLI (set SMQT_BIN or cargo build --release -p smqt-cli)")
    proc = subprocess.run(
        [exe, "run", "--builtin", name, "--no-log", "--json", "--quiet", "--duration", str(SHORT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    # the seeded run's verdict on its first 2 s: the rectangle's criteria (from t = 0) pass;
    # s3qt-pose's apply from t = 22 s, so no frame is evaluated and they fail (1)
    want = {"s2qt-rectangle": 0, "s3qt-pose": 1}[name]
    assert proc.returncode == want, f"smqt run exited {proc.returncode}: {proc.stderr}"
    cli = json.loads(proc.stdout)
    py = smqt.run(name, duration=SHORT)
    ours = dict(numeric_items(py.summary))
    theirs = dict(numeric_items(cli))
    shared = [k for k in ours if k in theirs and k.split(".")[-1] not in IGNORED]
    assert len(shared) >= 10, f"too few shared metrics: {sorted(theirs)}"
    for k in shared:
        assert ours[k] == pytest.approx(theirs[k], rel=1e-9, abs=1e-12), k


def test_log_writes_an_mcap(tmp_path):
    path = tmp_path / "run.mcap"
    r = smqt.run("s3qt-pose", log=path, duration=0.5)
    assert r.log == str(path)
    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    reader = pytest.importorskip("mcap.reader")
    with open(path, "rb") as f:
        summary = reader.make_reader(f).get_summary()
    topics = {c.topic for c in summary.channels.values()}
    assert "/tool/pose" in topics
    with pytest.raises(smqt.SimulationError, match="cannot write"):
        smqt.run("s3qt-pose", log=tmp_path / "no" / "such" / "dir.mcap", duration=0.1)


def test_gil_is_released_during_a_run():
    ticks = []
    stop = threading.Event()

    def counter():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.002)

    th = threading.Thread(target=counter)
    th.start()
    t0 = time.perf_counter()
    # long enough to take ≥ 0.05 s even several times faster than today's ~0.3 s
    smqt.run("s3qt-pose", duration=40.0)
    elapsed = time.perf_counter() - t0
    stop.set()
    th.join()
    during = [t for t in ticks if t0 < t < t0 + elapsed]
    assert elapsed > 0.05
    # the other thread kept running while the simulation ran
    assert len(during) > 0.3 * elapsed / 0.002 * 0.5


def test_scenario_dict_round_trip_and_overrides():
    d = smqt.scenario_dict("s2qt-rectangle")
    assert d["name"] == "s2qt-rectangle" and "model" in d and "reference" in d
    d["duration"] = 0.3
    d["engine"] = "reduced"
    r = smqt.run(d)
    assert r.simulated_time == pytest.approx(0.3)
    text = smqt.scenario_toml("s2qt-rectangle")
    assert "duration" in text


def test_scenario_file(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text(smqt.scenario_toml("s3qt-pose"))
    r = smqt.run(p, duration=0.2)
    assert r.n == 3 and len(r) > 0
    r2 = smqt.run(str(p), duration=0.2)
    assert np.array_equal(r.tip_position, r2.tip_position)


def test_scenario_errors():
    with pytest.raises(smqt.ConfigError, match="not a built-in"):
        smqt.run("no-such-scenario")
    d = smqt.scenario_dict("s3qt-pose")
    d["durration"] = 1.0
    with pytest.raises(smqt.ConfigError, match="durration"):
        smqt.run(d)
    d = smqt.scenario_dict("s3qt-pose")
    d["rates"]["physics"] = -5.0
    with pytest.raises(smqt.ConfigError, match="rates.physics"):
        smqt.run(d)
    with pytest.raises(smqt.ConfigError):
        smqt.run("s3qt-pose", duration=-1.0)
    with pytest.raises(smqt.InputError):
        smqt.run(42)


# Arrays that are wall-clock measurements, not functions of the scenario.
WALL_CLOCK = {"solve_time"}
SOLVE_METRICS = {"solve_p50_ns", "solve_p99_ns", "solve_max_ns", "real_time_factor"}


def assert_same_frames(stepped, ran, label):
    """Every recorded array of two results is equal bit for bit (wall-clock times excepted)."""
    a, b = stepped.signals, ran.signals
    keys = sorted(set(a) - WALL_CLOCK)
    assert len(keys) > 30 and set(keys) <= set(b), (sorted(a), sorted(b))
    for k in keys:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.shape == y.shape, (label, k)
        assert x.dtype == y.dtype, (label, k)
        if x.dtype.kind == "f":
            assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), (label, k)
        else:
            assert np.array_equal(x, y), (label, k)
    for k, v in ran.metrics.items():
        if k not in SOLVE_METRICS:
            assert stepped.metrics[k] == v or (v != v and stepped.metrics[k] != stepped.metrics[k]), (label, k)
    assert len(stepped) == len(ran) > 0


STEP_DURATION = 0.5  # s of every built-in, stepped and run


@pytest.mark.parametrize("name", smqt.scenarios())
def test_simulation_builtin_controller_matches_run(name):
    """smqt.Simulation with the scenario's own controller is smqt.run, frame for frame."""
    sim = smqt.Simulation(name, duration=STEP_DURATION)
    assert sim.t == 0.0
    assert np.array_equal(sim.gammas, np.zeros((sim.n, 3)))
    sim.run()
    res = sim.result()
    ref = smqt.run(name, duration=STEP_DURATION)
    assert sim.n == ref.n
    assert sim.t == pytest.approx(ref.simulated_time, abs=1e-12)
    assert len(ref) == round(STEP_DURATION / sim.dt)
    assert_same_frames(res, ref, name)
    # stepping one tick at a time is the same as run()
    one = smqt.Simulation(name, duration=0.1)
    while one.t < 0.1 - 0.5 * one.dt:
        one.step()
    assert_same_frames(one.result(), smqt.run(name, duration=0.1), name + " by step()")


def weak_rotors(d):
    # the true tool 20 times the controller's model: too heavy for the rotors (a model that
    # cannot hover is refused before the run)
    d["mismatch"] = {"tool_mass_scale": 20.0}
    return d


def tight_tilt(d):
    d["plant"]["max_tilt_deg"] = 1.0  # the gust tilts the tool by about 1.9 deg near t = 4.3 s
    return d


@pytest.mark.parametrize(
    "name, edit, bound",
    [
        ("s2qt-rectangle", weak_rotors, "plant.max_tip_error = "),
        ("s3qt-gust", tight_tilt, "plant.max_tilt_deg = 1 deg"),
    ],
)
def test_simulation_and_run_stop_at_the_same_divergence(name, edit, bound):
    """The divergence bounds stop smqt.run and smqt.Simulation at the same time, same message."""
    d = edit(smqt.scenario_dict(name))
    d["duration"] = 5.0
    with pytest.raises(smqt.SimulationError) as ran:
        smqt.run(d)
    sim = smqt.Simulation(d)
    with pytest.raises(smqt.SimulationError) as stepped:
        sim.run()
    assert str(stepped.value) == str(ran.value)
    assert "diverged at t = " in str(ran.value) and bound in str(ran.value)
    t_stop = float(str(ran.value).split("t = ")[1].split(" s")[0])
    assert t_stop < 5.0
    res = sim.result()
    assert len(res) > 0 and res.t[-1] < t_stop
    # the loop stays stopped
    with pytest.raises(smqt.SimulationError, match="stopped"):
        sim.step()


def test_simulation_with_a_python_controller():
    sim = smqt.Simulation("s3qt-pose", duration=1.0)
    model = sim.model
    ctl = smqt.S3qtController(model)
    alloc = smqt.Allocator(model)
    while sim.t < 1.0 - 1e-9:
        w, _ = ctl.update(sim.state, sim.reference(), tip_force=None)
        if int(round(sim.t / sim.dt)) % 2:
            sim.step(wrench=w)
        else:
            sim.step(gammas=alloc.allocate(w[:3], w[3:]).gammas)
    res = sim.result()
    assert res.gammas.shape == (len(res), 3, 3)
    assert res.metrics["tip_max"] < 0.5
    assert isinstance(sim.true_state, smqt.ToolState)
    assert sim.tip_force_measured.shape == (3,)
    with pytest.raises(smqt.InputError, match="not both"):
        sim.step(wrench=np.zeros(6), gammas=np.zeros((3, 3)))
    with pytest.raises(smqt.InputError, match="gammas"):
        sim.step(gammas=np.zeros((2, 3)))
    with pytest.raises(smqt.InputError, match="wrench"):
        sim.step(wrench=[np.nan] * 6)


def test_installed_from_the_wheel():
    """The package under test is the compiled wheel (abi3), with its stubs and py.typed."""
    pkg = Path(smqt.__file__).parent
    native = list(pkg.glob("_native*.so")) + list(pkg.glob("_native*.pyd"))
    assert native, list(pkg.iterdir())
    assert any("abi3" in p.name for p in native) or os.name == "nt"
    assert (pkg / "py.typed").exists() and (pkg / "_native.pyi").exists()
    wheels = sorted(glob.glob(str(ROOT / "target" / "wheels" / "smqt-*.whl")))
    if not wheels:
        pytest.skip("no wheel in target/wheels (run scripts/test.sh)")
    with zipfile.ZipFile(wheels[-1]) as z:
        names = z.namelist()
        assert "smqt/__init__.py" in names and "smqt/py.typed" in names
        assert "smqt/_native.pyi" in names
        meta = [n for n in names if n.endswith("METADATA")][0]
        text = z.read(meta).decode()
        assert "Name: smqt" in text and "Requires-Python: >=3.10" in text
