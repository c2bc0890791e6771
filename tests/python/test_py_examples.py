"""The Python examples run and the Fig. 5 script writes a PNG."""

from __future__ import annotations

import runpy
import subprocess
import sys
from pathlib import Path

import pytest

smqt = pytest.importorskip("smqt")
ROOT = Path(__file__).resolve().parents[2]


def test_quickstart_runs():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "quickstart.py")], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert "allocation: optimal" in proc.stdout


def test_fig5_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "fig5.png"
    mod = runpy.run_path(str(ROOT / "examples" / "fig5_rectangle.py"), run_name="not_main")
    mod["main"](["-o", str(out), "--duration", "3"])
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
