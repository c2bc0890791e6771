"""Shared by the tests that run the `smqt` CLI: where its binary is, `smqt_bin()`.

`sitl_fleet.py` and the test files import it from here (`from conftest import smqt_bin`: pytest's
default import mode puts this folder on `sys.path`, as it does for `sitl_fleet`).
"""

from __future__ import annotations

import glob
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def smqt_bin(build: bool = False) -> str:
    """The `smqt` binary: `$SMQT_BIN` (scripts/test.sh sets it), else the newest
    target*/{release,debug}/smqt of the repository. With none: `cargo build -p smqt-cli` when
    `build`, else the calling test is skipped. A `$SMQT_BIN` that is not an executable file fails
    the test (it names a binary to test: another one must not be used instead)."""
    env = os.environ.get("SMQT_BIN")
    if env:
        if not (os.path.isfile(env) and os.access(env, os.X_OK)):
            pytest.fail(f"SMQT_BIN={env!r} is not an executable file")
        return env
    candidates = [
        p
        for pattern in ("target*/release/smqt", "target*/debug/smqt")
        for p in glob.glob(str(ROOT / pattern))
        if os.access(p, os.X_OK)
    ]
    if candidates:
        return max(candidates, key=os.path.getmtime)
    if build:
        subprocess.run(["cargo", "build", "-p", "smqt-cli"], cwd=ROOT, check=True)
        target = Path(os.environ.get("CARGO_TARGET_DIR") or ROOT / "target")
        return str((ROOT / target) / "debug" / "smqt")
    pytest.skip("no smqt binary: set $SMQT_BIN (scripts/test.sh builds it)")
