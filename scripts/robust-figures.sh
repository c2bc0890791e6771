#!/usr/bin/env bash
# The robust layer's figures (docs/ROBUST.md, "Results"): each case run twice, same seed, with the
# paper's law and with `[controller.robust]` added, and the tip RMS and max printed side by side.
# "2nd order" rows: K₁ = 40 1/s, K₂ = 400 1/s², lead 30 ms; "filter 0.5 s": the measured tip force
# low-passed (`controller.tip_force_filter = 0.5`) before the observer takes it as known; "one
# setting": prediction, K₁ = 15 1/s, K₂ = 400 1/s², lead 30 ms and the filter (docs/ROBUST.md, "One
# setting for every goal").
#
#   ./scripts/robust-figures.sh [SMQT]      # SMQT: the binary (default target/release/smqt)
#
# The scenario variants are made in a temporary folder from the built-ins and the shipped study
# bases: only the key named in each row changes.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
SMQT=${1:-$ROOT/target/release/smqt}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# with_robust IN OUT "KEYS" ["CONTROLLER KEYS"]: OUT = IN with a [controller.robust] table of KEYS
# (\n-separated) and CONTROLLER KEYS (e.g. the tip-force filter) in its [controller] table
with_robust() {
  python3 - "$1" "$2" "$3" "${4:-}" <<'PY'
import sys
src, dst, keys, ctrl = sys.argv[1], sys.argv[2], sys.argv[3].replace("\\n", "\n"), sys.argv[4]
s = open(src).read()
marker = "[controller.gains]"
if keys:
    if marker not in s:
        sys.exit(f"{src}: no {marker} to put [controller.robust] before")
    s = s.replace(marker, "[controller.robust]\n" + keys + "\n\n" + marker, 1)
if ctrl:
    if "\n[controller]\n" in s:
        s = s.replace("\n[controller]\n", "\n[controller]\n" + ctrl + "\n", 1)
    else:
        s = s.replace("[controller.robust]", "[controller]\n" + ctrl + "\n\n[controller.robust]", 1)
open(dst, "w").write(s)
PY
}
# set_key IN OUT 'old line' 'new line' (the first exact line)
set_line() {
  python3 - "$@" <<'PY'
import sys
src, dst, old, new = sys.argv[1:5]
lines = open(src).read().split("\n")
i = lines.index(old)
lines[i] = new
open(dst, "w").write("\n".join(lines))
PY
}
metrics() { # FILE -> "rms max" in mm
  "$SMQT" -q run "$1" --no-log --json 2>/dev/null | python3 -c '
import json, sys
try:
    j = json.load(sys.stdin)
    print("%.2f %.1f" % (1000 * j["tip_error_rms"], 1000 * j["tip_error_max"]))
except Exception:
    print("diverged -")' || true
}
row() { # NAME BASE KEYS [CONTROLLER KEYS]
  local name=$1 base=$2 keys=$3 ctrl=${4:-}
  with_robust "$base" "$TMP/paper.toml" ""
  with_robust "$base" "$TMP/robust.toml" "$keys" "$ctrl"
  read -r p_rms p_max <<<"$(metrics "$TMP/paper.toml")"
  read -r r_rms r_max <<<"$(metrics "$TMP/robust.toml")"
  printf '| %s | %s | %s | %s | %s |\n' "$name" "$p_rms" "$p_max" "$r_rms" "$r_max"
}

PRED='predict = true'
BOTH='predict = true\nobserver_gain = 5.0'
echo "| case (robust keys: see the heading) | paper tip RMS (mm) | paper max (mm) | robust tip RMS (mm) | robust max (mm) |"
echo "|---|---|---|---|---|"
for lat in 0.005 0.010 0.0125 0.020 0.030 0.050; do
  set_line scenarios/s2qt-rectangle.toml "$TMP/rect.toml" "latency = 0.005" "latency = $lat"
  row "Fig. 5 rectangle, latency $lat s, predict" "$TMP/rect.toml" "$PRED"
