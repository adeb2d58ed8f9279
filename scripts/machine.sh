#!/usr/bin/env bash
# The machine a benchmark figure comes from, for every result line: the CPU model and the
# widest vectors it has, e.g. `AMD EPYC, 256-bit vectors`.
set -euo pipefail
cpu=$(sed -n 's/^model name[[:space:]]*: *//p' /proc/cpuinfo | head -1)
if grep -qw avx512f /proc/cpuinfo; then vector_bits=512
elif grep -qw avx2 /proc/cpuinfo; then vector_bits=256
else vector_bits=128; fi
echo "${cpu:-unknown CPU}, ${vector_bits}-bit vectors"
