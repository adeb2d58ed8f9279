//! `windload run` end to end: determinism, agreement with `simulate`, statistics against
//! exact computations, failed winds, and the output directory rules.

use std::path::Path;

use crate::common::{self, edited_default_config, f64_column, read_parquet, str_column, u64_column, windload};
use windload::accuracy::Verdict;
use windload::batch::job::{Job, NoCheckpoint, ProgressFn, write_outputs};
use windload::batch::partial;
use windload::batch::run::Engine;
use windload::config::{ConfigSource, Setup};
use windload::reduce::envelope::{EnvelopeData, cell_extreme, levels};
use windload::reduce::{min_n_for_bound, percentile_sorted, upper_bound_index};

fn run(config: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", config.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    windload(&args)
}

fn ok(result: &std::process::Output) {
    assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
}

const FILES: [&str; 3] = ["peaks.parquet", "design_loads.parquet", "envelopes.parquet"];

#[test]
fn outputs_are_bit_identical_for_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let config = common::default_config();
    // 3000 winds: more than the pilot, so envelopes take the counting path.
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    ok(&run(&config, &one, &["--winds", "3000", "--threads", "1"]));
    ok(&run(&config, &two, &["--winds", "3000", "--threads", "2"]));
    for f in FILES {
        let a = std::fs::read(one.join(f)).unwrap();
        let b = std::fs::read(two.join(f)).unwrap();
        assert!(a == b, "{f} differs between 1 and 2 threads");
    }
    // And a different seed changes the loads.
    let other = dir.path().join("other");
    ok(&run(&config, &other, &["--winds", "3000", "--seed", "7"]));
    assert_ne!(std::fs::read(one.join(FILES[1])).unwrap(), std::fs::read(other.join(FILES[1])).unwrap());
}

#[test]
fn peaks_kept_on_disk_give_the_files_of_peaks_held_in_memory() {
    // A large run keeps finished blocks' peaks in an unnamed temporary file; the outputs
    // and the partial a checkpoint writes must not tell.
    let dir = tempfile::tempdir().unwrap();
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid.toml");
    let setup = Setup::load(ConfigSource::File(config)).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let (mut written, mut saved) = (Vec::new(), Vec::new());
    for on_disk in [false, true] {
        let mut engine = Engine::new(&setup, Some(3000), None).unwrap();
        assert!(!engine.peaks_on_disk, "3000 winds of the rigid body are held in memory");
        engine.peaks_on_disk = on_disk;
        let Verdict::Accepted(accuracy) = engine.check_accuracy(&pool, false).unwrap() else { panic!("accurate") };
        let ran = Job::whole(&engine).run(&pool, &NoCheckpoint, &ProgressFn(&|_| {})).unwrap();
        let out = dir.path().join(format!("on_disk_{on_disk}"));
        std::fs::create_dir(&out).unwrap();
        let path = out.join("state.partial");
        partial::write(&path, &ran.identity, &ran.state).unwrap();
        let state = partial::read(&path, &ran.identity, ran.state.layout.clone()).unwrap();
        let p = engine.propagator.p;
        saved.push(state.blocks.values().flat_map(|(o, _)| o.peaks.wind_major(p).unwrap().into_owned()).collect::<Vec<_>>());
        write_outputs(&engine, &accuracy, &ran.finish(), &out, &pool, &[]).unwrap();
        written.push(out);
    }
    for file in FILES {
        let [held, on_disk] = [0, 1].map(|i| std::fs::read(written[i].join(file)).unwrap());
        assert!(held == on_disk, "{file} differs with the peaks on disk");
    }
    assert_eq!(saved[0].len(), 3000 * setup.model.p());
    assert!(saved[0] == saved[1], "the partials' peaks differ with the peaks on disk");
}

