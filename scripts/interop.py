#!/usr/bin/env python3
"""Check that windload's outputs read the same in pyarrow, pandas, polars and DuckDB.

    .venv/bin/python scripts/interop.py OUT_DIR

OUT_DIR is a `windload run` output directory (peaks.parquet, design_loads.parquet,
envelopes.parquet), optionally with a `windload simulate` history.parquet. For every file:
column names and types in each library, units in the Arrow field metadata and the `unit`
column, provenance in the schema metadata, row and null counts across the libraries. Then
typical queries (DuckDB design loads per station, a polars envelope, the pandas peaks of one
wind) and the design loads against numpy.percentile of the peaks. Exits 1 listing every
failure; prints a short summary on success.
"""

import argparse
import hashlib
import json
import sys
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

ROW_UNIT = "see column `unit`"  # field unit of value columns: the row's `unit` column gives it
RTOL = 1e-12

# Column kinds: Arrow type test, polars dtype, pandas dtype test, DuckDB type.
KINDS = {
    "u64": (pa.types.is_uint64, pl.UInt64, lambda d: d == np.uint64, "UBIGINT"),
    "f64": (pa.types.is_float64, pl.Float64, lambda d: d == np.float64, "DOUBLE"),
    "str": (lambda t: pa.types.is_string(t) or pa.types.is_large_string(t), pl.String, pd.api.types.is_string_dtype, "VARCHAR"),
}


def percentile_name(q):
    """Column name of a percentile, as windload writes it: 0.99865 -> p99_865."""
    return "p" + f"{q * 100:.6f}".rstrip("0").rstrip(".").replace(".", "_")


def expected_columns(name, percentiles):
    """(column, kind, nullable, unit) of each file; unit None for unitless columns."""
    keys = [("quantity", "str", False, None), ("station_m", "f64", True, "m"), ("unit", "str", False, None)]
    pnames = [percentile_name(q) for q in percentiles]
    if name == "peaks":
        return [
            ("wind_index", "u64", False, None), ("source", "str", False, None), ("status", "str", False, None),
            ("failure", "str", True, None), *keys, ("max", "f64", True, ROW_UNIT), ("max_time_s", "f64", True, "s"),
            ("min", "f64", True, ROW_UNIT), ("min_time_s", "f64", True, "s"),
        ]  # fmt: skip
    if name == "design_loads":
        cols = [*keys, ("extreme", "str", False, None), ("n_winds", "u64", False, None)]
        for p in pnames:
            cols += [(p, "f64", False, ROW_UNIT), (f"{p}_bound", "f64", True, ROW_UNIT), (f"{p}_bound_min_n", "u64", False, None)]
        return cols
    if name == "envelopes":
        return [
            *keys, ("extreme", "str", False, None), ("window_start_s", "f64", False, "s"), ("window_end_s", "f64", False, "s"),
            ("n_winds", "u64", False, None), *[(c, "f64", False, ROW_UNIT) for c in ("min", "max", "mean", "std")],
            *[(p, "f64", False, ROW_UNIT) for p in pnames], ("rank_error", "f64", False, "fraction of n_winds"),
        ]  # fmt: skip
    return [("time_s", "f64", False, "s"), ("quantity", "str", False, None), ("station_m", "f64", True, "m"),
            ("value", "f64", False, ROW_UNIT), ("unit", "str", False, None)]  # fmt: skip


class Checks:
    def __init__(self):
        self.failures = []

    def expect(self, ok, where, message):
        if not ok:
            self.failures.append(f"{where}: {message}")
        return ok


def provenance(check, where, table, run_keys):
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    required = ["engine", "engine_version", "command", "config_sha256", "config_toml"] + (
        ["seed", "winds", "block_size", "percentiles", "confidence"] if run_keys else []
    )
    missing = [k for k in required if f"windload.{k}" not in meta]
    if not check.expect(not missing, where, f"schema metadata lacks {', '.join('windload.' + k for k in missing)}"):
        return meta
    sha = hashlib.sha256(meta["windload.config_toml"].encode()).hexdigest()
    check.expect(sha == meta["windload.config_sha256"], where, f"config_sha256 {meta['windload.config_sha256']} but sha256(config_toml) is {sha}")
    if run_keys:
        check.expect(meta["windload.seed"].isdigit(), where, f"windload.seed {meta['windload.seed']!r} is not a whole number")
        check.expect(meta["windload.winds"].isdigit(), where, f"windload.winds {meta['windload.winds']!r} is not a whole number")
    return meta


