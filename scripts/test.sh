#!/usr/bin/env bash
# The whole test suite: Rust (unit, integration, doc tests) and Python (pytest on the compiled wheel
# and on MCAP logs read back by the independent `mcap` package).
#
#   ./scripts/test.sh            # everything
#   SMQT_SKIP_PYTHON=1 ./scripts/test.sh   # Rust only
#
# Python packages go into ./.venv (created on first use); nothing is installed system-wide.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test (workspace)"
cargo test --workspace --all-targets
cargo test --workspace --doc

if [ "${SMQT_SKIP_PYTHON:-0}" = "1" ]; then
  exit 0
fi

echo "== python environment (.venv)"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r tests/python/requirements.txt

echo "== cargo build -p smqt-cli (for the log tests; built by cargo test above)"
if [ -d crates/smqt-cli ]; then
  cargo build -p smqt-cli
  export SMQT_BIN="$PWD/target/debug/smqt"
fi

if [ -d crates/smqt-py ]; then
  # dev profile: the dependencies are those `cargo test` compiled above (one feature set:
  # scripts/check-features.sh), so only pyo3 and smqt-py are compiled here; the release wheel is
  # README's `maturin build --release`
  echo "== build and install the smqt wheel (dev profile)"
  rm -rf target/wheels
  .venv/bin/maturin build --profile dev -m crates/smqt-py/Cargo.toml --out target/wheels
  .venv/bin/python -m pip install --quiet --force-reinstall --no-deps target/wheels/smqt-*.whl
fi

echo "== pytest"
set +e
.venv/bin/python -m pytest -q tests/python
rc=$?
set -e
if [ $rc -eq 5 ]; then
  echo "pytest: no Python tests collected"
  exit 0
fi
exit $rc
