//! The catalogue of hostile inputs: one row per case, each run against the binary on a
//! fresh copy of the default vehicle. Every row states the exit code it must give, the
//! files that must not exist afterwards, and what the message must name (the file, line,
//! key or value, and what to change). A row is named for what it guards.

use std::path::{Path, PathBuf};

use crate::common::{copy_default_vehicle, windload};

/// One hostile input.
struct Hostile {
    /// What the row guards.
    name: &'static str,
    /// `(file, from, to)`: the first `from` in the case's file replaced by `to`.
    edits: &'static [(&'static str, &'static str, &'static str)],
    /// `(file, text)`: files written into the case's folder (`name/`: an empty directory).
    files: &'static [(&'static str, &'static str)],
    /// The command line; `{dir}` is the case's folder, which holds the default config as
    /// `v.toml`, its tables and the jet-plus-gust wind as `wind.csv`.
    args: &'static [&'static str],
    /// The exit code.
    exit: i32,
    /// Paths (under `{dir}`) that must not exist afterwards.
    not_written: &'static [&'static str],
    /// Fragments the first paragraph of stderr must contain.
    message: &'static [&'static str],
    /// Fragments stderr must not contain (a file's content a message must not echo).
    hidden: &'static [&'static str],
}

/// A simulate of `v.toml` with `wind.csv` into `out.parquet`.
const SIMULATE: &[&str] = &["simulate", "{dir}/v.toml", "--wind", "{dir}/wind.csv", "--out", "{dir}/out.parquet"];
/// A small run of `v.toml` into `out/`.
const RUN: &[&str] = &["run", "{dir}/v.toml", "--winds", "300", "--out", "{dir}/out"];

/// A made-up sounding in the University of Wyoming `TEXT:LIST` layout (four levels, west
/// winds in knots).
pub(crate) const SOUNDING: &str = "\
-----------------------------------------------------------------------------
   PRES   HGHT   TEMP   DWPT   RELH   MIXR   DRCT   SKNT   THTA   THTE   THTV
    hPa     m      C      C      %    g/kg    deg   knot     K      K      K
-----------------------------------------------------------------------------
 1000.0    100   20.0   10.0     50   8.00    270     10  293.0  315.0  294.0
  500.0   5500  -20.0  -30.0     40   0.50    270     40  310.0  312.0  310.1
  200.0  12000  -55.0  -65.0     20   0.02    270     90  340.0  340.1  340.0
   10.0  31000  -40.0  -70.0      5   0.00    270     20  800.0  800.0  800.0
";

/// [`SOUNDING`] cut off inside its last row, in the SKNT column (`9` of `90`).
const CUT_SOUNDING: &str = "\
-----------------------------------------------------------------------------
   PRES   HGHT   TEMP   DWPT   RELH   MIXR   DRCT   SKNT   THTA   THTE   THTV
    hPa     m      C      C      %    g/kg    deg   knot     K      K      K
-----------------------------------------------------------------------------
 1000.0    100   20.0   10.0     50   8.00    270     10  293.0  315.0  294.0
  500.0   5500  -20.0  -30.0     40   0.50    270     40  310.0  312.0  310.1
  200.0  12000  -55.0  -65.0     20   0.02    270     9";

/// [`SOUNDING`] whose last row, complete, has no newline after it.
const SOUNDING_NO_FINAL_NEWLINE: &str = "\
-----------------------------------------------------------------------------
   PRES   HGHT   TEMP   DWPT   RELH   MIXR   DRCT   SKNT   THTA   THTE   THTV
    hPa     m      C      C      %    g/kg    deg   knot     K      K      K
-----------------------------------------------------------------------------
 1000.0    100   20.0   10.0     50   8.00    270     10  293.0  315.0  294.0
  500.0   5500  -20.0  -30.0     40   0.50    270     40  310.0  312.0  310.1
  200.0  12000  -55.0  -65.0     20   0.02    270     90  340.0  340.1  340.0";