done
# observer_rows LABEL KEYS [CONTROLLER KEYS]: the built-ins and the mass-mismatch bases, each
# with KEYS
observer_rows() {
  local label=$1 keys=$2 ctrl=${3:-} s base scale
  for s in s2qt-gust s3qt-gust s2qt-impedance s3qt-pose; do
    "$SMQT" scenarios --toml "$s" > "$TMP/$s.toml"
    row "$s, predict + $label" "$TMP/$s.toml" "$keys" "$ctrl"
  done
  for base in s2qt-prototype-move s3qt-move; do
    for scale in 0.7 1.3; do
      cp "studies/scenarios/$base.toml" "$TMP/m.toml"
      printf '\n[mismatch]\ntool_mass_scale = %s\n' "$scale" >> "$TMP/m.toml"
      row "$base, tool mass x $scale, predict + $label" "$TMP/m.toml" "$keys" "$ctrl"
    done
  done
}
row "Fig. 5 rectangle, latency 0.005 s, predict + K_o 5" scenarios/s2qt-rectangle.toml "$BOTH"
observer_rows "K_o 5" "$BOTH"
# the second-order observer (docs/ROBUST.md, "The second-order observer")
SECOND='predict = true\nobserver_gain = 40.0\nobserver_integral_gain = 400.0\nobserver_lead = 0.03'
row "Fig. 5 rectangle, latency 0.005 s, predict + 2nd order" scenarios/s2qt-rectangle.toml "$SECOND"
set_line scenarios/s2qt-rectangle.toml "$TMP/rect.toml" "noise = true" "noise = false"
row "Fig. 5 rectangle, latency 0.005 s, sensor noise off, predict + 2nd order" "$TMP/rect.toml" "$SECOND"
observer_rows "2nd order" "$SECOND"
# the known tip force low-passed (`controller.tip_force_filter`, docs/ROBUST.md "The known wrench")
FILTER='tip_force_filter = 0.5'
row "Fig. 5 rectangle, latency 0.005 s, predict + K_o 5 + filter 0.5 s" scenarios/s2qt-rectangle.toml "$BOTH" "$FILTER"
observer_rows "K_o 5 + filter 0.5 s" "$BOTH" "$FILTER"
row "Fig. 5 rectangle, latency 0.005 s, predict + 2nd order + filter 0.5 s" scenarios/s2qt-rectangle.toml "$SECOND" "$FILTER"
observer_rows "2nd order + filter 0.5 s" "$SECOND" "$FILTER"
# the one setting (docs/ROBUST.md, "One setting for every goal"): every row of the table with it
ONE='predict = true\nobserver_gain = 15.0\nobserver_integral_gain = 400.0\nobserver_lead = 0.03'
for lat in 0.005 0.010 0.0125 0.020 0.030 0.050; do
  set_line scenarios/s2qt-rectangle.toml "$TMP/rect.toml" "latency = 0.005" "latency = $lat"
  row "Fig. 5 rectangle, latency $lat s, one setting" "$TMP/rect.toml" "$ONE" "$FILTER"
done
observer_rows "one setting" "$ONE" "$FILTER"

# docs/ROBUST.md, "The known wrench": the filter's time constant (Fig. 5 and Fig. 6, seed 1) ...

