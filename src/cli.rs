//! What each command does, from parsed arguments to files and printed reports.
//! `main.rs` only parses and calls these.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use crate::accuracy::AccuracyCheck;
use crate::batch::job::{self, Checkpoint, Job, PartialFile, ProgressFn, Written};
use crate::batch::outputs;
use crate::batch::run::{Engine, RunResult};
use crate::batch::shard::{Planned, make_plan, read_plan, shard_partial};
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::io::Provenance;
use crate::profiles::{export_ensemble, import_sounding};
use crate::simulate::{plane_wind, response, write_history};
use crate::validate::validate as run_validation;
use crate::wind::{Coverage, Profile};

/// `println!` that ignores a closed stdout (`windload run ... | head`) instead of panicking.
macro_rules! outln {
    ($($t:tt)*) => {{
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `print!` that ignores a closed stdout.
macro_rules! out {
    ($($t:tt)*) => {{
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

/// The wind `simulate` runs: a profile file, or a member of the config's ensemble.
#[derive(Debug, Clone, PartialEq)]
pub enum WindChoice {
    /// `--wind FILE`: a profile CSV in any layout of [`Profile::read_csv`].
    File(PathBuf),
    /// `--wind-index K`: member K of the `[winds]` ensemble.
    Index(u64),
}

/// The coverage policy when the command line gives none: the config's `[winds].coverage`,
/// so that one wind simulated alone is treated as the ensemble treats it; `error` for a
/// config without `[winds]`.
fn configured_coverage(setup: &Setup) -> Result<Coverage> {
    let coverage = setup.raw.winds.as_ref().map_or(Coverage::Error, |w| w.coverage);
    coverage.validate(&format!("{}: winds.coverage", setup.source.display()))?;
    Ok(coverage)
}

/// `windload simulate CONFIG (--wind FILE | --wind-index K) [--coverage C] --out FILE.parquet`.
pub fn simulate(config: &Path, wind: &WindChoice, coverage: Option<Coverage>, out: &Path, allow: bool) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    let coverage = match coverage {
        Some(c) => c,
        None => configured_coverage(&setup)?,
    };
    let mut prov = Provenance::new("simulate", &setup.sha256, &setup.text);
    let profile = match wind {
        WindChoice::File(path) => Profile::read_csv(path)?,
        WindChoice::Index(k) => {
            let ensemble = setup.ensemble(None, None)?;
            let member = ensemble.member(*k).map_err(|e| Error::Input(format!("--wind-index: {e}")))?;
            prov.push("wind_index", k);
            prov.push("seed", ensemble.seed());
            member.profile
        }
    };
    let plane = plane_wind(&setup, &profile, coverage)?;
    let propagator = setup.propagator(setup.method)?;
    let accuracy = AccuracyCheck::measure(&setup, &propagator, &plane, profile.source.clone()).verdict(&setup, allow)?;
    warn_accuracy(&setup, &accuracy);
    let values = response(&propagator, &plane);
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        let p = setup.model.p();
        return Err(Error::Check(format!(
            "the response to {} is not finite at t = {} s ({}): nothing written",
            profile.source,
            setup.grid.time(k / p),
            setup.model.outputs[k % p].quantity
        )));
    }
    prov.push("wind_source", &profile.source);
    prov.push("coverage", coverage.cli_name());
    prov.push("method", setup.method.name());
    prov.push("propagator", propagator.report.to_json());
    prov.push("accuracy_check", accuracy.to_json());
    write_history(out, &setup, &values, &prov)
}

/// The accuracy check's warning on stderr, if it has one.
fn warn_accuracy(setup: &Setup, accuracy: &AccuracyCheck) {
    if let Some(warning) = accuracy.warning(setup) {
        eprintln!("{warning}");
    }
}

/// `windload winds import FILE --db DIR --id ID`: a University of Wyoming TEXT:LIST
/// sounding into a wind_db, with the importer's report.
pub fn winds_import(file: &Path, db: &Path, id: &str, site: &str, date: &str) -> Result<()> {
    let (entry, report) = import_sounding(file, db, id, site, date)?;
    outln!("{}: {report}", file.display());
    let lines = |l: &[u64]| l.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    if !report.skipped_no_wind_lines.is_empty() {
        outln!("skipped without wind: lines {}", lines(&report.skipped_no_wind_lines));
    }
    if !report.skipped_no_height_lines.is_empty() {
        outln!("skipped without height: lines {}", lines(&report.skipped_no_height_lines));
    }
    outln!("added id {} to wind_db {} as {}", entry.id, db.display(), db.join(&entry.file).display());
    Ok(())
}

/// `windload winds export CONFIG --out FILE.parquet [--count N] [--threads T]`.
pub fn winds_export(config: &Path, out: &Path, count: Option<u64>, threads: Option<usize>) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    let ensemble = setup.ensemble(None, None)?;
    let pool = match threads {
        Some(0) => return Err(Error::Input("--threads 0: give at least 1, or leave it out for one per core".into())),
        Some(t) => rayon::ThreadPoolBuilder::new().num_threads(t),
        None => rayon::ThreadPoolBuilder::new(),
    }
    .build()
    .map_err(|e| Error::Input(format!("--threads: cannot start the threads: {e}")))?;
    let summary = export_ensemble(&setup, &ensemble, count.unwrap_or(ensemble.len()), &pool, out)?;
    outln!(
        "winds export: {} of {} winds (seed {}): {} profile rows to {}, {} parameter rows to {}",
        summary.members,
        ensemble.len(),
        ensemble.seed(),
        summary.profile_rows,
        out.display(),
        summary.parameter_rows,
        summary.parameters_path.display()
    );
    Ok(())
}

/// `windload validate CONFIG --wind FILE`: exits 1 when the configured method's largest
/// difference exceeds the tolerance.
pub fn validate(config: &Path, wind: &Path, tolerance: Option<f64>, json: bool) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    let tolerance = match tolerance {
        Some(t) if !(t > 0.0) => return Err(Error::Input(format!("--tolerance {t}: it must be positive"))),
        Some(t) => t,
        None => setup.tolerance,
    };
    let profile = Profile::read_csv(wind)?;
    let plane = plane_wind(&setup, &profile, Coverage::Error)?;
    let (_, reports) = run_validation(&setup, &plane)?;
    if json {
        let doc = serde_json::json!({ "tolerance": tolerance, "configured": setup.method.name(), "methods": reports });
        outln!("{}", serde_json::to_string_pretty(&doc).expect("report serialises"));
    } else {
        outln!(
            "validate: output step {} s; auto to {:.1e} per step, the subinterval methods on {} subintervals; \
             difference relative to each output's peak",
            setup.grid.step_s,
            setup.local_tolerance(),
            setup.schedule.lengths.len()
        );
        let width = reports[0].outputs.iter().map(|o| o.quantity.len()).max().unwrap_or(0).max(18);
        out!("{:<width$} {:>10}", "quantity", "station_m");
        for r in &reports {
            out!(" {:>12} {:>12}", format!("{}", r.method), format!("{} peak", r.method));
        }
        outln!();
        for (j, o) in reports[0].outputs.iter().enumerate() {
            let station = o.station_m.map_or("-".to_string(), |s| format!("{s}"));
            out!("{:<width$} {:>10}", o.quantity, station);
            for r in &reports {
                match r.outputs.get(j) {
                    Some(e) => out!(" {:>12.3e} {:>12.3e}", e.history, e.peak),
                    None => out!(" {:>12} {:>12}", "-", "-"),
                }
            }
            outln!();
        }
        for r in &reports {
            match &r.unavailable {
                None => outln!("{:<8} largest difference {:.3e}", r.method, r.worst()),
                Some(why) => outln!("{:<8} unavailable: {why}", r.method),
            }
        }
    }
    let worst = reports[0].worst();
    if worst > tolerance {
        return Err(Error::Check(format!(
            "method {} differs from the reference by {worst:.3e}, above the tolerance {tolerance:.1e}",
            reports[0].method
        )));
    }
    Ok(())
}

/// Options of `windload run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Ensemble size (default: the config's).
    pub winds: Option<u64>,
    /// Master seed (default: the config's).
    pub seed: Option<u64>,
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Replace the files of an existing output directory.
    pub force: bool,
    /// Print the summary as JSON.
    pub json: bool,
    /// Least seconds between checkpoints.
    pub checkpoint_s: f64,
    /// Run even above the accuracy check's tolerance.
    pub allow_inaccurate: bool,
}

/// Progress on stderr: a bar with winds/s and ETA on a terminal, a plain line every few
/// seconds otherwise (logs of batch jobs); a resumed job names the partial it goes on from.
struct Progress<'a> {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    resumed_from: &'a Path,
    start: Mutex<Instant>,
    last_line: Mutex<Instant>,
}

