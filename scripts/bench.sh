#!/usr/bin/env bash
# Speed benchmark of the estimators against FilterPy and bare numpy, in one run.
#
#   scripts/bench.sh [navc bench options…]      e.g. scripts/bench.sh --dt 60
#
# 1. builds navc (release, --no-default-features: the benchmark needs no middleware);
# 2. runs `navc bench --json --dump` (deterministic inputs, our timings, our Kalman filter's x and P);
# 3. runs scripts/bench_filterpy.py on the dump in the same run: FilterPy's KalmanFilter and a
#    bare-numpy step check x and P against ours (relative 1e-9) and are timed the same way;
# 4. prints the combined table with the ratios FilterPy ns / ours ns and numpy ns / ours ns.
#
# Outputs go to $BENCH_OUT (default out/bench/): navc.json, dump.json, peer.json, table.txt.
# Environment: NAVC_BIN (use this binary, skip the build), PYTHON (default python3, needs
# `pip install -r scripts/requirements.txt`), CARGO_TARGET_DIR (honoured).
# The machine is shared and noisy: read the ratios, which compare peers timed minutes apart in the
# same run, rather than the absolute numbers.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
OUT="${BENCH_OUT:-$ROOT/out/bench}"
PY="${PYTHON:-python3}"
mkdir -p "$OUT"

if ! "$PY" -c 'import filterpy, numpy' 2>/dev/null; then
    echo "bench.sh: $PY cannot import filterpy and numpy; run: $PY -m pip install -r scripts/requirements.txt" >&2
    exit 2
fi

if [[ -n "${NAVC_BIN:-}" ]]; then
    NAVC="$NAVC_BIN"
else
    echo "bench.sh: cargo build --release --no-default-features --bin navc" >&2
    cargo build --release --no-default-features --bin navc >&2
    NAVC="${CARGO_TARGET_DIR:-$ROOT/target}/release/navc"
fi
if ! "$NAVC" bench --help >/dev/null 2>&1; then
    echo "bench.sh: $NAVC has no \`bench\` subcommand (src/bin/navc/main.rs must declare \`mod bench;\` and a \`Bench(bench::BenchArgs)\` command calling \`bench::run\`)" >&2
    exit 2
fi

echo "bench.sh: navc bench --json --dump $OUT/dump.json $*" >&2
"$NAVC" bench --json --dump "$OUT/dump.json" "$@" > "$OUT/navc.json"
echo "bench.sh: scripts/bench_filterpy.py (cross-check + timing of FilterPy and numpy on the dump)" >&2
status=0
"$PY" scripts/bench_filterpy.py --dump "$OUT/dump.json" --out "$OUT/peer.json" --navc-json "$OUT/navc.json" | tee "$OUT/table.txt" || status=$?
if [[ $status -ne 0 ]]; then
    echo "bench.sh: the FilterPy/numpy cross-check FAILED (see above and $OUT/peer.json)" >&2
fi
echo "bench.sh: results in $OUT/" >&2
exit $status
