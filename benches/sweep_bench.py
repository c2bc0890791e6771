"""Study throughput, side by side in one process on one machine (run by benches/sweep.sh).

A 200-run study of a 5-s scenario (the built-in ``s2qt-gust`` shortened to 5 s, 200 seeds of its
sensor noise: a Monte Carlo over the noise) is run

1. by the CLI, ``smqt sweep STUDY -o OUT.parquet --workers 1`` and with all cores, and by
   ``smqt.sweep(study, workers=1 | all)``, alternating, REPS times each: runs per second (median
   of wall time) and the CPU time per run (user + sys), whose ratio between 1 and all workers is
   the scaling an otherwise idle machine would give;
2. from Python, ``smqt.sweep(study, "local")`` and ``smqt.sweep(study, "ray")`` on a local Ray
   cluster of all cores (started once, outside the timing; one warm-up sweep first), alternating:
   the Ray executor's throughput relative to the local one;
3. Ray's cost per task: a round trip of a task running an empty batch (the worker's compiled
   study cached), and the cost of compiling the study (``smqt._native.Study(text)``), which a
   worker pays once per study.

Prints a Markdown table and the machine's load (1-min load average before/after and the share of
CPU time spent by other processes during each measurement, from /proc/stat).

    .venv/bin/python benches/sweep_bench.py --bin target/release/smqt [--runs 200] [--reps 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def cpu_jiffies():
    """(busy, total) jiffies of the whole machine since boot (/proc/stat)."""
    with open("/proc/stat") as f:
        parts = [int(x) for x in f.readline().split()[1:]]
    idle = parts[3] + parts[4]
    total = sum(parts[:8])
    return total - idle, total


def own_cpu():
    """CPU seconds of this process and its finished children."""
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


class Measure:
    """Wall time, this process tree's CPU time, and the machine's busy CPU time over a block."""

    def __enter__(self):
        self.j0 = cpu_jiffies()
        self.c0 = own_cpu()
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.t0
        self.cpu = own_cpu() - self.c0
        j1 = cpu_jiffies()
        hz = os.sysconf("SC_CLK_TCK")
        self.machine_busy = (j1[0] - self.j0[0]) / hz  # CPU-seconds, everyone
        self.machine_total = (j1[1] - self.j0[1]) / hz
        return False


def write_study(tmp: Path, runs: int) -> Path:
    import smqt

    base = smqt.scenario_dict("s2qt-gust")
    base["duration"] = 5.0
    (tmp / "base.toml").write_text(smqt.scenario_toml(base))
    study = tmp / "bench.toml"
    study.write_text(
        f"""[study]
name = "bench-200"
base = "base.toml"
seed = 7
metrics = ["tip_rms", "tip_max", "tool_tilt_max"]