impl Progress<'_> {
    fn new(total: u64, resumed_from: &Path) -> Progress<'_> {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} winds  {per_sec}  ETA {eta}")
                    .expect("valid template"),
            );
            bar
        });
        Progress { bar, total, resumed_from, start: Mutex::new(Instant::now()), last_line: Mutex::new(Instant::now()) }
    }
}

impl job::Progress for Progress<'_> {
    fn begin(&self, done: usize, blocks: usize) {
        if done > 0 {
            eprintln!("resuming from {}: {done} of {blocks} blocks done", self.resumed_from.display());
        }
        *self.start.lock().expect("progress lock") = Instant::now();
        *self.last_line.lock().expect("progress lock") = Instant::now();
    }

    fn advanced(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            return;
        }
        let mut last = self.last_line.lock().expect("progress lock");
        if last.elapsed().as_secs_f64() >= 5.0 || done == self.total {
            *last = Instant::now();
            let t = self.start.lock().expect("progress lock").elapsed().as_secs_f64();
            let rate = done as f64 / t.max(1e-9);
            let eta = (self.total - done) as f64 / rate.max(1e-9);
            eprintln!("run: {done}/{} winds, {rate:.0} winds/s, ETA {eta:.0} s", self.total);
        }
    }

    fn finished(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    if threads == Some(0) {
        return Err(Error::Input("--threads 0: give at least one thread".into()));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Input(format!("cannot start {} worker threads: {e}", threads.unwrap_or(0))))
}

