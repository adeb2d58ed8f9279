#!/usr/bin/env bash
# What each part of the reference workload W1 costs end to end: W1 as it is, without its
# turbulence, without its envelopes, and without both, each through scripts/bench.sh, one
# after the other (this machine drifts, so compare runs made side by side). The numpy peer
# that scripts/bench.sh runs after windload is skipped here (it has neither turbulence nor
# envelopes, so it would run the same four times); PEER=1 runs it.
#   [PEER=1] scripts/bench_parts.sh [THREADS] [WINDS]
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-$(nproc)}
winds=${2:-100000}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
# The variants' table paths are relative to the config, as in configs/.
ln -s "$PWD/configs/saturn_v_rigid" "$dir/saturn_v_rigid"
no_turbulence='/^turbulence = /d'
no_envelopes='s/^envelope_quantities = .*/envelope_quantities = []/'
variant() { # NAME SED-SCRIPT...: configs/w1.toml edited, refused if an edit changed nothing
  local name=$1; shift
  cp configs/w1.toml "$dir/$name.toml"
  for edit in "$@"; do
    local before; before=$(cat "$dir/$name.toml")
    sed -i "$edit" "$dir/$name.toml"
    [ "$before" != "$(cat "$dir/$name.toml")" ] || { echo "edit '$edit' no longer applies to configs/w1.toml" >&2; exit 1; }
  done
}
variant w1
variant w1_no_turbulence "$no_turbulence"
variant w1_no_envelopes "$no_envelopes"
variant w1_no_turbulence_no_envelopes "$no_turbulence" "$no_envelopes"
for name in w1 w1_no_turbulence w1_no_envelopes w1_no_turbulence_no_envelopes; do
  PEER=${PEER:-0} scripts/bench.sh "$threads" "$winds" "$dir/$name.toml" | sed "s|$dir/||"
done
