#!/usr/bin/env bash
# The replay table of docs/pipeline.md: every shipped scenario simulated at 20 Hz, replayed through
# the node's pipeline with every estimator of the registry; prints horizontal velocity error RMS
# after 60 s (raw INS vs corrected) as a Markdown table. Usage: scripts/replay_all.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d)}
mkdir -p "$out"
cargo build --release --quiet --bin navc
navc=target/release/navc
est() { printf 'estimator: %s\n' "$1" > "$out/$1.yaml"; }
for e in kalman adaptive jazwinski bank; do est "$e"; done
printf 'diss: {enabled: false}\n' > "$out/gnss_only.yaml"
rms() { # log params → "raw corrected"
  "$navc" replay --log "$1" --params "$2" --out "$out/r.jsonl" 2>&1 | sed -n 's/.*raw INS \([0-9.]*\) m\/s, corrected \([0-9.]*\) m\/s.*/\1 \2/p' | head -1
}
echo "| scenario (duration) | raw INS m/s | kalman | adaptive | jazwinski (N = 50) | bank |"
echo "|---|---:|---:|---:|---:|---:|"
for sd in manoeuvres:900 cruise:1800 doppler_only:1800 gnss_outage:1800 autonomous:1800; do
  s=${sd%%:*}; d=${sd##*:}
  "$navc" simulate --scenario "config/scenarios/$s.yaml" --duration "$d" --rate 20 --out "$out/$s.jsonl" 2>/dev/null
  row="| $s ($d s) |"
  raw=""
  for e in kalman adaptive jazwinski bank; do
    read -r r c <<<"$(rms "$out/$s.jsonl" "$out/$e.yaml")"
    [ -z "$raw" ] && raw=$r && row="$row $raw |"
    row="$row $c |"
  done
  echo "$row"
  if [ "$s" = manoeuvres ]; then
    read -r r c <<<"$(rms "$out/$s.jsonl" "$out/gnss_only.yaml")"
    echo "| manoeuvres, \`diss.enabled: false\` | $r | $c | | | |"
  fi
done
