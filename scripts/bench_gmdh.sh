#!/usr/bin/env bash
# GMDH forecast benchmark (issue 11): our GMDH (`navc gmdh`) vs the PyPI `gmdh` package (COMBI,
# MULTI, MIA, RIA) vs a least-squares harmonic fit, plus the trend-reservation experiment. Writes
# docs/results/gmdh_bench.md (and prints it). Well under 2 min. See scripts/bench_gmdh.py.
#
#   scripts/bench_gmdh.sh [bench_gmdh.py options…]
#
# PyPI gmdh 1.0.3 crashes (SIGSEGV in its pybind11 extension) under numpy >= 2, which
# scripts/requirements.txt pins, so it is not in requirements.txt: this script runs it from a
# private venv, ${CARGO_TARGET_DIR:-target}/bench_gmdh_venv, with numpy 1.26.4 (made once by pip,
# ~10 s). GMDH_PYPI_PYTHON=PATH uses another interpreter instead; BENCH_GMDH_NO_VENV=1 makes no
# venv (then the PyPI rows are skipped with a message unless $PYTHON's gmdh works).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PY="${PYTHON:-python3}"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"

cargo build --release --bin navc

PYPI_PY="${GMDH_PYPI_PYTHON:-}"
if [[ -z "$PYPI_PY" && "${BENCH_GMDH_NO_VENV:-0}" != 1 ]]; then
    VENV="$TARGET/bench_gmdh_venv"
    if [[ ! -x "$VENV/bin/python" ]] || ! "$VENV/bin/python" -c 'import gmdh, numpy' 2>/dev/null; then
        echo "bench_gmdh.sh: making $VENV (numpy 1.26.4 + gmdh 1.0.3, for the PyPI baseline)" >&2
        rm -rf "$VENV"
        if ! { "$PY" -m venv "$VENV" && "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
                numpy==1.26.4 gmdh==1.0.3 docstring-inheritance==3.0.0; }; then
            echo "bench_gmdh.sh: could not make the venv; the PyPI rows will be skipped" >&2
            rm -rf "$VENV"
        fi
    fi
    [[ -x "$VENV/bin/python" ]] && PYPI_PY="$VENV/bin/python"
fi

exec "$PY" "$ROOT/scripts/bench_gmdh.py" --navc "$TARGET/release/navc" ${PYPI_PY:+--pypi-python "$PYPI_PY"} "$@"