[[axis]]
key = "seed"
values = [{", ".join(str(i) for i in range(runs))}]
"""
    )
    return study


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/smqt")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--no-ray", action="store_true")
    a = ap.parse_args()

    import smqt
    from smqt import _native

    ncpu = os.cpu_count() or 1
    load0 = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        study = write_study(tmp, a.runs)
        n = _native.Study(str(study)).n_runs
        assert n == a.runs, (n, a.runs)

        # 1. 1 worker vs all cores, alternating: the CLI (if it has `sweep`) and smqt.sweep
        has_cli = subprocess.run([a.bin, "sweep", "--help"], capture_output=True).returncode == 0
        scale = {}
        for label in (["cli"] if has_cli else []) + ["py"]:
            ms_by_w = {1: [], ncpu: []}
            for _ in range(a.reps):
                for w in (1, ncpu):
                    with Measure() as m:
                        if label == "cli":
                            out = tmp / f"out{w}.parquet"
                            args = [a.bin, "sweep", str(study), "-o", str(out), "--workers", str(w)]
                            subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                        else:
                            smqt.sweep(str(study), workers=w, progress=False)
                    ms_by_w[w].append(m)
            for w, ms in ms_by_w.items():
                wall = statistics.median(x.wall for x in ms)
                cpu = statistics.median(x.cpu for x in ms)
                other = statistics.median(max(0.0, x.machine_busy - x.cpu) / x.wall for x in ms)
                name = f"`smqt sweep --workers {w}`" if label == "cli" else f"`smqt.sweep(workers={w})`"
                rows.append((name, n / wall, 1e3 * cpu / n, other))
            wall1 = statistics.median(x.wall for x in ms_by_w[1])
            walln = statistics.median(x.wall for x in ms_by_w[ncpu])
            c1 = statistics.median(x.cpu for x in ms_by_w[1]) / a.runs
            cn = statistics.median(x.cpu for x in ms_by_w[ncpu]) / a.runs
            # CPU-bound scaling: what the workers would give if each had a whole core
            scale[label] = (wall1 / walln, c1, cn, ncpu * c1 / cn)

        # 2. Python local vs Ray
        ray_ratio = None
        overhead = compile_s = None
        if not a.no_ray:
            import ray

            ray.init(num_cpus=ncpu, include_dashboard=False, log_to_driver=False)
            try:
                smqt.sweep(str(study), executor="ray", progress=False)  # warm-up: workers up
                py = {"local": [], "ray": []}
                for _ in range(a.reps):
                    for ex in ("local", "ray"):
                        with Measure() as m:
                            t = smqt.sweep(str(study), executor=ex, progress=False)
                        assert t.num_rows == n
                        py[ex].append(m)
                for ex, ms in py.items():
                    wall = statistics.median(x.wall for x in ms)
                    other = statistics.median(max(0.0, x.machine_busy - x.cpu) / x.wall for x in ms)
                    # Ray's workers are not this process's children: no CPU figure for them
                    cpu = statistics.median(x.cpu for x in ms) if ex == "local" else float("nan")
                    rows.append((f'`smqt.sweep(executor="{ex}")`', n / wall, 1e3 * cpu / n, other))
                ray_ratio = statistics.median(x.wall for x in py["local"]) / statistics.median(
                    x.wall for x in py["ray"]
                )

                # 3. per-task overhead and compile cost
                from smqt.sweep import _worker_run_batch

                mod = sys.modules["smqt.sweep"]  # the module (smqt.sweep is the function)
                source = mod._portable(mod._source(str(study)))
                remote = ray.remote(num_cpus=1)(_worker_run_batch)
                ref = ray.put(source)
                ray.get([remote.remote(ref, []) for _ in range(4 * ncpu)])  # every worker compiles
                k = 400
                t0 = time.perf_counter()
                ray.get([remote.remote(ref, []) for _ in range(k)])
                overhead = (time.perf_counter() - t0) * ncpu / k  # CPU-parallel round trips
                t0 = time.perf_counter()
                for _ in range(5):
                    _native.Study(*source)
                compile_s = (time.perf_counter() - t0) / 5
            finally:
                ray.shutdown()
    load1 = os.getloadavg()

    print(f"machine: {ncpu} CPUs; 1-min load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    print(f"study: {a.runs} runs of s2qt-gust shortened to 5 s (rapier, 1 kHz physics), median of {a.reps}")
    print()
    print("| executor | runs/s | CPU ms per run | other processes' load during it (cores) |")
    print("|---|---|---|---|")
    for name, rate, cpu_ms, other in rows:
        cpu_txt = "—" if cpu_ms != cpu_ms else f"{cpu_ms:.1f}"
        print(f"| {name} | {rate:.1f} | {cpu_txt} | {other:.2f} |")
    print()
    for label, (s1, c1, cn, bound) in scale.items():
        what = "smqt sweep (CLI)" if label == "cli" else "smqt.sweep local"
        print(f"{what}: scaling {ncpu} workers / 1 worker (wall) {s1:.2f}x; CPU per run "
              f"{1e3 * c1:.1f} ms (1 worker), {1e3 * cn:.1f} ms ({ncpu} workers) -> CPU-bound "
              f"scaling {bound:.2f}x (what an otherwise idle machine would give)")
    if "cli" not in scale:
        print("(the smqt binary has no `sweep` command: CLI rows skipped)")
    if ray_ratio is not None:
        print(f"Ray executor / local executor throughput: {100 * ray_ratio:.0f} %")
    if overhead is not None:
        print(f"Ray task round trip (empty batch, compiled study cached): {1e3 * overhead:.2f} ms; "
              f"study compile: {1e3 * compile_s:.2f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
