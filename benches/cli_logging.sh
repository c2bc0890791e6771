#!/usr/bin/env bash
# The cost of MCAP logging: each scenario run with and without a log (goal: logging adds
# <= 15 % to the no-log run), optionally side by side with a baseline binary, runs alternating
# (no-log, log, baseline no-log, baseline log, ...) so that machine load hits all variants alike.
#
#   benches/cli_logging.sh                                  # target/release/smqt, 5 runs each
#   SMQT_BIN=path/to/smqt BASE_BIN=old/smqt RUNS=7 benches/cli_logging.sh
#   SCENARIOS="s3qt-pose:10 s2qt-rectangle:24" benches/cli_logging.sh   # NAME:SECONDS (default)
#
# Prints, per binary and scenario: median wall time without and with the log, the overhead, the
# log size and bytes per frame.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-5}
SCENARIOS=${SCENARIOS:-"s3qt-pose:10 s2qt-rectangle:24"}
BIN=${SMQT_BIN:-target/release/smqt}
BASE=${BASE_BIN:-}
if [ ! -x "$BIN" ]; then
  cargo build --release -p smqt-cli
  BIN=target/release/smqt
fi
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }

one_run() { # args: times-file, binary, scenario, duration, smqt args... ; appends the wall time
  local file=$1 bin=$2 sc=$3 dur=$4; shift 4
  local t0 t1
  t0=$(date +%s.%N)
  # exit code 1 = the shortened run misses the scenario's pass criteria: fine for timing
  "$bin" run --builtin "$sc" --duration "$dur" --quiet "$@" >/dev/null 2>&1 || [ $? -eq 1 ]
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN {print b - a}' >>"$file"
}

labels=("new:$BIN")
[ -n "$BASE" ] && labels=("base:$BASE" "${labels[@]}")

printf '%-5s %-15s %5s %10s %10s %9s %9s %8s\n' binary scenario sim_s "no log s" "log s" overhead "log MiB" "B/frame"
for entry in $SCENARIOS; do
  sc=${entry%%:*}; dur=${entry##*:}
  for _ in $(seq "$RUNS"); do
    for l in "${labels[@]}"; do
      name=${l%%:*}; bin=${l#*:}
      one_run "$OUT/$name-$sc-nolog" "$bin" "$sc" "$dur" --no-log
      one_run "$OUT/$name-$sc-log" "$bin" "$sc" "$dur" -o "$OUT/$name-$sc.mcap"
    done
  done
  for l in "${labels[@]}"; do
    name=${l%%:*}; bin=${l#*:}
    no_log=$(median <"$OUT/$name-$sc-nolog")
    with_log=$(median <"$OUT/$name-$sc-log")
    size=$(stat -c %s "$OUT/$name-$sc.mcap")
    frames=$({ "$bin" summary "$OUT/$name-$sc.mcap" --json 2>/dev/null || true; } | python3 -c 'import json,sys; print(json.load(sys.stdin)["frames"])')
    printf '%-5s %-15s %5s %10.3f %10.3f %+8.1f%% %9.2f %8.0f\n' "$name" "$sc" "$dur" "$no_log" "$with_log" \
      "$(awk -v a="$no_log" -v b="$with_log" 'BEGIN {print 100 * (b - a) / a}')" \
      "$(awk -v s="$size" 'BEGIN {print s / 1048576}')" "$(awk -v s="$size" -v f="$frames" 'BEGIN {print s / f}')"
  done
done
echo "($RUNS runs of each variant, alternating; medians)"