/// A partial holds counts past the 16 bits a counter keeps in memory: written as their
/// true counts and read back into the same low bits and wraps (a count of exactly 65,536,
/// whose low bits are zero, included); a count past the format's 32 bits is refused.
#[test]
fn a_partial_keeps_counts_past_sixteen_bits() {
    let dir = tempfile::tempdir().unwrap();
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid.toml");
    let setup = Setup::load(ConfigSource::File(config)).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let engine = Engine::new(&setup, Some(3000), None).unwrap();
    let mut ran = Job::whole(&engine).run(&pool, &NoCheckpoint, &ProgressFn(&|_| {})).unwrap();
    let layout = ran.state.layout.clone().expect("3000 winds are counted");
    let counts = ran.state.counts.as_mut().unwrap();
    // Cell 1: its first counter 3 × 65,536 + 7 values more, its second exactly 65,536.
    let first = layout.first_counter[1] as usize;
    let before = counts.cell_counts(&layout, 1);
    counts.counts[first] = counts.counts[first].wrapping_add(7);
    counts.wraps[1] = vec![0, 0, 0, 1];
    let added = |j: usize| [3 * 65_536 + 7, 65_536].get(j).copied().unwrap_or(0);
    let expected: Vec<u64> = before.iter().enumerate().map(|(j, &c)| c + added(j)).collect();
    assert_eq!(counts.cell_counts(&layout, 1), expected);
    let path = dir.path().join("state.partial");
    partial::write(&path, &ran.identity, &ran.state).unwrap();
    let read = partial::read(&path, &ran.identity, Some(layout.clone())).unwrap();
    let (saved, kept) = (read.counts.as_ref().unwrap(), ran.state.counts.as_ref().unwrap());
    assert_eq!(saved.counts, kept.counts);
    assert_eq!(saved.wraps, kept.wraps);
    assert_eq!(saved.cell_counts(&layout, 1), expected);
    // 2^32 values in one counter.
    ran.state.counts.as_mut().unwrap().wraps[1] = vec![0; 65_536];
    let refused = partial::write(&path, &ran.identity, &ran.state).unwrap_err().to_string();
    assert!(refused.contains("32-bit"), "{refused}");
}

