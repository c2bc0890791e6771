#!/usr/bin/env bash
# Runs the shipped studies with `smqt sweep` and draws docs/STUDIES.md's plots with `smqt sweep-plot`
# into docs/studies/; prints the cone-angle study's largest-held-load table, the design
# optimiser's closed-loop check (studies/design_held.py) and the two laws side by side
# (studies/both_laws.py: each study X beside its robust twin X-robust, issue #22's goals).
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
for s in s2qt-robustness s2qt-robustness-robust s2qt-robustness-robust2 s2qt-robustness-one; do
  sweep "$s"
  plot "$OUT/$s.parquet" -o "$FIG/$s-tip-rms.png" --x "$GUST" --y sensors.latency --metric tip_rms
  plot "$OUT/$s.parquet" -o "$FIG/$s-pass.png" --x "$GUST" --y sensors.latency --metric pass
done

MASS=mismatch.tool_mass_scale
COM='mismatch.tool_com_offset[2]'
for law in "" -robust -one; do # the paper's law, its robust twin, the one setting (same grid and seeds)
  sweep "model-mismatch-s2qt$law"
  sweep "model-mismatch-s3qt$law"
  # the S2QT table has two roll dampings: one figure each
  "$PY" - "$OUT" "$law" <<'PY'
import sys, pyarrow.compute as pc, pyarrow.parquet as pq
out, law = sys.argv[1], sys.argv[2]
t = pq.read_table(f"{out}/model-mismatch-s2qt{law}.parquet")
k = t.column("controller.roll_damping")
pq.write_table(t.filter(pc.equal(k, 0.0)), f"{out}/model-mismatch-s2qt{law}-no-damping.parquet")
pq.write_table(t.filter(pc.greater(k, 0.0)), f"{out}/model-mismatch-s2qt{law}-damping.parquet")
PY
  plot "$OUT/model-mismatch-s2qt$law-damping.parquet" -o "$FIG/model-mismatch-s2qt$law.png" --x "$MASS" --y "$COM" --metric tip_rms
  plot "$OUT/model-mismatch-s2qt$law-no-damping.parquet" -o "$FIG/model-mismatch-s2qt$law-no-damping.png" --x "$MASS" --y "$COM" --metric tip_rms
  plot "$OUT/model-mismatch-s3qt$law.parquet" -o "$FIG/model-mismatch-s3qt$law.png" --x "$MASS" --y "$COM" --metric tip_rms
done
# the robust twins' final tip error with the sensor noise on and off (printed by both_laws.py)
sweep model-mismatch-s2qt-robust-noise
sweep model-mismatch-s3qt-robust-noise

PHI='model.attachments[*].phi_deg'
LOAD='disturbances.tip_force[0].force[0]'
for s in cone-angle-load cone-angle-load-robust; do
  sweep "$s"
  "$PY" - "$OUT" "$s" <<'PY'
import sys, pyarrow.compute as pc, pyarrow.parquet as pq
out, s = sys.argv[1], sys.argv[2]
t = pq.read_table(f"{out}/{s}.parquet")
pq.write_table(t.filter(pc.equal(t.column("reference.attitude_deg[2]"), 0.0)), f"{out}/{s}-along.parquet")
PY
  plot "$OUT/$s-along.parquet" -o "$FIG/$s-along.png" --x "$PHI" --y "$LOAD" --metric pass
  plot "$OUT/$s.parquet" -o "$FIG/$s.png" --x "$PHI" --y "$LOAD" --metric pass
done
"$PY" studies/held_load.py "$OUT/cone-angle-load.parquet"

# issue #23: the closed-loop check of the design optimiser (the S3QT preset, the optimised N = 3 and
# N = 4 designs; 12 load directions each). design_held.py exits 1 when a design fails the check.
for d in design-s3qt-preset-load design-s3qt-opt3-load design-s3qt-opt4-load; do sweep "$d"; done
"$PY" studies/design_held.py "$OUT" || echo "design_held.py: the closed loop does not confirm every design within 10 % (docs/STUDIES.md)"

# issue #22: each study beside its robust twin, and the goals (docs/STUDIES.md, "Both laws side by side")
"$PY" studies/both_laws.py "$OUT"
