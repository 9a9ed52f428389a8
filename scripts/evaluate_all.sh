#!/usr/bin/env bash
# Runs every shipped evaluation config and writes the tables and JSON to docs/results/.
# The numbers quoted in docs/estimation.md come from this script.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --no-default-features --bin navc
mkdir -p docs/results
for f in config/evaluate/*.yaml; do
  n=$(basename "$f" .yaml)
  echo "== $n"
  target/release/navc evaluate --config "$f" | tee "docs/results/$n.txt"
  target/release/navc evaluate --config "$f" --json > "docs/results/$n.json"
done
