#!/usr/bin/env bash
# The main job: the simulator and the navigation-correction node over real DDS, scored against truth.
#
#   scripts/demo.sh [--duration S] [--estimator kalman|adaptive|jazwinski|bank] [--out DIR] [--quiet-nodes]
#
# 1. pip-installs scripts/requirements.txt (quietly);
# 2. builds the release binaries if they are missing or older than the sources
#    (`cargo build --release --bins`; set DEMO_NO_BUILD=1 to skip);
# 3. runs scripts/demo_monitor.py, which launches platform_sim + nav_correction_node from
#    config/launch/demo.yaml (parameters config/demo.yaml: manoeuvres at 20x on sim time), scores
#    the corrected velocity against /sim/truth live, records what it received to
#    demo_out/received.jsonl, writes demo_out/summary.json, and draws demo_out/report.html with
#    `navc plot --messages` (docs/plots.md).
# Network: everything runs inside a fresh network namespace holding only `lo` (needs root or
# CAP_SYS_ADMIN; python3 -m navros.hermetic). Without that it runs loopback-pinned on a unique
# ROS_DOMAIN_ID and says so. Nothing is sent off the host either way.
# Exit status: 0 when corrected RMS < raw INS RMS; 1 when not; 2 when the run failed; 130 on Ctrl-C.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
t0=$(date +%s.%N)

PIP_ROOT_USER_ACTION=ignore "$PY" -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt

bins=(target/release/nav_correction_node target/release/platform_sim target/release/navc)
need_build=0
if [ "${DEMO_NO_BUILD:-0}" != 1 ]; then
  for b in "${bins[@]}"; do
    if [ ! -x "$b" ] || [ -n "$(find src msg Cargo.toml Cargo.lock -newer "$b" -print -quit)" ]; then
      need_build=1
    fi
  done
fi
if [ "$need_build" = 1 ]; then
  command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup) first" >&2; exit 1; }
  echo "== cargo build --release --bins (a cold build takes a few minutes)"
  cargo build --release --bins
fi
for b in "${bins[@]}"; do
  [ -x "$b" ] || { echo "demo.sh: $b missing (cargo build --release --bins failed?)" >&2; exit 2; }
done
t1=$(date +%s.%N)

export PYTHONPATH="$PWD/scripts${PYTHONPATH:+:$PYTHONPATH}"
# Ctrl-C reaches the monitor too (same foreground process group); it stops the nodes and prints
# the partial summary. This trap only keeps the shell alive long enough to report the time.
trap 'true' INT TERM
rc=0
"$PY" -m navros.hermetic -- "$PY" scripts/demo_monitor.py "$@" || rc=$?
t2=$(date +%s.%N)
awk -v a="$t0" -v b="$t1" -v c="$t2" \
  'BEGIN { printf "demo.sh: wall time %.1f s (pip + build check %.1f s, demo %.1f s)\n", c - a, b - a, c - b }'
exit "$rc"
