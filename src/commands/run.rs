//! `windload run CONFIG --out DIR`: the ensemble through the vehicle, reduced to per-wind
//! peaks, design loads and envelopes; or `windload run --plan DIR --shard K`: one shard of
//! a plan, into `DIR/partials/`.
//!
//! A checkpoint in DIR (`.windload-run.part`), or the shard's partial, lets the same
//! command, run again after a crash, skip the blocks already done.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{ArgGroup, Args};

use super::progress::Progress;
use super::{EnsembleArgs, EnsembleChoice, Status, Threads, accepted, outln};
use crate::accuracy::AccuracyCheck;
use crate::batch::job::{self, Checkpoint, Job, PartialFile, Written};
use crate::reduce::{DesignLoad, Exceedance};
use crate::schema::percentile_name;
use crate::batch::run::{Engine, RunResult};
use crate::batch::shard::{Planned, read_plan, shard_partial};
use crate::batch::until::{Converged, LoadGap, Stopping, UntilPrecision, WaveHooks, run_until};
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::io::outdir::{CHECKPOINT, LOCK, Lock, Writers, holds_results, refuse_a_file, remove_temporaries};
use crate::resources::MemoryLimit;

/// The arguments of `windload run`.
#[derive(Args)]
#[command(group(ArgGroup::new("what").required(true).args(["config", "plan"])))]
pub struct RunArgs {
    /// The config (TOML).
    #[arg(requires = "out")]
    config: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run one shard of the plan in this directory (instead of CONFIG).
    #[arg(long, requires = "shard", conflicts_with_all = ["out", "winds", "seed", "force", "json"])]
    plan: Option<PathBuf>,
    /// The shard to run (with --plan).
    #[arg(long, requires = "plan")]
    shard: Option<usize>,
    #[command(flatten)]
    ensemble: EnsembleArgs,
    /// Replace the files of an existing output directory.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Least seconds between checkpoints, which let the same command resume after a crash
    /// (and at least 19 times the last save's duration, so saving stays under 5 %).
    #[arg(long, default_value_t = 5.0)]
    checkpoint_s: f64,
    /// Run even when the accuracy check finds the propagator beyond validate.tolerance
    /// (recorded in the outputs' provenance; a shard follows its plan).
    #[arg(long, conflicts_with = "plan")]
    allow_inaccurate: bool,
    /// Run waves of growing ensembles (instead of --winds) until every design load's
    /// confidence bound at the highest percentile is within this relative precision of its
    /// estimate, e.g. 0.01; the outputs are those of a fixed run of the final N.
    #[arg(long, conflicts_with_all = ["winds", "plan", "checkpoint_s"])]
    until_precision: Option<f64>,
    /// Most winds of --until-precision (default: the config's run.winds).
    #[arg(long, requires = "until_precision")]
    max_winds: Option<u64>,
}

/// `windload run CONFIG`: the whole ensemble.
struct WholeRun {
    config: PathBuf,
    out: PathBuf,
    ensemble: EnsembleChoice,
    force: bool,
    json: bool,
    checkpoint_s: f64,
    allow_inaccurate: bool,
    /// `--until-precision` and `--max-winds`, checked against the config once it is read.
    until: Option<(f64, Option<u64>)>,
}

/// `windload run --plan DIR --shard K`: one shard of a plan.
struct ShardRun {
    plan: PathBuf,
    shard: usize,
    threads: Threads,
    memory: MemoryLimit,
    checkpoint_s: f64,
}

/// What `windload run` runs.
enum RunChoice {
    Whole(WholeRun),
    Shard(ShardRun),
}

impl RunArgs {
    /// Checked once: the ensemble (`--winds`, `--threads`), and which run it is.
    fn resolve(self) -> Result<RunChoice> {
        let ensemble = self.ensemble.resolve()?;
        if !(self.checkpoint_s.is_finite() && self.checkpoint_s >= 0.0) {
            return Err(Error::Input(format!(
                "--checkpoint-s {}: give a number of seconds, 0 or more (0 saves after every block)",
                self.checkpoint_s
            )));
        }
        Ok(match (self.config, self.out, self.plan, self.shard) {
            (Some(config), Some(out), _, _) => RunChoice::Whole(WholeRun {
                config,
                out,
                ensemble,
                force: self.force,
                json: self.json,
                checkpoint_s: self.checkpoint_s,
                allow_inaccurate: self.allow_inaccurate,
                until: self.until_precision.map(|p| (p, self.max_winds)),
            }),
            (_, _, Some(plan), Some(shard)) => {
                let (threads, memory) = (ensemble.threads, ensemble.memory);
                RunChoice::Shard(ShardRun { plan, shard, threads, memory, checkpoint_s: self.checkpoint_s })
            }
            _ => unreachable!("clap requires CONFIG with --out, or --plan with --shard"),
        })
    }
}

