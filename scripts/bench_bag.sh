#!/usr/bin/env bash
# Bag replay speed and memory (issue 22): the same 100 Hz manoeuvres flight, 10 min and 1 h, as a
# JSON Lines log and as a rosbag2 MCAP bag (navc simulate --out --bag), replayed in one run by
# navc replay --log and --bag (outputs to /dev/null: the reading and the pipeline), and --bag with
# --out-bag (the outputs as a bag too). Prints wall time, × real time, peak RSS and the bag/JSONL
# ratio; a 2 h bag shows the memory past the forecaster's 1 h history. Usage: scripts/bench_bag.sh [BIN_DIR] (default target/release, built if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release}
[ -x "$bin/navc" ] || cargo build --release --bin navc
navc=$bin/navc
work=$(mktemp -d /tmp/navc_bench_bag.XXXXXX)
trap 'rm -rf "$work"' EXIT
# one timed run: prints "wall_s peak_rss_kb"
timed() { /usr/bin/time -f "%e %M" -o "$work/t" "$navc" "$@" >/dev/null 2>"$work/err" || { cat "$work/err" >&2; exit 1; }; cat "$work/t"; }
printf '%-8s %-22s %9s %12s %10s %12s\n' flight replay wall_s "x_real_time" rss_MiB "vs_jsonl"
for dur in 600 3600; do
  "$navc" simulate --scenario config/scenarios/manoeuvres.yaml --duration "$dur" --rate 100 --out "$work/f.jsonl" --bag "$work/f_bag" 2>/dev/null
  read -r jw jr < <(timed replay --log "$work/f.jsonl" --out /dev/null)
  read -r bw br < <(timed replay --bag "$work/f_bag" --out /dev/null)
  read -r ow or < <(timed replay --bag "$work/f_bag" --out-bag "$work/o_bag")
  for row in "--log_-->_jsonl $jw $jr" "--bag_-->_jsonl $bw $br" "--bag_-->_--out-bag $ow $or"; do
    set -- $row
    awk -v f="${dur}s" -v n="${1//_/ }" -v w="$2" -v r="$3" -v d="$dur" -v j="$jw" \
      'BEGIN { printf "%-8s %-22s %9.2f %12.0f %10.1f %12.2f\n", f, n, w, d / w, r / 1024, w / j }'
  done
  echo "  sizes: $(du -sh "$work/f.jsonl" | cut -f1) JSONL, $(du -sh "$work/f_bag" | cut -f1) bag, $(du -sh "$work/o_bag" | cut -f1) output bag"
  rm -rf "$work/f.jsonl" "$work/f_bag" "$work/o_bag"
done
# 2 h as a bag only: the reader's memory against the length beyond the forecaster's 1 h history
# (filter.outage_bridging keeps history_s = 3600 s of aided flight, the pipeline's one growing store)
"$navc" simulate --scenario config/scenarios/manoeuvres.yaml --duration 7200 --rate 100 --bag "$work/f_bag" 2>/dev/null
read -r bw br < <(timed replay --bag "$work/f_bag" --out /dev/null)
awk -v w="$bw" -v r="$br" 'BEGIN { printf "%-8s %-22s %9.2f %12.0f %10.1f %12s\n", "7200s", "--bag --> jsonl", w, 7200 / w, r / 1024, "-" }'
