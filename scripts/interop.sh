#!/usr/bin/env bash
# Interoperability check: runs the main job on the default config into a temporary folder,
# reads every output with pyarrow, pandas, polars and DuckDB (scripts/interop.py) and plots
# the envelopes (scripts/plot_envelopes.py). Quiet on success apart from a summary.
# WINDLOAD=path/to/windload uses that binary instead of building one.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/venv.sh >/dev/null
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
if [ -z "${WINDLOAD:-}" ]; then
    cargo build --quiet --release
    WINDLOAD="${CARGO_TARGET_DIR:-target}/release/windload"
fi
config=configs/saturn_v_rigid.toml
"$WINDLOAD" run "$config" --out "$out/run" >"$out/run.log" 2>&1 || { cat "$out/run.log" >&2; exit 1; }
"$WINDLOAD" simulate "$config" --wind configs/winds/jet_gust_75mps.csv --out "$out/run/history.parquet" \
    >"$out/simulate.log" 2>&1 || { cat "$out/simulate.log" >&2; exit 1; }
.venv/bin/python scripts/interop.py "$out/run"
.venv/bin/python scripts/plot_envelopes.py "$out/run" --out "$out/envelope.png" >/dev/null
echo "interop: envelope plot ok"