/// Run `windload run`.
pub fn run(args: RunArgs) -> Result<Status> {
    match args.resolve()? {
        RunChoice::Whole(run) => run_whole(run),
        RunChoice::Shard(shard) => run_shard(shard),
    }
}

/// The whole ensemble into `out`, going on from the checkpoint there unless `--force`.
fn run_whole(run: WholeRun) -> Result<Status> {
    refuse_a_file(&run.out)?;
    let setup = Setup::load(ConfigSource::File(run.config.clone()))?.with_memory_limit(run.ensemble.memory);
    let pool = run.ensemble.threads.pool()?;
    if let Some((precision, max_winds)) = run.until {
        let until = UntilPrecision::resolve(precision, max_winds, &setup.run)?;
        return run_converging(&run, &setup, until, &pool);
    }
    let checkpoint = run.out.join(CHECKPOINT);
    let resuming = checkpoint.exists() && !run.force;
    // A lock file left in `out` is a run or merge that did not finish: written again.
    let finished = |out: &Path| -> Result<bool> { Ok(!out.join(LOCK).exists() && holds_results(out)?) };
    if run.out.exists() && !run.force && !resuming && finished(&run.out)? {
        return Err(Error::Input(format!(
            "output directory {} exists: choose another --out or pass --force to replace its files",
            run.out.display()
        )));
    }
    let engine = Engine::new(&setup, run.ensemble.winds, run.ensemble.seed)?;
    for (extension, winds) in engine.extensions() {
        eprintln!("warning: {extension} ({winds} winds of the ensemble)");
    }
    let blocks: Vec<u64> = (0..engine.blocks.count()).collect();
    job::disk_estimate(&engine, &blocks, Some(&checkpoint), true)
        .check(&run.out, &format!("{}: a run of {} winds", setup.source.display(), engine.blocks.winds))?;
    let accuracy = match accepted(&setup, engine.check_accuracy(&pool, run.allow_inaccurate)?) {
        Ok(accuracy) => accuracy,
        Err(refused) => return Ok(refused),
    };
    let lock = Lock::take(&run.out)?;
    // Looked at again under the lock: a run that finished into `out` meanwhile is not replaced.
    let meanwhile = resuming != checkpoint.exists() || !resuming && !lock.unfinished && holds_results(&run.out)?;
    if !run.force && meanwhile {
        return Err(Error::Input(format!(
            "output directory {}: another run wrote there meanwhile; choose another --out or pass --force",
            run.out.display()
        )));
    }
    remove_temporaries(&run.out, Writers::Any);
    let saved = PartialFile::new(checkpoint, resuming, run.checkpoint_s);
    let progress = Progress::new(engine.blocks.winds, saved.path());
    let result = Job::whole(&engine).run(&pool, &saved, &progress)?.finish();
    // The checkpoint goes once the outputs are written; if writing failed (a full disk) it
    // stays, and the lock file with it, so that the same command, once there is room, goes
    // on from the last checkpoint.
    let status = report(&engine, &accuracy, &result, &run.out, run.json, &pool, None)?;
    if saved.path().exists() {
        std::fs::remove_file(saved.path()).map_err(|e| Error::writing(saved.path(), e))?;
    }
    // Done: the directory holds the outputs alone (a run that took the lock meanwhile finds
    // them and stops, see above).
    lock.release(&run.out);
    Ok(status)
}

/// Waves of growing ensembles into `out` until `until` is met (see
/// [`crate::batch::until`]); no checkpoint: a wave is a fixed run, and a crashed one is
/// run again from its first wave.
fn run_converging(run: &WholeRun, setup: &Setup, until: UntilPrecision, pool: &rayon::ThreadPool) -> Result<Status> {
    let out = &run.out;
    // A checkpoint in `out` is an unfinished fixed run's, which its own command goes on from.
    let replaces = |unfinished: bool| -> Result<bool> { Ok(out.join(CHECKPOINT).exists() || !unfinished && holds_results(out)?) };
    if out.exists() && !run.force && replaces(out.join(LOCK).exists())? {
        return Err(Error::Input(format!(
            "output directory {} exists: choose another --out or pass --force to replace its files",
            out.display()
        )));
    }
    let lock = Lock::take(out)?;
    if !run.force && replaces(lock.unfinished)? {
        return Err(Error::Input(format!(
            "output directory {}: another run wrote there meanwhile; choose another --out or pass --force",
            out.display()
        )));
    }
    let mut hooks = Waves { pool, allow_inaccurate: run.allow_inaccurate, refused: None, wave: 0 };
    let Some(converged) = run_until(setup, until, run.ensemble.seed, pool, out, &mut hooks)? else {
        return Ok(hooks.refused.expect("a refused check says why"));
    };
    let Converged { engine, accuracy, result, stopping } = converged;
    for (extension, winds) in engine.extensions() {
        eprintln!("warning: {extension} ({winds} winds of the ensemble)");
    }
    remove_temporaries(out, Writers::Any);
    let status = report(&engine, &accuracy, &result, out, run.json, pool, Some(&stopping))?;
    // A fixed run's checkpoint replaced with `--force` would be gone on from by its command.
    let checkpoint = out.join(CHECKPOINT);
    if checkpoint.exists() {
        std::fs::remove_file(&checkpoint).map_err(|e| Error::writing(&checkpoint, e))?;
    }
    lock.release(out);
    Ok(status)
}

