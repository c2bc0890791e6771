"""Per-call cost of smqt.allocate from Python against the same SOCP (6)-(7) written in cvxpy with
parameters (DPP: compiled once, re-solved with new F_d, M_d) and re-solved by clarabel.

    .venv/bin/python benches/python_allocate.py            # S3QT preset, 2000 calls each
    .venv/bin/python benches/python_allocate.py --preset s2qt-prototype --calls 5000

Prints the median per-call times and the ratio (goal: smqt ≥ 100× faster). Both sides get the
same sequence of feasible wrenches (hover plus random lateral forces and moments); the answers are
checked to agree before timing.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import cvxpy as cp
import numpy as np

import smqt


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def cvxpy_problem(model):
    n = model.n
    G = cp.Variable((n, 3))
    F = cp.Parameter(3)
    M = cp.Parameter(3)
    cons = [cp.sum(G, axis=0) == F]
    mom = 0
    for i in range(n):
        mom = mom + skew(model.attachment_points[i]) @ G[i]
        cons.append(cp.SOC(model.cone_axes[i] @ G[i] / math.cos(model.cone_half_angles[i]), G[i]))
        cons.append(cp.norm(G[i]) <= model.thrust_max[i])
    cons.append(mom == M)
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(G)), cons)
    assert prob.is_dpp()
    return prob, G, F, M


def wrenches(model, count, seed=3):
    d = model.to_dict()
    mi = np.array([q["mass"] for q in d["quadrotors"]])
    s = (mi[:, None] * model.attachment_points).sum(0)
    f0 = np.array([0, 0, model.mass_total * model.g])
    m0 = model.g * np.cross(s, [0, 0, 1])
    rng = np.random.default_rng(seed)
    out = []
    n = model.actuation().missing_direction
    for _ in range(count):
        w = np.concatenate([f0 + rng.normal(scale=[2.0, 2.0, 1.0]), m0 + rng.normal(scale=0.2, size=3)])
        if n is not None:  # S2QT: keep the wrench producible (no moment about the joint line)
            w = w - n * (n @ w)
        out.append((w[:3].copy(), w[3:].copy()))
    return out


def time_calls(fn, args, repeat=5):
    per_call = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for a in args:
            fn(*a)
        per_call.append((time.perf_counter() - t0) / len(args))
    return statistics.median(per_call)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="s3qt")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--method", default="realtime")
    args = ap.parse_args()
    model = smqt.Model.preset(args.preset)
    ws = wrenches(model, args.calls)
    prob, G, F, M = cvxpy_problem(model)

    def cvx(f, m):
        F.value, M.value = f, m
        prob.solve(solver=cp.CLARABEL, warm_start=True)
        return G.value

    # agreement first
    for f, m in ws[:20]:
        a = smqt.allocate(model, f, m, method=args.method)
        g = cvx(f, m)
        assert a.status == "optimal" and np.allclose(a.gammas, g, atol=1e-4 * np.abs(g).max()), (a, g)

    cvx_calls = ws[: max(50, args.calls // 10)]
    t_cvx = time_calls(cvx, cvx_calls, repeat=3)
    t_smqt = time_calls(lambda f, m: smqt.allocate(model, f, m, method=args.method), ws)
    alloc = smqt.Allocator(model, method=args.method)
    t_warm = time_calls(alloc.allocate, ws)
    print(f"preset {args.preset} (N = {model.n}), method {args.method}")
    print(f"  cvxpy DPP + clarabel re-solve : {t_cvx * 1e6:10.1f} us/call ({len(cvx_calls)} calls)")
    print(f"  smqt.allocate (stateless)     : {t_smqt * 1e6:10.2f} us/call ({len(ws)} calls)")
    print(f"  smqt.Allocator (warm start)   : {t_warm * 1e6:10.2f} us/call")
    print(f"  ratio cvxpy / smqt.allocate   : {t_cvx / t_smqt:10.0f}x   (goal >= 100x)")


if __name__ == "__main__":
    main()
