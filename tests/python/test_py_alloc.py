"""smqt.allocate / smqt.Allocator against an independent formulation of the SOCP (6)-(7) in cvxpy
(solved by cvxpy's bundled CLARABEL, falling back to ECOS or SCS), on feasible wrenches built as
BΓ from random thrusts inside the cones, on hover and lateral-force wrenches, and on infeasible
ones (best effort / InfeasibleError)."""

from __future__ import annotations

import math

import numpy as np
import pytest

smqt = pytest.importorskip("smqt")
cp = pytest.importorskip("cvxpy")

METHODS = ["realtime", "clarabel"]


def solver_name():
    installed = cp.installed_solvers()
    for s in ("CLARABEL", "ECOS", "SCS"):
        if s in installed:
            return s
    pytest.skip("no SOCP solver in cvxpy")


def reference_socp(model, force, moment, thrust_limits=True):
    """min ½Σ|Γᵢ|²  s.t. ΣΓᵢ = F, Σ rᵢ×Γᵢ = M, pᵢᵀΓᵢ ≥ |Γᵢ|cos φᵢ, |Γᵢ| ≤ λ_max,i."""
    n = model.n
    r = model.attachment_points
    p = model.cone_axes
    phi = model.cone_half_angles
    lmax = model.thrust_max
    G = cp.Variable((n, 3))
    cons = [cp.sum(G, axis=0) == np.asarray(force, float)]
    mom = 0
    for i in range(n):
        S = np.array([[0, -r[i, 2], r[i, 1]], [r[i, 2], 0, -r[i, 0]], [-r[i, 1], r[i, 0], 0]])
        mom = mom + S @ G[i]
        cons.append(cp.SOC(p[i] @ G[i] / math.cos(phi[i]), G[i]) if phi[i] < math.pi / 2 - 1e-12 else p[i] @ G[i] >= 0)
        if thrust_limits:
            cons.append(cp.norm(G[i]) <= lmax[i])
    cons.append(mom == np.asarray(moment, float))
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(G)), cons)
    prob.solve(solver=solver_name())
    return prob.status, (G.value if G.value is not None else None), prob.value


def random_feasible_wrench(model, rng, scale=1.0):
    """BΓ for random Γᵢ strictly inside their cones and thrust balls."""
    g = np.zeros((model.n, 3))
    for i in range(model.n):
        p = model.cone_axes[i]
        a = np.cross(p, [1, 0, 0] if abs(p[0]) < 0.9 else [0, 1, 0])
        a /= np.linalg.norm(a)
        b = np.cross(p, a)
        ang = rng.uniform(0, 0.8 * model.cone_half_angles[i])
        az = rng.uniform(0, 2 * math.pi)
        d = math.cos(ang) * p + math.sin(ang) * (math.cos(az) * a + math.sin(az) * b)
        g[i] = d * rng.uniform(2.0, 0.8 * model.thrust_max[i]) * scale
    w = model.wrench_of(g)
    return w[:3], w[3:]


def hover(model):
    d = model.to_dict()
    mi = np.array([q["mass"] for q in d["quadrotors"]])
    r = model.attachment_points
    s = (mi[:, None] * r).sum(0)
    return np.array([0, 0, model.mass_total * model.g]), model.g * np.cross(s, [0, 0, 1])


@pytest.mark.parametrize("preset", ["s2qt-prototype", "s2qt-ideal", "s3qt"])
@pytest.mark.parametrize("method", METHODS)
def test_matches_cvxpy_on_random_feasible_wrenches(preset, method):
    model = smqt.Model.preset(preset)
    rng = np.random.default_rng(11)
    for _ in range(12):
        f, m = random_feasible_wrench(model, rng)
        a = smqt.allocate(model, f, m, method=method)
        status, gref, obj = reference_socp(model, f, m)
        assert status in ("optimal", "optimal_inaccurate")
        assert a.status == "optimal", (f, m, a)
        assert a.gammas.shape == (model.n, 3) and a.gammas.dtype == np.float64
        assert a.residual.shape == (6,)
        assert np.abs(a.residual).max() < 1e-6
        assert a.objective == pytest.approx(obj, rel=1e-5, abs=1e-6)
        assert np.allclose(a.gammas, gref, atol=2e-4 * max(1.0, np.abs(gref).max()))
        # every thrust inside its cone (eq. 1) and ball
        for i in range(model.n):
            gi = a.gammas[i]
            assert model.cone_axes[i] @ gi >= np.linalg.norm(gi) * math.cos(model.cone_half_angles[i]) - 1e-7
            assert np.linalg.norm(gi) <= model.thrust_max[i] + 1e-7


def test_closed_form_matches_cvxpy_for_s2qt():
    model = smqt.Model.preset("s2qt-prototype")
    rng = np.random.default_rng(5)
    for _ in range(12):
        f, m = random_feasible_wrench(model, rng)
        a = smqt.allocate(model, f, m, method="closed-form")
        status, gref, obj = reference_socp(model, f, m)
        assert a.status == "optimal", a
        assert a.iterations == 0
        assert np.allclose(a.gammas, gref, atol=2e-4 * max(1.0, np.abs(gref).max()))
    with pytest.raises(smqt.ConfigError, match="N = 2"):
        smqt.allocate(smqt.Model.preset("s3qt"), [0, 0, 20], [0, 0, 0], method="closed-form")


