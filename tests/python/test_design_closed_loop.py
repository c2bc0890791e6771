"""The closed-loop check of the design optimiser (issue #23; studies/design_held.py): the shipped
studies are what their generator writes, and, in closed loop, the optimised three-quadrotor design
holds a tip load just below its static capability and does not hold one just above it.

The reference is smqt-core's capability SOCP (``smqt.Model.max_load``, itself checked against an
independent cvxpy formulation in test_py_design.py): along a direction where the allocation's
thrust limits or cones are what stops the closed loop (docs/STUDIES.md, "Design optimiser, closed
loop": the first load not held there is 0.98-0.99 × the static capability sₖ, the allocation
saturated), 0.9 sₖ and 0.95 sₖ must be held (no saturated allocation, tip within 5 cm) and 1.03 sₖ
must saturate the allocation or diverge. The margins (10 % and 5 % below, 3 % above) are wider
than the closed loop's measured 1-2 % shortfall along these two directions (held 0.984 and
0.985 sₖ, first not held 0.993 and 0.997 sₖ in the shipped study, with its 50-ms tip-force filter
and 2-N least axial thrust). Six runs of the CLI
(``$SMQT_BIN``), two workers: about 5 s.
"""

from __future__ import annotations

import filecmp
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import smqt_bin

smqt = pytest.importorskip("smqt")
pq = pytest.importorskip("pyarrow.parquet")

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "studies"


def _design_held():
    spec = importlib.util.spec_from_file_location("design_held", STUDIES / "design_held.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["design_held"] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


DH = _design_held()
OPT3 = next(d for d in DH.DESIGNS if d.name == "design-s3qt-opt3-load")


def test_the_shipped_studies_are_their_generator_output(tmp_path):
    # regenerating (which recomputes every guaranteed force against the recorded one) writes the
    # committed files byte for byte: their loads are the static capabilities of today's model
    assert DH.generate(tmp_path) == 0
    for d in DH.DESIGNS:
        name = f"{d.name}.toml"
        assert filecmp.cmp(tmp_path / name, STUDIES / name, shallow=False), name
        if hasattr(smqt._native, "Study"):
            n = smqt._native.Study(str(STUDIES / name)).n_runs
            v = DH.icosahedron()
            m = DH.model(d)
            assert n == sum(len(DH.magnitudes(DH.static_load(m, e), d.step)) for e in v)


def test_the_icosahedron_is_evenly_spread():
    v = DH.icosahedron()
    assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-15)
    # every vertex: five nearest neighbours at arccos(1/√5) = 63.43°, its antipode, none closer
    c = v @ v.T
    np.fill_diagonal(c, 0.0)
    near = np.sort(c, axis=1)[:, -5:]
    assert np.allclose(near, 1.0 / np.sqrt(5.0), atol=1e-12)
    assert np.allclose(c.min(axis=1), -1.0, atol=1e-12)


STUDY = """
[study]
name = "design-closed-loop-ci"
base = "{base}"
seed = 23
metrics = ["tip_max", "infeasible_ticks", "tool_tilt_max"]
keep_logs = "none"

[study.pass]
max_tip_error = 0.05
max_infeasible_ticks = 0

[[axis]]
key = "disturbances.tip_force[0].force"
values = [{values}]
"""
# icosahedron vertices 5 (+0.851, 0, -0.526) and 11 (+0.851, 0, +0.526): loads forward and
# up / forward and down, where the allocation saturates near the static capability
DIRECTIONS = (5, 11)
FRACTIONS = (0.9, 0.95, 1.03)


def test_opt3_holds_its_static_capability_in_closed_loop(tmp_path):
    m = DH.model(OPT3)
    v = DH.icosahedron()
    cases = [(k, f, DH.static_load(m, v[k])) for k in DIRECTIONS for f in FRACTIONS]
    vectors = ", ".join(
        "[" + ", ".join(f"{x:.9f}" for x in f * s * v[k]) + "]" for k, f, s in cases
    )
    study = tmp_path / "study.toml"
    base = (STUDIES / "scenarios" / f"{OPT3.name}.toml").as_posix()
    study.write_text(STUDY.format(base=base, values=vectors))
    out = tmp_path / "out.parquet"
    p = subprocess.run(
        [smqt_bin(), "sweep", str(study), "-o", str(out), "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode in (0, 1), p.stderr  # 1: some runs failed their criteria (expected)
    rows = pq.read_table(out).to_pylist()
    assert len(rows) == len(cases)
    for (k, f, s), r in zip(cases, rows):
        what = f"direction {k}, {f} x {s:.2f} N: {r['outcome']} {r['message']}"
        if f < 1.0:
            assert r["pass"] and r["infeasible_ticks"] == 0 and r["tip_max"] < 0.05, what
        else:
            assert not r["pass"], what
            assert r["outcome"] == "diverged" or r["infeasible_ticks"] > 0, what
