#!/usr/bin/env python3
"""Plot wind profiles from a `windload winds export` file: the pitch-plane wind the model
sees (headwind positive) against altitude, one line per member.

    scripts/venv.sh
    .venv/bin/python scripts/plot_winds.py winds.parquet --out winds.png --indices 0,70,2100
"""

import argparse
import sys

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt
import pyarrow.parquet as pq


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("winds", help="profiles file written by `windload winds export`")
    parser.add_argument("--out", required=True, help="image file to write (PNG, PDF, SVG)")
    parser.add_argument("--indices", default="0,1,2", help="comma-separated wind_index values (default 0,1,2)")
    args = parser.parse_args()

    try:
        indices = [int(i) for i in args.indices.split(",")]
    except ValueError:
        print(f"error: --indices {args.indices}: give whole numbers separated by commas", file=sys.stderr)
        return 2
    table = pq.read_table(args.winds, columns=["wind_index", "source", "altitude_m", "pitch_plane_mps"])
    meta = table.schema.metadata or {}
    seed = meta.get(b"windload.seed", b"?").decode()
    azimuth = meta.get(b"windload.flight_azimuth_deg", b"?").decode()
    frame = table.to_pandas()
    missing = [i for i in indices if i not in set(frame.wind_index)]
    if missing:
        print(
            f"error: {args.winds} has no wind_index {missing} (it has {frame.wind_index.min()}-{frame.wind_index.max()})",
            file=sys.stderr,
        )
        return 2

    fig, ax = plt.subplots(figsize=(6, 7))
    for i in indices:
        wind = frame[frame.wind_index == i]
        ax.plot(wind.pitch_plane_mps, wind.altitude_m / 1000.0, lw=1, label=f"{i}: {wind.source.iloc[0]}")
    ax.axvline(0.0, color="0.6", lw=0.5)
    ax.set_xlabel("pitch-plane wind, headwind positive (m/s)")
    ax.set_ylabel("altitude (km)")
    ax.set_title(f"windload ensemble, seed {seed}, flight azimuth {azimuth}°", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}: winds {', '.join(map(str, indices))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
