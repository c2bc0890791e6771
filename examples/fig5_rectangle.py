"""A figure like the paper's Fig. 5: the S2QT tool tip tracking a rectangle (built-in scenario
`s2qt-rectangle`, rapier multibody plant), drawn with matplotlib to a PNG.

    .venv/bin/python examples/fig5_rectangle.py [-o fig5.png] [--duration SECONDS]

Panels: (a) the tip's path seen from above (East vs North) against the reference rectangle;
(b) tip position per axis against the reference; (c) tip tracking error |y - y_d| (cm);
(d) thrust magnitudes and joint swing angles against the cone limit.
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import smqt  # noqa: E402


def main(argv=None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="fig5_rectangle.png")
    ap.add_argument("--duration", type=float, default=None, help="override the scenario duration (s)")
    args = ap.parse_args(argv)

    r = smqt.run("s2qt-rectangle", duration=args.duration)
    model = smqt.Model.from_dict(r.scenario["model"])
    t, y, yd = r.t, r.tip_position, r.tip_reference
    err_cm = 100 * np.linalg.norm(y - yd, axis=1)

    fig, ax = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    a = ax[0, 0]
    a.plot(yd[:, 1], yd[:, 0], "k--", lw=1, label="reference $y_d$")
    a.plot(y[:, 1], y[:, 0], "C0", lw=1.5, label="tool tip $y$")
    a.set_xlabel("East (m)")
    a.set_ylabel("North (m)")
    a.set_aspect("equal", adjustable="datalim")
    a.set_title("(a) tip path, top view")
    a.legend(loc="best")

    a = ax[0, 1]
    for k, name in enumerate("NED"):
        a.plot(t, y[:, k], f"C{k}", label=f"$y_{name}$")
        a.plot(t, yd[:, k], f"C{k}--", lw=1)
    a.set_xlabel("t (s)")
    a.set_ylabel("tip position (m)")
    a.set_title("(b) tip position (dashed: reference)")
    a.legend(loc="best")

    a = ax[1, 0]
    a.plot(t, err_cm, "C3")
    a.axhline(5.0, color="k", ls=":", lw=1, label="5 cm (paper's flight result)")
    a.set_xlabel("t (s)")
    a.set_ylabel("|y - y_d| (cm)")
    a.set_title(f"(c) tracking error: RMS {100 * r.metrics['tip_rms']:.2f} cm, max {100 * r.metrics['tip_max']:.2f} cm")
    a.legend(loc="best")

    a = ax[1, 1]
    for i in range(r.n):
        a.plot(t, r.thrust[:, i], f"C{i}", label=f"$\\lambda_{i + 1}$ (N)")
    a.set_xlabel("t (s)")
    a.set_ylabel("thrust (N)")
    b = a.twinx()
    for i in range(r.n):
        b.plot(t, np.degrees(r.swing[:, i]), f"C{i}:", lw=1)
    b.axhline(np.degrees(model.cone_half_angles[0]), color="k", ls="--", lw=1)
    b.set_ylabel("joint swing (deg, dotted; dashed: cone limit)")
    a.set_title("(d) thrusts and joint swing")
    a.legend(loc="best")

    fig.suptitle("S2QT rectangle tracking (cf. Fig. 5 of Nguyen, Park & Lee, IROS 2015)")
    fig.savefig(args.output, dpi=120)
    print(f"wrote {args.output}: {len(t)} ticks, tip RMS {100 * r.metrics['tip_rms']:.2f} cm")
    return args.output


if __name__ == "__main__":
    main()
