//! `windload merge DIR [--out OUT]`: the shards' partials of a plan into the outputs
//! `windload run` writes.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::{MemoryArgs, Status, Threads};
use crate::batch::job::{self, ProgressFn};
use crate::batch::shard::{Planned, read_plan};
use crate::error::{Error, Result};
use crate::io::outdir::{CHECKPOINT, LOCK, Lock, Writers, holds_results, refuse_a_file, remove_temporaries};

/// The arguments of `windload merge`.
#[derive(Args)]
pub struct MergeArgs {
    /// Plan directory.
    dir: PathBuf,
    /// Output directory (default: DIR/out).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the files of an existing output directory.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    memory: MemoryArgs,
}

/// Run `windload merge`: the plan's job with every block done by its shards, reported as
/// `windload run` reports.
pub fn run(args: MergeArgs) -> Result<Status> {
    // The merge's wall time counts reading the plan and building its engine.
    let start = Instant::now();
    let dir = &args.dir;
    let memory = args.memory.resolve()?;
    let (plan, setup) = read_plan(dir)?;
    let setup = setup.with_memory_limit(memory);
    let planned = Planned::new(dir, plan, &setup)?;
    let out = args.out.unwrap_or_else(|| dir.join("out"));
    let pool = Threads::default().pool()?;
    refuse_a_file(&out)?;
    // A lock file left in `out` is a merge that did not finish (killed, or its writing
    // failed): the same command writes there again. A run's checkpoint is another run's.
    let replaces = |unfinished: bool| -> Result<bool> {
        Ok(out.join(CHECKPOINT).exists() || !unfinished && holds_results(&out)?)
    };
    if out.exists() && !args.force && replaces(out.join(LOCK).exists())? {
        return Err(Error::Input(format!(
            "output directory {} exists: pass --force to replace its files",
            out.display()
        )));
    }
    job::disk_estimate(&planned.engine, &[], None, true)
        .check(&out, &format!("the merge of {}", dir.display()))?;
    let every_block = (0..planned.engine.blocks.count()).collect();
    let shards = planned.finished_shards(dir);
    let ran = planned.job(every_block, start).run(&pool, &shards, &ProgressFn(&|_| {}))?;
    let lock = Lock::take(&out)?;
    if !args.force && replaces(lock.unfinished)? {
        return Err(Error::Input(format!(
            "output directory {}: another run or merge wrote there meanwhile; pass --force to replace its files",
            out.display()
        )));
    }
    remove_temporaries(&out, Writers::Any);
    // The shards' partials stay: a merge whose writing fails is run again as it was.
    let status = super::run::report(&planned.engine, &planned.plan.accuracy, &ran.finish(), &out, args.json, &pool, None)?;
    lock.release(&out);
    Ok(status)
}
