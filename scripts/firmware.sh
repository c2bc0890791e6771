#!/usr/bin/env bash
# smqt-core on a flight controller (firmware/README.md): builds firmware/cortex-m7 for a
# Cortex-M7 (double-precision FPU) and a Cortex-M4F (single-precision FPU, f64 in software),
# checks that the image links with the panic-never handler and has no soft-float calls on the M7,
# runs both under QEMU (mps2-an500, mps2-an386) with the instruction-count plugin, and compares
# every command with the host build (tests/firmware_compare.rs). The image runs the paper-law
# ticks and the robust ticks (the robust layer of docs/ROBUST.md) over the same recorded states.
#
#   ./scripts/firmware.sh              # everything (as root it installs what it needs)
#   ./scripts/firmware.sh panic-sites  # list the panic call sites (image with a real handler)
#   ./scripts/firmware.sh profile KIND # where the M7 instructions of one tick kind go
#                                      # (KIND: s3qt, s2qt, r3qt, r2qt; tbprofile plugin)
#
# Output: target/firmware/ (QEMU outputs, instruction counts, sizes, report.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
OUT=$ROOT/target/firmware
FW=$ROOT/firmware/cortex-m7
ELF_NAME=thumbv7em-none-eabihf/release/smqt-firmware
QEMU_TIMEOUT=${QEMU_TIMEOUT:-120}
mkdir -p "$OUT"

