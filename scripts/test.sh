#!/usr/bin/env bash
# The project's test command (README): builds in release, runs every test, checks that the
# benchmarks still build, then that the main job's outputs read alike in pyarrow, pandas,
# polars and DuckDB (scripts/interop.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release
cargo bench --no-run --quiet
./scripts/interop.sh
