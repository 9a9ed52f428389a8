#!/usr/bin/env bash
# `navc replay` speed of two binaries in the same run, interleaved so load drifts hit both alike:
#   scripts/bench_replay_ab.sh OLD_BIN_DIR NEW_BIN_DIR [ROUNDS (5)] [SCENARIOS (manoeuvres autonomous)]
# Each scenario is simulated once (1800 s at 100 Hz INS) by the new binary; every round replays
# it with the old and the new binary (default settings, who goes first alternating) and times each. Prints per-binary median
# wall time, inputs per second and the new/old ratio (< 1: the new one is faster).
set -euo pipefail
old=$(realpath "$1"); new=$(realpath "$2"); rounds=${3:-5}; shift $(( $# < 3 ? $# : 3 ))
scenarios=${*:-manoeuvres autonomous}
cd "$(dirname "$0")/.."
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
for s in $scenarios; do
  "$new/navc" simulate --scenario "config/scenarios/$s.yaml" --duration 1800 --rate 100 --out "$tmp/$s.jsonl" 2>/dev/null
  n=$(grep -vc '"kind":"truth"' "$tmp/$s.jsonl" || true)
  : >"$tmp/old.t"; : >"$tmp/new.t"
  for r in $(seq "$rounds"); do
    order="old new"; [ $((r % 2)) = 0 ] && order="new old"  # alternate who goes first
    for who in $order; do
      bin=$old; [ $who = new ] && bin=$new
      t0=$(date +%s.%N)
      "$bin/navc" replay --log "$tmp/$s.jsonl" --out "$tmp/$who.out" 2>/dev/null
      echo "$(date +%s.%N) - $t0" | bc >>"$tmp/$who.t"
    done
  done
  cmp -s "$tmp/old.out" "$tmp/new.out" && same=identical || same=DIFFERENT
  mo=$(median <"$tmp/old.t"); mn=$(median <"$tmp/new.t")
  printf '%-12s %8d records  old %.3f s (%.0f/s)  new %.3f s (%.0f/s)  new/old %.3f  outputs %s\n' \
    "$s" "$n" "$mo" "$(echo "$n / $mo" | bc -l)" "$mn" "$(echo "$n / $mn" | bc -l)" "$(echo "$mn / $mo" | bc -l)" "$same"
done