/// `windload run CONFIG --out DIR`: the ensemble through the vehicle, reduced to per-wind
/// peaks, design loads and envelopes. A checkpoint in DIR lets the same command, run
/// again after a crash, skip the blocks already done.
pub fn run(config: &Path, opts: &RunOptions) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    if opts.winds == Some(0) {
        return Err(Error::Input("--winds 0: the ensemble needs at least one wind".into()));
    }
    let pool = thread_pool(opts.threads)?;
    let checkpoint = opts.out.join(".windload-run.part");
    let resuming = checkpoint.exists() && !opts.force;
    if opts.out.exists() && !opts.force && !resuming {
        return Err(Error::Input(format!(
            "output directory {} exists: choose another --out or pass --force to replace its files",
            opts.out.display()
        )));
    }
    let engine = Engine::new(&setup, opts.winds, opts.seed)?;
    let accuracy = engine.check_accuracy(&pool, opts.allow_inaccurate)?;
    warn_accuracy(&setup, &accuracy);
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::writing(&opts.out, e))?;
    let saved = PartialFile::new(checkpoint, resuming, opts.checkpoint_s);
    let progress = Progress::new(engine.blocks.winds, saved.path());
    let result = Job::whole(&engine).run(&pool, &saved, &progress)?.finish();
    let outcome = write_and_report(&engine, &accuracy, &result, &opts.out, opts.json, &pool);
    if saved.path().exists() {
        std::fs::remove_file(saved.path()).map_err(|e| Error::writing(saved.path(), e))?;
    }
    outcome
}