def read_everywhere(check, where, path, columns):
    """Read with the four libraries; compare types, row counts and null counts."""
    table = pq.read_table(path)
    frame, polars = pd.read_parquet(path), pl.read_parquet(path)
    con = duckdb.connect()
    duck_types = dict(con.execute(f"SELECT column_name, column_type FROM (DESCRIBE SELECT * FROM '{path}')").fetchall())
    names = [c[0] for c in columns]
    for lib, got in [("pyarrow", table.column_names), ("pandas", list(frame.columns)), ("polars", polars.columns), ("duckdb", list(duck_types))]:
        check.expect(got == names, where, f"{lib} columns {got}, expected {names}")
    if table.column_names != names:
        return table, frame, polars
    rows = {"pyarrow": table.num_rows, "pandas": len(frame), "polars": polars.height,
            "duckdb": con.execute(f"SELECT count(*) FROM '{path}'").fetchone()[0]}  # fmt: skip
    check.expect(len(set(rows.values())) == 1, where, f"row counts differ: {rows}")
    for name, kind, nullable, unit in columns:
        arrow_ok, polars_type, pandas_ok, duck_type = KINDS[kind]
        field = table.schema.field(name)
        col = f"{where} column {name}"
        check.expect(arrow_ok(field.type), col, f"pyarrow type {field.type}, expected {kind}")
        check.expect(polars.schema[name] == polars_type, col, f"polars type {polars.schema[name]}, expected {polars_type}")
        check.expect(pandas_ok(frame[name].dtype), col, f"pandas dtype {frame[name].dtype}, expected {kind}")
        check.expect(duck_types[name] == duck_type, col, f"DuckDB type {duck_types[name]}, expected {duck_type}")
        check.expect(field.nullable == nullable, col, f"Arrow nullable={field.nullable}, expected {nullable}")
        field_unit = (field.metadata or {}).get(b"unit", b"").decode() or None
        check.expect(field_unit == unit, col, f"field metadata unit {field_unit!r}, expected {unit!r}")
        nulls = table.column(name).null_count
        check.expect(nullable or nulls == 0, col, f"{nulls} nulls in a non-nullable column")
        nans = (pc.sum(pc.is_nan(table.column(name))).as_py() or 0) if kind == "f64" else 0
        counts = {"pyarrow": nulls, "polars": polars[name].null_count(), "pandas": int(frame[name].isna().sum()) - nans,
                  "duckdb": rows["duckdb"] - con.execute(f'SELECT count("{name}") FROM \'{path}\'').fetchone()[0]}  # fmt: skip
        check.expect(len(set(counts.values())) == 1, col, f"null counts differ: {counts}")
    # Units: one unit per quantity, every row has one, station_m null exactly for vehicle-level rows.
    units = polars.group_by("quantity").agg(pl.col("unit").n_unique().alias("n"), pl.col("unit").first())
    check.expect((units["n"] == 1).all(), where, f"quantities with several units: {units.filter(pl.col('n') > 1)['quantity'].to_list()}")
    check.expect((polars["unit"].str.len_chars() > 0).all(), where, "rows with an empty `unit`")
    # Provenance as plain key-value metadata too, for readers that do not decode ARROW:schema.
    kv = {k.decode(): v.decode() for k, v in con.execute(f"SELECT key, value FROM parquet_kv_metadata('{path}')").fetchall()}
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    check.expect(all(kv.get(k) == v for k, v in meta.items() if k.startswith("windload.")) and "windload.config_sha256" in kv,
                 where, "DuckDB's parquet_kv_metadata lacks the provenance of the schema metadata")
    return table, frame, polars