#[test]
fn design_loads_are_percentiles_of_the_peaks_with_order_statistic_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    ok(&run(&common::default_config(), &out, &["--winds", "1800"]));
    let (_, peaks) = read_parquet(&out.join("peaks.parquet"));
    let (schema, loads) = read_parquet(&out.join("design_loads.parquet"));
    let meta = schema.metadata();
    assert_eq!(meta.get("windload.winds").map(String::as_str), Some("1800"));
    assert_eq!(meta.get("windload.seed").map(String::as_str), Some("20261213"));
    assert_eq!(meta.get("windload.block_size").map(String::as_str), Some("1024"));
    let (pq, ps, pmax, pmin) = (
        str_column(&peaks, "quantity"),
        f64_column(&peaks, "station_m"),
        f64_column(&peaks, "max"),
        f64_column(&peaks, "min"),
    );
    let (lq, ls, lx) = (str_column(&loads, "quantity"), f64_column(&loads, "station_m"), str_column(&loads, "extreme"));
    let n_winds = u64_column(&loads, "n_winds");
    let mut checked = 0;
    for row in 0..lq.len() {
        let mut v: Vec<f64> = (0..pq.len())
            .filter(|&r| pq[r] == lq[row] && ps[r] == ls[row])
            .map(|r| if lx[row] == "max" { pmax[r] } else { pmin[r] }.unwrap())
            .collect();
        v.sort_by(f64::total_cmp);
        assert_eq!(v.len() as u64, n_winds[row]);
        for (q, name) in [(0.5, "p50"), (0.99, "p99"), (0.99865, "p99_865")] {
            let level = if lx[row] == "max" { q } else { 1.0 - q };
            let got = f64_column(&loads, name)[row].unwrap();
            assert_eq!(got, percentile_sorted(&v, level), "{} {:?} {} {name}", lq[row], ls[row], lx[row]);
            let bound = f64_column(&loads, &format!("{name}_bound"))[row];
            let need = u64_column(&loads, &format!("{name}_bound_min_n"))[row];
            assert_eq!(need, min_n_for_bound(q, 0.9));
            if v.len() as u64 >= need {
                let b = bound.expect("enough winds for a bound");
                if lx[row] == "max" {
                    assert_eq!(b, v[upper_bound_index(v.len(), q, 0.9).unwrap()]);
                    assert!(b >= got);
                } else {
                    assert!(b <= got);
                }
            } else {
                assert!(bound.is_none(), "1800 winds are too few for a 90 % bound of P99.865 (1705 needed)... {name}");
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 2 * 19);
}

#[test]
fn run_and_simulate_agree_on_a_wind() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let config = common::default_config();
    // The config's own ensemble size: with weighted sources, which source a wind index
    // belongs to depends on the ensemble size, and `simulate` uses the config's.
    ok(&run(&config, &out, &[]));
    let (_, peaks) = read_parquet(&out.join("peaks.parquet"));
    let (wi, q, st) =
        (u64_column(&peaks, "wind_index"), str_column(&peaks, "quantity"), f64_column(&peaks, "station_m"));
    let (max, tmax, min) = (f64_column(&peaks, "max"), f64_column(&peaks, "max_time_s"), f64_column(&peaks, "min"));
    // A design-sweep wind, a measured one and a stochastic one.
    for k in [3u64, 500, 9000] {
        let history = dir.path().join(format!("h{k}.parquet"));
        let sim = windload(&[
            "simulate",
            config.to_str().unwrap(),
            "--wind-index",
            &k.to_string(),
            "--out",
            history.to_str().unwrap(),
        ]);
        ok(&sim);
        let (_, h) = read_parquet(&history);
        let (hq, hs, ht, hv) = (
            str_column(&h, "quantity"),
            f64_column(&h, "station_m"),
            f64_column(&h, "time_s"),
            f64_column(&h, "value"),
        );
        for r in (0..wi.len()).filter(|&r| wi[r] == k) {
            let values: Vec<(f64, f64)> = (0..hq.len())
                .filter(|&i| hq[i] == q[r] && hs[i] == st[r])
                .map(|i| (ht[i].unwrap(), hv[i].unwrap()))
                .collect();
            let top = values.iter().copied().fold((f64::NAN, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
            let bottom = values.iter().map(|v| v.1).fold(f64::INFINITY, f64::min);
            assert_eq!(max[r].unwrap(), top.1, "wind {k} {} {:?}", q[r], st[r]);
            assert_eq!(tmax[r].unwrap(), top.0, "time of the peak, wind {k} {}", q[r]);
            assert_eq!(min[r].unwrap(), bottom);
        }
    }
}

#[test]
fn envelope_percentiles_match_exact_sorting_within_the_rank_error() {
    // The default mixed ensemble, every envelope output: it has cells where many winds
    // give nearly the same extreme (narrow spikes in the distribution).
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid.toml");
    let setup = Setup::load(ConfigSource::File(config)).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let n = 20_000u64;
    let sketch = Engine::new(&setup, Some(n), None).unwrap();
    let mut exact = Engine::new(&setup, Some(n), None).unwrap();
    exact.pilot_winds = n;
    let (a, b) = (sketch.run(&pool, &|_| {}), exact.run(&pool, &|_| {}));
    let (EnvelopeData::Sketch { layout, counts }, EnvelopeData::Exact(values)) = (&a.envelope, &b.envelope) else {
        panic!("expected the counting path and the exact path");
    };
    let percentiles = &setup.run.percentiles;
    let mut worst: f64 = 0.0;
    for (cell, sorted) in values.iter().enumerate() {
        assert_eq!(sorted.len() as u64, n);
        let levels = levels(percentiles, cell_extreme(cell));
        let range = [sorted[0], sorted[sorted.len() - 1]];
        for (&q, &(v, bound)) in levels.iter().zip(&layout.quantiles(cell, counts, n, range, &levels)) {
            let rank = q * (n as f64 - 1.0);
            let below = sorted.partition_point(|&x| x < v) as f64;
            let upto = sorted.partition_point(|&x| x <= v) as f64;
            let err = if rank < below {
                below - rank
            } else if rank > upto {
                rank - upto
            } else {
                0.0
            };
            assert!(err <= bound as f64 + 1.0, "cell {cell} q {q}: error {err} above its bound {bound}");
            assert!(err <= 0.001 * n as f64, "cell {cell} q {q}: rank error {err}");
            assert!(bound as f64 <= 0.001 * n as f64, "cell {cell} q {q}: reported bound {bound}");
            if bound == 0 {
                assert_eq!(v, percentile_sorted(sorted, q), "exact tail, cell {cell} q {q}");
            }
            worst = worst.max(err);
        }
    }
    println!("largest rank error over {} cells: {worst} of {n}", values.len());
}

#[test]
fn failed_winds_are_recorded_and_end_the_run_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    // A file profile stopping at 10 km under `coverage = "error"`: that wind is invalid.
    std::fs::write(dir.path().join("short.csv"), "altitude_m,wind_mps\n0,0\n10000,30\n").unwrap();
    let edits = [
        ("coverage = { taper = { length_m = 2000.0 } }", "coverage = \"error\""),
        (
            "[[winds.sources]]\nkind = \"measured\"",
            "[[winds.sources]]\nkind = \"file\"\npaths = [\"short.csv\"]\n\n[[winds.sources]]\nkind = \"measured\"",
        ),
    ];
    let config = edited_default_config(dir.path(), "failing.toml", &edits);
    let out = dir.path().join("out");
    let result = run(&config, &out, &["--winds", "300"]);
    assert_eq!(result.status.code(), Some(1), "{}", String::from_utf8_lossy(&result.stderr));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(stderr.contains("max_failure_fraction"), "{stderr}");
    let (_, peaks) = read_parquet(&out.join("peaks.parquet"));
    let (status, index, failure) =
        (str_column(&peaks, "status"), u64_column(&peaks, "wind_index"), common::opt_str_column(&peaks, "failure"));
    let mut failed: Vec<u64> = (0..status.len()).filter(|&r| status[r] == "failed").map(|r| index[r]).collect();
    failed.dedup();
    // The file wind follows the 68 design winds; the measured profiles stop near 30 km
    // and fail too under "error"; the design and stochastic winds cover the flight.
    assert_eq!(failed[0], 68, "{failed:?}");
    assert!(failed.iter().all(|w| (68..69 + 46).contains(w)), "{failed:?}");
    for r in (0..status.len()).filter(|&r| status[r] == "failed") {
        let reason = failure[r].as_deref().unwrap();
        assert!(reason.starts_with("invalid profile") && reason.contains("covers"), "{reason}");
        assert!(f64_column(&peaks, "max")[r].is_none());
    }
    let (_, loads) = read_parquet(&out.join("design_loads.parquet"));
    assert!(u64_column(&loads, "n_winds").iter().all(|&n| n == 300 - failed.len() as u64));

    let tolerant = edited_default_config(
        dir.path(),
        "tolerant.toml",
        &[edits[0], edits[1], ("max_failure_fraction = 0.0", "max_failure_fraction = 0.5")],
    );
    ok(&run(&tolerant, &dir.path().join("out2"), &["--winds", "300"]));
}

#[test]
fn an_existing_output_directory_needs_force() {
    // A directory holding anything but a run's lock and temporary files (an empty one is
    // taken as made for the run: tests/integration/hostile.rs).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "someone's file").unwrap();
    let config = common::default_config();
    common::expect_refused(
        &["run", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--winds", "100"],
        &[&out.join("peaks.parquet")],
        &["exists", "--force"],
    );
    ok(&run(&config, &out, &["--winds", "100", "--force"]));
    assert!(FILES.iter().all(|f| out.join(f).exists()));
}

#[test]
fn per_wind_results_do_not_depend_on_the_block_size() {
    let dir = tempfile::tempdir().unwrap();
    let small = edited_default_config(dir.path(), "small.toml", &[("block_size = 1024", "block_size = 128")]);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    ok(&run(&common::default_config(), &a, &["--winds", "2500"]));
    ok(&run(&small, &b, &["--winds", "2500"]));
    let ((_, pa), (_, pb)) = (read_parquet(&a.join("peaks.parquet")), read_parquet(&b.join("peaks.parquet")));
    for column in ["max", "max_time_s", "min", "min_time_s"] {
        assert_eq!(f64_column(&pa, column), f64_column(&pb, column), "peaks.{column}");
    }
    assert_eq!(u64_column(&pa, "wind_index"), u64_column(&pb, "wind_index"));
    let ((_, da), (_, db)) =
        (read_parquet(&a.join("design_loads.parquet")), read_parquet(&b.join("design_loads.parquet")));
    for column in ["p50", "p99", "p99_865", "p99_865_bound"] {
        assert_eq!(f64_column(&da, column), f64_column(&db, column), "design_loads.{column}");
    }
}
