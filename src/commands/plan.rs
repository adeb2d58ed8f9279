//! `windload plan CONFIG --shards K --out DIR`: the ensemble cut into K shards of whole
//! blocks; the plan, its envelope layout and a Slurm job array (plus a dependent merge
//! job) written into DIR.
//!
//! With `--until-precision P`, the plan of a wave (see [`crate::batch::until`]): the first,
//! or with `--after MERGED` the one after the wave merged there, unless that wave met the
//! precision or the cap (then nothing is planned, and MERGED holds the result).

use std::path::PathBuf;

use clap::Args;

use super::{EnsembleArgs, Status, accepted, outln};
use crate::batch::run::Engine;
use crate::batch::shard::make_plan;
use crate::batch::until::{Stopping, UntilPrecision, read_wave};
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};

/// The arguments of `windload plan`.
#[derive(Args)]
pub struct PlanArgs {
    /// The config (TOML).
    config: PathBuf,
    /// Number of shards (of a wave: at most one per block).
    #[arg(long)]
    shards: u64,
    /// Plan directory.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    ensemble: EnsembleArgs,
    /// Plan even when the accuracy check finds the propagator beyond validate.tolerance
    /// (recorded in the plan and in the merged outputs' provenance).
    #[arg(long)]
    allow_inaccurate: bool,
    /// Plan a wave of a run until every design load's bound at the highest percentile is
    /// within this relative precision (as `run --until-precision`), instead of --winds.
    #[arg(long, conflicts_with = "winds")]
    until_precision: Option<f64>,
    /// Most winds of a wave (default: the config's run.winds).
    #[arg(long, requires = "until_precision")]
    max_winds: Option<u64>,
    /// The merged outputs of the last wave: plan the next one, or say it converged.
    #[arg(long, requires = "until_precision", conflicts_with = "seed")]
    after: Option<PathBuf>,
}

/// Run `windload plan`.
pub fn run(args: PlanArgs) -> Result<Status> {
    let PlanArgs { config, shards, out, ensemble, allow_inaccurate, until_precision, max_winds, after } = args;
    let ensemble = ensemble.resolve()?;
    let setup = Setup::load(ConfigSource::File(config.clone()))?.with_memory_limit(ensemble.memory);
    if out.join("plan.json").exists() {
        return Err(Error::Input(format!("{} already holds a plan: choose another --out", out.display())));
    }
    let planning = Planning { config, shards, out, allow_inaccurate, until: until_precision.map(|p| (p, max_winds)), pool: ensemble.threads.pool()? };
    let (winds, seed) = match until_precision {
        None => (ensemble.winds, ensemble.seed),
        Some(precision) => {
            let until = UntilPrecision::resolve(precision, max_winds, &setup.run)?;
            let Some(after) = &after else { return planning.wave(&setup, Some(until.first_wave(&setup.run)), None) };
            // The waves go on with the seed of the last one.
            let (winds, seed, gaps) = read_wave(after, &setup, precision)?;
            let stopping = Stopping::new(until, &[(winds, gaps)]);
            match until.next_wave(winds).filter(|_| !stopping.converged) {
                Some(next) => {
                    let unmet = stopping.not_converged.len();
                    outln!("{winds} winds in {}: {unmet} design loads not within the precision", after.display());
                    (Some(next), Some(seed))
                }
                None => {
                    outln!("{}", stopping.summary());
                    outln!("nothing planned: {} holds the outputs", after.display());
                    return Ok(Status::Passed);
                }
            }
        }
    };
    planning.wave(&setup, winds, seed)
}

/// What `windload plan` plans with, resolved.
struct Planning {
    config: PathBuf,
    shards: u64,
    out: PathBuf,
    allow_inaccurate: bool,
    /// `--until-precision` and `--max-winds`, for the line on the next wave.
    until: Option<(f64, Option<u64>)>,
    pool: rayon::ThreadPool,
}

impl Planning {
    /// Plan `winds` winds (default: the config's) with master `seed` (default: the config's).
    fn wave(&self, setup: &Setup, winds: Option<u64>, seed: Option<u64>) -> Result<Status> {
        let (pool, out) = (&self.pool, &self.out);
        let engine = Engine::new(setup, winds, seed)?;
        let accuracy = match accepted(setup, engine.check_accuracy(pool, self.allow_inaccurate)?) {
            Ok(accuracy) => accuracy,
            Err(refused) => return Ok(refused),
        };
        // A wave has as many shards as asked, or one per block if it has fewer blocks: the
        // first waves are small.
        let shards = if self.until.is_some() { self.shards.min(engine.blocks.count()) } else { self.shards };
        let plan = make_plan(&engine, pool, &self.config, shards, out, accuracy)?;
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
        if let Some((precision, max_winds)) = self.until {
            outln!(
                "then: windload plan {} --until-precision {precision}{} --after MERGED --shards {} --out NEXT, \
                 with MERGED the merge's output directory, plans the next wave or says it converged",
                self.config.display(),
                max_winds.map_or(String::new(), |n| format!(" --max-winds {n}")),
                self.shards
            );
        }
        Ok(Status::Passed)
    }
}
