#!/usr/bin/env bash
# Regenerate the committed change-indication CSVs (tests/change_indication/*.csv) after an
# intended numeric change; review and commit the diff. Usage: scripts/change_indication.sh
set -euo pipefail
cd "$(dirname "$0")/.."
NAVC_BLESS=1 cargo test --release --test integration change_indication:: -- --nocapture
git --no-pager diff --stat -- tests/change_indication || true