/// `windload run --plan DIR --shard K`: one shard of a plan, into `DIR/partials/`.
pub fn run_shard(dir: &Path, shard: usize, threads: Option<usize>, checkpoint_s: f64) -> Result<()> {
    let (plan, setup) = read_plan(dir)?;
    let planned = Planned::new(dir, plan, &setup)?;
    let blocks = planned.shard_blocks(shard)?;
    let pool = thread_pool(threads)?;
    let (first, end) = (blocks[0], blocks[blocks.len() - 1] + 1);
    std::fs::create_dir_all(dir.join("partials")).map_err(|e| Error::writing(dir, e))?;
    let saved = PartialFile::new(shard_partial(dir, shard), true, checkpoint_s);
    let progress = Progress::new(planned.engine.blocks.winds, saved.path());
    let ran = planned.job(blocks, Instant::now()).run(&pool, &saved, &progress)?;
    saved.save(&ran.identity, &ran.state)?;
    eprintln!("shard {shard}: blocks {first}..{end} written to {}", saved.path().display());
    Ok(())
}

/// `windload plan CONFIG --shards K --out DIR`.
pub fn plan(
    config: &Path,
    shards: u64,
    out: &Path,
    winds: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    allow_inaccurate: bool,
) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    if out.join("plan.json").exists() {
        return Err(Error::Input(format!("{} already holds a plan: choose another --out", out.display())));
    }
    let engine = Engine::new(&setup, winds, seed)?;
    let pool = thread_pool(threads)?;
    let accuracy = engine.check_accuracy(&pool, allow_inaccurate)?;
    warn_accuracy(&setup, &accuracy);
    let plan = make_plan(&engine, &pool, config, shards, out, accuracy)?;
    outln!(
        "planned {} winds (seed {}) in {} blocks of {} as {} shards in {}; submit with {}",
        plan.spec.winds,
        plan.spec.seed,
        engine.blocks.count(),
        plan.spec.block_size,
        plan.shards.len(),
        out.display(),
        out.join("submit.sh").display()
    );
    Ok(())
}

/// `windload merge DIR [--out OUT]`: the shards' partials into the outputs of `windload run`.
pub fn merge(dir: &Path, out: Option<&Path>, force: bool, json: bool) -> Result<()> {
    let start = Instant::now();
    let (plan, setup) = read_plan(dir)?;
    let planned = Planned::new(dir, plan, &setup)?;
    let out = out.map_or_else(|| dir.join("out"), Path::to_path_buf);
    let pool = thread_pool(None)?;
    if out.exists() && !force {
        return Err(Error::Input(format!(
            "output directory {} exists: pass --force to replace its files",
            out.display()
        )));
    }
    let shards = planned.finished_shards(dir);
    let ran = planned.job((0..planned.engine.blocks.count()).collect(), start).run(&pool, &shards, &ProgressFn(&|_| {}))?;
    std::fs::create_dir_all(&out).map_err(|e| Error::writing(&out, e))?;
    write_and_report(&planned.engine, &planned.plan.accuracy, &ran.finish(), &out, json, &pool)
}

/// Write a finished run's outputs, print the summary, and fail when too many winds failed.
fn write_and_report(
    engine: &Engine,
    accuracy: &AccuracyCheck,
    result: &RunResult,
    out: &Path,
    json: bool,
    pool: &rayon::ThreadPool,
) -> Result<()> {
    let Written { loads, write_s } = job::write_outputs(engine, accuracy, result, out, pool)?;
    let threads = pool.current_num_threads();

    let failures: Vec<&(u64, String)> = result.outcomes.iter().flat_map(|b| &b.failures).collect();
    let n = engine.blocks.winds;
    let wall_s = result.run_s + write_s;
    if json {
        let doc = serde_json::json!({
            "winds": n,
            "failed": failures.len(),
            "seed": engine.ensemble.seed(),
            "block_size": engine.blocks.block_size,
            "threads": threads,
            "wall_s": wall_s,
            "winds_per_s": n as f64 / wall_s,
            "pilot_s": result.pilot_s,
            "write_s": write_s,
            "thread_time_s": result.timing,
            "accuracy_check": accuracy,
            "accuracy_check_s": accuracy.cost_s,
            "setup_s": { "read": engine.setup.load_s, "propagator": engine.propagator.build_s },
            "propagator": engine.propagator.report,
            "failures": failures.iter().take(20).map(|(i, r)| serde_json::json!({"wind_index": i, "reason": r})).collect::<Vec<_>>(),
            "design_loads": loads,
        });
        outln!("{}", serde_json::to_string_pretty(&doc).expect("summary serialises"));
    } else {
        print_summary(engine, &loads, failures.len(), wall_s, result, write_s);
        let report = &engine.propagator.report;
        outln!(
            "setup: config and tables read in {:.2} s; propagator ({}{}) built in {:.2} s",
            engine.setup.load_s,
            report.method.name(),
            report.max_substeps.map_or(String::new(), |s| format!(", at most {s} sub-steps per output step")),
            engine.propagator.build_s
        );
        outln!("{}", accuracy.summary());
    }
    let fraction = failures.len() as f64 / n as f64;
    if fraction > engine.settings.max_failure_fraction {
        let (i, reason) = failures[0];
        return Err(Error::Check(format!(
            "{} of {n} winds failed ({:.3} %), above run.max_failure_fraction = {}; the first, wind {i}: {reason}",
            failures.len(),
            100.0 * fraction,
            engine.settings.max_failure_fraction
        )));
    }
    Ok(())
}

