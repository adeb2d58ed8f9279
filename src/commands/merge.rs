//! `windload merge DIR [--out OUT]`: the shards' partials of a plan into the outputs
//! `windload run` writes.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::{MemoryArgs, Status, Threads};
use crate::batch::job::ProgressFn;
use crate::batch::shard::{Planned, read_plan};
use crate::error::{Error, Result};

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
    if out.exists() && !args.force {
        return Err(Error::Input(format!(
            "output directory {} exists: pass --force to replace its files",
            out.display()
        )));
    }
    let every_block = (0..planned.engine.blocks.count()).collect();
    let shards = planned.finished_shards(dir);
    let ran = planned.job(every_block, start).run(&pool, &shards, &ProgressFn(&|_| {}))?;
    std::fs::create_dir_all(&out).map_err(|e| Error::writing(&out, e))?;
    super::run::report(&planned.engine, &planned.plan.accuracy, &ran.finish(), &out, args.json, &pool)
}
