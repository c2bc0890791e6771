"""The shipped studies with both laws side by side (docs/STUDIES.md, "Both laws side by side").

Each study ``X`` has a robust twin ``X-robust`` (the same base, grid and seeds, only
``[controller.robust]`` added: ``predict = true``, ``observer_gain = 5.0``); this prints, from
their Parquet tables in OUT, Markdown tables of the two laws beside each other and the checks
against issue #22's goals:

The one setting of docs/ROBUST.md ("One setting for every goal") has its twins too:
``s2qt-robustness-one``, ``model-mismatch-s2qt-one``, ``model-mismatch-s3qt-one``.

- ``s2qt-robustness`` (and ``-robust2``, the second-order observer's twin): pass count (of the 5 noise seeds) and mean tip RMS per (gust, latency)
  cell; the goal "every latency ≤ 30 ms at every gust ≤ 4 m/s passes" with the robust law, and
  the cells where it does not (pass count, mean and largest tip RMS over the seeds);
- ``model-mismatch-s2qt``/``-s3qt``: per tool-mass scale the range over the centre-of-mass
  offsets of the final tip error (``tip_final``, the last sample; ``tip_final_mean``, the mean
  over the final second) and the tip RMS, and at ±30 % of the mass every cell against the goals
  (final ≤ 1 mm, measured by ``tip_final_mean`` where the table has it: one noisy sample is not
  a steady-state error; RMS ≤ 5 mm);
- ``model-mismatch-*-robust-noise``: the robust twins' final tip error with the sensor noise on
  and off, over 6 and 12 s (what the final error is made of);
- ``cone-angle-load``: the largest held load per (cone angle, load direction), both laws
  (``held_load.held``).

    .venv/bin/python studies/both_laws.py out/studies     # after studies/run_all.sh
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path

import pyarrow.parquet as pq

from held_load import LOAD, PHI, PSI, held

GUST = "disturbances.wind.gusts[0].peak[1]"
LATENCY = "sensors.latency"
MASS = "mismatch.tool_mass_scale"
COM = "mismatch.tool_com_offset[2]"
DAMPING = "controller.roll_damping"

# issue #22's goals
GOAL_LATENCY = 0.030  # s: every latency up to this ...
GOAL_GUST = 4.0  # m/s: ... at every gust up to this passes (tip RMS ≤ 1 cm, every seed)
GOAL_FINAL = 0.001  # m: final tip error at ±30 % tool mass
GOAL_RMS = 0.005  # m: tip RMS at ±30 % tool mass
EPS = 1e-9  # grid values are linspace floats: compare with a margin far below the grid step


def rows(out: Path, name: str) -> list[dict]:
    return pq.read_table(out / f"{name}.parquet").to_pylist()


def mm(v: float | None, digits: int = 1) -> str:
    return "div." if v is None else f"{1000 * v:.{digits}f}"


def cells(table: list[dict], x: str, y: str) -> dict:
    """(x, y) -> the rows of that grid point."""
    by = defaultdict(list)
    for r in table:
        by[(r[x], r[y])].append(r)
    return by


def mean(values: list[float | None]) -> float | None:
    """Mean of the completed runs' values; None when none completed."""
    v = [a for a in values if a is not None]
    return sum(v) / len(v) if v else None