/// The per-station table at the end of a run.
fn print_summary(
    engine: &Engine,
    loads: &[outputs::DesignLoad],
    failed: usize,
    wall_s: f64,
    result: &RunResult,
    write_s: f64,
) {
    let qs = &engine.settings.percentiles;
    let top = qs.len() - 1;
    let name = outputs::percentile_name(qs[top]);
    let conf = (engine.settings.confidence * 100.0).round();
    outln!(
        "windload run: {} winds ({failed} failed), seed {}, {:.2} s, {:.0} winds/s",
        engine.blocks.winds,
        engine.ensemble.seed(),
        wall_s,
        engine.blocks.winds as f64 / wall_s
    );
    outln!(
        "time (summed over threads): wind {:.2} s, propagation {:.2} s, reduction {:.2} s; pilot {:.2} s; writing {:.2} s",
        result.timing.wind_s,
        result.timing.propagate_s,
        result.timing.reduce_s,
        result.pilot_s,
        write_s
    );
    outln!(
        "{:<16} {:>9} {:>8} {:>13} {:>13} {:>13} {:>13}",
        "quantity",
        "station_m",
        "unit",
        format!("max {name}"),
        format!("bound {conf}%"),
        format!("min {name}"),
        format!("bound {conf}%")
    );
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4e}"));
    for pair in loads.chunks(2) {
        let (hi, lo) = (&pair[0], &pair[1]);
        outln!(
            "{:<16} {:>9} {:>8} {:>13} {:>13} {:>13} {:>13}",
            hi.quantity,
            hi.station_m.map_or("-".to_string(), |s| format!("{s}")),
            hi.unit,
            fmt(Some(hi.percentiles[top].0)),
            fmt(hi.percentiles[top].1),
            fmt(Some(lo.percentiles[top].0)),
            fmt(lo.percentiles[top].1)
        );
    }
}

/// `windload check --baseline DIR --candidate DIR`: exits 1 when a statistic changed
/// beyond the noise and the tolerance (see [`crate::check`]).
pub fn check_runs(baseline: &Path, candidate: &Path, rtol: f64, top: usize, json: bool) -> Result<()> {
    let comparison = crate::check::compare(baseline, candidate, rtol, top)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&comparison).expect("comparison serialises"));
    } else {
        print!("{}", comparison.table());
    }
    if comparison.counts.changed > 0 {
        return Err(Error::Check(format!(
            "{} of {} statistics changed beyond the noise and --rtol {rtol}",
            comparison.counts.changed, comparison.counts.compared
        )));
    }
    Ok(())
}

/// `windload check --convergence DIR`: exits 1 when the halves of the ensemble disagree.
pub fn check_convergence(dir: &Path, precision: f64, json: bool) -> Result<()> {
    let report = crate::check::convergence(dir, precision)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report).expect("report serialises"));
    } else {
        print!("{}", report.table());
    }
    if !report.agree {
        return Err(Error::Check(format!(
            "the halves of {} disagree beyond the noise in {} of {} design-load statistics",
            dir.display(),
            report.disagreeing,
            report.rows.len()
        )));
    }
    Ok(())
}
