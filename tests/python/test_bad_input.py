"""Issue #11 items 2-6 through Python: every bad scenario of tests/data/bad is refused by
`smqt.run`, `smqt.Simulation` and (for a model section) `smqt.Model.from_dict` with a ConfigError
whose message is the CLI's: `smqt check FILE` prints `error: FILE:LINE:COL: FIELD: REASON`, the
source line and a hint (exit code 2), and a scenario file's ConfigError is that text exactly.
Item 4: tests/data/bad/all-infeasible.toml (rotors of 1 N) used to run with the outcome "every
allocation was infeasible"; since issue #24's `check = run` it is refused before the run, at
`model`, with the tool's thrust/weight, by the CLI and by Python alike (the outcome's words are
tested in Rust, `scenario_bad_input.rs`, and on a log in `log_summary.rs`).

The CLI is `$SMQT_BIN`, else the newest target*/{release,debug}/smqt (conftest.smqt_bin)."""

from __future__ import annotations

import json
import re
import subprocess
import tomllib
from pathlib import Path

import pytest

from conftest import smqt_bin

smqt = pytest.importorskip("smqt")

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "data" / "bad"

# file -> (field the CLI names, words of the reason); one per class of issue #11 items 2-6
CASES = {
    "duration-tiny": ("duration", "shorter than one control period"),
    "duration-huge": ("duration", "longer than max_duration"),
    "collinear-s3qt": ("model.attachments", "under-actuated"),
    "tool-mass-1e308": ("model.tool.mass", "too large"),
    "initial-out-of-bounds": ("initial.tip_offset", "beyond plant.max_tip_error"),
    "gain-1e308": ("controller.gains.k_e", "too large"),
    "latency-longer-than-run": ("sensors.latency", "never see a measurement"),
    "inertia-triangle": ("model.tool.inertia", "triangle inequality"),
    "inertia-1e308": ("model.tool.inertia", "too large"),
    "quadrotor-arm-length-zero": ("model.quadrotor.arm_length", "got 0"),
    "quadrotor-mass-zero": ("model.quadrotor.mass", "got 0"),
    "quadrotor-mass-nan": ("model.quadrotor.mass", "must be finite"),
    "quadrotor-thrust-max-negative": ("model.quadrotor.rotor_thrust_max", "got -1"),
    "quadrotor-thrust-max-inf": ("model.quadrotor.rotor_thrust_max", "must be finite"),
    "quadrotor-inertia-inf": ("model.quadrotor.inertia", "must be finite"),
    "quadrotor-motor-time-constant-zero": ("model.quadrotor.motor_time_constant", "got 0"),
    "quadrotor-thrust-coefficient-zero": ("model.quadrotor.rotor_thrust_coefficient", "got 0"),
    "all-infeasible": ("model", "the tool cannot hover"),
}
# TOML-level errors (the toml crate's message; the CLI adds the key path and a hint)
PARSE_CASES = {
    "tip-wrong-length": ("reference.tip", "invalid length 2, expected an array of length 3"),
    "typo-phi": ("model.attachments[0].phi", "unknown field `phi`, expected one of `r`, `p`, `phi_deg`"),
}
# classes whose model section alone is invalid (Model.from_dict applies)
# (the collinear model is a valid model: it is the s3qt controller that it cannot serve)
MODEL_CASES = [k for k, (field, _) in CASES.items() if field.startswith("model.") and k != "collinear-s3qt"]

LOCATED = re.compile(r"^error: (?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+): (?P<field>[^:]+): (?P<reason>.*)$")
FROM_DEFAULT = " (the value comes from a default or the preset)"


def cli_check(name):
    """(exit code, field, reason) of `smqt check` on tests/data/bad/NAME.toml."""
    exe = smqt_bin()
    p = subprocess.run([exe, "check", str(BAD / f"{name}.toml")], capture_output=True, text=True)
    first = p.stderr.splitlines()[0] if p.stderr else ""
    m = LOCATED.match(first)
    assert m, f"not a located error: {p.stderr!r}"
    return p.returncode, m["field"], m["reason"].removesuffix(FROM_DEFAULT), int(m["line"])


