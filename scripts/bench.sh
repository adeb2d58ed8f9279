#!/usr/bin/env bash
# End-to-end benchmark of the reference workload W1 (configs/w1.toml): 100,000 stochastic
# winds through the reference vehicle on a 0.02 s grid, envelopes and design loads, all
# outputs written. Prints winds/s, wall time, peak RSS and where the time went.
#   scripts/bench.sh [THREADS] [WINDS] [CONFIG]
# CONFIG (default configs/w1.toml) runs a variant of W1 instead (scripts/bench_parts.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-$(nproc)}
winds=${2:-100000}
config=${3:-configs/w1.toml}
command -v /usr/bin/time >/dev/null || { apt-get update -qq && apt-get install -y -qq time >/dev/null; }
cargo build --release --quiet
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
/usr/bin/time -v -o "$out/time.txt" target/release/windload run "$config" --out "$out/run" \
  --threads "$threads" --winds "$winds" --json > "$out/summary.json" 2> "$out/progress.txt"
python3 - "$out/summary.json" "$out/time.txt" "$config" <<'PY'
import json, re, sys
s = json.load(open(sys.argv[1]))
t = open(sys.argv[2]).read()
rss_kib = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", t).group(1)
tt = s["thread_time_s"]
print(f"{sys.argv[3]}: {s['winds']} winds on {s['threads']} threads: {s['winds_per_s']:.0f} winds/s, "
      f"run {s['wall_s']:.2f} s (process wall {wall}), peak RSS {rss_kib / 1024:.0f} MiB")
print(f"  thread time: wind generation {tt['wind_s']:.2f} s, propagation {tt['propagate_s']:.2f} s, "
      f"reduction {tt['reduce_s']:.2f} s; wall: pilot {s['pilot_s']:.2f} s, writing {s['write_s']:.2f} s")
PY
