#!/usr/bin/env bash
# Study throughput (issue #13): runs per second of a 200-run study of a 5-s scenario on 1 worker
# vs all cores (`smqt sweep`; goal: >= 1.8x on 2 cores), and the Ray executor of smqt.sweep vs
# the local one (goal: >= 80 %), side by side in one run on one machine. Also prints the CPU
# time per run (a scaling figure that does not depend on what else the machine runs) and the
# machine's load during each measurement.
#
#   benches/sweep.sh                         # builds target/release/smqt if needed, 3 reps
#   SMQT_BIN=path/to/smqt REPS=5 RUNS=200 benches/sweep.sh
#   NO_RAY=1 benches/sweep.sh                # CLI only
#
# Needs the smqt wheel, pyarrow and ray in ./.venv (tests/python/requirements.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${SMQT_BIN:-target/release/smqt}
if [ ! -x "$BIN" ]; then
  cargo build --release -p smqt-cli
  BIN=target/release/smqt
fi
PY=${PYTHON:-.venv/bin/python}
extra=()
if [ "${NO_RAY:-0}" = "1" ]; then extra+=(--no-ray); fi
exec "$PY" benches/sweep_bench.py --bin "$BIN" --runs "${RUNS:-200}" --reps "${REPS:-3}" "${extra[@]}"
