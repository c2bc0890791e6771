#!/usr/bin/env bash
# Short, time-boxed fuzz pass (issue #11): builds the cargo-fuzz targets of fuzz/ (nightly, own
# target dir fuzz/target) and runs each for FUZZ_SECONDS (default 60) on a copy of the committed
# corpus (fuzz/corpus/<target>/ stays as committed). Fails on a crash; the crashing input is left
# in fuzz/artifacts/<target>/ — add it to fuzz/regressions/<target>/ (tests/fuzz_regressions.rs
# replays it under cargo test) and fix the cause.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds="${FUZZ_SECONDS:-60}"

if ! rustup toolchain list | grep -q nightly; then
  rustup toolchain install nightly --profile minimal
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi

echo "== cargo fuzz build"
cargo +nightly fuzz build -O
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for target in scenario allocator log_reader; do
  echo "== cargo fuzz run $target (${seconds} s)"
  mkdir -p "$work/$target"
  cp corpus/"$target"/* "$work/$target/"
  cargo +nightly fuzz run -O "$target" "$work/$target" -- \
    -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=4096
done
