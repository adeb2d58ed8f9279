#!/usr/bin/env bash
# The project's test command (README): builds in release and runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release
