"""N = 5, 7 and 8 quadrotors through the Python bindings: Model.from_dict / from_toml, the
actuation and force closure, smqt.allocate and smqt.Allocator against an independent cvxpy
formulation of the SOCP (6)-(7) (the helpers of test_py_alloc.py), S3qtController, and smqt.run on
both plants under a tip-error bound from the linearised closed loop (as crates/smqt-cli/tests/sizes.rs).

The scenario files are tests/data/sizes/*.toml: Hummingbirds on a circle or an ellipse around the
tool, cones tilted 30° outwards with φ = 65°, a 2-s hold from an offset start."""

from __future__ import annotations

import copy
import math
import pathlib
import tomllib

import numpy as np
import pytest

smqt = pytest.importorskip("smqt")

from test_py_alloc import hover, random_feasible_wrench, reference_socp  # noqa: E402

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "sizes"
FILES = [("n5-ring", 5), ("n7-ellipse", 7), ("n8-ring", 8)]

AFTER = 1.5  # s: the tip error is checked from here on
LAG_FACTOR = 1.5  # allowance for what the linearisation leaves out (attitude loops, motors, latency)
NOISE_FLOOR_SIGMAS = 4.0  # standard deviations of |position noise|


def scenario(name):
    with open(DATA / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def model_of(name):
    return smqt.Model.from_dict(scenario(name)["model"])


@pytest.mark.parametrize("name,n", FILES)
def test_model_from_dict_and_toml(name, n):
    sc = scenario(name)
    m = smqt.Model.from_dict(sc["model"])
    assert m.n == n
    assert smqt.Model.from_toml(DATA / f"{name}.toml") == m
    assert smqt.Model.from_dict(m.to_dict()) == m
    # the file's numbers, independently of the bindings
    r = np.array([a["r"] for a in sc["model"]["attachments"]])
    assert np.array_equal(m.attachment_points, r)
    p = np.array([a["p"] for a in sc["model"]["attachments"]])
    assert np.allclose(m.cone_axes, p / np.linalg.norm(p, axis=1)[:, None], atol=1e-12)
    assert m.mass_total == pytest.approx(sc["model"]["tool"]["mass"] + 0.6 * n, rel=1e-12)
    assert m.input_matrix().shape == (6, 3 * n)
    assert np.linalg.matrix_rank(m.input_matrix()) == 6
    a = m.actuation()
    assert a.rank == 6 and a.fully_actuated and a.missing_direction is None
    fc = m.force_closure()
    assert fc["holds"]
    # every cone reaches tilt + φ = 95° from e₃: the direction against e₃ binds, by 5°
    assert math.degrees(fc["angle_margin"]) == pytest.approx(30.0 + 65.0 - 90.0, abs=0.05)


def test_unsupported_sizes_are_refused():
    d = scenario("n8-ring")["model"]
    nine = copy.deepcopy(d)
    nine["attachments"].append({"r": [0.0, 0.0, 0.3], "p": [0.0, 0.0, 1.0], "phi_deg": 65.0})
    with pytest.raises(smqt.ConfigError, match=r"model.attachments: 9 quadrotors are not supported \(from 2 to 8\)"):
        smqt.Model.from_dict(nine)
    one = copy.deepcopy(d)
    one["attachments"] = one["attachments"][:1]
    with pytest.raises(smqt.ConfigError, match="1 quadrotors are not supported"):
        smqt.Model.from_dict(one)


@pytest.mark.parametrize("name,n", FILES)
@pytest.mark.parametrize("method", ["realtime", "clarabel"])
def test_allocate_matches_cvxpy(name, n, method):
    model = model_of(name)
    rng = np.random.default_rng(100 + n)
    for _ in range(8):
        f, mom = random_feasible_wrench(model, rng)
        a = smqt.allocate(model, f, mom, method=method)
        status, gref, obj = reference_socp(model, f, mom)
        assert status in ("optimal", "optimal_inaccurate")
        assert a.status == "optimal", (f, mom, a)
        assert a.gammas.shape == (n, 3)
        assert np.abs(a.residual).max() < 1e-6
        assert a.objective == pytest.approx(obj, rel=1e-5, abs=1e-6)
        assert np.allclose(a.gammas, gref, atol=2e-4 * max(1.0, np.abs(gref).max()))
        for i in range(n):
            gi = a.gammas[i]
            assert model.cone_axes[i] @ gi >= np.linalg.norm(gi) * math.cos(model.cone_half_angles[i]) - 1e-7
            assert np.linalg.norm(gi) <= model.thrust_max[i] + 1e-7
    # hover, and the warm-started Allocator gives the same optimum
    f, mom = hover(model)
    a = smqt.allocate(model, f, mom, method=method)
    status, gref, obj = reference_socp(model, f, mom)
    assert a.status == "optimal" and a.objective == pytest.approx(obj, rel=1e-5)
    alloc = smqt.Allocator(model, method=method)
    assert alloc.n == n
    for _ in range(3):
        b = alloc.allocate(f, mom)
        assert b.status == "optimal" and b.objective == pytest.approx(obj, rel=1e-5)
    with pytest.raises(smqt.ConfigError, match="N = 2"):
        smqt.allocate(model, f, mom, method="closed-form")


@pytest.mark.parametrize("name,n", FILES)
def test_s3qt_controller_at_hover_asks_for_the_hover_wrench(name, n):
    model = model_of(name)
    c = smqt.S3qtController(model, scenario(name)["controller"]["gains"])
    x0 = np.array([0.2, -0.1, -1.5])
    state = smqt.ToolState(position=x0, attitude=np.eye(3))
    w, _ = c.update(state, smqt.Reference(tip_position=x0 + model.tip))
    f, mom = hover(model)
    assert np.allclose(w, np.concatenate([f, mom]), atol=1e-9)


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def linear_tip_error(sc, model):
    """max |e_y(t)| for t in [AFTER, duration] of Theorem 2's loop linearised about hover (ideal
    actuation): ė_y = −k_y e_y + ė_x − S(d)e_ω, θ̇ = e_ω,
    M [ë_x; ė_ω] = [−k_e e_y − k_x ė_x; −k_e S(d)e_y − k_ω e_ω − k_R θ]; RK4 from the offsets."""
    g = sc["controller"]["gains"]
    ke, ky, kx, kw, kr = g["k_e"], g["k_y"], g["k_x"], g["k_omega"], g["k_r"]
    m_inv = np.linalg.inv(model.mass_matrix(np.eye(3)))
    sd = skew(model.tip)
    i3, z3 = np.eye(3), np.zeros((3, 3))
    force = np.block([[-ke * i3, -kx * i3, z3, z3], [-ke * sd, z3, -kr * i3, -kw * i3]])
    a = np.vstack([np.hstack([-ky * i3, i3, z3, -sd]), (m_inv @ force)[:3], np.hstack([z3, z3, z3, i3]), (m_inv @ force)[3:]])
    ey0 = np.array(sc["initial"]["tip_offset"])
    th0 = np.radians(sc["initial"]["attitude_offset_deg"])
    x = np.concatenate([ey0, ky * ey0, th0, np.zeros(3)])
    dt, worst = 1e-3, 0.0
    for k in range(int(round(sc["duration"] / dt)) + 1):
        if k * dt >= AFTER - 1e-9:
            worst = max(worst, np.linalg.norm(x[:3]))
        k1 = a @ x
        k2 = a @ (x + 0.5 * dt * k1)
        k3 = a @ (x + 0.5 * dt * k2)
        k4 = a @ (x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return worst, np.linalg.norm(ey0)


@pytest.mark.parametrize("name,n", FILES)
@pytest.mark.parametrize("engine", ["rapier", "reduced"])
def test_run_converges(name, n, engine):
    sc = scenario(name)
    sc["engine"] = engine
    model = smqt.Model.from_dict(sc["model"])
    linear, initial = linear_tip_error(sc, model)
    pos_std = sc["sensors"]["position_std"] if sc["sensors"]["noise"] else 0.0
    bound = LAG_FACTOR * linear + NOISE_FLOOR_SIGMAS * math.sqrt(3) * pos_std
    assert bound < 0.3 * initial
    r = smqt.run(sc)
    assert r.gammas.shape == (len(r.t), n, 3)
    assert r.swing.shape == (len(r.t), n)
    assert (r.cone_margin > 0).all()
    assert r.t[-1] == pytest.approx(sc["duration"], abs=0.01)
    err = np.linalg.norm(r.tip_error, axis=1)
    late = err[r.t >= AFTER]
    assert late.size > 0
    print(f"{name} {engine}: max tip error after {AFTER} s {late.max() * 1e3:.2f} mm, bound {bound * 1e3:.2f} mm")
    assert late.max() <= bound
    assert (r.alloc_status == "optimal").all()


@pytest.mark.parametrize("name,n", FILES)
def test_simulation_stepped_with_the_scenario_controller_equals_run(name, n):
    path = DATA / f"{name}.toml"
    sim = smqt.Simulation(path)
    assert sim.n == n and sim.model.n == n
    while sim.t < sim.duration - 1e-9:
        sim.step()
    a, b = sim.result(), smqt.run(path)
    assert len(a.t) == len(b.t) > 0
    for key in ("t", "tool_position", "tool_quaternion", "tip_position", "gammas", "swing", "cone_margin"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