def robustness(out: Path, twin: str = "s2qt-robustness-robust") -> None:
    paper = cells(rows(out, "s2qt-robustness"), GUST, LATENCY)
    robust = cells(rows(out, twin), GUST, LATENCY)
    assert paper.keys() == robust.keys(), "the twins' grids differ"
    gusts = sorted({k[0] for k in paper})
    lats = sorted({k[1] for k in paper})
    n = len(next(iter(paper.values())))
    head = " | ".join(f"{g:g}" for g in gusts)
    for title, cell in (
        (f"passing seeds of {n}, paper / robust", lambda rs: f"{sum(r['pass'] for r in rs)}"),
        ("mean tip RMS (mm), paper / robust", lambda rs: mm(mean([r["tip_rms"] for r in rs]))),
    ):
        print(f"\n{title}; rows: latency (ms), columns: gust peak (m/s)\n")
        print(f"| latency \\ gust | {head} |")
        print("|---|" + "---|" * len(gusts))
        for lat in lats:
            c = [f"{cell(paper[(g, lat)])} / {cell(robust[(g, lat)])}" for g in gusts]
            print(f"| {1000 * lat:g} | " + " | ".join(c) + " |")
    goal = [k for k in robust if k[0] <= GOAL_GUST + EPS and k[1] <= GOAL_LATENCY + EPS]
    bad = sorted((k for k in goal if not all(r["pass"] for r in robust[k])), key=lambda k: (k[1], k[0]))
    print(
        f"\nrobust law, goal: every latency ≤ {1000 * GOAL_LATENCY:g} ms at every gust ≤ {GOAL_GUST:g} m/s"
        f" passes: {len(goal) - len(bad)} of {len(goal)} cells pass in every seed"
    )
    if bad:
        print("\n| gust (m/s) | latency (ms) | passing seeds | mean tip RMS (mm) | largest tip RMS (mm) | paper: passing, mean (mm) |")
        print("|---|---|---|---|---|---|")
        for k in bad:
            rs = robust[k]
            rms = [r["tip_rms"] for r in rs]
            worst = None if any(v is None for v in rms) else max(rms)
            p = paper[k]
            print(
                f"| {k[0]:g} | {1000 * k[1]:g} | {sum(r['pass'] for r in rs)}/{len(rs)} | {mm(mean(rms), 2)} | "
                f"{mm(worst, 2)} | {sum(r['pass'] for r in p)}/{len(p)}, {mm(mean([r['tip_rms'] for r in p]), 2)} |"
            )


def span(values: list[float | None], digits: int) -> str:
    v = [a for a in values if a is not None]
    if not v:
        return "div."
    lo, hi = mm(min(v), digits), mm(max(v), digits)
    s = lo if lo == hi else f"{lo}–{hi}"
    return s + (" (some div.)" if len(v) < len(values) else "")


def mismatch(out: Path, name: str, twin: str | None = None) -> None:
    paper, robust = rows(out, name), rows(out, twin or f"{name}-robust")
    groups = sorted({r.get(DAMPING) for r in paper}, key=lambda d: -1.0 if d is None else d)
    for d in groups:
        label = name if d is None else f"{name}, roll damping {d:g} N·m·s/rad"
        p = [r for r in paper if r.get(DAMPING) == d]
        q = [r for r in robust if r.get(DAMPING) == d]
        masses = sorted({r[MASS] for r in p})
        print(f"\n**{label}**: over the 7 centre-of-mass offsets, mm\n")
        windowed = all("tip_final_mean" in r for r in p + q)
        final = "tip_final_mean" if windowed else "tip_final"
        if windowed:
            print("| tool mass scale | paper final | robust final | paper final, 1-s mean | robust final, 1-s mean "
                  "| paper tip RMS | robust tip RMS |")
            print("|---|---|---|---|---|---|---|")
        else:
            print("| tool mass scale | paper final | robust final | paper tip RMS | robust tip RMS |")
            print("|---|---|---|---|---|")
        for m in masses:
            pm = [r for r in p if r[MASS] == m]
            qm = [r for r in q if r[MASS] == m]
            means = (f"{span([r['tip_final_mean'] for r in pm], 1)} | {span([r['tip_final_mean'] for r in qm], 2)} | "
                     if windowed else "")
            print(
                f"| {m:.2f} | {span([r['tip_final'] for r in pm], 1)} | {span([r['tip_final'] for r in qm], 2)} | "
                f"{means}{span([r['tip_rms'] for r in pm], 1)} | {span([r['tip_rms'] for r in qm], 2)} |"
            )
        ends = [r for r in q if abs(abs(r[MASS] - 1.0) - 0.3) < EPS]
        ok_final = [r for r in ends if r[final] is not None and r[final] <= GOAL_FINAL]
        ok_rms = [r for r in ends if r["tip_rms"] is not None and r["tip_rms"] <= GOAL_RMS]
        ok_both = [r for r in ok_final if r in ok_rms]
        print(
            f"\nrobust law at ±30 % tool mass ({len(ends)} cells): final ({final}) ≤ {1000 * GOAL_FINAL:g} mm in "
            f"{len(ok_final)}, tip RMS ≤ {1000 * GOAL_RMS:g} mm in {len(ok_rms)}, both in {len(ok_both)}"
        )
        fails = [r for r in ends if r not in ok_both]
        if fails:
            print(f"\n| tool mass scale | centre-of-mass offset (mm) | {final} (mm) | tip RMS (mm) |")
            print("|---|---|---|---|")
            for r in sorted(fails, key=lambda r: (r[MASS], r[COM])):
                print(f"| {r[MASS]:.2f} | {1000 * r[COM]:+.1f} | {mm(r[final], 2)} | {mm(r['tip_rms'], 2)} |")