/// `winds import` of [`SOUNDING`] into `db/` under `id`.
macro_rules! import_as {
    ($id:expr) => {
        &["winds", "import", "{dir}/sounding.txt", "--db", "{dir}/db", "--id", $id, "--site", "test", "--date", "2026-12-17"]
    };
}

/// A config whose one wind is a 0-5 km profile, under `coverage = "error"`: every wind fails.
const ALL_FAIL: &str = "\
[vehicle]
model = \"rigid_body\"
coefficients = \"saturn_v_rigid/coefficients.csv\"
stations = \"saturn_v_rigid/stations.csv\"
flight_azimuth_deg = 72.0

[analysis]
start_s = 10.0
end_s = 150.0
output_step_s = 0.01

[winds]
seed = 1
coverage = \"error\"

[[winds.sources]]
kind = \"file\"
paths = [\"short.csv\"]
";

/// A 2-row in-plane profile of 1e300 m/s.
const FAR_TOO_FAST: &str = "altitude_m,wind_mps\n0,1e300\n100000,1e300\n";

/// A speed/direction profile of 200 m/s at 5 km (line 3), above the 150 m/s limit.
const TOO_FAST: &str = "altitude_m,speed_mps,direction_deg\n0,10,270\n5000,200,270\n70000,10,270\n";

/// [`SOUNDING`] with 300 knots (154 m/s) at 12 km, on line 7.
const TOO_FAST_SOUNDING: &str = "\
-----------------------------------------------------------------------------
   PRES   HGHT   TEMP   DWPT   RELH   MIXR   DRCT   SKNT   THTA   THTE   THTV
    hPa     m      C      C      %    g/kg    deg   knot     K      K      K
-----------------------------------------------------------------------------
 1000.0    100   20.0   10.0     50   8.00    270     10  293.0  315.0  294.0
  500.0   5500  -20.0  -30.0     40   0.50    270     40  310.0  312.0  310.1
  200.0  12000  -55.0  -65.0     20   0.02    270    300  340.0  340.1  340.0
   10.0  31000  -40.0  -70.0      5   0.00    270     20  800.0  800.0  800.0
";

/// A wind_db of one profile with 200 m/s at 5 km (line 3 of `a.csv`).
const TOO_FAST_DB: &[(&str, &str)] = &[("db/index.csv", "id,file,source\na,a.csv,test\n"), ("db/a.csv", TOO_FAST)];

const CATALOGUE: &[Hostile] = &[
    Hostile {
        name: "a coefficient far too large is refused at once, naming the time",
        edits: &[("saturn_v_rigid/coefficients.csv", "76,10439.5,393.457,30240.5,1.32237,18.8093,", "76,10439.5,393.457,30240.5,1.32237,1e80,")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["‖A‖·h", "check the table rows near t = 7"],
        hidden: &[],
    },
    Hostile {
        name: "a coefficient far too large is refused at once by an explicit schedule too",
        edits: &[
            ("saturn_v_rigid/coefficients.csv", "76,10439.5,393.457,30240.5,1.32237,18.8093,", "76,10439.5,393.457,30240.5,1.32237,1e80,"),
            ("v.toml", "[analysis]", "[propagator]\nmethod = \"magnus4\"\nsubinterval_s = 0.5\n\n[analysis]"),
        ],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["method magnus4", "‖A‖·τ", "check the table rows near t = 7"],
        hidden: &[],
    },
    Hostile {
        name: "a velocity far too small is refused at once, naming the time",
        edits: &[("saturn_v_rigid/coefficients.csv", "76,10439.5,393.457,", "76,10439.5,1e-300,")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["‖A‖·h", "check the table rows near t = 7"],
        hidden: &[],
    },
    Hostile {
        name: "the made-up sounding imports under a plain id (the control of the id rows)",
        edits: &[],
        files: &[("sounding.txt", SOUNDING)],
        args: import_as!("plain_id-1.0"),
        exit: 0,
        not_written: &[],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "a sounding cut off inside its last row is refused naming the line, nothing imported",
        edits: &[],
        files: &[("sounding.txt", CUT_SOUNDING)],
        args: import_as!("cut"),
        exit: 2,
        not_written: &["db"],
        message: &["sounding.txt, line 7", "ends inside this row, in column SKNT", "download the sounding again"],
        hidden: &[],
    },
    Hostile {
        name: "a sounding whose complete last row has no final newline imports",
        edits: &[],
        files: &[("sounding.txt", SOUNDING_NO_FINAL_NEWLINE)],
        args: import_as!("no_final_newline"),
        exit: 0,
        not_written: &[],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "an id `..` would name the database's parent: refused, nothing created",
        edits: &[],
        files: &[("sounding.txt", SOUNDING)],
        args: import_as!(".."),
        exit: 2,
        not_written: &["db", ".csv", "...csv"],
        message: &["id `..`", "must not start with `.`"],
        hidden: &[],
    },
    Hostile {
        name: "an id starting with `.` would be a hidden file: refused",
        edits: &[],
        files: &[("sounding.txt", SOUNDING)],
        args: import_as!(".hidden"),
        exit: 2,
        not_written: &["db"],
        message: &["id `.hidden`", "must not start with `.`"],
        hidden: &[],
    },
    Hostile {
        name: "an id too long for a file name is refused before the database is created",
        edits: &[],
        files: &[("sounding.txt", SOUNDING)],
        args: import_as!(concat!(
            "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa",
            "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa"
        )),
        exit: 2,
        not_written: &["db"],
        message: &["has 300 characters", "use at most 100"],
        hidden: &[],
    },
    Hostile {
        name: "simulate --out naming its own wind file is refused, the wind kept",
        edits: &[],
        files: &[],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/wind.csv", "--out", "{dir}/wind.csv"],
        exit: 2,
        not_written: &[],
        message: &["--out", "is the --wind file", "choose another --out"],
        hidden: &[],
    },
    Hostile {
        name: "simulate --out naming its config is refused",
        edits: &[],
        files: &[],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/wind.csv", "--out", "{dir}/v.toml"],
        exit: 2,
        not_written: &[],
        message: &["is the CONFIG file"],
        hidden: &[],
    },
    Hostile {
        name: "a column named twice in a wind file is refused",
        edits: &[],
        files: &[("twice.csv", "altitude_m,wind_mps,wind_mps\n0,1,2\n100000,1,2\n")],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/twice.csv", "--out", "{dir}/out.parquet"],
        exit: 2,
        not_written: &["out.parquet"],
        message: &["twice.csv", "column `wind_mps` twice (columns 2 and 3)"],
        hidden: &[],
    },
    Hostile {
        name: "a column named twice in a vehicle table is refused",
        edits: &[("saturn_v_rigid/coefficients.csv", "t_s,altitude_m,", "t_s,t_s,")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["coefficients.csv", "column `t_s` twice (columns 1 and 2)"],
        hidden: &[],
    },
    Hostile {
        name: "--checkpoint-s NaN is refused",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out", "--checkpoint-s", "NaN"],
        exit: 2,
        not_written: &["out"],
        message: &["--checkpoint-s NaN", "0 or more"],
        hidden: &[],
    },
    Hostile {
        name: "--checkpoint-s -5 is refused",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out", "--checkpoint-s=-5"],
        exit: 2,
        not_written: &["out"],
        message: &["--checkpoint-s -5", "0 or more"],
        hidden: &[],
    },
    Hostile {
        name: "--checkpoint-s inf is refused",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out", "--checkpoint-s", "inf"],
        exit: 2,
        not_written: &["out"],
        message: &["--checkpoint-s inf", "0 or more"],
        hidden: &[],
    },
    Hostile {
        name: "--threads 100000 is refused instead of stalling",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out", "--threads", "100000"],
        exit: 2,
        not_written: &["out"],
        message: &["--threads 100000", "at most 1024"],
        hidden: &[],
    },
    Hostile {
        name: "a run where every wind fails writes nothing and names the first failure",
        edits: &[],
        files: &[("all_fail.toml", ALL_FAIL), ("short.csv", "altitude_m,wind_mps\n0,10\n5000,20\n")],
        args: &["run", "{dir}/all_fail.toml", "--out", "{dir}/out"],
        exit: 1,
        not_written: &["out"],
        message: &["every one of the 1 winds scanned", "nothing was run or written", "wind 0", "short.csv) covers 0-5000 m"],
        hidden: &[],
    },
    Hostile {
        name: "a profile of 1e300 m/s is refused by simulate",
        edits: &[],
        files: &[("fast.csv", FAR_TOO_FAST)],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/fast.csv", "--out", "{dir}/out.parquet"],
        exit: 2,
        not_written: &["out.parquet"],
        message: &["fast.csv, line 2: a horizontal wind of 1.0000e300 m/s at 0 m", "above the 150 m/s limit"],
        hidden: &[],
    },
    Hostile {
        name: "a profile of 200 m/s is refused by simulate, naming its line",
        edits: &[],
        files: &[("fast.csv", TOO_FAST)],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/fast.csv", "--out", "{dir}/out.parquet"],
        exit: 2,
        not_written: &["out.parquet"],
        message: &["fast.csv, line 3: a horizontal wind of 2.0000e2 m/s at 5000 m", "above the 150 m/s limit", "max_speed_mps"],
        hidden: &[],
    },
    Hostile {
        name: "winds.max_speed_mps raises the limit (the control of the 200 m/s rows)",
        edits: &[("v.toml", "grid_step_m = 25.0", "grid_step_m = 25.0\nmax_speed_mps = 250.0")],
        files: &[("fast.csv", TOO_FAST)],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/fast.csv", "--out", "{dir}/out.parquet"],
        exit: 0,
        not_written: &[],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "simulate --max-speed-mps lowers the limit below a profile's speed",
        edits: &[],
        files: &[],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/wind.csv", "--max-speed-mps", "50", "--out", "{dir}/out.parquet"],
        exit: 2,
        not_written: &["out.parquet"],
        message: &["wind.csv, line", "above the 50 m/s limit"],
        hidden: &[],
    },
    Hostile {
        name: "a winds.max_speed_mps that is not a positive speed is refused",
        edits: &[("v.toml", "grid_step_m = 25.0", "grid_step_m = 25.0\nmax_speed_mps = 0.0")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["v.toml", "winds.max_speed_mps = 0", "positive number of m/s"],
        hidden: &[],
    },
    Hostile {
        name: "a file source of 1e300 m/s is refused by run, naming the key, file and line",
        edits: &[("v.toml", "[run]", "[[winds.sources]]\nkind = \"file\"\npaths = [\"fast.csv\"]\n\n[run]")],
        files: &[("fast.csv", FAR_TOO_FAST)],
        args: RUN,
        exit: 2,
        not_written: &["out"],
        message: &["winds.sources[3].paths", "fast.csv, line 2: a horizontal wind of 1.0000e300 m/s"],
        hidden: &[],
    },
    Hostile {
        name: "a wind_db profile of 200 m/s is refused by run, naming the file and line",
        edits: &[("v.toml", "wind_db = \"", "wind_db = \"db\" # ")],
        files: TOO_FAST_DB,
        args: RUN,
        exit: 2,
        not_written: &["out"],
        message: &["winds.sources[1]", "a.csv, line 3: a horizontal wind of 2.0000e2 m/s at 5000 m"],
        hidden: &[],
    },
    Hostile {
        name: "a misspelt turbulence form is refused, naming the forms",
        edits: &[("v.toml", "turbulence = { sigma_mps = 1.0 }", "turbulence = { form = \"von_karmen\", sigma_mps = 1.0 }")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["v.toml, line 26", "unknown variant `von_karmen`, expected `dryden` or `von_karman`"],
        hidden: &[],
    },
    Hostile {
        name: "von Kármán turbulence on the measured winds simulates (the control of the form row)",
        edits: &[("v.toml", "turbulence = { sigma_mps = 1.0 }", "turbulence = { form = \"von_karman\", sigma_mps = 1.0 }")],
        files: &[],
        args: &["simulate", "{dir}/v.toml", "--wind-index", "100", "--out", "{dir}/out.parquet"],
        exit: 0,
        not_written: &[],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "winds import of a 300-knot sounding is refused, naming its line",
        edits: &[],
        files: &[("sounding.txt", TOO_FAST_SOUNDING)],
        args: import_as!("fast"),
        exit: 2,
        not_written: &["db"],
        message: &["sounding.txt, line 7: a horizontal wind of 1.5433e2 m/s at 12000 m", "--max-speed-mps"],
        hidden: &[],
    },
    Hostile {
        name: "winds import --max-speed-mps 200 takes the 300-knot sounding",
        edits: &[],
        files: &[("sounding.txt", TOO_FAST_SOUNDING)],
        args: &["winds", "import", "{dir}/sounding.txt", "--db", "{dir}/db", "--id", "fast", "--max-speed-mps", "200"],
        exit: 0,
        not_written: &[],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "a profile of 1e300 m/s is refused by validate",
        edits: &[],
        files: &[("fast.csv", FAR_TOO_FAST)],
        args: &["validate", "{dir}/v.toml", "--wind", "{dir}/fast.csv"],
        exit: 2,
        not_written: &[],
        message: &["fast.csv", "above the 150 m/s"],
        hidden: &[],
    },
    Hostile {
        name: "a jet speed distribution drawing absurd speeds fails those winds, never ok",
        edits: &[("v.toml", "mean = 45.0, std_dev = 15.0, min = 5.0, max = 110.0", "mean = 1e308, std_dev = 1e308, min = 0.0")],
        files: &[],
        args: RUN,
        exit: 1,
        not_written: &[],
        message: &["winds failed", "above the 150 m/s"],
        hidden: &[],
    },
    Hostile {
        name: "run --out naming a file is refused before anything is computed, even with --force",
        edits: &[],
        files: &[("out", "not a directory")],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out", "--force"],
        exit: 2,
        not_written: &[],
        message: &["--out", "is a file, not a directory"],
        hidden: &[],
    },
    Hostile {
        name: "an empty --out made beforehand is accepted",
        edits: &[],
        files: &[("out/", "")],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out"],
        exit: 0,
        not_written: &[],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "a run killed before its first checkpoint starts again with the same command",
        edits: &[],
        files: &[("out/.windload-run.lock", ""), ("out/.windload-run.part.tmp-999999", "half a checkpoint")],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out"],
        exit: 0,
        not_written: &["out/.windload-run.part.tmp-999999"],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "a trillion winds are refused up front with the memory they would need",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "1000000000000", "--out", "{dir}/out"],
        exit: 2,
        not_written: &["out"],
        message: &["a run of 1000000000000 winds needs about", "per-wind peaks", "is free: nothing was run", "--winds"],
        hidden: &[],
    },
    Hostile {
        name: "--max-memory below a run's estimate refuses it up front, naming the limit",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "300", "--out", "{dir}/out", "--max-memory", "64MiB"],
        exit: 2,
        not_written: &["out"],
        message: &["a run of 300 winds needs about", "--max-memory allows 0.06 GiB", "nothing was run", "or a larger --max-memory"],
        hidden: &[],
    },
    Hostile {
        name: "--max-memory below a plan's estimate refuses it, nothing planned",
        edits: &[],
        files: &[],
        args: &["plan", "{dir}/v.toml", "--shards", "2", "--winds", "3000", "--out", "{dir}/plan", "--max-memory", "100M"],
        exit: 2,
        not_written: &["plan"],
        message: &["a run of 3000 winds needs about", "--max-memory allows 0.10 GiB"],
        hidden: &[],
    },
    Hostile {
        name: "--max-memory below simulate's propagator refuses it",
        edits: &[],
        files: &[],
        args: &["simulate", "{dir}/v.toml", "--wind", "{dir}/wind.csv", "--out", "{dir}/out.parquet", "--max-memory", "1MiB"],
        exit: 2,
        not_written: &["out.parquet"],
        message: &["the propagator needs about", "--max-memory allows 0.00 GiB", "analysis.output_step_s"],
        hidden: &[],
    },
    Hostile {
        name: "--max-memory with an unknown unit is refused, naming the flag and the value",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out", "--max-memory", "4XB"],
        exit: 2,
        not_written: &["out"],
        message: &["--max-memory 4XB", "unknown unit `XB`", "e.g. --max-memory 4GiB"],
        hidden: &[],
    },
    Hostile {
        name: "merge --max-memory 0 is refused before the plan is read",
        edits: &[],
        files: &[],
        args: &["merge", "{dir}/no-plan", "--max-memory", "0"],
        exit: 2,
        not_written: &["no-plan"],
        message: &["--max-memory 0", "at least one byte"],
        hidden: &[],
    },
    Hostile {
        name: "a run within --max-memory runs",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "100", "--out", "{dir}/out", "--max-memory", "64GiB"],
        exit: 0,
        not_written: &[],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "a microsecond output step is refused up front for its propagator's memory",
        edits: &[("v.toml", "output_step_s = 0.01", "output_step_s = 1e-6")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["the propagator needs about", "analysis.output_step_s"],
        hidden: &[],
    },
    Hostile {
        name: "a run onto a filesystem without room is refused up front with the estimate and the free space",
        edits: &[],
        files: &[],
        args: &["run", "{dir}/v.toml", "--winds", "300", "--out", "/proc/windload-no-room"],
        exit: 2,
        not_written: &[],
        message: &["a run of 300 winds would write up to", "into /proc/windload-no-room", "outputs", "checkpoints", "has 0.0 MiB free: nothing was run"],
        hidden: &[],
    },
    Hostile {
        name: "a plan onto a filesystem without room is refused before it writes",
        edits: &[],
        files: &[],
        args: &["plan", "{dir}/v.toml", "--shards", "2", "--winds", "3000", "--out", "/proc/windload-no-room"],
        exit: 2,
        not_written: &[],
        message: &["a plan of 3000 winds in 2 shards would write up to", "has 0.0 MiB free"],
        hidden: &[],
    },
    Hostile {
        name: "a plan removes a dead plan's temporary file from its directory",
        edits: &[],
        files: &[("plan/.plan.json.tmp-4194305", "half a plan")],
        args: &["plan", "{dir}/v.toml", "--shards", "2", "--winds", "3000", "--out", "{dir}/plan"],
        exit: 0,
        not_written: &["plan/.plan.json.tmp-4194305"],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "winds import removes a dead import's temporary file from the wind_db",
        edits: &[],
        files: &[("sounding.txt", SOUNDING), ("db/.index.csv.tmp-4194305", "half an index")],
        args: import_as!("after_a_crash"),
        exit: 0,
        not_written: &["db/.index.csv.tmp-4194305"],
        message: &[],
        hidden: &[],
    },
    Hostile {
        name: "a vehicle table set to /etc/passwd is refused without echoing its content",
        edits: &[("v.toml", "\"saturn_v_rigid/coefficients.csv\"", "\"/etc/passwd\"")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["/etc/passwd", "the first line is not a CSV header"],
        hidden: &["root:", "/bin/", "nologin"],
    },
    Hostile {
        name: "a vehicle table set to /dev/zero is refused before it is read",
        edits: &[("v.toml", "\"saturn_v_rigid/stations.csv\"", "\"/dev/zero\"")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["v.toml: vehicle.stations = \"/dev/zero\"", "it is a device, not a regular file"],
        hidden: &[],
    },
    Hostile {
        name: "a vehicle table set to a directory is refused naming the key",
        edits: &[("v.toml", "\"saturn_v_rigid/coefficients.csv\"", "\"saturn_v_rigid\"")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["vehicle.coefficients = \"saturn_v_rigid\"", "it is a directory, not a regular file"],
        hidden: &[],
    },
    Hostile {
        name: "a vehicle table set to a /proc file is refused",
        edits: &[("v.toml", "\"saturn_v_rigid/stations.csv\"", "\"/proc/self/status\"")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["vehicle.stations = \"/proc/self/status\"", "a file of the kernel's /proc or /sys"],
        hidden: &["VmRSS"],
    },
    Hostile {
        name: "a wind file source set to a directory is refused naming the key",
        edits: &[("v.toml", "[[winds.sources]]", "[[winds.sources]]\nkind = \"file\"\npaths = [\"saturn_v_rigid\"]\n\n[[winds.sources]]")],
        files: &[],
        args: RUN,
        exit: 2,
        not_written: &["out"],
        message: &["winds.sources[0].paths", "saturn_v_rigid", "it is a directory"],
        hidden: &[],
    },
    Hostile {
        name: "a config at /dev/zero is refused before it is read",
        edits: &[],
        files: &[],
        args: &["run", "/dev/zero", "--winds", "100", "--out", "{dir}/out"],
        exit: 2,
        not_written: &["out"],
        message: &["cannot read config /dev/zero", "it is a device"],
        hidden: &[],
    },
    Hostile {
        name: "a bad analysis window names the config file",
        edits: &[("v.toml", "output_step_s = 0.01", "output_step_s = -1")],
        files: &[],
        args: SIMULATE,
        exit: 2,
        not_written: &["out.parquet"],
        message: &["v.toml: analysis.output_step_s = -1", "positive"],
        hidden: &[],
    },
];

/// The default config, its tables and a covering wind in a fresh folder, `edits` applied.
fn prepare(case: &Hostile) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    copy_default_vehicle(dir.path(), Some(&Path::new(env!("CARGO_MANIFEST_DIR")).join("wind_db")));
    for (file, text) in case.files {
        // `name/` is a directory; a file's folders are made for it.
        let path = dir.path().join(file);
        std::fs::create_dir_all(if file.ends_with('/') { &path } else { path.parent().unwrap() }).unwrap();
        if !file.ends_with('/') {
            std::fs::write(path, text).unwrap();
        }
    }
    for (file, from, to) in case.edits {
        let path = dir.path().join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains(from), "{}: {file} has no `{from}`", case.name);
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    }
    dir
}

/// Run one row; the failures found, as text.
fn check(case: &Hostile) -> Vec<String> {
    let dir = prepare(case);
    let at = |s: &str| s.replace("{dir}", dir.path().to_str().unwrap());
    let args: Vec<String> = case.args.iter().map(|a| at(a)).collect();
    let result = windload(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let stderr = String::from_utf8_lossy(&result.stderr);
    let message = stderr.split("\n\n").next().unwrap_or("").trim();
    let mut failures = Vec::new();
    if result.status.code() != Some(case.exit) {
        failures.push(format!("exit {:?}, expected {}", result.status.code(), case.exit));
    }
    for fragment in case.message {
        if !message.contains(fragment) {
            failures.push(format!("`{fragment}` not in the message"));
        }
    }
    for fragment in case.hidden.iter().filter(|f| stderr.contains(*f)) {
        failures.push(format!("`{fragment}` echoed on stderr"));
    }
    for path in case.not_written.iter().map(|p| PathBuf::from(at(&format!("{{dir}}/{p}")))) {
        if path.exists() {
            failures.push(format!("{} was written", path.display()));
        }
    }
    let leftovers = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .count();
    if leftovers > 0 {
        failures.push(format!("{leftovers} temporary files left behind"));
    }
    failures.into_iter().map(|f| format!("{}: {f}\n    stderr: {message}", case.name)).collect()
}

#[test]
fn every_hostile_input_is_refused_as_the_catalogue_says() {
    let failures: Vec<String> = CATALOGUE.iter().flat_map(check).collect();
    assert!(failures.is_empty(), "{} of {} cases:\n{}", failures.len(), CATALOGUE.len(), failures.join("\n"));
}

#[test]
fn the_catalogue_names_each_case_once() {
    let mut names: Vec<&str> = CATALOGUE.iter().map(|c| c.name).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), CATALOGUE.len());
}

/// A vehicle table that is a FIFO is refused before it is opened (opening one blocks
/// until a writer comes).
#[test]
fn a_vehicle_table_that_is_a_fifo_is_refused() {
    let case = Hostile { name: "fifo", edits: &[("v.toml", "\"saturn_v_rigid/stations.csv\"", "\"stations.fifo\"")], files: &[], args: &[], exit: 0, not_written: &[], message: &[], hidden: &[] };
    let dir = prepare(&case);
    let fifo = std::ffi::CString::new(dir.path().join("stations.fifo").to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path that outlives the call.
    assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o600) }, 0, "mkfifo");
    let at = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    let (config, wind, out) = (at("v.toml"), at("wind.csv"), at("out.parquet"));
    let refused = windload(&["simulate", &config, "--wind", &wind, "--out", &out]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("vehicle.stations = \"stations.fifo\"") && stderr.contains("it is a FIFO"), "{stderr}");
}

/// A temporary file of a live process (this test's) in a wind_db is not another import's
/// to remove: it stays.
#[test]
fn winds_import_keeps_a_live_processs_temporary_file() {
    let case = Hostile { name: "live", edits: &[], files: &[("sounding.txt", SOUNDING)], args: &[], exit: 0, not_written: &[], message: &[], hidden: &[] };
    let dir = prepare(&case);
    let live = dir.path().join(format!("db/.index.csv.tmp-{}", std::process::id()));
    std::fs::create_dir(dir.path().join("db")).unwrap();
    std::fs::write(&live, "being written").unwrap();
    let at = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    let (sounding, db) = (at("sounding.txt"), at("db"));
    let imported = windload(&["winds", "import", &sounding, "--db", &db, "--id", "live_neighbour"]);
    assert!(imported.status.success(), "{}", String::from_utf8_lossy(&imported.stderr));
    assert!(live.exists(), "a live process's temporary file was removed");
}

/// A second run into the directory a run is writing is refused while the first holds it.
#[test]
fn a_second_run_into_a_busy_output_directory_is_refused() {
    let case = Hostile { name: "busy", edits: &[], files: &[], args: &[], exit: 0, not_written: &[], message: &[], hidden: &[] };
    let dir = prepare(&case);
    let (config, out) = (dir.path().join("v.toml"), dir.path().join("out"));
    let mut first = std::process::Command::new(env!("CARGO_BIN_EXE_windload"))
        .args(["run", config.to_str().unwrap(), "--winds", "200000", "--threads", "1", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // The lock is taken after the accuracy check, before the first block.
    let start = std::time::Instant::now();
    while !out.join(".windload-run.lock").exists() && start.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(200));
    let second = windload(&["run", config.to_str().unwrap(), "--winds", "100", "--out", out.to_str().unwrap()]);
    let still_running = first.try_wait().unwrap().is_none();
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(still_running, "the first run ended before the second started");
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("another windload run is writing there"), "{stderr}");
}