/// What `windload run --until-precision` does around each wave: the accuracy check's
/// verdict, the wave's progress and a line when it is done, on stderr.
struct Waves<'p> {
    pool: &'p rayon::ThreadPool,
    allow_inaccurate: bool,
    /// The accuracy check's refusal, when it refused.
    refused: Option<Status>,
    wave: usize,
}

impl WaveHooks for Waves<'_> {
    type Progress = Progress<'static>;

    fn accuracy(&mut self, engine: &Engine) -> Result<Option<AccuracyCheck>> {
        match accepted(engine.setup, engine.check_accuracy(self.pool, self.allow_inaccurate)?) {
            Ok(accuracy) => Ok(Some(accuracy)),
            Err(refused) => {
                self.refused = Some(refused);
                Ok(None)
            }
        }
    }

    fn progress(&mut self, engine: &Engine) -> Progress<'static> {
        self.wave += 1;
        eprintln!("wave {}: {} winds", self.wave, engine.blocks.winds);
        Progress::new(engine.blocks.winds, Path::new(""))
    }

    fn wave_done(&mut self, engine: &Engine, gaps: &[LoadGap]) {
        let met = gaps.iter().filter(|g| g.met).count();
        eprintln!("wave {}: {} winds, {met} of {} design loads within the precision", self.wave, engine.blocks.winds, gaps.len());
    }
}

/// One shard of a plan, into its partial.
fn run_shard(run: ShardRun) -> Result<Status> {
    let dir = &run.plan;
    let (plan, setup) = read_plan(dir)?;
    let setup = setup.with_memory_limit(run.memory);
    let planned = Planned::new(dir, plan, &setup)?;
    let blocks = planned.shard_blocks(run.shard)?;
    let pool = run.threads.pool()?;
    let (first, end) = (blocks[0], blocks[blocks.len() - 1] + 1);
    let partial = shard_partial(dir, run.shard);
    job::disk_estimate(&planned.engine, &blocks, Some(&partial), false)
        .check(dir, &format!("shard {} of {}", run.shard, dir.display()))?;
    std::fs::create_dir_all(dir.join("partials")).map_err(|e| Error::writing(dir, e))?;
    let saved = PartialFile::new(partial, true, run.checkpoint_s);
    let progress = Progress::new(planned.engine.blocks.winds, saved.path());
    let ran = planned.job(blocks, Instant::now()).run(&pool, &saved, &progress)?;
    saved.save(&ran.identity, &ran.state)?;
    eprintln!("shard {}: blocks {first}..{end} written to {}", run.shard, saved.path().display());
    Ok(Status::Passed)
}

