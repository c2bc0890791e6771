#!/usr/bin/env bash
# Runs the shipped studies with `smqt sweep` and draws docs/STUDIES.md's plots with `smqt sweep-plot`
# into docs/studies/; prints the cone-angle study's largest-held-load table and the design
# optimiser's closed-loop check (studies/design_held.py).
#
#   studies/run_all.sh                 # all cores; results in out/studies/*.parquet
#   WORKERS=1 SMQT_BIN=path/to/smqt studies/run_all.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${SMQT_BIN:-target/release/smqt}
PY=${PYTHON:-.venv/bin/python}
OUT=${OUT:-out/studies}
FIG=docs/studies
mkdir -p "$OUT" "$FIG"
workers=()
if [ -n "${WORKERS:-}" ]; then workers=(--workers "$WORKERS"); fi

sweep() { # study name
  local t0 t1
  t0=$(date +%s.%N)
  # exit code 1 = some runs failed their pass criteria: expected in a study
  "$BIN" sweep "studies/$1.toml" -o "$OUT/$1.parquet" "${workers[@]}" || [ $? -eq 1 ]
  t1=$(date +%s.%N)
  echo "$1: $(awk -v a="$t0" -v b="$t1" 'BEGIN {printf "%.1f", b - a}') s"
}
plot() { "$BIN" sweep-plot "$@"; }

GUST='disturbances.wind.gusts[0].peak[1]'
sweep s2qt-robustness
plot "$OUT/s2qt-robustness.parquet" -o "$FIG/s2qt-robustness-tip-rms.png" --x "$GUST" --y sensors.latency --metric tip_rms
plot "$OUT/s2qt-robustness.parquet" -o "$FIG/s2qt-robustness-pass.png" --x "$GUST" --y sensors.latency --metric pass

MASS=mismatch.tool_mass_scale
COM='mismatch.tool_com_offset[2]'
sweep model-mismatch-s2qt
sweep model-mismatch-s3qt
# the S2QT table has two roll dampings: one figure each
"$PY" - "$OUT" <<'PY'
import sys, pyarrow.compute as pc, pyarrow.parquet as pq
out = sys.argv[1]
t = pq.read_table(f"{out}/model-mismatch-s2qt.parquet")
k = t.column("controller.roll_damping")
pq.write_table(t.filter(pc.equal(k, 0.0)), f"{out}/model-mismatch-s2qt-no-damping.parquet")
pq.write_table(t.filter(pc.greater(k, 0.0)), f"{out}/model-mismatch-s2qt-damping.parquet")
PY
plot "$OUT/model-mismatch-s2qt-damping.parquet" -o "$FIG/model-mismatch-s2qt.png" --x "$MASS" --y "$COM" --metric tip_rms
plot "$OUT/model-mismatch-s2qt-no-damping.parquet" -o "$FIG/model-mismatch-s2qt-no-damping.png" --x "$MASS" --y "$COM" --metric tip_rms
plot "$OUT/model-mismatch-s3qt.parquet" -o "$FIG/model-mismatch-s3qt.png" --x "$MASS" --y "$COM" --metric tip_rms

PHI='model.attachments[*].phi_deg'
LOAD='disturbances.tip_force[0].force[0]'
sweep cone-angle-load
"$PY" - "$OUT" <<'PY'
import sys, pyarrow.compute as pc, pyarrow.parquet as pq
out = sys.argv[1]
t = pq.read_table(f"{out}/cone-angle-load.parquet")
pq.write_table(t.filter(pc.equal(t.column("reference.attitude_deg[2]"), 0.0)), f"{out}/cone-angle-load-along.parquet")
PY
plot "$OUT/cone-angle-load-along.parquet" -o "$FIG/cone-angle-load-along.png" --x "$PHI" --y "$LOAD" --metric pass
plot "$OUT/cone-angle-load.parquet" -o "$FIG/cone-angle-load.png" --x "$PHI" --y "$LOAD" --metric pass
"$PY" studies/held_load.py "$OUT/cone-angle-load.parquet"

# issue #23: the closed-loop check of the design optimiser (the S3QT preset, the optimised N = 3 and
# N = 4 designs; 12 load directions each). design_held.py exits 1 when a design fails the check.
for d in design-s3qt-preset-load design-s3qt-opt3-load design-s3qt-opt4-load; do sweep "$d"; done
"$PY" studies/design_held.py "$OUT" || echo "design_held.py: the closed loop does not confirm every design within 10 % (docs/STUDIES.md)"