# --- tools (Debian packages; idempotent) ---
need=()
[ -x /usr/bin/rustc ] && /usr/bin/rustc --print target-list 2>/dev/null | grep -qx thumbv7em-none-eabihf || need+=(rustc-web)
[ -d /usr/lib/rustlib/src/rust/library/core ] || need+=(rust-web-src)
command -v qemu-system-arm >/dev/null || need+=(qemu-system-arm)
command -v arm-none-eabi-ld >/dev/null || need+=(binutils-arm-none-eabi)
command -v cc >/dev/null || need+=(gcc)
command -v python3 >/dev/null || need+=(python3)
if [ ${#need[@]} -gt 0 ]; then
  echo "== apt-get install ${need[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi
if ! command -v cargo >/dev/null 2>&1 && [ -x "$HOME/.cargo/bin/cargo" ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi

# Debian's rustc 1.96 has the thumbv7em targets' sources (rust-web-src); -Zbuild-std needs the
# bootstrap switch on that stable compiler.
export RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 CARGO_TERM_COLOR=never
LINK=(-C link-arg=-Tlink.x -C linker=arm-none-eabi-ld)

build() { # build CPU TARGET_DIR [cargo args...]
  local cpu=$1 dir=$2
  shift 2
  (cd "$FW" && RUSTFLAGS="-C target-cpu=$cpu ${LINK[*]}" CARGO_TARGET_DIR="$dir" \
    cargo build --release --quiet "$@")
}

if [ "${1:-}" = "panic-sites" ]; then
  build cortex-m7 "$ROOT/target/firmware-sites" --features panic-sites
  exec python3 "$ROOT/firmware/tools/panic_sites.py" "$ROOT/target/firmware-sites/$ELF_NAME"
fi

if [ "${1:-}" = "profile" ]; then
  kind=${2:?usage: firmware.sh profile s3qt|s2qt|r3qt|r2qt}
  build cortex-m7 "$ROOT/target/firmware-m7"
  M7=$ROOT/target/firmware-m7/$ELF_NAME
  cc -shared -fPIC -O2 -Wall -o "$OUT/libtbprofile.so" "$ROOT/firmware/qemu-plugin/tbprofile.c"
  qemu() { timeout "$QEMU_TIMEOUT" qemu-system-arm -machine mps2-an500 -nographic -monitor none \
    -serial none -semihosting-config enable=on,target=native "$@" -kernel "$M7"; }
  qemu >"$OUT/profile-run.txt"
  # measured passes: the empty pair, then each kind's rows in the order of the output
  skip=$(awk -v k="$kind" '$1 == k {print NR; exit}' <(grep -E '^(s3qt|s2qt|r3qt|r2qt) ' "$OUT/profile-run.txt"))
  take=$(grep -c "^$kind " "$OUT/profile-run.txt")
  b=$(arm-none-eabi-nm "$M7" | awk '/ smqt_tick_begin$/{print "0x"$1}')
  e=$(arm-none-eabi-nm "$M7" | awk '/ smqt_tick_end$/{print "0x"$1}')
  qemu -plugin "$OUT/libtbprofile.so,begin=$b,end=$e,skip=$skip,take=$take,out=$OUT/profile-$kind.txt" >/dev/null
  exec python3 "$ROOT/firmware/tools/profile.py" "$M7" "$OUT/profile-$kind.txt" "$take"
fi

echo "== build (Cortex-M7, Cortex-M4F): panic-never link"
t0=$(date +%s)
if ! build cortex-m7 "$ROOT/target/firmware-m7" 2>"$OUT/build-m7.log"; then
  cat "$OUT/build-m7.log"
  if grep -q smqt_firmware_panic_is_reachable "$OUT/build-m7.log"; then
    echo "A panic path is reachable; list the sites with: ./scripts/firmware.sh panic-sites"
  fi
  exit 1
fi
build cortex-m4 "$ROOT/target/firmware-m4" 2>"$OUT/build-m4.log" || { cat "$OUT/build-m4.log"; exit 1; }
M7=$ROOT/target/firmware-m7/$ELF_NAME
M4=$ROOT/target/firmware-m4/$ELF_NAME
echo "   built in $(($(date +%s) - t0)) s"

echo "== soft-float calls"
m7_soft=$(arm-none-eabi-objdump -d "$M7" | grep -cE "bl\s.*<__aeabi_(d|f2d|d2f|l2d|ul2d|i2d|ui2d)" || true)
m4_soft=$(arm-none-eabi-objdump -d "$M4" | grep -cE "bl\s.*<__aeabi_(d|f2d|d2f|l2d|ul2d|i2d|ui2d)" || true)
echo "   Cortex-M7: $m7_soft calls to __aeabi_d* (must be 0); Cortex-M4F: $m4_soft"
if [ "$m7_soft" != 0 ]; then
  arm-none-eabi-objdump -d -C "$M7" | grep -E "bl\s.*<__aeabi_d" | head
  echo "soft-float f64 calls in the Cortex-M7 image"
  exit 1
fi

echo "== instruction-count plugin"
PLUGIN=$OUT/libtickcount.so
cc -shared -fPIC -O2 -Wall -o "$PLUGIN" "$ROOT/firmware/qemu-plugin/tickcount.c"

run() { # run MACHINE ELF NAME
  local machine=$1 elf=$2 name=$3 b e
  b=$(arm-none-eabi-nm "$elf" | awk '/ smqt_tick_begin$/{print "0x"$1}')
  e=$(arm-none-eabi-nm "$elf" | awk '/ smqt_tick_end$/{print "0x"$1}')
  timeout "$QEMU_TIMEOUT" qemu-system-arm -machine "$machine" -nographic -monitor none \
    -serial none -semihosting-config enable=on,target=native \
    -plugin "$PLUGIN,begin=$b,end=$e,out=$OUT/$name-insns.txt" \
    -kernel "$elf" >"$OUT/$name.txt"
  grep -qx done "$OUT/$name.txt" || { echo "$name: incomplete output"; tail -3 "$OUT/$name.txt"; exit 1; }
}
echo "== QEMU mps2-an500 (Cortex-M7) and mps2-an386 (Cortex-M4F)"
t0=$(date +%s)
run mps2-an500 "$M7" m7
run mps2-an386 "$M4" m4
echo "   ran in $(($(date +%s) - t0)) s"

echo "== figures"
python3 "$ROOT/firmware/tools/report.py" "$OUT" "$M7" "$M4" | tee "$OUT/report.txt"

echo "== host build against both QEMU runs"
cmp -s "$OUT/m7.txt" "$FW/expected/m7.txt" ||
  echo "   note: the M7 output differs from the committed firmware/cortex-m7/expected/m7.txt (refresh: cp target/firmware/m7.txt firmware/cortex-m7/expected/)"
set +e
# the host side with the workspace's own toolchain (not the Debian rustc exported above for the
# firmware): then this build is the one `cargo test --workspace` reuses (one feature set:
# scripts/check-features.sh), not a second build of every dependency
SMQT_FIRMWARE_OUTPUT="$OUT/m7.txt:$OUT/m4.txt" env -u RUSTC -u RUSTC_BOOTSTRAP \
  cargo test -p smqt --test firmware_compare -- --nocapture >"$OUT/compare.log" 2>&1
rc=$?
set -e
grep -E "bit-identical|: host .* firmware|^test result" "$OUT/compare.log" || true
if [ $rc -ne 0 ]; then
  tail -40 "$OUT/compare.log"
  exit 1
fi
echo "firmware: OK"
