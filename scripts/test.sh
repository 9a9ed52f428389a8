#!/usr/bin/env bash
# Every test: the estimation core alone, the whole crate (with the ROS feature), then the Python
# suites against the built binary, each node integration test on both DDS backends (Cyclone DDS and
# real ROS 2 Jazzy rclpy on Fast DDS). Installs what it needs (Rust crates via cargo; the Python
# side, the Jazzy wheels and nav_correction_msgs built with rosidl into a venv by
# scripts/jazzy_env.sh: target/jazzy-venv, or $NAVC_JAZZY_VENV). Usage: scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."

command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup) first" >&2; exit 1; }
now() { date +%s.%N; }
took() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f s", b - a }'; }

echo "== cargo test --no-default-features (estimation core alone, no middleware)"
cargo test --no-default-features

echo "== cargo test --release (default features: the ROS layer too; also builds the release binaries)"
# Release, because the Python suites run the nodes at kHz message rates next to their Python peers
# on two cores: a debug RustDDS costs ~6x the CPU and the end-to-end test would measure the build.
cargo test --release

echo "== scripts/jazzy_env.sh (venv: ROS 2 Jazzy wheels + scripts/requirements.txt, nav_correction_msgs by rosidl)"
t=$(now)
PY=$(scripts/jazzy_env.sh)
echo "jazzy venv ready in $(took "$t"): $PY"

echo "== pytest tests/python (each DDS test in its own network namespace; node tests on cyclonedds and rclpy)"
export NAVC_BIN="$PWD/target/release/navc"
export NAVC_BIN_DIR="$PWD/target/release"
# here a missing rclpy is a broken setup: the [rclpy] variants fail instead of skipping
export NAVC_REQUIRE_RCLPY=1
# Serial by default. Two workers (NAVC_PYTEST_WORKERS=2, pytest-xdist) halve the time (159 in
# 404–422 s vs 812 s: the tests mostly wait on the wall clock, each in its own netns), but on the
# 2-core machine 2 of 5 cold runs so had a real-rclpy reader get nothing from a RustDDS writer
# (/ins/solution from platform_sim; the node's /diagnostics): see docs/ros.md.
# NAVC_PYTEST_DURATIONS=N lists the N slowest tests (0 = all; default 10).
workers=${NAVC_PYTEST_WORKERS:-0}
set +e
"$PY" -m pytest -q -n "$workers" --durations="${NAVC_PYTEST_DURATIONS:-10}" tests/python   # (its closing line says how long it took)
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "pytest: no Python tests collected"
  rc=0
fi
exit "$rc"