def check_run(check, out):
    paths = {n: out / f"{n}.parquet" for n in ("peaks", "design_loads", "envelopes")}
    absent = [str(p) for p in paths.values() if not p.exists()]
    if not check.expect(not absent, str(out), f"missing {', '.join(absent)} (not a `windload run` output directory?)"):
        return {}
    meta = provenance(check, str(paths["peaks"]), pq.read_table(paths["peaks"]), run_keys=True)
    percentiles = json.loads(meta.get("windload.percentiles", "[]"))
    tables, readable = {}, True
    for name, path in paths.items():
        where, before = str(path), len(check.failures)
        table, frame, polars = read_everywhere(check, where, path, expected_columns(name, percentiles))
        readable &= len(check.failures) == before
        m = provenance(check, where, table, run_keys=True)
        check.expect(m == meta, where, f"provenance differs from {paths['peaks'].name}'s")
        tables[name] = (frame, polars)
    if not readable:
        return {}  # the queries below need the columns as expected
    peaks, design, env = tables["peaks"][0], tables["design_loads"][0], tables["envelopes"][1]
    winds = int(meta["windload.winds"])
    units = dict(zip(peaks.quantity, peaks.unit))
    outputs = peaks[peaks.wind_index == peaks.wind_index.iloc[0]]
    check.expect(peaks.wind_index.nunique() == winds, "peaks.parquet", f"{peaks.wind_index.nunique()} winds, provenance says {winds}")
    check.expect(len(peaks) == winds * len(outputs), "peaks.parquet", f"{len(peaks)} rows, expected winds x outputs = {winds * len(outputs)}")
    for name, frame in [("design_loads", design), ("envelopes", env.to_pandas())]:
        other = dict(zip(frame.quantity, frame.unit))
        check.expect(all(units.get(q) == u for q, u in other.items()), f"{name}.parquet", f"units {other} differ from peaks.parquet's {units}")

    # pandas: the peaks of one wind, one row per output, max after min, times in the window.
    w = peaks[peaks.wind_index == winds - 1]
    t0, t1 = env["window_start_s"].min(), env["window_end_s"].max()
    check.expect(len(w) == len(outputs), "pandas peaks of one wind", f"wind {winds - 1} has {len(w)} rows, expected {len(outputs)}")
    ok = w[w.status == "ok"]
    check.expect((ok["max"] >= ok["min"]).all(), "pandas peaks of one wind", "max < min")
    times = pd.concat([ok.max_time_s, ok.min_time_s])
    check.expect(times.between(t0, t1).all(), "pandas peaks of one wind", f"peak times outside the window {t0}-{t1} s")

    # numpy: design loads equal numpy.percentile of the peaks of the ok winds.
    ok = peaks[peaks.status == "ok"]
    compared = 0
    for row in design.itertuples(index=False):
        sel = ok[(ok.quantity == row.quantity) & ((ok.station_m == row.station_m) | (ok.station_m.isna() & pd.isna(row.station_m)))]
        values = sel["max" if row.extreme == "max" else "min"].to_numpy()
        where = f"design_loads {row.quantity}" + ("" if pd.isna(row.station_m) else f" at {row.station_m:g} m") + f" {row.extreme}"
        check.expect(row.n_winds == len(values), where, f"n_winds {row.n_winds}, peaks.parquet has {len(values)} ok winds")
        for q in percentiles:
            name = percentile_name(q)
            level = 100 * q if row.extreme == "max" else 100 * (1 - q)
            want, got = float(np.percentile(values, level)), getattr(row, name)
            check.expect(np.isclose(got, want, rtol=RTOL, atol=0), where, f"{name} = {got!r}, numpy.percentile(peaks.{row.extreme}, {level:g}) = {want!r}")
            bound = getattr(row, f"{name}_bound")
            if pd.isna(bound):
                check.expect(row.n_winds < getattr(row, f"{name}_bound_min_n"), where, f"{name}_bound is null with n_winds >= {name}_bound_min_n")
            else:
                check.expect(bound >= got if row.extreme == "max" else bound <= got, where, f"{name}_bound {bound} on the wrong side of {got}")
            compared += 1

    # DuckDB: the P99.865 bending moment per station.
    top = percentile_name(max(percentiles))
    path = paths["design_loads"]
    q = f"SELECT station_m, {top} FROM '{path}' WHERE quantity='bending_moment' AND extreme='max' ORDER BY station_m"
    duck = duckdb.sql(q).fetchall()
    expect = design[(design.quantity == "bending_moment") & (design.extreme == "max")].sort_values("station_m")
    check.expect(duck == list(zip(expect.station_m, expect[top])), "DuckDB design loads per station", f"`{q}` disagrees with pandas")

    # polars: the envelope of bending moment at the station of the largest design load.
    station = expect.station_m.iloc[int(np.argmax(expect[top]))]
    series = env.filter(pl.col("quantity") == "bending_moment", pl.col("station_m") == station).sort("window_start_s")
    where = f"polars envelope of bending_moment at {station} m"
    mx, mn = series.filter(pl.col("extreme") == "max"), series.filter(pl.col("extreme") == "min")
    check.expect(mx.height == mn.height > 0 and (mx["window_end_s"][:-1] == mx["window_start_s"][1:]).all(), where, "windows missing or not contiguous")
    ordered = [mx["min"], *(mx[percentile_name(q)] for q in percentiles), mx["max"]]
    check.expect(all((a <= b).all() for a, b in zip(ordered, ordered[1:])), where, "percentiles of the window maxima not in order min <= ... <= max")
    at = ok[(ok.quantity == "bending_moment") & (ok.station_m == station)]
    check.expect(mx["max"].max() == at["max"].max() and mn["min"].min() == at["min"].min(), where,
                 f"ensemble extremes {mn['min'].min()}, {mx['max'].max()} differ from peaks.parquet's {at['min'].min()}, {at['max'].max()}")  # fmt: skip
    # The envelope sketch's documented behaviour (README): a bound in [0, 1] on every row,
    # at most 0.001 on at least 95 % of the rows of the default ensemble.
    errors = env["rank_error"]
    check.expect(errors.is_between(0.0, 1.0).all(), "envelopes.parquet", "rank_error outside [0, 1]")
    share = (errors <= 1e-3).mean()
    check.expect(share >= 0.95, "envelopes.parquet", f"only {share:.1%} of the rows have rank_error <= 0.001")
    return {"winds": winds, "outputs": len(outputs), "compared": compared, "station": station, "top": top,
            "top_value": expect[top].max(), "unit": units["bending_moment"], "windows": mx.height}  # fmt: skip


