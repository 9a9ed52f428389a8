#!/usr/bin/env bash
# Byte-level behaviour fingerprint of a `navc` binary, for refactors that must not change numbers.
#   scripts/behaviour_check.sh BIN_DIR OUT_DIR          write OUT_DIR/*.{jsonl,json,txt} + SHA256SUMS
#   scripts/behaviour_check.sh --compare OLD_OUT NEW_OUT  diff the two manifests (exit 1 on any change)
# It simulates every shipped scenario (10 min at 20 Hz), replays each through the pipeline under
# eleven settings (every estimator, no DISS, compensation both ways, autonomous, freezing, bridging
# off) and runs every evaluation config and analysis verb. Replay wall time goes to OUT_DIR/times.txt.
# Settings files are written in the shape the binary accepts (`gate:` nesting, issue 20).
set -euo pipefail
if [ "${1:-}" = --compare ]; then
  diff <(cd "$2" && cat SHA256SUMS) <(cd "$3" && cat SHA256SUMS) && echo "identical: $(wc -l <"$2/SHA256SUMS") files"
  exit
fi
bin=$(realpath "$1"); out=$2
cd "$(dirname "$0")/.."
mkdir -p "$out"; out=$(realpath "$out")
navc=$bin/navc
p=$out/params; mkdir -p "$p"
printf 'estimator: kalman\n' >"$p/kalman.yaml"
printf 'estimator: adaptive\n' >"$p/adaptive.yaml"
printf 'estimator: jazwinski\n' >"$p/jazwinski.yaml"
printf 'estimator: bank\n' >"$p/bank.yaml"
printf 'diss: {enabled: false}\n' >"$p/no_diss.yaml"
printf 'compensation: {enabled: true, apply: output}\n' >"$p/comp_output.yaml"
printf 'compensation: {enabled: true, apply: filter_input}\n' >"$p/comp_filter.yaml"
printf 'autonomous: {enabled: true}\n' >"$p/autonomous.yaml"
printf 'autonomous: {enabled: true}\ncompensation: {enabled: true, apply: filter_input}\n' >"$p/auto_comp.yaml"
printf 'freeze_below_degree: 0.3\n' >"$p/freeze.yaml"
printf 'outage_bridging: predict\nmax_latency_s: 0.3\n' >"$p/predict.yaml"
: >"$out/times.txt"
for sc in config/scenarios/*.yaml; do
  s=$(basename "$sc" .yaml)
  "$navc" simulate --scenario "$sc" --duration 600 --rate 20 --out "$out/sim_$s.jsonl" 2>/dev/null
  for f in "$p"/*.yaml; do
    e=$(basename "$f" .yaml)
    t0=$(date +%s.%N)
    "$navc" replay --log "$out/sim_$s.jsonl" --params "$f" --out "$out/replay_${s}_$e.jsonl" >"$out/replay_${s}_$e.txt" 2>&1
    echo "$s $e $(echo "$(date +%s.%N) - $t0" | bc)" >>"$out/times.txt"
  done
done
for f in config/evaluate/*.yaml; do
  n=$(basename "$f" .yaml)
  "$navc" evaluate --config "$f" --json >"$out/evaluate_$n.json"
done
for m in channel3 test4 platform8 platform10 platform14; do
  "$navc" analyze observability --model $m --json >"$out/analyze_observability_$m.json" 2>&1 || true
  "$navc" analyze controllability --model $m --json >"$out/analyze_controllability_$m.json" 2>&1 || true
done
"$navc" analyze lqr >"$out/analyze_lqr.txt" 2>&1
"$navc" analyze azimuth-drift >"$out/analyze_azimuth.txt" 2>&1
# the replay's summary names its files: the same name in every run, so two runs compare
sed -i "s#$out/#OUT/#g" "$out"/*.txt
(cd "$out" && sha256sum -- *.jsonl *.json *.txt | grep -v ' times.txt$' >SHA256SUMS)
echo "$(wc -l <"$out/SHA256SUMS") files in $out/SHA256SUMS; replay time $(awk '{s+=$3} END {printf "%.1f s", s}' "$out/times.txt")"