/// Write a finished run's outputs into `out` and print its summary; failed when more
/// winds failed than `run.max_failure_fraction` allows. `windload merge` reports alike.
/// `until`: how a run until converged stopped, added to the summary and provenance.
pub fn report(
    engine: &Engine,
    accuracy: &AccuracyCheck,
    result: &RunResult,
    out: &Path,
    json: bool,
    pool: &rayon::ThreadPool,
    until: Option<&Stopping>,
) -> Result<Status> {
    let extra = until.map_or_else(Vec::new, Stopping::provenance);
    let Written { loads, exceedance, write_s } = job::write_outputs(engine, accuracy, result, out, pool, &extra)?;
    let threads = pool.current_num_threads();

    let failures: Vec<&(u64, String)> = result.outcomes.iter().flat_map(|b| &b.failures).collect();
    let n = engine.blocks.winds;
    let extended = engine.extended_winds();
    let wall_s = result.run_s + write_s;
    if json {
        let mut doc = serde_json::json!({
            "winds": n,
            "failed": failures.len(),
            "extended": extended,
            "seed": engine.ensemble.seed(),
            "block_size": engine.blocks.block_size,
            "threads": threads,
            "wall_s": wall_s,
            "winds_per_s": n as f64 / wall_s,
            "pilot_s": result.pilot_s,
            "write_s": write_s,
            "thread_time_s": result.timing,
            "flop_per_wind": engine.propagator.flop_per_wind(),
            "propagate_gflop_per_s": propagate_gflop_per_s(engine, result),
            "accuracy_check": accuracy,
            "accuracy_check_s": accuracy.cost_s,
            "setup_s": { "read": engine.setup.load_s, "propagator": engine.propagator.build_s },
            "propagator": engine.propagator.report,
            "failures": failures.iter().take(20).map(|(i, r)| serde_json::json!({"wind_index": i, "reason": r})).collect::<Vec<_>>(),
            "design_loads": loads,
        });
        if let Some(until) = until {
            doc["until_precision"] = serde_json::to_value(until).expect("the stopping serialises");
        }
        if !exceedance.is_empty() {
            doc["exceedance"] = serde_json::json!({ "confidence": engine.settings.confidence, "rows": exceedance });
        }
        outln!("{}", serde_json::to_string_pretty(&doc).expect("summary serialises"));
    } else {
        print_summary(engine, &loads, (failures.len(), extended), wall_s, result, write_s);
        print_exceedance(engine, &exceedance);
        if let Some(until) = until {
            outln!("{}", until.summary());
        }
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
        return Ok(Status::Failed(format!(
            "{} of {n} winds failed ({:.3} %), above run.max_failure_fraction = {}; the first, wind {i}: {reason}",
            failures.len(),
            100.0 * fraction,
            engine.settings.max_failure_fraction
        )));
    }
    Ok(Status::Passed)
}

/// The per-station table at the end of a run; `failed` and `extended`: the winds that
/// failed, and those the coverage policy extended.
fn print_summary(
    engine: &Engine,
    loads: &[DesignLoad],
    (failed, extended): (usize, u64),
    wall_s: f64,
    result: &RunResult,
    write_s: f64,
) {
    let qs = &engine.settings.percentiles;
    let top = qs.len() - 1;
    let name = percentile_name(qs[top]);
    let conf = (engine.settings.confidence * 100.0).round();
    outln!(
        "windload run: {} winds ({failed} failed, {extended} extended by the coverage policy), seed {}, {:.2} s, {:.0} winds/s",
        engine.blocks.winds,
        engine.ensemble.seed(),
        wall_s,
        engine.blocks.winds as f64 / wall_s
    );
    outln!(
        "time (summed over threads): wind {:.2} s, propagation {:.2} s ({:.1} MFLOP per wind, {:.2} GFLOP/s), \
         reduction {:.2} s; pilot {:.2} s; writing {:.2} s",
        result.timing.wind_s,
        result.timing.propagate_s,
        engine.propagator.flop_per_wind() / 1e6,
        propagate_gflop_per_s(engine, result),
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

/// The exceedance table after the design loads (nothing without allowables): per output
/// with an allowable and overall, the winds with a negative margin, their fraction with its
/// Clopper–Pearson interval and one-sided upper bound, and the smallest margin.
fn print_exceedance(engine: &Engine, rows: &[Exceedance]) {
    let Some(overall) = rows.last() else { return };
    // Percent, without the binary fraction's tail (90, not 90.00000000000001).
    let conf = (engine.settings.confidence * 1e6).round() / 1e4;
    outln!(
        "allowables: {} of {} winds exceed one (fraction {:.4e}, {conf}% interval [{:.4e}, {:.4e}], \
         one-sided {conf}% upper bound {:.4e}); smallest margin {:.4}",
        overall.exceeding,
        overall.winds,
        overall.fraction,
        overall.interval.0,
        overall.interval.1,
        overall.upper_bound,
        overall.min_margin
    );
    outln!(
        "{:<16} {:>9} {:>8} {:>10} {:>11} {:>25} {:>11} {:>10}",
        "quantity",
        "station_m",
        "unit",
        "exceeding",
        "fraction",
        format!("{conf}% interval"),
        format!("upper {conf}%"),
        "min margin"
    );
    for r in &rows[..rows.len() - 1] {
        outln!(
            "{:<16} {:>9} {:>8} {:>10} {:>11.4e} {:>25} {:>11.4e} {:>10.4}",
            r.quantity,
            r.station_m.map_or("-".to_string(), |s| format!("{s}")),
            r.unit,
            r.exceeding,
            r.fraction,
            format!("[{:.4e}, {:.4e}]", r.interval.0, r.interval.1),
            r.upper_bound,
            r.min_margin
        );
    }
}

/// The propagation kernel's rate over the run's winds, GFLOP/s of thread time (see
/// [`crate::propagate::Propagator::flop_per_wind`]).
fn propagate_gflop_per_s(engine: &Engine, result: &RunResult) -> f64 {
    engine.propagator.flop_per_wind() * engine.blocks.winds as f64 / result.timing.propagate_s.max(f64::MIN_POSITIVE) / 1e9
}
