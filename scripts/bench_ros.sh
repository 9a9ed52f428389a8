#!/usr/bin/env bash
# ROS-side benchmark of nav_correction_node (latency vs a Python DDS echo peer, highest lossless INS
# rate, RSS/CPU), run inside a fresh network namespace holding only `lo` (navros.hermetic; needs
# root or CAP_SYS_ADMIN — without it navros.hermetic falls back to a loopback-pinned unique
# ROS_DOMAIN_ID and says so). Nothing leaves the host.
#
#   scripts/bench_ros.sh [bench_ros.py options…]     e.g. scripts/bench_ros.sh --only latency
#
# Needs target/release/nav_correction_node (cargo build --release --bins; or NAV_NODE_BIN=PATH)
# and PyPI cyclonedds (pip install -r scripts/requirements.txt). The default run takes ~4 min and
# writes docs/results/ros_bench.{txt,json} (--out-prefix changes that). See scripts/bench_ros.py.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PY="${PYTHON:-python3}"
NODE="${NAV_NODE_BIN:-${CARGO_TARGET_DIR:-$ROOT/target}/release/nav_correction_node}"

if [[ ! -x "$NODE" ]]; then
    echo "bench_ros.sh: $NODE missing: run \`cargo build --release --bins\` first (or set NAV_NODE_BIN)" >&2
    exit 2
fi
if ! "$PY" -c 'import cyclonedds' 2>/dev/null; then
    echo "bench_ros.sh: $PY cannot import cyclonedds; run: $PY -m pip install -r scripts/requirements.txt" >&2
    exit 2
fi
if [[ $(id -u) -ne 0 ]]; then
    echo "bench_ros.sh: not root: unshare(CLONE_NEWNET) will probably be refused; navros.hermetic then runs loopback-pinned on a unique ROS_DOMAIN_ID" >&2
fi

export PYTHONPATH="$ROOT/scripts${PYTHONPATH:+:$PYTHONPATH}"
export NAVROS_BACKEND=cyclonedds
export NAVROS_BENCH_HERMETIC=1   # bench_ros.py: we are the isolation, do not re-exec
export NAVROS_BENCH_COMMAND="scripts/bench_ros.sh"
export NAV_NODE_BIN="$NODE"
exec "$PY" -m navros.hermetic -- "$PY" "$ROOT/scripts/bench_ros.py" "$@"
