"""Closed-loop check of the design optimiser (issue #23): the largest tip load each design holds
along 12 directions, beside the static capability along each and the guaranteed force.

The designs are the S3QT preset and the optimised three- and four-quadrotor designs of
`smqt design --optimize` (their base scenarios, ``scenarios/design-s3qt-*-load.toml``, say which
command and seed produced them). Each hovers while a tip force ramps up over 8 s and holds for
2 s, fed forward from the force sensor (four times slower than the cone-angle study's ramp, whose
rate-proportional tip transient leaves 5 cm before the capability is reached); a run is **held**
when the allocation never saturated and the tip stayed within 5 cm.

**Directions**: the 12 vertices of the regular icosahedron (0, ±1, ±φ), (±1, ±φ, 0), (±φ, 0, ±1)
normalised, φ = (1 + √5)/2, in the world NED frame (the tool hovers level and unyawed, so they
are the tool's axes too): evenly spread (every vertex has its five nearest neighbours at
arccos(1/√5) = 63.4°), six antipodal pairs (a load and its opposite), four of them
horizontal. They are not points of the 50-point Fibonacci sphere the optimiser maximises over, so
they test it between its points.

**Loads along direction eₖ**: magnitudes F = j·h (integer j) with h the design's step (≤ 2 % of
its guaranteed force), fine (every step) from 0.7 sₖ to 1.1 sₖ, coarse below (≈ 0.2, 0.4, 0.6 sₖ)
and above (≈ 1.2, 1.3 sₖ), where sₖ is the static capability along eₖ: smqt-core's
``max_load`` with the tool level (``smqt.Model.max_load``; the SOCP of ``smqt design``: the
largest tip force α eₖ held on top of the hover wrench under the cones and the thrust limits).
The study format has vector-valued axes (``values = [[x, y, z], …]``) but no product of a
magnitude and a direction, and a product grid would give every direction the same magnitudes
(sₖ varies 1.05–4 × the guaranteed force: a common grid fine enough would triple the runs); so
each study has one axis on ``disturbances.tip_force[0].force`` listing the force vectors, which
this script writes (``generate``). The direction and the magnitude of a row are its vector's.

**Held load** Hₖ: the largest grid magnitude such that it and every smaller one passed.

**The check** (issue #23: "the closed loop confirms the guaranteed force within 10 %"), per design:

1. Hₖ ≥ 0.9 F_guar for every k (F_guar: the guaranteed force, min over the 50-point sphere, as
   ``smqt design --optimize --json`` reports it; recomputed here with ``max_load`` and compared);
2. 0.9 sₖ ≤ Hₖ and the first failing load ≤ 1.1 sₖ + h for every k: along each direction the
   closed loop holds the static capability within 10 %, and no more than 10 % above it.

    python studies/design_held.py generate [DIR]   # writes DIR/design-s3qt-*-load.toml (studies/)
    smqt sweep studies/design-s3qt-opt4-load.toml -o out/studies/design-s3qt-opt4-load.parquet
    python studies/design_held.py out/studies      # the tables and the check; exit 1 if it fails
"""

from __future__ import annotations

import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import smqt

HERE = Path(__file__).resolve().parent
FORCE = "disturbances.tip_force[0].force"


@dataclass(frozen=True)
class Design:
    """One design of the check: its study's name (= its base scenario's stem), the guaranteed
    force `smqt design --optimize --json` reported for it (N), and the load grid's step (N)."""

    name: str
    label: str
    guaranteed: float
    step: float


DESIGNS = [
    # "before" of `smqt design --optimize designs/s3qt-optimize.toml --json`
    Design("design-s3qt-preset-load", "S3QT preset", 5.682674497009082, 0.1),
    # "after", CMA-ES seed 2, budget 600 (16.530 N reported; 16.409 N with the base scenario's
    # 2-N least axial thrust, which the search did not have: the preset and N = 4 keep theirs)
    Design("design-s3qt-opt3-load", "optimised, N = 3", 16.409369752198817, 0.3),
    # "after", quadrotors = 4, CMA-ES seed 3, budget 2000
    Design("design-s3qt-opt4-load", "optimised, N = 4", 21.42749507599309, 0.4),
]


def icosahedron() -> np.ndarray:
    """The 12 unit vertices (12, 3) of the regular icosahedron, world NED."""
    g = (1.0 + 5.0**0.5) / 2.0
    v = []
    for a in (-1.0, 1.0):
        for b in (-g, g):
            v += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    v = np.array(v)
    return v / np.linalg.norm(v, axis=1)[:, None]