@pytest.mark.parametrize("method", METHODS)
def test_hover_and_lateral_force(method):
    model = smqt.Model.preset("s3qt")
    f, m = hover(model)
    a = smqt.allocate(model, f, m, method=method)
    assert a.status == "optimal" and a.feasible
    assert np.allclose(model.wrench_of(a.gammas), np.concatenate([f, m]), atol=1e-7)
    assert a.thrusts.shape == (3,)
    # a lateral force on top of the hover (within the cones)
    f2 = f + np.array([6.0, -3.0, 0.0])
    a2 = smqt.allocate(model, f2, m, method=method)
    s, gref, obj = reference_socp(model, f2, m)
    assert a2.status == "optimal"
    assert a2.objective == pytest.approx(obj, rel=1e-5)


@pytest.mark.parametrize("method", METHODS + ["closed-form"])
def test_infeasible_wrench_is_best_effort_and_strict_raises(method):
    model = smqt.Model.preset("s2qt-prototype")
    f, m = hover(model)
    m = m + np.array([2.0, 0.0, 0.0])  # a moment about the joint line: not producible (Prop. 1)
    s, gref, obj = reference_socp(model, f, m)
    assert s in ("infeasible", "infeasible_inaccurate")
    a = smqt.allocate(model, f, m, method=method)
    assert a.status == "best_effort"
    assert not a.feasible
    assert np.abs(a.residual).max() > 0.1
    for i in range(model.n):  # the answer still respects every cone
        gi = a.gammas[i]
        assert model.cone_axes[i] @ gi >= np.linalg.norm(gi) * math.cos(model.cone_half_angles[i]) - 1e-7
    with pytest.raises(smqt.InfeasibleError, match="cannot be produced"):
        smqt.allocate(model, f, m, method=method, strict=True)


@pytest.mark.parametrize("method", METHODS)
def test_thrust_max_override(method):
    model = smqt.Model.preset("s3qt")
    f, m = hover(model)
    lam = smqt.allocate(model, f, m, method=method).thrusts
    # a limit below the hover thrust makes the hover infeasible
    tight = smqt.allocate(model, f, m, method=method, thrust_max=0.5 * lam.min())
    assert tight.status == "best_effort"
    assert np.all(tight.thrusts <= 0.5 * lam.min() + 1e-7)
    free = smqt.allocate(model, f * 5, m * 5, method=method, thrust_max=np.inf)
    assert free.status == "optimal"
    per = smqt.allocate(model, f, m, method=method, thrust_max=[30.0, 30.0, 30.0])
    assert per.status == "optimal"
    with pytest.raises(smqt.ConfigError, match="thrust_max"):
        smqt.allocate(model, f, m, thrust_max=-1.0)
    with pytest.raises(smqt.InputError, match="thrust_max"):
        smqt.allocate(model, f, m, thrust_max=[1.0, 2.0])


def test_weights_and_stateless_repeatability():
    model = smqt.Model.preset("s3qt")
    f, m = hover(model)
    a = smqt.allocate(model, f + [3, 0, 0], m, weights=[1.0, 2.0, 3.0])
    assert a.status == "optimal"
    b = smqt.allocate(model, f + [3, 0, 0], m, weights=[1.0, 2.0, 3.0])
    assert np.array_equal(a.gammas, b.gammas) and a.iterations == b.iterations
    with pytest.raises(smqt.ConfigError, match="weights"):
        smqt.allocate(model, f, m, weights=[1.0, 0.0, 1.0])


def test_allocator_warm_start():
    model = smqt.Model.preset("s3qt")
    f, m = hover(model)
    alloc = smqt.Allocator(model, method="realtime")
    assert alloc.n == 3 and alloc.method == "realtime"
    first = alloc.allocate(f + [4, 0, 0], m)
    second = alloc.allocate(f + [4.01, 0, 0], m)
    assert first.status == second.status == "optimal"
    assert second.iterations <= first.iterations
    alloc.reset()
    assert "Allocator" in repr(alloc)
    assert "AllocationResult" in repr(first)
    with pytest.raises(smqt.InfeasibleError):
        alloc.allocate(f * 100, m, strict=True)


def test_bad_inputs_raise_clear_errors():
    model = smqt.Model.preset("s3qt")
    with pytest.raises(smqt.InputError, match=r"force: expected shape \(3,\)"):
        smqt.allocate(model, [0, 0], [0, 0, 0])
    with pytest.raises(smqt.InputError, match="moment.*finite"):
        smqt.allocate(model, [0, 0, 1], [np.nan, 0, 0])
    with pytest.raises(smqt.InputError, match="force"):
        smqt.allocate(model, "up", [0, 0, 0])
    with pytest.raises(smqt.InputError, match="model: expected smqt.Model"):
        smqt.allocate("s3qt", [0, 0, 1], [0, 0, 0])
    with pytest.raises(smqt.ConfigError, match="unknown allocator"):
        smqt.allocate(model, [0, 0, 1], [0, 0, 0], method="lp")
    with pytest.raises(smqt.InputError):
        smqt.Allocator(model).allocate([0, 0, 1], [0, 0, np.inf])