def check_history(check, path):
    before = len(check.failures)
    table, frame, polars = read_everywhere(check, str(path), path, expected_columns("history", []))
    meta = provenance(check, str(path), table, run_keys=False)
    if "windload.units" in meta and len(check.failures) == before:
        units = json.loads(meta["windload.units"])
        got = dict(zip(frame.quantity, frame.unit))
        check.expect(got == units, str(path), f"unit column {got} differs from windload.units {units}")
    return table.num_rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out_dir", type=Path, help="output directory of `windload run` (and optionally history.parquet)")
    args = parser.parse_args()
    check = Checks()
    summary = check_run(check, args.out_dir)
    history = args.out_dir / "history.parquet"
    history_rows = check_history(check, history) if history.exists() else None
    if check.failures:
        print(f"interop: {len(check.failures)} check(s) failed in {args.out_dir}:", file=sys.stderr)
        for f in check.failures:
            print(f"  {f}", file=sys.stderr)
        return 1
    s = summary
    print(
        f"interop ok: {args.out_dir} read alike by pyarrow {pa.__version__}, pandas {pd.__version__}, "
        f"polars {pl.__version__}, duckdb {duckdb.__version__}; {s['winds']} winds x {s['outputs']} outputs; "
        f"{s['compared']} design loads equal numpy.percentile to {RTOL:g}; "
        f"largest {s['top']} bending moment {s['top_value']:.4e} {s['unit']} at {s['station']:g} m; "
        f"envelope {s['windows']} windows" + (f"; history {history_rows} rows" if history_rows is not None else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
