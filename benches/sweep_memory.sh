#!/usr/bin/env bash
# Peak memory of `smqt sweep` against the number of runs (issue #13: rows are written to the
# Parquet file in row groups and a run's frames are not kept, so memory does not grow with the
# number of runs). Studies of N runs of a 0.2-s s2qt-rectangle (the seed varied), N = 100, 1000,
# 10000; peak RSS from GNU time.
#
#   benches/sweep_memory.sh            # target/release/smqt (built if missing)
#   SMQT_BIN=path/to/smqt benches/sweep_memory.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${SMQT_BIN:-target/release/smqt}
[ -x "$BIN" ] || cargo build --release -p smqt-cli
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "| runs | peak RSS (MB) | wall (s) | Parquet (KB) |"
echo "|---|---|---|---|"
for n in 100 1000 10000; do
  {
    echo "[study]"
    echo "name = \"memory-$n\""
    echo "base = \"builtin:s2qt-rectangle\""
    echo "seed = 3"
    echo "metrics = [\"tip_rms\"]"
    echo "keep_logs = \"none\""
    echo "[study.set]"
    echo "duration = 0.2"
    echo "[[axis]]"
    echo "key = \"seed\""
    echo "values = [$(seq -s, 1 "$n")]"
  } >"$work/m$n.toml"
  /usr/bin/time -f "%M %e" -o "$work/time" "$BIN" -q sweep "$work/m$n.toml" -o "$work/m$n.parquet" --workers 2
  read -r rss wall <"$work/time"
  echo "| $n | $(awk "BEGIN{printf \"%.1f\", $rss/1024}") | $wall | $(($(stat -c %s "$work/m$n.parquet") / 1024)) |"
done
