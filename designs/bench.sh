#!/usr/bin/env bash
# The speed benchmark of docs/DESIGN_OPTIMISATION.md (issue #23): one N = 4 optimisation of the
# shipped problem (designs/s3qt-optimize.toml with `quadrotors = 4`) over a 200-direction
# Fibonacci sphere, on every core, timed end to end (the CLI run, wall clock). Force closure is
# not required here, so that every evaluation solves its 200 SOCPs (with it, seed 1 finds no
# design with closure in 600 evaluations and most evaluations end at the closure test). Printed with the
# evaluations, the objective's SOCPs per second and the guaranteed force before and after. The
# inner SOCP's own cost is criterion's: `cargo bench --bench design`.
#   designs/bench.sh [SMQT_BINARY] [BUDGET]
set -euo pipefail
cd "$(dirname "$0")/.."
smqt=${1:-target/release/smqt}
budget=${2:-600}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed "s/^symmetry = .*/quadrotors = 4\nsymmetry = \"rotational\"/; s/^points = .*/points = 200/;
     s/^budget = .*/budget = $budget/; s/^force_closure = .*/force_closure = false/" \
  designs/s3qt-optimize.toml > "$tmp/n4.toml"
start=$(date +%s.%N)
"$smqt" design --json --optimize "$tmp/n4.toml" > "$tmp/out.json"
end=$(date +%s.%N)
python3 - "$tmp/out.json" "$start" "$end" "$(nproc)" <<'PY'
import json, sys
o = json.load(open(sys.argv[1]))
wall = float(sys.argv[3]) - float(sys.argv[2])
socps = o["evaluations"] * len(o["directions"])
print(f"N = {o['quadrotors']}, {len(o['directions'])} directions, {o['algorithm']} seed {o['seed']}, "
      f"{o['evaluations']} evaluations ({o['generations']} generations), {sys.argv[4]} cores: "
      f"{wall:.1f} s wall, {socps} SOCPs ({socps / wall:.0f}/s); guaranteed tip force "
      f"{o['before']['guaranteed']:.2f} N (start) -> {o['after']['guaranteed']:.2f} N")
PY
