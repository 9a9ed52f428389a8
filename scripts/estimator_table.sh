#!/usr/bin/env bash
# Every estimator against Kalman through the node's pipeline (`navc simulate` + `navc replay`):
# the shipped scenarios (600 s at 20 Hz) and the held-out flights in tests/flights/ (1800 s),
# horizontal velocity error RMS after 60 s (the replay's `corrected` figure), m/s.
#   scripts/estimator_table.sh [BIN_DIR] [-- extra params lines, e.g. 'drift_std_rps: 1.7e-9']
# BIN_DIR defaults to target/release. Prints a markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release
if [ $# -gt 0 ] && [ "$1" != -- ]; then bin=$1; shift; fi
[ "${1:-}" = -- ] && shift
navc=$(realpath "$bin")/navc
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
for e in kalman adaptive jazwinski bank; do
  { echo "estimator: $e"; for l in "$@"; do echo "$l"; done; } >"$work/$e.yaml"
done
row() { # name scenario duration
  "$navc" simulate --scenario "$2" --duration "$3" --rate 20 --out "$work/sim.jsonl" 2>/dev/null
  local line="| $1 ($3 s)" k=""
  for e in kalman adaptive jazwinski bank; do
    v=$("$navc" replay --log "$work/sim.jsonl" --params "$work/$e.yaml" --out /dev/null 2>&1 | grep -o 'corrected [0-9.]*' | awk '{print $2}')
    [ -z "$k" ] && k=$v
    line="$line | $v"
  done
  a=$(echo "$line" | awk -F'|' '{print $4}'); j=$(echo "$line" | awk -F'|' '{print $5}')
  echo "$line | $(awk "BEGIN{printf \"%.2f\", $a/$k}") | $(awk "BEGIN{printf \"%.2f\", $j/$k}") |"
}
echo "| flight | kalman | adaptive | jazwinski | bank | adaptive/kalman | jazwinski/kalman |"
echo "|---|---:|---:|---:|---:|---:|---:|"
for sc in config/scenarios/*.yaml; do row "$(basename "$sc" .yaml)" "$sc" 600; done
for sc in tests/flights/*.yaml; do row "$(basename "$sc" .yaml)" "$sc" 1800; done