@pytest.mark.parametrize("name", sorted(CASES))
def test_cli_refuses_at_the_field(name):
    code, field, reason, _ = cli_check(name)
    assert code == 2
    assert field == CASES[name][0]
    assert CASES[name][1] in reason
    assert "comes from a default" not in reason


@pytest.mark.parametrize("name", sorted(CASES))
def test_run_and_simulation_raise_the_cli_message(name):
    _, field, reason, _ = cli_check(name)
    expected = f"{field}: {reason}"
    path = BAD / f"{name}.toml"
    with pytest.raises(smqt.ConfigError) as e:
        smqt.run(str(path))
    assert expected in str(e.value)
    with pytest.raises(smqt.ConfigError) as e:
        smqt.Simulation(str(path))
    assert expected in str(e.value)
    # the same scenario as a dict: the same field and reason (a NaN or inf is refused by the
    # dict conversion already, at the same field: "must be finite (got nan)")
    d = tomllib.loads(path.read_text())
    with pytest.raises(smqt.ConfigError) as e:
        smqt.run(d)
    assert same_or_non_finite(str(e.value), field, reason, CASES[name][1])


def same_or_non_finite(text, field, reason, words):
    if f"{field}: {reason}" in text:
        return True
    # the dict conversion names the element of a vector: `model.quadrotor.inertia[0]`
    return re.search(re.escape(field) + r"(\[\d+\])*: must be finite \(got ", text) is not None and words in text


@pytest.mark.parametrize("name", MODEL_CASES)
def test_model_from_dict_raises_the_cli_message(name):
    _, field, reason, _ = cli_check(name)
    model = tomllib.loads((BAD / f"{name}.toml").read_text())["model"]
    with pytest.raises(smqt.ConfigError) as e:
        smqt.Model.from_dict(model)
    assert same_or_non_finite(str(e.value), field, reason, CASES[name][1]), str(e.value)


@pytest.mark.parametrize("name", sorted(PARSE_CASES))
def test_parse_errors_name_the_key_and_the_same_reason(name):
    code, field, reason, line = cli_check(name)
    assert code == 2
    assert field == PARSE_CASES[name][0]
    assert reason == PARSE_CASES[name][1]
    path = BAD / f"{name}.toml"
    for call in (smqt.run, smqt.Simulation):
        with pytest.raises(smqt.ConfigError) as e:
            call(str(path))
        text = str(e.value)
        assert reason in text, text
        # located as the CLI locates it (the library's Scenario::from_toml_source): FILE:LINE:COL
        assert text.startswith(f"{path}:{line}:"), text


