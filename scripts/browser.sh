#!/usr/bin/env bash
# A headless browser for the HTML report's render test (tests/integration/report.rs):
# installs Debian's `chromium` package when no chromium is on the PATH (needs root, as in
# CI). Running it again does nothing. Prints the browser's path.
set -euo pipefail
if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "error: chromium is not installed; run this script as root to install it" >&2
        exit 2
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends chromium >/dev/null
fi
command -v chromium
