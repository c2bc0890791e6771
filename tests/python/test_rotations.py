"""Rotation matrices through the bindings (issue #11, item 8): an orthonormal matrix is used
unchanged, and eq. (4) through `Model.mass_matrix / coriolis / gravity / forward_dynamics` equals
the Rust result for the same doubles.

The Rust reference is `tests/data/rotations_eq4.txt`, written by the Rust test
`tests/rotation_projection.rs` (which also checks that the file is what Rust computes now) from
`smqt_core` directly, without the bindings: 64 seeded rotations of the S3QT preset, the first of
every ten within 1e-6 of 180° and the second exactly 180°."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

smqt = pytest.importorskip("smqt")

DATA = Path(__file__).resolve().parents[1] / "data" / "rotations_eq4.txt"


def quat_matrix(q):
    """Unit quaternion [w, x, y, z] (Hamilton) → rotation matrix, orthonormal to round-off."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotations(n, seed=11):
    """n seeded rotations: a tenth within 1e-6 of 180°, a tenth exactly 180° (2uuᵀ − I), the
    rest uniform (normalised Gaussian quaternions)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        if i % 10 == 0:
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            a = math.pi - 1e-6 * rng.random()
            out.append(quat_matrix(np.r_[math.cos(a / 2), math.sin(a / 2) * u]))
        elif i % 10 == 1:
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            out.append(2.0 * np.outer(u, u) - np.eye(3))
        else:
            out.append(quat_matrix(rng.normal(size=4)))
    return out


def test_orthonormal_matrices_are_used_unchanged():
    """The rotation the bindings store (ToolState.attitude) is the input, to 1e-15 per entry:
    an input orthonormal to round-off needs no projection (before the fix: up to ~1e-6)."""
    worst = 0.0
    for r in rotations(10_000):
        # orthonormal to round-off (the bindings' threshold, so3::ORTHONORMAL_ROUND_OFF = 4e-15)
        assert np.abs(r.T @ r - np.eye(3)).max() <= 4e-15
        used = smqt.ToolState(attitude=r).attitude
        worst = max(worst, np.abs(used - r).max())
    assert worst <= 1e-15, worst


def reference_cases():
    for line in DATA.read_text().splitlines():
        if line.startswith("#"):
            continue
        head, tail = line.split("|")
        a = np.array(head.split(), float)
        b = np.array(tail.split(), float)
        yield (
            a[:9].reshape(3, 3),
            a[9:12],
            a[12:21].reshape(3, 3),
            b[:36].reshape(6, 6),
            b[36:42],
            b[42:48],
            b[48:54],
        )


def test_eq4_through_the_bindings_equals_rust():
    """Both sides run the same Rust code on the same doubles once the rotation is used
    unchanged, so the only possible difference is the projection: 1e-14 (relative to each
    term's scale) leaves room for a 1e-15 change of R amplified by M⁻¹'s condition (≈ 10 for
    S3QT), and is far below the ~1e-6 the old projection caused."""
    m = smqt.Model.preset("s3qt")
    cases = list(reference_cases())
    assert len(cases) == 64
    for i, (r, w, gam, mm, c, g, xi) in enumerate(cases):
        for name, got, ref in [
            ("mass_matrix", m.mass_matrix(r), mm),
            ("coriolis", m.coriolis(r, w), c),
            ("gravity", m.gravity(r), g),
            ("forward_dynamics", m.forward_dynamics(r, w, gam), xi),
        ]:
            scale = max(1.0, np.abs(ref).max())
            err = np.abs(np.asarray(got) - ref).max() / scale
            assert err <= 1e-14, f"case {i} {name}: {err:.2e}"


def test_non_rotations_are_refused_naming_the_argument():
    m = smqt.Model.preset("s3qt")
    with pytest.raises(smqt.InputError, match=r"R0: not a rotation matrix: max \|R\^T R - I\| = 2\.00e-5 \(at most 1e-6 accepted\)"):
        m.gravity(np.eye(3) * (1 + 1e-5))
    with pytest.raises(smqt.InputError, match=r"attitude: not a rotation matrix.*det = -1\.000000"):
        smqt.ToolState(attitude=np.diag([1.0, 1.0, -1.0]))
    # within the tolerance: accepted and projected onto SO(3)
    r = rotations(3)[2] + 3e-7
    used = smqt.ToolState(attitude=r).attitude
    assert np.abs(used.T @ used - np.eye(3)).max() <= 4e-15
    assert np.abs(used - r).max() < 1e-6
