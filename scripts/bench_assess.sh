#!/usr/bin/env bash
# Launch-day benchmark: `windload assess` of one measured profile with a prepared vehicle,
# the whole command (reading and checking the cache, reading the sounding, the response,
# the verdict), for the default vehicle (configs/saturn_v_rigid.toml) and the flexible
# two-plane one (configs/flex_two_plane.toml), each given a moment allowable (assess needs
# one). Prints per vehicle the cache size, the prepare time, and the wall and CPU seconds
# of REPEATS assessments (best and median), with the CPU model and the load average, since
# wall time on a busy machine is mostly waiting for a core.
#   scripts/bench_assess.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-11}
command -v /usr/bin/time >/dev/null || { apt-get update -qq && apt-get install -y -qq time >/dev/null; }
cargo build --release --quiet
root=$(pwd)
machine=$(scripts/machine.sh)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
allowables='[vehicle.allowables]\nmoment_rows = [{ station_m = 0.0, M_allow_Nm = 5e7 }, { station_m = 120.0, M_allow_Nm = 5e7 }]\n\n[analysis]'
wind="$root/wind_db/example_winter_1.csv"
for vehicle in saturn_v_rigid flex_two_plane; do
  # The config with its tables and wind_db by absolute path, the allowables before [analysis].
  sed -e "s#\"$vehicle/#\"$root/configs/$vehicle/#g" -e "s#\"../wind_db\"#\"$root/wind_db\"#" \
    -e "s#^\[analysis\]#$allowables#" "configs/$vehicle.toml" > "$out/$vehicle.toml"
  /usr/bin/time -f "%e" -o "$out/prepare.txt" target/release/windload prepare "$out/$vehicle.toml" \
    --out "$out/$vehicle.cache" > /dev/null 2>&1
  : > "$out/times.txt"
  for _ in $(seq "$repeats"); do
    # Exit 0 (GO) or 1 (NO-GO) are both answers; anything else is a failure.
    /usr/bin/time -f "%e %U %S" -a -o "$out/times.txt" target/release/windload assess "$out/$vehicle.cache" \
      --wind "$wind" --json > /dev/null 2>&1 || [ $? -eq 1 ]
  done
  # Best and median of a column of the times (1: wall; 2 + 3: user + system CPU).
  stats() { grep -v status "$out/times.txt" | awk "{ print $1 }" | sort -g | awk '{ v[NR] = $1 } END { printf "best %.3f s, median %.3f s", v[1], v[int((NR + 1) / 2)] }'; }
  printf '%s: cache %.1f MB, prepare %s s; assess wall %s; CPU %s (%d runs) [%s, load %s]\n' "$vehicle" \
    "$(awk -v b="$(stat -c %s "$out/$vehicle.cache")" 'BEGIN { print b / 1e6 }')" "$(cat "$out/prepare.txt")" \
    "$(stats '$1')" "$(stats '$2 + $3')" "$repeats" "$machine" "$(cut -d' ' -f1 /proc/loadavg)"
done