def cli_check_stderr(name):
    """The whole stderr of `smqt check` on tests/data/bad/NAME.toml, without `error: `."""
    exe = smqt_bin()
    path = BAD / f"{name}.toml"
    p = subprocess.run([exe, "check", str(path)], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    return p.stderr.removeprefix("error: ").rstrip("\n")


@pytest.mark.parametrize("name", sorted(CASES) + sorted(PARSE_CASES))
def test_python_message_is_the_cli_message(name):
    """The ConfigError of a scenario file says exactly what `smqt check` prints after `error: `:
    location, key path, reason, the source line with its caret and the hint (issue #11: a
    wrong-length `tip` was placed at the `[reference]` header and `phi` had no hint in Python)."""
    cli = cli_check_stderr(name)
    path = BAD / f"{name}.toml"
    for call in (smqt.run, smqt.Simulation):
        with pytest.raises(smqt.ConfigError) as e:
            call(str(path))
        assert str(e.value) == cli, f"python:\n{e.value}\ncli:\n{cli}"


def test_python_locates_a_wrong_length_tip_at_its_key():
    path = BAD / "tip-wrong-length.toml"
    with pytest.raises(smqt.ConfigError) as e:
        smqt.run(str(path))
    assert str(e.value).startswith(
        f"{path}:9:7: reference.tip: invalid length 2, expected an array of length 3"
    ), str(e.value)


def test_python_offers_phi_deg_for_phi():
    with pytest.raises(smqt.ConfigError) as e:
        smqt.run(str(BAD / "typo-phi.toml"))
    assert "did you mean `phi_deg`?" in str(e.value), str(e.value)


def test_all_infeasible_is_refused_with_its_thrust_to_weight():
    """Issue #11 item 4 under issue #24's `check = run`: rotors of at most 1 N cannot carry the
    tool, so the run is refused before it starts, with the figures: 2 x 4 x 1 N = 8 N of thrust
    against the weight of the preset's 1.54 kg at 9.81 m/s² (15.107 N), thrust/weight 0.53."""
    with pytest.raises(smqt.ConfigError) as e:
        smqt.run(str(BAD / "all-infeasible.toml"))
    text = str(e.value)
    assert "sum to 8 N" in text or "sum to 8.000 N" in text, text
    assert "thrust/weight 0.53 < 1" in text, text


def test_typo_phi_is_offered_phi_deg():
    exe = smqt_bin()
    p = subprocess.run([exe, "check", str(BAD / "typo-phi.toml")], capture_output=True, text=True)
    assert "did you mean `phi_deg`?" in p.stderr, p.stderr


def test_long_run_override():
    """`max_duration` is the documented override of the one-hour bound (nothing is run here:
    Simulation only builds the loop): the same dict without it is refused, with it the loop is
    built for the whole 1e9 s and starts at t = 0."""
    d = tomllib.loads((BAD / "duration-huge.toml").read_text())
    with pytest.raises(smqt.ConfigError, match="longer than max_duration = 3600 s"):
        smqt.Simulation(d)
    d["max_duration"] = 1e9
    sim = smqt.Simulation(d)
    assert sim.duration == 1e9
    assert sim.t == 0.0
    assert sim.n == 3  # preset s3qt
    assert sim.dt > 0.0 and sim.duration / sim.dt > 1e9


def test_paths_names_and_values_are_shown_escaped(tmp_path):
    """Issue #24's trial: `check`'s "ok:" line, `run`'s log row, an unknown built-in and a
    scenario `name` printed an escape sequence, a newline or U+202E raw (able to recolour,
    clear or forge the terminal's lines); each is escaped as every path already was."""
    odd = "x\x1b[31m\ny\u202e"
    src = (ROOT / "scenarios" / "s2qt-rectangle.toml").read_text()
    scen = tmp_path / f"{odd}.toml"
    scen.write_text(src.replace('name = "s2qt-rectangle"', 'name = "n\\u001b[2J\\u202e"', 1))
    exe = smqt_bin()
    runs = [
        [exe, "check", str(scen)],
        [exe, "run", str(scen), "--duration", "0.05", "-o", str(tmp_path / f"{odd}.mcap")],
        [exe, "run", "--builtin", odd, "--no-log"],
    ]
    for argv in runs:
        p = subprocess.run(argv, capture_output=True, text=True, timeout=120)
        out = p.stdout + p.stderr
        assert "\x1b" not in out and "\u202e" not in out and "\ny" not in out, (argv, out)
        assert "\\u{1b}" in out, (argv, out)


def test_design_output_needs_optimize():
    """`smqt design MODEL -o FILE` ignored `-o` and exited 0 (clap's `requires` is not enforced
    beside the other options' conflicts): refused, exit 2, naming the model."""
    p = subprocess.run([smqt_bin(), "design", "--preset", "s3qt", "-o", "x.toml"],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "--optimize" in p.stderr and "s3qt" in p.stderr, p.stderr
