#!/usr/bin/env bash
# Every test: the estimation core alone, the whole crate (with the ROS feature), then the Python
# suites against the built binary. Installs what it needs (Rust crates via cargo, Python packages
# via pip). Usage: scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."

command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup) first" >&2; exit 1; }
PY=${PYTHON:-python3}

echo "== pip install -r scripts/requirements.txt"
"$PY" -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt

echo "== cargo test --no-default-features (estimation core alone, no middleware)"
cargo test --no-default-features

echo "== cargo test --release (default features: the ROS layer too; also builds the release binaries)"
# Release, because the Python suites run the nodes at kHz message rates next to their Python peers
# on two cores: a debug RustDDS costs ~6x the CPU and the end-to-end test would measure the build.
cargo test --release

echo "== pytest tests/python (each DDS test in its own network namespace)"
export NAVC_BIN="$PWD/target/release/navc"
export NAVC_BIN_DIR="$PWD/target/release"
set +e
"$PY" -m pytest -q tests/python
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "pytest: no Python tests collected"
  rc=0
fi
exit "$rc"
