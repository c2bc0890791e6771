"""`smqt.design` (issue #23): the design optimisation from Python is `smqt design --optimize`
(same result object as `--json`, same located errors), and its inner problem, the largest tip
load along a direction (`Model.max_load`), equals an independent cvxpy formulation of the SOCP
on random geometries."""

from __future__ import annotations

import json
import math
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import smqt_bin

smqt = pytest.importorskip("smqt")

ROOT = Path(__file__).resolve().parents[2]
SLICE = ROOT / "tests" / "data" / "designs" / "s3qt-slice.toml"


def small_design(tmp_path, budget=40):
    p = tmp_path / "small.toml"
    p.write_text(SLICE.read_text().replace("budget = 150", f"budget = {budget}"))
    return p


def cli_json(path):
    r = subprocess.run([smqt_bin(), "design", "--optimize", str(path), "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_optimize_is_the_cli_with_json(tmp_path):
    """The same design file, the same seed: Python's result is the CLI's `--json` object, key
    for key and number for number (the search is reproducible whatever the thread count), and
    a dict or TOML text with the file's keys gives the same result."""
    path = small_design(tmp_path)
    best = tmp_path / "best.toml"
    py = smqt.design.optimize(path, output=best)
    assert py == cli_json(path)
    assert py["quadrotors"] == 3 and py["evaluations"] >= 40  # whole CMA-ES generations
    assert py["after"]["guaranteed"] >= py["before"]["guaranteed"] > 0.0
    assert smqt.design.optimize(tomllib.loads(path.read_text())) == py
    assert smqt.design.optimize(path.read_text()) == py
    # the best design is a scenario that runs (a hover), with the optimised attachments
    r = smqt.run(str(best), duration=0.2)
    assert r.outcome == "completed", r.outcome
    written = tomllib.loads(best.read_text())["model"]["attachments"]
    assert [a["r"] for a in written] == [a["r"] for a in py["model"]["attachments"]]
    check = subprocess.run([smqt_bin(), "check", str(best)], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


def test_a_bad_design_raises_the_cli_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SLICE.read_text().replace("budget = 150", "budjet = 150"))
    with pytest.raises(smqt.ConfigError) as e:
        smqt.design.optimize(bad)
    cli = subprocess.run([smqt_bin(), "design", "--optimize", str(bad)], capture_output=True,
                         text=True)
    assert cli.returncode == 2
    assert str(e.value).startswith(f"{bad}:24:1: optimizer.budjet: unknown field"), str(e.value)
    assert cli.stderr.startswith(f"error: {e.value}"), (cli.stderr, str(e.value))
    # text and dicts are located in `<design>`; a wrong type is a TypeError
    with pytest.raises(smqt.ConfigError, match=r"^<design>:\d+:\d+: optimizer.budjet"):
        smqt.design.optimize(bad.read_text())
    with pytest.raises(TypeError):
        smqt.design.optimize(42)
    with pytest.raises(smqt.ConfigError, match="nope.toml"):
        smqt.design.optimize(tmp_path / "nope.toml")


cp = pytest.importorskip("cvxpy")
from test_py_alloc import hover, solver_name  # noqa: E402  (the allocation tests' helpers)


def reference_max_load(model, w):
    """max α s.t. BΓ − α w = hover wrench, α ≥ 0, pᵢᵀΓᵢ ≥ |Γᵢ| cos φᵢ, |Γᵢ| ≤ λ_max,i
    (R₀ = I), written from the model's geometry alone."""
    n = model.n
    r, p, phi, lmax = (model.attachment_points, model.cone_axes, model.cone_half_angles,
                       model.thrust_max)
    G = cp.Variable((n, 3))
    a = cp.Variable()
    f0, m0 = hover(model)
    mom = 0
    cons = [a >= 0]
    for i in range(n):
        S = np.array([[0, -r[i, 2], r[i, 1]], [r[i, 2], 0, -r[i, 0]], [-r[i, 1], r[i, 0], 0]])
        mom = mom + S @ G[i]
        cons += [cp.SOC(p[i] @ G[i] / math.cos(phi[i]), G[i]), cp.norm(G[i]) <= lmax[i]]
    cons += [cp.sum(G, axis=0) - a * w[:3] == f0, mom - a * w[3:] == m0]
    prob = cp.Problem(cp.Maximize(a), cons)
    kwargs = {}
    if solver_name() == "CLARABEL":
        kwargs = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)
    prob.solve(solver=solver_name(), **kwargs)
    return prob.status, (a.value if prob.status == "optimal" else None)


def random_model(rng, n):
    d = smqt.Model.preset("s3qt").to_dict()
    q = d["quadrotors"][0]
    atts = []
    for i in range(n):
        th = 2 * math.pi * i / n + rng.uniform(-0.3, 0.3)
        rad = rng.uniform(0.25, 0.6)
        tilt = rng.uniform(0.0, math.radians(35))
        az = th + rng.uniform(-0.5, 0.5)
        atts.append({"r": [rad * math.cos(th), rad * math.sin(th), rng.uniform(-0.1, 0.05)],
                     "p": [math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)],
                     "phi_deg": rng.uniform(25.0, 60.0)})
    d["attachments"] = atts
    d["quadrotors"] = [dict(q) for _ in range(n)]
    return smqt.Model.from_dict(d)


def test_max_load_equals_an_independent_cvxpy_socp_on_random_geometries():
    """Issue #23's proof of the inner problem: 2 to 6 quadrotors at random points, axes and
    half-angles, random tip-force directions (w = [e; d × e]): α from smqt (clarabel through
    smqt-core's SOCP assembly, its tolerances 1e-8) equals the cvxpy problem written here from
    the geometry (solved to 1e-9; at 1e-10 clarabel reports one of them inaccurate), to the
    issue's 1e-7 relative; measured 8.9e-10 at worst (6.3e-9 with cvxpy's default tolerances).
    Hover-infeasible geometries (5 of the 30) are None here and infeasible there."""
    rng = np.random.default_rng(23)
    checked = infeasible = 0
    for trial in range(30):
        model = random_model(rng, 2 + trial % 5)
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        w = np.concatenate([e, np.cross(model.tip, e)])
        ours = model.max_load(np.eye(3), w)
        status, ref = reference_max_load(model, w)
        if ours is None:
            assert status in ("infeasible", "infeasible_inaccurate"), (trial, status, ref)
            infeasible += 1
            continue
        assert status == "optimal", (trial, status, ours)
        assert abs(ours - ref) <= 1e-7 * max(1.0, abs(ref)), (trial, ours, ref)
        checked += 1
    assert checked >= 20, (checked, infeasible)
