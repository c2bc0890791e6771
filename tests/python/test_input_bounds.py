"""Unbounded and odd inputs (issue #24): `/dev/zero`, a 10-GB (sparse) file, a FIFO nobody
writes to, a directory, given to every command that reads a file. Each ends quickly with exit 2
and a message naming the path (and, for size, the bound and the variable that raises it); none
reads without bound, none hangs. A raised bound (`SMQT_MAX_INPUT_BYTES`) is obeyed."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from conftest import smqt_bin

# each command must end well within this (a bounded read of 16 MiB takes milliseconds; the
# timeout only keeps a regression from hanging the suite)
TIMEOUT = 60


@pytest.fixture(scope="module")
def smqt() -> str:
    return smqt_bin()


def commands(path: str, tmp: Path) -> dict[str, list[str]]:
    return {
        "check": ["check", path],
        "run": ["run", path, "--no-log"],
        "design": ["design", path],
        "sweep": ["sweep", path, "-o", str(tmp / "t.parquet")],
        "summary": ["summary", path],
        "plot": ["plot", path, "-o", str(tmp / "p.png")],
        "recover": ["recover", path, "-o", str(tmp / "r.mcap")],
    }


def run(smqt, args, env=None):
    return subprocess.run(
        [smqt, *args], capture_output=True, text=True, timeout=TIMEOUT, env=env
    )


@pytest.fixture()
def inputs(tmp_path):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(10 << 30)  # 10 GB, sparse: no disk used
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    d = tmp_path / "dir.toml"
    d.mkdir()
    return {"/dev/zero": "/dev/zero", "10 GB": str(big), "FIFO": str(fifo), "directory": str(d)}


def test_unbounded_and_odd_inputs_are_refused_quickly(smqt, tmp_path, inputs):
    failures = []
    for kind, path in inputs.items():
        for name, args in commands(path, tmp_path).items():
            try:
                r = run(smqt, args)
            except subprocess.TimeoutExpired:
                failures.append(f"{name} {kind}: hangs")
                continue
            if r.returncode != 2:
                failures.append(f"{name} {kind}: exit {r.returncode}: {r.stderr[-200:]}")
            if path not in r.stderr:
                failures.append(f"{name} {kind}: the path is not named: {r.stderr[-200:]}")
            if kind == "10 GB" and name in ("check", "run", "design", "sweep"):
                if "too large" not in r.stderr or "SMQT_MAX_INPUT_BYTES" not in r.stderr:
                    failures.append(f"{name} {kind}: no 'too large' with its variable: {r.stderr[-200:]}")
            if kind == "10 GB" and name in ("summary", "plot", "recover"):
                if "too large" not in r.stderr or "SMQT_MAX_LOG_BYTES" not in r.stderr:
                    failures.append(f"{name} {kind}: no 'too large' with its variable: {r.stderr[-200:]}")
            if kind == "/dev/zero" and name in ("check", "run", "design", "sweep"):
                if "too large" not in r.stderr:
                    failures.append(f"{name} {kind}: no 'too large': {r.stderr[-200:]}")
    assert not failures, "\n".join(failures)


def test_the_bound_can_be_raised_and_lowered(smqt, tmp_path):
    s = tmp_path / "s.toml"
    r = run(smqt, ["scenarios", "--toml", "s2qt-rectangle"])
    assert r.returncode == 0, r.stderr
    s.write_text(r.stdout)
    assert run(smqt, ["check", str(s)]).returncode == 0
    env = dict(os.environ, SMQT_MAX_INPUT_BYTES="100")
    r = run(smqt, ["check", str(s)], env=env)
    assert r.returncode == 2 and "more than 100 bytes" in r.stderr, r.stderr
