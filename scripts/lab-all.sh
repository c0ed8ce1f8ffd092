#!/usr/bin/env bash
# Regenerates docs/ (SVG charts, CSV tables, summaries and docs/RESULTS.md):
# fetches the real cars if needed, then runs every experiment.
#
#   scripts/lab-all.sh            # full sweeps (tens of minutes on 2 cores)
#   scripts/lab-all.sh --quick    # reduced sweeps, same files
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/fetch-cars.sh
cargo run --release -p crumple-lab -- all --out docs "$@" >/dev/null
echo "lab-all: docs/RESULTS.md written"