def noise(out: Path) -> None:
    """The robust twins' final tip error with and without sensor noise (``*-robust-noise``)."""
    print("\nrobust law, tool mass scale x sensor noise x duration, centre of mass as modelled, mm\n")
    print("| study | tool mass scale | noise | duration (s) | final | tip RMS |")
    print("|---|---|---|---|---|---|")
    for n in ("s2qt", "s3qt"):
        path = out / f"model-mismatch-{n}-robust-noise.parquet"
        if not path.exists():
            print(f"| model-mismatch-{n}-robust-noise | not run | | | | |")
            continue
        for r in pq.read_table(path).to_pylist():
            print(
                f"| model-mismatch-{n}-robust-noise | {r[MASS]:.1f} | {'on' if r['sensors.noise'] else 'off'} | "
                f"{r['duration']:g} | {mm(r['tip_final'], 3)} | {mm(r['tip_rms'], 2)} |"
            )


def cone(out: Path) -> None:
    cols = [PHI, PSI, LOAD, "pass"]
    p = held(pq.read_table(out / "cone-angle-load.parquet", columns=cols).to_pylist())
    q = held(pq.read_table(out / "cone-angle-load-robust.parquet", columns=cols).to_pylist())
    phis = sorted({k[0] for k in p})
    psis = sorted({k[1] for k in p})
    print("\nlargest held load (N), paper / robust\n")
    print("| φ | " + " | ".join(f"ψ = {s:g}°" for s in psis) + " |")
    print("|---|" + "---|" * len(psis))
    for phi in phis:
        print(f"| {phi:g}° | " + " | ".join(f"{p[(phi, s)]:.1f} / {q[(phi, s)]:.1f}" for s in psis) + " |")


def main(out: Path) -> int:
    # (paper study, its robust twin) -> what to print
    parts = {
        ("s2qt-robustness", "s2qt-robustness-robust"): lambda: robustness(out),
        # the second-order observer's twin (docs/ROBUST.md, "The second-order observer")
        ("s2qt-robustness", "s2qt-robustness-robust2"): lambda: robustness(out, "s2qt-robustness-robust2"),
        # the one setting's twins (docs/ROBUST.md, "One setting for every goal")
        ("s2qt-robustness", "s2qt-robustness-one"): lambda: robustness(out, "s2qt-robustness-one"),
        ("model-mismatch-s2qt", "model-mismatch-s2qt-robust"): lambda: mismatch(out, "model-mismatch-s2qt"),
        ("model-mismatch-s3qt", "model-mismatch-s3qt-robust"): lambda: mismatch(out, "model-mismatch-s3qt"),
        ("model-mismatch-s2qt", "model-mismatch-s2qt-one"): lambda: mismatch(
            out, "model-mismatch-s2qt", "model-mismatch-s2qt-one"
        ),
        ("model-mismatch-s3qt", "model-mismatch-s3qt-one"): lambda: mismatch(
            out, "model-mismatch-s3qt", "model-mismatch-s3qt-one"
        ),
        ("cone-angle-load", "cone-angle-load-robust"): lambda: cone(out),
    }
    for (paper, twin), part in parts.items():
        name = twin
        if not (out / f"{paper}.parquet").exists() or not (out / f"{twin}.parquet").exists():
            print(f"\n## {name}: not run (no {paper}.parquet and {twin}.parquet in {out})")
            continue
        print(f"\n## {name}")
        part()
    print("\n## model-mismatch-*-robust-noise")
    noise(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/studies")))
