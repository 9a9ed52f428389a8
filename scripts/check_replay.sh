#!/usr/bin/env bash
# The bit-exact replay check (issue 22): replay a recorded flight's inputs with `navc replay --bag`
# and compare, message by message and field by field, the node's recorded outputs with the
# replay's (scripts/check_replay.py; docs/check_replay.md).
#   scripts/check_replay.sh BAG [--tolerance X] [--out-bag DIR] [--json FILE] [--navc PATH] [NAVC REPLAY ARGS...]
#   scripts/check_replay.sh --compare RECORDED REPLAYED [--tolerance X]
# e.g. scripts/check_replay.sh flight/ --params config/nav_correction_node.yaml -p filter.estimator:=adaptive
# BAG: a rosbag2 MCAP bag (directory or .mcap) from scripts/bag_record.py or `ros2 bag record -s mcap`.
# Exit 0: bit-identical (or within --tolerance); 1: they differ; 2: bad input.
# navc: --navc, else $NAVC_BIN, else target/release/navc, else navc on the PATH. Python: the
# project's venv ($NAVC_JAZZY_VENV, default target/jazzy-venv), else python3 if it has rosbags.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
venv=${NAVC_JAZZY_VENV:-$root/target/jazzy-venv}
case $venv in /*) ;; *) venv=$root/$venv ;; esac
if [[ -x "$venv/bin/python" ]]; then
  py=$venv/bin/python
elif command -v python3 >/dev/null && python3 -c 'import rosbags' 2>/dev/null; then
  py=python3
else
  echo "check_replay.sh: no python with rosbags: build the venv with scripts/jazzy_env.sh (or pip install -r scripts/requirements.txt)" >&2
  exit 2
fi
exec "$py" "$here/check_replay.py" "$@"