variant() { # BASE KEYS CTRL SEED -> tip RMS (mm)
  with_robust "$1" "$TMP/v.toml" "$2" "$3"
  set_line "$TMP/v.toml" "$TMP/v.toml" "seed = 1" "seed = $4"
  read -r rms _ <<<"$(metrics "$TMP/v.toml")"
  echo "$rms"
}
"$SMQT" scenarios --toml s2qt-impedance > "$TMP/fig6.toml"
echo
echo "| \`tip_force_filter\` | Fig. 5, K_o 5 | Fig. 5, 2nd order | Fig. 6, K_o 5 | Fig. 6, 2nd order |"
echo "|---|---|---|---|---|"
for tau in unset 0.05 0.2 0.5 1.0; do
  ctrl=""; [ "$tau" = unset ] || ctrl="tip_force_filter = $tau"
  printf '| %s | %s | %s | %s | %s |\n' "$tau" \
    "$(variant scenarios/s2qt-rectangle.toml "$BOTH" "$ctrl" 1)" \
    "$(variant scenarios/s2qt-rectangle.toml "$SECOND" "$ctrl" 1)" \
    "$(variant "$TMP/fig6.toml" "$BOTH" "$ctrl" 1)" \
    "$(variant "$TMP/fig6.toml" "$SECOND" "$ctrl" 1)"
done
# ... and Fig. 5 over six noise seeds (mean tip RMS, mm)
echo
echo "| Fig. 5 rectangle, 5 ms, seeds 1–6 | tip RMS per seed (mm) | mean (mm) |"
echo "|---|---|---|"
seeds_row() { # NAME KEYS CTRL
  local v all="" s
  for s in 1 2 3 4 5 6; do
    v=$(variant scenarios/s2qt-rectangle.toml "$2" "$3" "$s")
    all="$all $v"
  done
  printf '| %s |%s | %s |\n' "$1" "$all" \
    "$(python3 -c 'import sys; v=[float(x) for x in sys.argv[1:]]; print("%.2f" % (sum(v) / len(v)))' $all)"
}
seeds_row "paper law" "" ""
seeds_row "predict" "$PRED" ""
seeds_row "predict + K_o 5" "$BOTH" ""
seeds_row "predict + K_o 5 + filter 0.5 s" "$BOTH" "$FILTER"
seeds_row "predict + 2nd order" "$SECOND" ""
seeds_row "predict + 2nd order + filter 0.5 s" "$SECOND" "$FILTER"
seeds_row "one setting" "$ONE" "$FILTER"
# ... and the second order's gains with the filter (docs/ROBUST.md, "The second-order observer
# with the filter"): what the lead buys against gusts and costs in delay margin
echo
echo "| K₁ (1/s) | K₂ (1/s²) | lead (s) | Fig. 5, 5 ms | s2qt-gust | s3qt-gust | Fig. 5, 30 ms | Fig. 5, 50 ms |"
echo "|---|---|---|---|---|---|---|---|"
"$SMQT" scenarios --toml s2qt-gust > "$TMP/g2.toml"
"$SMQT" scenarios --toml s3qt-gust > "$TMP/g3.toml"
set_line scenarios/s2qt-rectangle.toml "$TMP/r30.toml" "latency = 0.005" "latency = 0.030"
set_line scenarios/s2qt-rectangle.toml "$TMP/r50.toml" "latency = 0.005" "latency = 0.050"
for gains in "40 400 0.03" "20 300 0.03" "20 300 0.02" "20 300 0" "25 400 0.02" "25 400 0" "30 225 0.05" "30 400 0.02" \
  "15 400 0.03" "20 400 0.03" "20 500 0.03" "20 600 0.03" "15 500 0.04" "15 600 0.03" "10 500 0.03" "20 500 0.05"; do
  read -r k1 k2 lead <<<"$gains"
  keys="predict = true\nobserver_gain = $k1\nobserver_integral_gain = $k2\nobserver_lead = $lead"
  printf '| %s | %s | %s | %s | %s | %s | %s | %s |\n' "$k1" "$k2" "$lead" \
    "$(variant scenarios/s2qt-rectangle.toml "$keys" "$FILTER" 1)" \
    "$(variant "$TMP/g2.toml" "$keys" "$FILTER" 1)" \
    "$(variant "$TMP/g3.toml" "$keys" "$FILTER" 1)" \
    "$(variant "$TMP/r30.toml" "$keys" "$FILTER" 1)" \
    "$(variant "$TMP/r50.toml" "$keys" "$FILTER" 1)"
done
