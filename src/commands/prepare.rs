//! `windload prepare CONFIG --out vehicle.cache`: the vehicle built once for launch day
//! (see [`crate::launch`]).

use std::path::PathBuf;

use clap::Args;

use super::{MemoryArgs, Status, Threads, accepted, outln};
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::launch::{cache, checked_engine, prepared};

/// The arguments of `windload prepare`.
#[derive(Args)]
pub struct PrepareArgs {
    /// The config (TOML), with [vehicle.allowables] and [winds].
    config: PathBuf,
    /// The vehicle cache to write.
    #[arg(long)]
    out: PathBuf,
    /// Write even when the accuracy check finds the propagator beyond validate.tolerance
    /// (recorded in the cache's provenance).
    #[arg(long)]
    allow_inaccurate: bool,
    /// Worker threads (default: all cores); the cache does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    memory: MemoryArgs,
}

/// Run `windload prepare`.
pub fn run(args: PrepareArgs) -> Result<Status> {
    if std::fs::canonicalize(&args.out).is_ok_and(|out| std::fs::canonicalize(&args.config).is_ok_and(|c| c == out)) {
        return Err(Error::Input(format!(
            "--out {} is the CONFIG file: writing the cache would replace it; choose another --out",
            args.out.display()
        )));
    }
    let memory = args.memory.resolve()?;
    let pool = Threads::resolve(args.threads)?.pool()?;
    let setup = Setup::load(ConfigSource::File(args.config))?.with_memory_limit(memory);
    let (engine, verdict) = checked_engine(&setup, &pool, args.allow_inaccurate)?;
    let accuracy = match accepted(&setup, verdict) {
        Ok(accuracy) => accuracy,
        Err(refused) => return Ok(refused),
    };
    let vehicle = prepared(engine, &accuracy);
    let bytes = cache::write(&args.out, &vehicle)?;
    let judged = vehicle.allowables.per_output.iter().filter(|a| a.is_some()).count();
    outln!(
        "prepare: vehicle cache {} ({} bytes): {} outputs over {} output steps, {judged} with allowables; \
         accuracy check on {}: {:.2e} of the peak (tolerance {:.0e})",
        args.out.display(),
        bytes,
        vehicle.outputs.len(),
        vehicle.propagator.grid.steps,
        accuracy.wind,
        accuracy.error,
        accuracy.tolerance
    );
    Ok(Status::Passed)
}
