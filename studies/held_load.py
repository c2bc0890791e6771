"""The largest held tip load of ``cone-angle-load.toml``'s results, beside the static capability.

For each cone half-angle φ and load direction ψ (the tool's yaw from the world-N load: 0° = along
the joint line, 90° = across it) the closed-loop figure is the largest load F such that every
load ≤ F of the grid passed (allocation never saturated, tip within 5 cm; the grid step is the
resolution). The static figure is smqt-core's capability analysis for the same direction with the
tool level (``smqt.Model.max_load``: the largest tip force along the direction that the cones
and thrust limits allow on top of the hover wrench).

    .venv/bin/python studies/held_load.py out/cone-angle-load.parquet   # prints a Markdown table
"""

from __future__ import annotations

import sys
from collections import defaultdict

import numpy as np
import pyarrow.parquet as pq

import smqt

PHI = "model.attachments[*].phi_deg"
PSI = "reference.attitude_deg[2]"
LOAD = "disturbances.tip_force[0].force[0]"


def static_load(phi_deg: float, psi_deg: float) -> float:
    """Capability analysis: the largest tip force along world N held with the tool level and
    yawed by ψ (S2QT prototype geometry with every cone at φ)."""
    model = smqt.Model.from_dict(
        {
            "preset": "s2qt-prototype",
            "attachments": [
                {"r": [-0.35, 0.0, -0.05], "p": [0.0, 0.0, 1.0], "phi_deg": phi_deg},
                {"r": [0.35, 0.0, -0.05], "p": [0.0, 0.0, 1.0], "phi_deg": phi_deg},
            ],
        }
    )
    r0 = smqt.rotation_from_rpy(0.0, 0.0, np.radians(psi_deg))
    f = r0.T @ np.array([1.0, 0.0, 0.0])  # the load in the tool frame
    wrench = np.concatenate([f, np.cross(np.asarray(model.tip), f)])
    v = model.max_load(r0, wrench)
    return float("nan") if v is None else v


def held(rows) -> dict:
    """(φ, ψ) -> largest F whose every smaller grid load passed."""
    by = defaultdict(list)
    for r in rows:
        by[(r[PHI], r[PSI])].append((r[LOAD], r["pass"]))
    out = {}
    for k, v in by.items():
        best = 0.0
        for load, ok in sorted(v):
            if not ok:
                break
            best = load
        out[k] = best
    return out


def main(path: str) -> int:
    rows = pq.read_table(path, columns=[PHI, PSI, LOAD, "pass"]).to_pylist()
    h = held(rows)
    phis = sorted({k[0] for k in h})
    psis = sorted({k[1] for k in h})
    head = " | ".join(f"ψ = {p:g}°: closed loop / static" for p in psis)
    print(f"| φ | {head} |")
    print("|---|" + "---|" * len(psis))
    for phi in phis:
        cells = [f"{h[(phi, psi)]:.1f} / {static_load(phi, psi):.2f} N" for psi in psis]
        print(f"| {phi:g}° | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "out/cone-angle-load.parquet"))
