#!/usr/bin/env python3
"""Plot the bending-moment envelopes and design loads of a `windload run` output directory:
(a) per station, the envelope over time: the band from P50 to the highest percentile of the
window maxima, its mirror for the minima, and the ensemble max and min; (b) the design loads
versus station at the highest percentile, max and min, with their confidence bounds.

    scripts/venv.sh
    .venv/bin/python scripts/plot_envelopes.py out --out envelope.png [--station 60]
"""

import argparse
import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt
import polars as pl
import pyarrow.parquet as pq

QUANTITY = "bending_moment"
PREFIXES = {0: "", 3: "k", 6: "M", 9: "G"}


def percentile_name(q):
    """Column name of a percentile, as windload writes it: 0.99865 -> p99_865."""
    return "p" + f"{q * 100:.6f}".rstrip("0").rstrip(".").replace(".", "_")


def scale_for(values, unit):
    """A power of 1000 that keeps the axis numbers short, and the unit with its SI prefix."""
    big = max(abs(v) for v in values)
    exponent = min(9, max(0, 3 * math.floor(math.log10(big) / 3))) if big > 0 else 0
    return 10.0**exponent, f"{PREFIXES[exponent]}{unit}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out_dir", type=Path, help="output directory of `windload run`")
    parser.add_argument("--out", required=True, help="image file to write (PNG, PDF, SVG)")
    parser.add_argument("--station", type=float, help="one station (m) for the envelope panel (default: every station)")
    args = parser.parse_args()

    paths = [args.out_dir / f for f in ("envelopes.parquet", "design_loads.parquet")]
    missing = [str(p) for p in paths if not p.exists()]
    if missing:
        print(f"error: {', '.join(missing)} not found (is {args.out_dir} a `windload run` output directory?)", file=sys.stderr)
        return 2
    meta = pq.read_schema(paths[0]).metadata or {}
    percentiles = json.loads(meta.get(b"windload.percentiles", b"[]"))
    confidence = meta.get(b"windload.confidence", b"?").decode()
    seed, winds = meta.get(b"windload.seed", b"?").decode(), meta.get(b"windload.winds", b"?").decode()
    lo, hi = percentile_name(min(percentiles)), percentile_name(max(percentiles))
    # Rows of the minima read percentile q at 1 - q: their band is the mirrored lower tail.
    labels = {"max": (f"P{100 * min(percentiles):g}", f"P{100 * max(percentiles):g}"),
              "min": (f"P{100 * (1 - min(percentiles)):g}", f"P{100 * (1 - max(percentiles)):g}")}  # fmt: skip
    env = pl.read_parquet(paths[0]).filter(pl.col("quantity") == QUANTITY)
    design = pl.read_parquet(paths[1]).filter(pl.col("quantity") == QUANTITY).sort("station_m")
    if env.is_empty():
        print(f"error: {paths[0]} has no {QUANTITY} envelope", file=sys.stderr)
        return 2
    all_stations = env["station_m"].unique().sort().to_list()
    stations = all_stations if args.station is None else [args.station]
    if args.station is not None and args.station not in all_stations:
        print(f"error: --station {args.station:g}: no such station (stations: {', '.join(f'{s:g}' for s in all_stations)} m)", file=sys.stderr)
        return 2
    unit = env["unit"][0]
    scale, shown = scale_for(env["max"].to_list() + env["min"].to_list(), unit)

    cols = 1 if len(stations) == 1 else 4
    rows = math.ceil(len(stations) / cols)
    fig = plt.figure(figsize=(11, 3.2 + 2.0 * rows) if cols > 1 else (8, 7.5))
    grid = fig.add_gridspec(rows + 1, cols, height_ratios=[1.2 if cols == 1 else 1] * rows + [1.5 if cols > 1 else 1.2])
    first = None
    for i, station in enumerate(stations):
        ax = fig.add_subplot(grid[i // cols, i % cols], sharex=first, sharey=first)
        first = first or ax
        at = env.filter(pl.col("station_m") == station).sort("window_start_s")
        for extreme, color in [("max", "tab:red"), ("min", "tab:blue")]:
            e = at.filter(pl.col("extreme") == extreme)
            t = ((e["window_start_s"] + e["window_end_s"]) / 2).to_numpy()
            ax.fill_between(t, e[lo] / scale, e[hi] / scale, color=color, alpha=0.3, lw=0, label="{}-{} of window {}ima".format(*labels[extreme], extreme))
            ax.plot(t, e[extreme] / scale, color=color, lw=0.6, label=f"ensemble {extreme}")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.grid(True, lw=0.3)
        ax.set_title(f"station {station:g} m", fontsize=9)
        ax.tick_params(labelsize=8)
        if i % cols == 0:
            ax.set_ylabel(f"bending moment ({shown})", fontsize=8)
        if i // cols == rows - 1 or i + cols >= len(stations):
            ax.set_xlabel("flight time (s)", fontsize=8)
    first.legend(fontsize=7, loc="lower left")

    ax = fig.add_subplot(grid[rows, :])
    for extreme, color in [("max", "tab:red"), ("min", "tab:blue")]:
        d = design.filter(pl.col("extreme") == extreme)
        x, value, bound = d["station_m"], d[hi] / scale, d[f"{hi}_bound"] / scale
        ax.plot(x, value, "o-", color=color, ms=3, lw=1, label=f"{labels[extreme][1]} of the wind {extreme}ima")
        ax.fill_between(x, value, bound, color=color, alpha=0.25, lw=0, label=f"to its {confidence} confidence bound")
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xlabel("station, from the nose (m)")
    ax.set_ylabel(f"design bending moment ({shown})")
    ax.set_title(f"design loads, {design['n_winds'][0]} winds", fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, ncol=2, loc="center")
    fig.suptitle(f"windload bending-moment envelopes: {winds} winds, seed {seed}", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}: {QUANTITY} at {len(stations)} station(s), design loads at {labels['max'][1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
