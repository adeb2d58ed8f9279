#!/usr/bin/env bash
# Merge cost at scale: W1 (configs/w1.toml, 100,000 winds) planned as SHARDS shards, every
# shard run here one after the other, then `windload merge` timed and compared with W1 run
# in one process (`windload run`, all cores) and with the shards' total. Needs about 15 MB
# of disk per shard.
#   scripts/bench_merge.sh [SHARDS] [WINDS]
set -euo pipefail
cd "$(dirname "$0")/.."
shards=${1:-64}
winds=${2:-100000}
cargo build --release --quiet
bin=target/release/windload
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
start=$(date +%s.%N)
"$bin" plan configs/w1.toml --shards "$shards" --out "$dir/plan" --winds "$winds" >/dev/null
for ((k = 0; k < shards; k++)); do
    "$bin" run --plan "$dir/plan" --shard "$k" 2>/dev/null
done
shards_done=$(date +%s.%N)
/usr/bin/time -f "%e %M" -o "$dir/merge.time" "$bin" merge "$dir/plan" >/dev/null
read -r merge_s merge_kib <"$dir/merge.time"
partials=$(du -sm "$dir/plan/partials" | cut -f1)
shards_s=$(echo "$shards_done - $start" | bc)
/usr/bin/time -f "%e" -o "$dir/run.time" "$bin" run configs/w1.toml --out "$dir/run" --winds "$winds" >/dev/null 2>&1
read -r run_s <"$dir/run.time"
pct() { echo "scale=1; 100 * $merge_s / $1" | bc; }
echo "W1 in $shards shards: merge ${merge_s} s, peak RSS $((merge_kib / 1024)) MiB, partials ${partials} MiB"
echo "  $(pct "$run_s") % of W1 in one process (${run_s} s); $(pct "$shards_s") % of plan and shards run one after the other (${shards_s} s)"
