#!/usr/bin/env bash
# The main job. Until the ROS nodes land this is the evaluation: the embedded channel3 setup
# (config/evaluate/channel3_low_noise.yaml), 100 seeded Monte-Carlo runs of every estimator
# against the oracle KF. Extra arguments go to `navc evaluate` (e.g. --config FILE, --json).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup) first" >&2; exit 1; }
cargo build --release --no-default-features --bin navc
exec target/release/navc evaluate "$@"
