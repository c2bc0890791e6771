#!/usr/bin/env bash
# The headline table of docs/DESIGN_OPTIMISATION.md: the guaranteed all-direction tip force (50-point
# sphere, tool level) of the optimised N = 3, 4, 6 designs against the S3QT preset's geometry
# evenly spaced for N (radius 0.45 m, height -0.05 m, axes 30 deg outward, phi 65 deg), same
# quadrotors, tool and tip. Each design: designs/s3qt-optimize.toml with `quadrotors = N`, the
# given algorithm and budget, seeds 1..5 (the best of the five is reported, with the spread).
#   designs/headline.sh [SMQT_BINARY] [ALGORITHM] [BUDGET]
set -euo pipefail
cd "$(dirname "$0")/.."
smqt=${1:-target/release/smqt}
alg=${2:-cmaes}
budget=${3:-2000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
value() { "$smqt" design --json --optimize "$1" | python3 -c 'import json,sys; o=json.load(sys.stdin); print("%.2f" % (o["after"]["guaranteed"] or 0.0))'; }
echo "| N | preset geometry, evenly spaced (N) | optimised, best of seeds 1-5 (N) | seeds 1-5 (N) |"
echo "|---|---|---|---|"
for n in 3 4 6; do
  sed "s/^symmetry = .*/quadrotors = $n\nsymmetry = \"rotational\"/" designs/s3qt-optimize.toml > "$tmp/base.toml"
  # the reference: every variable fixed at the preset's attachment 1
  sed 's/^r_min = .*/r_min = [0.45, 0.0, -0.05]/; s/^r_max = .*/r_max = [0.45, 0.0, -0.05]/;
       s/^tilt_deg = .*/tilt_deg = [30.0, 30.0]/; s/^azimuth_deg = .*/azimuth_deg = [0.0, 0.0]/;
       s/^phi_deg = .*/phi_deg = [65.0, 65.0]/' "$tmp/base.toml" > "$tmp/ref.toml"
  ref=$(value "$tmp/ref.toml")
  all=()
  for seed in 1 2 3 4 5; do
    sed "s/^algorithm = .*/algorithm = \"$alg\"/; s/^seed = .*/seed = $seed/; s/^budget = .*/budget = $budget/" \
      "$tmp/base.toml" > "$tmp/opt.toml"
    all+=("$(value "$tmp/opt.toml")")
  done
  best=$(printf '%s\n' "${all[@]}" | sort -g | tail -1)
  echo "| $n | $ref | $best | ${all[*]} |"
done
