#!/usr/bin/env bash
# The project's test command (README): builds in release, runs every test, checks that the
# benchmarks still build, then that the main job's outputs read alike in pyarrow, pandas,
# polars and DuckDB (scripts/interop.sh), with the binary the tests built: a plain
# `cargo build` resolves the dependencies' features without the dev-dependencies and would
# build them all a second time. The report's test renders it in a headless Chromium, which
# scripts/browser.sh installs first when it is missing (so that the test never skips here).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/browser.sh >/dev/null
cargo test --release
cargo bench --no-run --quiet
WINDLOAD="${CARGO_TARGET_DIR:-target}/release/windload" ./scripts/interop.sh
