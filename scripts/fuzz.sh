#!/usr/bin/env bash
# Short, time-boxed fuzz pass (issue #11): builds the cargo-fuzz targets of fuzz/ (nightly, own
# target dir fuzz/target) and runs each for FUZZ_SECONDS (default 60) on a copy of the committed
# corpus (fuzz/corpus/<target>/ stays as committed), then prints per target the execs, exec/s,
# coverage (cov, ft) and the corpus it ended with (files, bytes). Fails on a crash; the crashing
# input is left in fuzz/artifacts/<target>/ — add it to fuzz/regressions/<target>/
# (tests/fuzz_regressions.rs replays it under cargo test) and fix the cause.
#
# The build (fuzz/README.md, "Build cost"): optimised (cargo-fuzz always builds --release) with
# debug assertions and overflow checks (no -O: cargo-fuzz's -O turns them off), libFuzzer
# coverage instrumentation, and no sanitizer (--sanitizer none: the targets are safe Rust; the
# findings so far were panics and aborts, which need no ASan, and the allocation bound ASan's
# malloc hooks gave libFuzzer is checked by the targets' own allocator, smqt_fuzz::BoundedAllocator).
# smqt-sim is built without its `study` feature (fuzz/Cargo.toml), so no arrow/parquet.
#
# Environment: FUZZ_SECONDS (per target, default 60), FUZZ_TARGETS (default all three), FUZZ_JOBS
# (targets run at once, default nproc),
# FUZZ_SEED (libFuzzer's -seed; default 0 = a random seed; CI sets 1 so that its pass is
# repeatable: the same seed and corpus explore the same inputs, up to how many fit the time),
# FUZZ_CLEAN=1 removes fuzz/target when the script ends (CI: little disk), FUZZ_TOOLCHAIN
# (default nightly).
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds="${FUZZ_SECONDS:-60}"
targets="${FUZZ_TARGETS:-scenario allocator log_reader}"
toolchain="${FUZZ_TOOLCHAIN:-nightly}"
build_flags=(--sanitizer none --debug-assertions)

if ! rustup toolchain list | grep -q "^$toolchain"; then
  if ! rustup toolchain install "$toolchain" --profile minimal; then
    # no nightly and no way to fetch one (a machine that reaches only package registries):
    # cargo-fuzz's unstable rustc flags on the stable compiler, unlocked as the firmware build
    # does (scripts/firmware.sh)
    echo "   no $toolchain toolchain: using stable with RUSTC_BOOTSTRAP=1"
    toolchain=stable
    export RUSTC_BOOTSTRAP=1
  fi
fi
if ! cargo "+$toolchain" fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi

work="$(mktemp -d)"
cleanup() {
  rm -rf "$work"
  if [ "${FUZZ_CLEAN:-0}" = 1 ]; then
    rm -rf target
  fi
}
trap cleanup EXIT

echo "== cargo fuzz build ${build_flags[*]}"
start=$(date +%s)
cargo "+$toolchain" fuzz build "${build_flags[@]}"
echo "== build: $(($(date +%s) - start)) s wall; fuzz/target: $(du -sh target | cut -f1)"

# The targets run side by side, FUZZ_JOBS at a time (default: the number of cores; each libFuzzer
# process is single-threaded), each for FUZZ_SECONDS of wall time on its own core.
jobs="${FUZZ_JOBS:-$(nproc)}"
run_one() { # target: fuzz a copy of its corpus; the log goes to $work/<target>.log
  local target=$1
  mkdir -p "$work/$target"
  cp corpus/"$target"/* "$work/$target/"
  find "$work/$target" -type f | wc -l >"$work/$target.seeds"
  # the same build flags as the build above, or cargo fuzz rebuilds
  cargo "+$toolchain" fuzz run "${build_flags[@]}" "$target" "$work/$target" -- \
    -max_total_time="$seconds" -seed="${FUZZ_SEED:-0}" -print_final_stats=1 -rss_limit_mb=4096 \
    >"$work/$target.log" 2>&1
}
declare -A pid_of
for target in $targets; do
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
  echo "== cargo fuzz run $target (${seconds} s)"
  : >"$work/$target.log"
  run_one "$target" &
  pid_of[$target]=$!
done
failed=()
summary=()
for target in $targets; do
  if ! wait "${pid_of[$target]}"; then failed+=("$target"); fi
  echo "== $target: the end of its log"
  tail -n 25 "$work/$target.log" 2>/dev/null || echo "   (no log: the run did not start)"
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/$target.log")
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$work/$target.log")
  cov=$(grep -E '^#[0-9]+' "$work/$target.log" | tail -1 | grep -oE 'cov: [0-9]+ ft: [0-9]+' || true)
  seeds=$(cat "$work/$target.seeds" 2>/dev/null || echo 0)
  files=$(find "$work/$target" -type f | wc -l)
  bytes=$(find "$work/$target" -type f -printf '%s\n' | awk '{s += $1} END {print s + 0}')
  summary+=("$target: ${seconds} s, ${execs:-?} execs (${rate:-?}/s), ${cov:-cov ?}, corpus ${seeds} -> ${files} files, ${bytes} bytes")
done
echo "== fuzz summary"
printf '%s\n' "${summary[@]}"
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: ${failed[*]} failed (a crash leaves its input in fuzz/artifacts/<target>/; the log is above)" >&2
  exit 1
fi
