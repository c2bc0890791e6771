#!/usr/bin/env bash
# The cost of MCAP logging: a 10-s `s3qt-pose` run with and without a log (goal: logging adds < 20 %).
#
#   benches/cli_logging.sh            # builds target/release/smqt if needed, 3 runs each
#   SMQT_BIN=path/to/smqt RUNS=5 benches/cli_logging.sh
#
# Prints the median wall time of each variant, the overhead and the log size.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-3}
SCENARIO=${SCENARIO:-s3qt-pose}
DURATION=${DURATION:-10}
BIN=${SMQT_BIN:-target/release/smqt}
if [ ! -x "$BIN" ]; then
  cargo build --release -p smqt-cli
  BIN=target/release/smqt
fi
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

time_run() { # args: label, smqt args...
  local label=$1; shift
  local times=()
  for _ in $(seq "$RUNS"); do
    local t0 t1
    t0=$(date +%s.%N)
    # exit code 1 = the shortened run misses the scenario's pass criteria: fine for timing
    "$BIN" run --builtin "$SCENARIO" --duration "$DURATION" --quiet "$@" >/dev/null 2>&1 || [ $? -eq 1 ]
    t1=$(date +%s.%N)
    times+=("$(awk -v a="$t0" -v b="$t1" 'BEGIN {print b - a}')")
  done
  printf '%s\n' "${times[@]}" | median
}

no_log=$(time_run "no log" --no-log)
with_log=$(time_run "log" -o "$OUT/run.mcap")
size=$(stat -c %s "$OUT/run.mcap")
overhead=$(awk -v a="$no_log" -v b="$with_log" 'BEGIN {print 100 * (b - a) / a}')
frames=$({ "$BIN" summary "$OUT/run.mcap" --json || true; } | python3 -c 'import json,sys; print(json.load(sys.stdin)["frames"])')

printf 'scenario          %s, %s s simulated, %s runs each (median)\n' "$SCENARIO" "$DURATION" "$RUNS"
printf 'wall, no log      %.3f s\n' "$no_log"
printf 'wall, with log    %.3f s\n' "$with_log"
printf 'logging overhead  %+.1f %%\n' "$overhead"
printf 'log size          %.2f MiB (%s frames, %.0f B/frame)\n' "$(awk -v s="$size" 'BEGIN {print s / 1048576}')" "$frames" "$(awk -v s="$size" -v f="$frames" 'BEGIN {print s / f}')"
