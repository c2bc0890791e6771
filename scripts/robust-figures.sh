#!/usr/bin/env bash
# The robust layer's figures (docs/ROBUST.md, "Results"): each case run twice, same seed, with the
# paper's law and with `[controller.robust]` added, and the tip RMS and max printed side by side.
# "2nd order" rows: K₁ = 40 1/s, K₂ = 400 1/s², lead 30 ms.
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

# with_robust IN OUT "KEYS": OUT = IN with a [controller.robust] table of KEYS (\n-separated)
with_robust() {
  python3 - "$1" "$2" "$3" <<'PY'
import sys
src, dst, keys = sys.argv[1], sys.argv[2], sys.argv[3].replace("\\n", "\n")
s = open(src).read()
if keys:
    marker = "[controller.gains]"
    if marker not in s:
        sys.exit(f"{src}: no {marker} to put [controller.robust] before")
    s = s.replace(marker, "[controller.robust]\n" + keys + "\n\n" + marker, 1)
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
row() { # NAME BASE KEYS
  local name=$1 base=$2 keys=$3
  with_robust "$base" "$TMP/paper.toml" ""
  with_robust "$base" "$TMP/robust.toml" "$keys"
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
# observer_rows LABEL KEYS: the built-ins and the mass-mismatch bases, each with KEYS
observer_rows() {
  local label=$1 keys=$2 s base scale
  for s in s2qt-gust s3qt-gust s2qt-impedance s3qt-pose; do
    "$SMQT" scenarios --toml "$s" > "$TMP/$s.toml"
    row "$s, predict + $label" "$TMP/$s.toml" "$keys"
  done
  for base in s2qt-prototype-move s3qt-move; do
    for scale in 0.7 1.3; do
      cp "studies/scenarios/$base.toml" "$TMP/m.toml"
      printf '\n[mismatch]\ntool_mass_scale = %s\n' "$scale" >> "$TMP/m.toml"
      row "$base, tool mass x $scale, predict + $label" "$TMP/m.toml" "$keys"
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
