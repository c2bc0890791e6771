"""smqt.Model: presets, dict/TOML round trips, the dynamics of eq. (4) against an independent
numpy implementation written here from the paper, Prop. 1 and the design analyses, and clear
exceptions (never a crash) for wrong shapes, types and NaN."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

smqt = pytest.importorskip("smqt")

PRESETS = ["s2qt-prototype", "s2qt-ideal", "s3qt"]


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = skew(axis)
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def params(model):
    """Masses, inertias, rᵢ from to_dict() (the scenario model section)."""
    d = model.to_dict()
    m0 = d["tool"]["mass"]
    j0 = np.array(d["tool"]["inertia"], float)
    mi = np.array([q["mass"] for q in d["quadrotors"]])
    r = np.array([a["r"] for a in d["attachments"]], float)
    return m0, j0, mi, r, d["gravity"]


def reference_dynamics(model, R0, w, gammas, fe=np.zeros(3), te=np.zeros(3)):
    """Eq. (4) as printed in the paper, assembled in numpy."""
    m0, j0, mi, r, g = params(model)
    m = m0 + mi.sum()
    s = (mi[:, None] * r).sum(0)
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    M[:3, 3:] = -R0 @ skew(s)
    M[3:, :3] = skew(s) @ R0.T
    M[3:, 3:] = j0 - sum(mi[i] * skew(r[i]) @ skew(r[i]) for i in range(len(mi)))
    C = np.zeros(6)
    C[:3] = -sum(mi[i] * R0 @ skew(w) @ skew(r[i]) @ w for i in range(len(mi)))
    C[3:] = -sum(mi[i] * skew(r[i]) @ skew(w) @ skew(r[i]) @ w for i in range(len(mi))) + skew(
        w
    ) @ j0 @ w
    e3 = np.array([0.0, 0.0, 1.0])
    G = np.concatenate([-m * g * e3, -g * skew(s) @ R0.T @ e3])
    U = -np.concatenate([R0 @ gammas.sum(0), sum(skew(r[i]) @ gammas[i] for i in range(len(mi)))])
    return M, C, G, np.linalg.solve(M, U + np.concatenate([fe, te]) - C - G)


@pytest.mark.parametrize("name", PRESETS)
def test_presets_and_properties(name):
    m = smqt.Model.preset(name)
    n = 2 if name.startswith("s2qt") else 3
    assert m.n == n
    assert m.attachment_points.shape == (n, 3)
    assert m.cone_axes.shape == (n, 3)
    assert np.allclose(np.linalg.norm(m.cone_axes, axis=1), 1.0)
    assert m.cone_half_angles.shape == (n,)
    assert m.thrust_max.shape == (n,)
    assert m.tip.shape == (3,) and m.tip.dtype == np.float64
    assert m.inertia_bar.shape == (3, 3)
    assert m.g == pytest.approx(9.81)
    assert "Model(n=" in repr(m)
    assert set(smqt.Model.presets()) == set(PRESETS)


def test_prototype_numbers_from_the_paper():
    m = smqt.Model.preset("s2qt-prototype")
    assert m.mass_total == pytest.approx(0.34 + 2 * 0.6)
    assert np.allclose(m.thrust_max, 20.0)
    assert np.allclose(np.degrees(m.cone_half_angles), 32.0)


def test_unknown_preset_lists_the_names():
    with pytest.raises(smqt.ConfigError, match="s2qt-prototype, s2qt-ideal, s3qt"):
        smqt.Model.preset("s4qt")


@pytest.mark.parametrize("name", PRESETS)
def test_dict_round_trip(name):
    m = smqt.Model.preset(name)
    d = m.to_dict()
    # the scenario file's model section: explicit, no preset
    assert set(d) >= {"tool", "quadrotors", "attachments", "gravity", "tip"}
    assert set(d["attachments"][0]) == {"r", "p", "phi_deg"}
    assert {"mass", "inertia", "arm_length", "rotor_thrust_max"} <= set(d["quadrotors"][0])
    m2 = smqt.Model.from_dict(d)
    assert m2.n == m.n
    for attr in ("attachment_points", "cone_axes", "cone_half_angles", "thrust_max", "tip"):
        assert np.allclose(getattr(m2, attr), getattr(m, attr), rtol=1e-14, atol=1e-15)
    assert np.allclose(m2.mass_matrix(np.eye(3)), m.mass_matrix(np.eye(3)), rtol=1e-14)
    m3 = pickle.loads(pickle.dumps(m))
    assert np.allclose(m3.mass_matrix(np.eye(3)), m.mass_matrix(np.eye(3)))


def test_from_dict_preset_with_overrides_and_errors():
    m = smqt.Model.from_dict({"preset": "s3qt", "tip": [1.2, 0.0, 0.1]})
    assert np.allclose(m.tip, [1.2, 0.0, 0.1])
    with pytest.raises(smqt.ConfigError, match="tool.mass"):
        d = smqt.Model.preset("s3qt").to_dict()
        d["tool"]["mass"] = -1.0
        smqt.Model.from_dict(d)
    with pytest.raises(smqt.ConfigError, match="unknown field"):
        smqt.Model.from_dict({"preset": "s3qt", "tipp": [0, 0, 0]})
    with pytest.raises(smqt.ConfigError, match="phi_deg"):
        d = smqt.Model.preset("s2qt-prototype").to_dict()
        d["attachments"][0]["phi_deg"] = 120.0
        smqt.Model.from_dict(d)
    with pytest.raises(smqt.InputError):
        smqt.Model.from_dict([1, 2, 3])
    # errors are also ValueErrors and SmqtErrors
    with pytest.raises(ValueError):
        smqt.Model.preset("nope")
    with pytest.raises(smqt.SmqtError):
        smqt.Model.preset("nope")


def test_four_and_six_quadrotors(tmp_path):
    for n in (4, 6):
        att = []
        for k in range(n):
            th = 2 * math.pi * k / n
            att.append(
                {"r": [0.5 * math.cos(th), 0.5 * math.sin(th), -0.05], "p": [0, 0, 1], "phi_deg": 50}
            )
        m = smqt.Model.from_dict({"tool": {"mass": 0.8, "inertia": [0.03, 0.03, 0.05]}, "attachments": att})
        assert m.n == n
        assert m.input_matrix().shape == (6, 3 * n)
        assert m.actuation().fully_actuated


def test_from_toml(tmp_path):
    p = tmp_path / "model.toml"
    p.write_text('preset = "s2qt-prototype"\ntip = [0.8, 0.0, 0.0]\n')
    m = smqt.Model.from_toml(p)
    assert m.n == 2 and np.allclose(m.tip, [0.8, 0, 0])
    s = tmp_path / "scenario.toml"
    s.write_text('[model]\npreset = "s3qt"\n')
    assert smqt.Model.from_toml(str(s)).n == 3
    with pytest.raises(smqt.ConfigError):
        smqt.Model.from_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("preset = [\n")
    with pytest.raises(smqt.ConfigError, match="bad.toml"):
        smqt.Model.from_toml(bad)


@pytest.mark.parametrize("name", PRESETS)
def test_dynamics_match_an_independent_implementation(name):
    rng = np.random.default_rng(7)
    m = smqt.Model.preset(name)
    for _ in range(5):
        R0 = rot(rng.normal(size=3), rng.uniform(0, 2))
        w = rng.normal(size=3)
        gam = rng.normal(size=(m.n, 3)) * 5 + np.array([0, 0, 8.0])
        fe, te = rng.normal(size=3), rng.normal(size=3)
        M, C, G, xi = reference_dynamics(m, R0, w, gam, fe, te)
        assert np.allclose(m.mass_matrix(R0), M, atol=1e-12)
        assert np.allclose(m.coriolis(R0, w), C, atol=1e-12)
        assert np.allclose(m.gravity(R0), G, atol=1e-12)
        out = m.forward_dynamics(R0, w, gam, f_ext=fe, tau_ext=te)
        assert out.shape == (6,) and out.dtype == np.float64
        assert np.allclose(out, xi, atol=1e-10)
    M = m.mass_matrix(np.eye(3))
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)


def test_hover_balances_gravity():
    m = smqt.Model.preset("s3qt")
    _, _, mi, r, g = params(m)
    s = (mi[:, None] * r).sum(0)
    hover = smqt.allocate(m, [0, 0, m.mass_total * g], g * np.cross(s, [0, 0, 1]))
    assert hover.status == "optimal"
    assert np.allclose(m.forward_dynamics(np.eye(3), np.zeros(3), hover.gammas), 0, atol=1e-9)


def test_quaternion_and_matrix_inputs_agree():
    m = smqt.Model.preset("s3qt")
    R = rot([1, 2, 3], 0.7)
    # quaternion [w, x, y, z] of R
    ang = 0.7
    ax = np.array([1, 2, 3]) / np.linalg.norm([1, 2, 3])
    quat = np.concatenate([[math.cos(ang / 2)], math.sin(ang / 2) * ax])
    assert np.allclose(m.mass_matrix(R), m.mass_matrix(quat))
    assert np.allclose(smqt.quat_to_matrix(quat), R)
    assert np.allclose(m.mass_matrix(list(map(list, R))), m.mass_matrix(R))


def test_input_matrix_and_wrench_of():
    m = smqt.Model.preset("s3qt")
    B = m.input_matrix()
    assert B.shape == (6, 9) and B.dtype == np.float64
    g = np.arange(9.0).reshape(3, 3)
    assert np.allclose(B @ g.reshape(-1), m.wrench_of(g))


def test_actuation_prop1():
    a2 = smqt.Model.preset("s2qt-prototype").actuation()
    assert a2.rank == 5 and not a2.fully_actuated
    n = a2.missing_direction
    assert n.shape == (6,) and abs(np.linalg.norm(n) - 1) < 1e-12
    B = smqt.Model.preset("s2qt-prototype").input_matrix()
    assert np.allclose(n @ B, 0, atol=1e-12)
    p, u = a2.joint_line
    assert p.shape == (3,) and abs(abs(u[0]) - 1) < 1e-12
    a3 = smqt.Model.preset("s3qt").actuation()
    assert a3.rank == 6 and a3.fully_actuated
    assert a3.missing_direction is None and a3.joint_line is None
    assert "rank=6" in repr(a3)


def test_force_closure_and_capability():
    fc = smqt.Model.preset("s3qt").force_closure()
    assert fc["holds"] is True and fc["rank"] == 6
    assert fc["internal_force"].shape == (3, 3)
    assert fc["angle_margin"] is not None and fc["angle_margin"] > 0
    fc2 = smqt.Model.preset("s2qt-prototype").force_closure()
    assert fc2["holds"] is False and fc2["rank"] == 5
    cap = smqt.Model.preset("s2qt-prototype").capability(max_tilt=math.radians(10), tilt_steps=5)
    assert cap["weight"] == pytest.approx(1.54 * 9.81)
    assert len(cap["entries"]) == 12
    e = cap["entries"][0]
    assert {"axis", "sign", "level", "tilted"} <= set(e)
    # the paper: about 14 N of horizontal force while hovering (Sec. IV-A), along the joint line
    fx = [x for x in cap["entries"] if x["axis"] == "force N" and x["sign"] == 1][0]
    assert fx["level"] is not None and fx["level"] > 5.0
    assert 10.0 < fx["tilted"]["value"] < 18.0
    load = smqt.Model.preset("s3qt").max_load(np.eye(3), [1, 0, 0, 0, 0, 0])
    assert load is not None and load > 0
    with pytest.raises(smqt.ConfigError, match="out of range"):
        smqt.Model.preset("s3qt").capability(max_tilt=3.0)


BAD_R = [
    (np.eye(4), "shape"),
    (np.zeros((3, 3)), "rotation"),
    (np.diag([1.0, 1.0, -1.0]), "rotation"),
    (np.full((3, 3), np.nan), "finite"),
    ("identity", "str"),
    (None, "None"),
    ([[1, 2], [3]], "array"),
    (np.zeros(4), "non-zero"),
]


@pytest.mark.parametrize("bad,msg", BAD_R)
def test_bad_rotations_raise_input_error(bad, msg):
    m = smqt.Model.preset("s3qt")
    with pytest.raises(smqt.InputError, match=msg):
        m.mass_matrix(bad)
    with pytest.raises(smqt.InputError, match="R0"):
        m.gravity(bad)


def test_bad_vectors_and_gammas():
    m = smqt.Model.preset("s3qt")
    R = np.eye(3)
    with pytest.raises(smqt.InputError, match=r"omega0: expected shape \(3,\), got \(4,\)"):
        m.coriolis(R, np.zeros(4))
    with pytest.raises(smqt.InputError, match="omega0.*finite"):
        m.coriolis(R, [np.nan, 0, 0])
    with pytest.raises(smqt.InputError, match=r"gammas: expected shape \(3, 3\), got \(2, 3\)"):
        m.forward_dynamics(R, np.zeros(3), np.zeros((2, 3)))
    with pytest.raises(smqt.InputError, match="f_ext"):
        m.forward_dynamics(R, np.zeros(3), np.zeros((3, 3)), f_ext=[np.inf, 0, 0])
    with pytest.raises(smqt.InputError, match="tau_ext"):
        m.forward_dynamics(R, np.zeros(3), np.zeros((3, 3)), tau_ext="x")
    with pytest.raises(TypeError):
        m.forward_dynamics(R)  # missing arguments: Python's own TypeError
    # integer and list inputs are converted; non-contiguous views too
    big = np.arange(18.0).reshape(3, 6)[:, ::2]
    assert m.forward_dynamics(R, [0, 0, 0], big).shape == (6,)
    assert m.forward_dynamics(R, np.zeros(3, dtype=np.int32), np.zeros((3, 3), np.float32)).dtype == np.float64
