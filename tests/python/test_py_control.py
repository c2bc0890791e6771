"""S2qtController / S3qtController from Python: shapes, the hover wrench at rest, gains, the
S2QT joint-line moment removed, and clear exceptions for bad states and references."""

from __future__ import annotations

import math

import numpy as np
import pytest

smqt = pytest.importorskip("smqt")


def test_s3qt_hover_at_the_reference():
    model = smqt.Model.preset("s3qt")
    ctl = smqt.S3qtController(model)
    d = model.tip
    state = smqt.ToolState(position=[0.0, 0.0, -1.0])
    ref = smqt.Reference(tip_position=np.array([0.0, 0.0, -1.0]) + d)
    w, diag = ctl.update(state, ref)
    assert w.shape == (6,) and w.dtype == np.float64
    # at rest on the reference the law asks for the weight (tool frame: +D)
    assert w[2] == pytest.approx(model.mass_total * model.g, rel=1e-9)
    assert np.allclose(diag.tip_error, 0, atol=1e-12)
    assert diag.lyapunov == pytest.approx(0.0, abs=1e-12)
    assert set(diag.to_dict()) >= {"tip_error", "lyapunov", "attitude_error_angle"}
    # and that wrench is allocatable
    a = smqt.allocate(model, w[:3], w[3:])
    assert a.status == "optimal"


def test_s3qt_error_pushes_back_and_dicts_work():
    model = smqt.Model.preset("s3qt")
    ctl = smqt.S3qtController(model, gains={"k_e": 5.0})
    assert ctl.gains["k_e"] == 5.0
    assert set(smqt.S3qtController.default_gains()) == {"k_e", "k_y", "k_x", "k_omega", "k_r"}
    w0, _ = ctl.update({"position": [0, 0, -1]}, {"tip_position": np.array([0, 0, -1]) + model.tip})
    w1, d1 = ctl.update(
        {"position": [0.1, 0, -1]}, {"tip_position": np.array([0, 0, -1]) + model.tip}
    )
    assert d1.tip_error[0] == pytest.approx(0.1)
    # F_d is ΣΓᵢ (thrusts push the tool along −Γ): a restoring force towards −N is F_d[0] > 0
    assert w1[0] > w0[0]
    # a measured tip force is compensated
    w2, _ = ctl.update(
        {"position": [0, 0, -1]}, {"tip_position": np.array([0, 0, -1]) + model.tip}, tip_force=[2.0, 0, 0]
    )
    assert w2[0] == pytest.approx(w0[0] + 2.0, abs=1e-9)


def test_s2qt_removes_the_joint_line_moment():
    model = smqt.Model.preset("s2qt-prototype")
    ctl = smqt.S2qtController(model)
    u = ctl.pointing_axis
    assert abs(abs(u[0]) - 1) < 1e-12
    R = np.array([[1, 0, 0], [0, math.cos(0.3), -math.sin(0.3)], [0, math.sin(0.3), math.cos(0.3)]])
    state = smqt.ToolState(position=[0.2, -0.1, -1.0], velocity=[0.1, 0, 0], attitude=R, omega=[0.5, 0.2, 0])
    ref = smqt.Reference(tip_position=[1.0, 0.0, -1.0], pointing=[0, 1, 0])
    w, diag = ctl.update(state, ref)
    n = model.actuation().missing_direction
    assert abs(n @ w) < 1e-9
    a = smqt.allocate(model, w[:3], w[3:], method="closed-form")
    assert a.status in ("optimal", "best_effort")


def test_controller_model_checks():
    with pytest.raises(smqt.ConfigError, match="exactly two"):
        smqt.S2qtController(smqt.Model.preset("s3qt"))
    with pytest.raises(smqt.ConfigError, match="at least 3"):
        smqt.S3qtController(smqt.Model.preset("s2qt-prototype"))
    with pytest.raises(smqt.ConfigError, match="gains.k_r"):
        smqt.S3qtController(smqt.Model.preset("s3qt"), gains={"k_r": -1.0})
    with pytest.raises(smqt.ConfigError, match="unknown gain"):
        smqt.S3qtController(smqt.Model.preset("s3qt"), gains={"kp": 1.0})
    with pytest.raises(smqt.InputError, match="model"):
        smqt.S3qtController("s3qt")


def test_bad_states_and_references():
    model = smqt.Model.preset("s3qt")
    ctl = smqt.S3qtController(model)
    ref = smqt.Reference(tip_position=[0, 0, -1])
    with pytest.raises(smqt.InputError, match="position"):
        ctl.update(smqt.ToolState(position=[np.nan, 0, 0]), ref)
    with pytest.raises(smqt.InputError, match="velocity"):
        smqt.ToolState(velocity=[0, 0])
    with pytest.raises(smqt.InputError, match="attitude"):
        smqt.ToolState(attitude=np.ones((3, 3)))
    with pytest.raises(smqt.InputError, match="state"):
        ctl.update(42, ref)
    with pytest.raises(smqt.InputError, match="reference"):
        ctl.update(smqt.ToolState(), "ref")
    with pytest.raises(smqt.InputError, match="tip_force"):
        ctl.update(smqt.ToolState(), ref, tip_force=[0, 0, np.inf])
    with pytest.raises(smqt.InputError, match="pointing"):
        smqt.Reference(tip_position=[0, 0, 0], pointing=[0, 0, 0])
    with pytest.raises(TypeError):
        smqt.ToolState(positon=[0, 0, 0])  # misspelt keyword: Python's TypeError


def test_state_and_reference_accessors():
    R = smqt.rotation_from_rpy(0.1, -0.2, 0.3)
    s = smqt.ToolState(position=[1, 2, 3], attitude=R, omega=[0.1, 0, 0])
    assert np.allclose(s.attitude, R)
    assert np.allclose(smqt.quat_to_matrix(s.quaternion), R)
    assert np.allclose(s.tip_position([1, 0, 0]), np.array([1, 2, 3]) + R[:, 0])
    r = smqt.Reference(tip_position=[1, 0, 0], attitude=R)
    assert np.allclose(r.pointing, R[:, 0])
    assert "ToolState" in repr(s) and "Reference" in repr(r)
