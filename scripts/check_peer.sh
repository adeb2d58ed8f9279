#!/usr/bin/env bash
# Does the numpy peer (scripts/peer_numpy.py) compute what windload computes? For each config
# (default configs/w1.toml and configs/w2.toml) the peer draws a few winds and writes its first
# wind's profile; `windload simulate` runs that profile, and the peak maximum and minimum of
# every output over the window are compared with the peer's for that wind. Prints the largest
# relative difference per config (relative to the output's largest |peak|) and fails above
# LIMIT (default 1e-5): windload's default `auto` transition is Magnus-4 on sub-steps, the
# peer's e^{A(t_mid) h}, so they differ by the midpoint rule's error, not by rounding.
# With STEPS=1 each config is also checked with its output step halved and quartered (copies
# of the config beside it, removed at exit): a difference that falls 4x per halving is that
# O(h²) error of the peer's transition, where a wrong input or output would not fall.
#   [LIMIT=1e-5] [STEPS=1] scripts/check_peer.sh [CONFIG...]
set -euo pipefail
cd "$(dirname "$0")/.."
limit=${LIMIT:-1e-5}
configs=("$@")
[ ${#configs[@]} -gt 0 ] || configs=(configs/w1.toml configs/w2.toml)
labels=("${configs[@]}")
[ -x .venv/bin/python ] && .venv/bin/python -c "import pyarrow, scipy" 2>/dev/null || {
    ./scripts/venv.sh >/dev/null
    .venv/bin/python -m pip install --quiet --disable-pip-version-check scipy
}
cargo build --release --quiet
out=$(mktemp -d)
variants=()
trap 'rm -rf "$out" "${variants[@]}"' EXIT
if [ "${STEPS:-0}" = 1 ]; then
    for config in "${configs[@]}"; do
        step=$(sed -n 's/^output_step_s *= *//p' "$config")
        for div in 2 4; do
            variant=$(mktemp "$(dirname "$config")/.peer_check_XXXXXX.toml")
            variants+=("$variant")
            new=$(python3 -c "print($step / $div)")
            sed "s/^output_step_s *=.*/output_step_s = $new/" "$config" > "$variant"
            configs+=("$variant")
            labels+=("$config")
        done
    done
fi
status=0
for i in "${!configs[@]}"; do
    config=${configs[$i]}
    name=$(basename "$config" .toml)
    step=$(sed -n 's/^output_step_s *= *//p' "$config")
    .venv/bin/python scripts/peer_numpy.py "$config" --winds 16 --json --check-wind "$out/$name.csv" > "$out/$name.json"
    target/release/windload simulate "$config" --wind "$out/$name.csv" --out "$out/$name.parquet" \
        > "$out/$name.log" 2>&1 || { cat "$out/$name.log"; exit 1; }
    .venv/bin/python - "$out/$name.json" "$out/$name.parquet" "${labels[$i]}" "$limit" "$step" <<'PY' || status=1
import json, math, sys
import pyarrow.parquet as pq
peer = json.load(open(sys.argv[1]))["check_wind"]["peaks"]
h = pq.read_table(sys.argv[2]).to_pydict()
engine = {}
for q, s, v in zip(h["quantity"], h["station_m"], h["value"]):
    lo, hi = engine.get((q, s), (math.inf, -math.inf))
    engine[(q, s)] = (min(lo, v), max(hi, v))
assert len(engine) == len(peer), f"windload has {len(engine)} outputs, the peer {len(peer)}"
worst = (0.0, None)
for o in peer:
    lo, hi = engine[(o["quantity"], o["station_m"])]
    scale = max(abs(lo), abs(hi), 1e-300)
    rel = max(abs(o["max"] - hi), abs(o["min"] - lo)) / scale
    if rel > worst[0]:
        worst = (rel, o["quantity"] + ("" if o["station_m"] is None else f" at {o['station_m']} m"))
limit = float(sys.argv[4])
verdict = "ok" if worst[0] <= limit else f"ABOVE {limit:g}"
print(f"{sys.argv[3]} (output step {sys.argv[5]} s): peer vs windload simulate, one wind, {len(peer)} outputs: "
      f"largest relative peak difference {worst[0]:.2e} ({worst[1]}) {verdict}")
sys.exit(0 if worst[0] <= limit else 1)
PY
done
exit $status