def fibonacci_sphere(n: int) -> np.ndarray:
    """The optimiser's direction set (docs/DESIGN_OPTIMISATION.md): zₖ = 1 − (2k+1)/n,
    θₖ = k π (3 − √5)."""
    k = np.arange(n)
    z = 1.0 - (2.0 * k + 1.0) / n
    th = k * np.pi * (3.0 - 5.0**0.5)
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(th), s * np.sin(th), z], axis=1)


def base_path(d: Design) -> Path:
    return HERE / "scenarios" / f"{d.name}.toml"


def model(d: Design) -> smqt.Model:
    with open(base_path(d), "rb") as f:
        return smqt.Model.from_dict(tomllib.load(f)["model"])


def static_load(m: smqt.Model, e: np.ndarray) -> float:
    """The largest tip force along world direction `e` held with the tool level (N)."""
    wrench = np.concatenate([e, np.cross(np.asarray(m.tip), e)])
    v = m.max_load(np.eye(3), wrench)
    return float("nan") if v is None else v


def guaranteed(m: smqt.Model) -> float:
    """min over the 50-point Fibonacci sphere of the static capability (N)."""
    return min(static_load(m, e) for e in fibonacci_sphere(50))


def magnitudes(s: float, h: float) -> list[float]:
    """The load grid along a direction of static capability `s` (see the module doc)."""
    j = {max(1, round(f * s / h)) for f in (0.2, 0.4, 0.6, 1.2, 1.3)}
    j |= set(range(int(np.floor(0.7 * s / h)), int(np.ceil(1.1 * s / h)) + 1))
    return [k * h for k in sorted(j)]


def check_guaranteed(d: Design, m: smqt.Model) -> None:
    """The recorded guaranteed force against a recomputation (the same SOCP, so to solver
    precision: 1e-6 relative)."""
    g = guaranteed(m)
    if abs(g - d.guaranteed) > 1e-6 * d.guaranteed:
        raise SystemExit(f"{d.name}: guaranteed force {g} N, recorded {d.guaranteed} N")


def generate(out: Path = HERE) -> int:
    """Writes OUT/DESIGN.toml (studies/ by default) for every design."""
    verts = icosahedron()
    total = 0
    for d in DESIGNS:
        m = model(d)
        check_guaranteed(d, m)
        lines = []
        n = 0
        for k, e in enumerate(verts):
            s = static_load(m, e)
            mags = magnitudes(s, d.step)
            n += len(mags)
            lines.append(
                f"  # direction {k}: [{e[0]:.4f}, {e[1]:.4f}, {e[2]:.4f}], static capability "
                f"{s:.3f} N; {len(mags)} loads {mags[0]:.1f}-{mags[-1]:.1f} N"
            )
            for f in mags:
                v = ", ".join(f"{x:.9f}" for x in f * e)
                lines.append(f"  [{v}],")
        total += n
        text = f"""# Closed-loop check of the design optimiser (issue #23): {d.label},
# guaranteed tip force {d.guaranteed:.3f} N (min over the 50-point sphere, tool level). Tip loads
# along the 12 icosahedron vertices (world NED), magnitudes in steps of {d.step:g} N from 0.7 to
# 1.1 x the static capability along each (coarser below and up to 1.3 x): {n} runs. Held = the
# allocation never saturated and the tip stayed within 5 cm. GENERATED by
# `python studies/design_held.py generate` (the directions, the grid and the check are documented
# there); do not edit by hand.
#
#   smqt sweep studies/{d.name}.toml -o out/studies/{d.name}.parquet
#   python studies/design_held.py out/studies
[study]
name = "{d.name}"
description = "{d.label}: tip load along 12 directions x magnitude -> held or not"
base = "scenarios/{d.name}.toml"
seed = 23
metrics = ["tip_max", "infeasible_ticks", "tool_tilt_max", "swing_max", "cone_margin_min"]
keep_logs = "none"

[study.pass]
max_tip_error = 0.05
max_infeasible_ticks = 0

# the tip force (world NED, N): direction x magnitude
[[axis]]
key = "{FORCE}"
values = [
""" + "\n".join(lines) + "\n]\n"
        (out / f"{d.name}.toml").write_text(text)
        print(f"{d.name}: {n} runs")
    print(f"total: {total} runs")
    return 0


@dataclass
class Direction:
    """One direction's closed-loop result."""

    e: np.ndarray
    static: float
    held: float
    first_fail: float | None
    why: str
    tilt_deg: float  # the tool's largest tilt in the first run not held (nan: it diverged)
    on_cone: float | None  # the smallest load whose run had a quadrotor on its cone (N)


# a quadrotor is on its cone when its swing (the angle of its thrust axis from its cone axis)
# is within this of the smallest half-angle φ (rad; 0.06°, the allocation's cone margin at a
# binding cone is ≈ -1e-4 rad in the runs)
ON_CONE = 1e-3


