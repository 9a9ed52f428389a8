#!/usr/bin/env bash
# Simulator speed and memory: 1 h of the `manoeuvres` scenario at 100 Hz, once serialising the
# whole log to /dev/null (the simulation and JSON encoding) and once to a file on disk, with the
# peak resident memory of each run. Usage: scripts/bench_simulate.sh [scenario.yaml]
set -euo pipefail
cd "$(dirname "$0")/.."
sc=${1:-config/scenarios/manoeuvres.yaml}
cargo build --release --no-default-features --bin navc
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for target in /dev/null "$out/log.jsonl"; do
  /usr/bin/time -f "peak RSS %M kB" target/release/navc simulate --scenario "$sc" --out "$target"
  [ -f "$target" ] && ls -l "$target" | awk '{print "log size", $5, "bytes"}'
done
