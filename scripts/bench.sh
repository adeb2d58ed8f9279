#!/usr/bin/env bash
# End-to-end benchmark of the reference workload W1 (configs/w1.toml): 100,000 stochastic
# winds through the reference vehicle on a 0.02 s grid, envelopes and design loads, all
# outputs written. Prints winds/s, wall time, peak RSS and where the time went. Then the numpy
# peer (scripts/peer_numpy.py: the same propagation written the ordinary way in numpy, one BLAS
# thread, jet + gust winds without turbulence, peaks only, no envelopes) runs the same config
# on the same number of winds, at most 20,000 (rates are what is compared), and the last line
# gives windload's winds/s over the peer's. Every result line names the CPU and its widest
# vectors. PEER=0 skips the peer.
#   [PEER=0] scripts/bench.sh [THREADS] [WINDS] [CONFIG]
# CONFIG (default configs/w1.toml) runs a variant of W1 instead (scripts/bench_parts.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-$(nproc)}
winds=${2:-100000}
config=${3:-configs/w1.toml}
command -v /usr/bin/time >/dev/null || { apt-get update -qq && apt-get install -y -qq time >/dev/null; }
cargo build --release --quiet
peer=${PEER:-1}
if [ "$peer" = 1 ]; then
  # The peer's numpy, scipy and (for Parquet tables) pyarrow, in the project's .venv.
  .venv/bin/python -c "import numpy, scipy, pyarrow" 2>/dev/null || {
    scripts/venv.sh >/dev/null
    .venv/bin/python -m pip install --quiet --disable-pip-version-check scipy
  }
fi
machine="[$(scripts/machine.sh)]"
load_start=$(cut -d' ' -f1 /proc/loadavg)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
/usr/bin/time -v -o "$out/time.txt" target/release/windload run "$config" --out "$out/run" \
  --threads "$threads" --winds "$winds" --json > "$out/summary.json" 2> "$out/progress.txt"
peer_winds=$(( winds < 20000 ? winds : 20000 ))
if [ "$peer" = 1 ]; then
  .venv/bin/python scripts/peer_numpy.py "$config" --winds "$peer_winds" --json > "$out/peer.json"
else
  echo null > "$out/peer.json"
fi
python3 - "$out/summary.json" "$out/time.txt" "$config" "$out/peer.json" "$machine" "$winds" "$load_start" \
  "$(cut -d' ' -f1 /proc/loadavg)" <<'PY'
import json, re, sys
s = json.load(open(sys.argv[1]))
t = open(sys.argv[2]).read()
peer = json.load(open(sys.argv[4]))
machine, winds, load_start, load_end = sys.argv[5], int(sys.argv[6]), sys.argv[7], sys.argv[8]
rss_kib = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", t).group(1)
tt = s["thread_time_s"]

# windload's propagation: the arithmetic it does per wind (structural zeros left out) and
# its rate over the thread time of the propagation.
windload_flop = (f", {s['flop_per_wind'] / 1e6:.1f} MFLOP per wind, "
                 f"{s['propagate_gflop_per_s']:.2f} GFLOP/s in propagation")

print(f"{sys.argv[3]}: {s['winds']} winds on {s['threads']} threads: {s['winds_per_s']:.0f} winds/s, "
      f"run {s['wall_s']:.2f} s (process wall {wall}), peak RSS {rss_kib / 1024:.0f} MiB{windload_flop} {machine}")
print(f"  thread time: wind generation {tt['wind_s']:.2f} s, propagation {tt['propagate_s']:.2f} s, "
      f"reduction {tt['reduce_s']:.2f} s; wall: pilot {s['pilot_s']:.2f} s, writing {s['write_s']:.2f} s")
if peer is not None:
    fewer = f" (of the {winds}: rates are what is compared)" if peer["winds"] < winds else ""
    print(f"{sys.argv[3]}: peer (numpy, 1 BLAS thread, {peer['blas']}): {peer['winds']} winds{fewer}, "
          f"{peer['winds_per_s']:.0f} winds/s (setup {peer['setup_s']:.2f} s, winds {peer['wind_s']:.2f} s, "
          f"propagation {peer['propagate_s']:.2f} s), {peer['mflop_per_wind']:.1f} MFLOP per wind, "
          f"{peer['gflop_per_s']:.2f} GFLOP/s {machine}")
    ratio = s["winds_per_s"] / peer["winds_per_s"]
    per_thread = ratio / s["threads"]
    print(f"{sys.argv[3]}: windload {s['winds_per_s']:.0f} winds/s on {s['threads']} threads, peer "
          f"{peer['winds_per_s']:.0f} winds/s on 1: windload/peer {ratio:.1f}x ({per_thread:.1f}x per thread; "
          f"the peer has no turbulence and no envelopes); load average {load_start} at the "
          f"start, {load_end} at the end {machine}")
PY
