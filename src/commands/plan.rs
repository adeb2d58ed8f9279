//! `windload plan CONFIG --shards K --out DIR`: the ensemble cut into K shards of whole
//! blocks; the plan, its envelope layout and a Slurm job array (plus a dependent merge
//! job) written into DIR.

use std::path::PathBuf;

use clap::Args;

use super::{EnsembleArgs, Status, accepted, outln};
use crate::batch::run::Engine;
use crate::batch::shard::make_plan;
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};

/// The arguments of `windload plan`.
#[derive(Args)]
pub struct PlanArgs {
    /// The config (TOML).
    config: PathBuf,
    /// Number of shards.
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
}

/// Run `windload plan`.
pub fn run(args: PlanArgs) -> Result<Status> {
    let ensemble = args.ensemble.resolve()?;
    let setup = Setup::load(ConfigSource::File(args.config.clone()))?.with_memory_limit(ensemble.memory);
    let out = &args.out;
    if out.join("plan.json").exists() {
        return Err(Error::Input(format!("{} already holds a plan: choose another --out", out.display())));
    }
    let engine = Engine::new(&setup, ensemble.winds, ensemble.seed)?;
    let pool = ensemble.threads.pool()?;
    let accuracy = match accepted(&setup, engine.check_accuracy(&pool, args.allow_inaccurate)?) {
        Ok(accuracy) => accuracy,
        Err(refused) => return Ok(refused),
    };
    let plan = make_plan(&engine, &pool, &args.config, args.shards, out, accuracy)?;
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
    Ok(Status::Passed)
}