def held(d: Design, rows: list[dict]) -> list[Direction]:
    """Per icosahedron vertex: the held load, the first failing load and why it failed, and
    the smallest load at which a quadrotor reached its cone."""
    verts = icosahedron()
    m = model(d)
    phi = float(np.min(np.asarray(m.cone_half_angles)))
    cone: dict[int, list[float]] = {k: [] for k in range(len(verts))}
    by: dict[int, list[tuple[float, bool, str, float]]] = {k: [] for k in range(len(verts))}
    for r in rows:
        v = np.array(tomllib.loads(f"v = {r[FORCE]}")["v"], dtype=float)
        f = float(np.linalg.norm(v))
        k = int(np.argmax(verts @ (v / f)))
        tilt = np.degrees(r["tool_tilt_max"]) if r["tool_tilt_max"] is not None else np.nan
        by[k].append((f, bool(r["pass"]), r["message"] or "", tilt))
        if r["swing_max"] is not None and r["swing_max"] >= phi - ON_CONE:
            cone[k].append(f)
    out = []
    for k, e in enumerate(verts):
        best, fail, why, tilt = 0.0, None, "", np.nan
        for f, ok, msg, tl in sorted(by[k]):
            if not ok:
                fail, why, tilt = f, msg, tl
                break
            best = f
        on = min(cone[k]) if cone[k] else None
        out.append(Direction(e, static_load(m, e), best, fail, why, tilt, on))
    return out


def reason(msg: str) -> str:
    """The failed criteria of a run's message, short."""
    if "diverged" in msg:
        return "diverged (tool tilt > 75°)" if "tool tilt" in msg else "diverged"
    parts = []
    if "infeasible" in msg:
        parts.append("saturated")
    if "tip" in msg:
        parts.append("tip > 5 cm")
    return " + ".join(parts) or msg[:40]


def report(out_dir: Path) -> int:
    import pyarrow.parquet as pq

    verdicts = []
    for d in DESIGNS:
        path = out_dir / f"{d.name}.parquet"
        if not path.exists():
            print(f"{path}: missing (run the study first)")
            continue
        m = model(d)
        check_guaranteed(d, m)
        cols = [FORCE, "pass", "message", "tool_tilt_max", "swing_max"]
        rows = pq.read_table(path, columns=cols).to_pylist()
        res = held(d, rows)
        fg = d.guaranteed
        print(
            f"\n**{d.label}** (`{d.name}`, {len(rows)} runs): F_guar = {fg:.2f} N, "
            f"grid step {d.step:g} N"
        )
        print(
            "\n| direction (N, E, D) | static sₖ (N) | held Hₖ (N) | first not held (N): why, "
            "tool tilt | Hₖ/sₖ | Hₖ/F_guar | first load with a quadrotor on its cone (/sₖ) |"
        )
        print("|---|---|---|---|---|---|---|")
        ok1 = ok2 = True
        for r in res:
            e = ", ".join(f"{x:+.3f}" for x in r.e)
            if r.first_fail is None:
                ff = "none"
            else:
                tilt = "" if np.isnan(r.tilt_deg) else f", {r.tilt_deg:.1f}°"
                ff = f"{r.first_fail:.1f}: {reason(r.why)}{tilt}"
            on = "never" if r.on_cone is None else f"{r.on_cone / r.static:.2f}"
            print(
                f"| ({e}) | {r.static:.2f} | {r.held:.1f} | {ff} | {r.held / r.static:.3f} | "
                f"{r.held / fg:.2f} | {on} |"
            )
            ok1 &= r.held >= 0.9 * fg
            ok2 &= r.held >= 0.9 * r.static and (
                r.first_fail is not None and r.first_fail <= 1.1 * r.static + d.step
            )
        fcl = min(r.held for r in res)
        ratio = [r.held / r.static for r in res]
        print(
            f"\nclosed-loop guaranteed force min Hₖ = {fcl:.1f} N = {fcl / fg:.3f} F_guar; "
            f"Hₖ/sₖ {min(ratio):.3f}-{max(ratio):.3f}. "
            f"Check 1 (Hₖ ≥ 0.9 F_guar): {'pass' if ok1 else 'FAIL'}; "
            f"check 2 (0.9 sₖ ≤ Hₖ, first failure ≤ 1.1 sₖ + h): {'pass' if ok2 else 'FAIL'}"
        )
        verdicts.append(ok1 and ok2)
    return 0 if verdicts and all(verdicts) else 1


def main(argv: list[str]) -> int:
    if argv[:1] == ["generate"]:
        return generate(Path(argv[1]) if len(argv) > 1 else HERE)
    return report(Path(argv[0] if argv else "out/studies"))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
