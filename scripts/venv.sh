#!/usr/bin/env bash
# A Python environment for reading and plotting windload's Parquet outputs: creates
# `.venv/` at the repository root (gitignored) with pyarrow, pandas, polars, duckdb and
# matplotlib. Running it again only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check pyarrow pandas polars duckdb matplotlib
echo "Python environment ready: .venv/bin/python"
