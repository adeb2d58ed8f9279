//! Scale-out: a plan cut into shards of whole blocks, a Slurm job array that runs them,
//! and the merge that turns their partials into the outputs `windload run` writes.
//!
//! A plan directory holds `plan.json` (the config, seed, ensemble size and each shard's
//! blocks), `layout.bin` (the envelope layout from the pilot, computed once so every
//! shard counts alike), `windload.sbatch` and `merge.sbatch` (Slurm batch scripts) and
//! `submit.sh` (submits the array, then the merge with `--dependency=afterok`). Shards
//! write `partials/shard-K.part`; merging adds them up block by block in block order,
//! so the outputs equal a single-process run's for any number of shards.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use super::job::{Checkpoint, Job, Layout};
use super::outputs;
use super::partial::{self, Identity};
use super::run::{Engine, RunState};
use super::spec::RunSpec;
use crate::accuracy::AccuracyCheck;
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::io::outdir::{Writers, remove_temporaries};
use crate::io::write_atomic;
use crate::reduce::envelope::CellLayout;
use crate::resources::DiskEstimate;

/// A plan: `plan.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(from = "PlanFile", into = "PlanFile")]
pub struct Plan {
    /// Plan format version.
    pub format_version: u32,
    /// The run the shards make up; its config SHA-256 is the config's when planned, and
    /// shards refuse a changed config.
    pub spec: RunSpec,
    /// The config, as an absolute path.
    pub config: PathBuf,
    /// Blocks of each shard.
    pub shards: Vec<Range<u64>>,
    /// The accuracy check made when planning (a function of the config and the ensemble),
    /// for the merged outputs' provenance.
    pub accuracy: AccuracyCheck,
}

/// `plan.json` field by field: the config's path sits between the spec's engine version
/// and config SHA-256, an order `#[serde(flatten)]` cannot give, and unknown fields are
/// refused (which `flatten` does not support either).
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    format_version: u32,
    engine_version: String,
    config: PathBuf,
    config_sha256: String,
    tables_sha256: String,
    seed: u64,
    winds: u64,
    block_size: u64,
    shards: Vec<Range<u64>>,
    accuracy: AccuracyCheck,
}

impl From<PlanFile> for Plan {
    fn from(file: PlanFile) -> Plan {
        let PlanFile {
            format_version,
            engine_version,
            config,
            config_sha256,
            tables_sha256,
            seed,
            winds,
            block_size,
            shards,
            accuracy,
        } = file;
        let spec = RunSpec { engine_version, config_sha256, tables_sha256, seed, winds, block_size };
        Plan { format_version, spec, config, shards, accuracy }
    }
}

impl From<Plan> for PlanFile {
    fn from(plan: Plan) -> PlanFile {
        let Plan { format_version, spec, config, shards, accuracy } = plan;
        let RunSpec { engine_version, config_sha256, tables_sha256, seed, winds, block_size } = spec;
        PlanFile {
            format_version,
            engine_version,
            config,
            config_sha256,
            tables_sha256,
            seed,
            winds,
            block_size,
            shards,
            accuracy,
        }
    }
}

const PLAN: &str = "plan.json";
const LAYOUT: &str = "layout.bin";

/// Partial file of shard `k`.
pub fn shard_partial(dir: &Path, k: usize) -> PathBuf {
    dir.join("partials").join(format!("shard-{k}.part"))
}

/// Cut `blocks` into `shards` contiguous runs of whole blocks, as even as possible.
pub fn split(blocks: u64, shards: u64) -> Vec<Range<u64>> {
    (0..shards).map(|k| (k * blocks / shards)..((k + 1) * blocks / shards)).collect()
}

/// `windload plan`: write the plan directory for `shards` shards.
pub fn make_plan(
    engine: &Engine,
    threads: &rayon::ThreadPool,
    config: &Path,
    shards: u64,
    dir: &Path,
    accuracy: AccuracyCheck,
) -> Result<Plan> {
    let blocks = engine.blocks.count();
    if shards == 0 || shards > blocks {
        return Err(Error::Input(format!(
            "--shards {shards}: choose 1 to {blocks} (the ensemble has {blocks} blocks of {} winds)",
            engine.blocks.block_size
        )));
    }
    let config = std::fs::canonicalize(config).map_err(|e| Error::reading(config.display(), e))?;
    let plan = Plan {
        format_version: partial::FORMAT_VERSION,
        spec: RunSpec::of(engine),
        config,
        shards: split(blocks, shards),
        accuracy,
    };
    // The shards' partials and the merged outputs will go into `dir`.
    let disk = DiskEstimate {
        outputs: outputs::bytes_bound(engine),
        checkpoints: plan.shards.iter().map(|blocks| partial::bytes_bound(engine, blocks.clone())).sum(),
        replaced: 0,
    };
    disk.check(dir, &format!("a plan of {} winds in {shards} shards", engine.blocks.winds))?;
    std::fs::create_dir_all(dir.join("partials")).map_err(|e| Error::writing(dir, e))?;
    // A plan killed while writing left its temporary files; a live one's stay.
    remove_temporaries(dir, Writers::Dead);
    let layout = engine.layout(threads);
    partial::write_layout(&dir.join(LAYOUT), layout.as_deref())?;
    write_json(&dir.join(PLAN), &plan)?;
    let exe = std::env::current_exe().map_err(|e| Error::Output(format!("cannot locate the windload binary: {e}")))?;
    let dir_abs = std::fs::canonicalize(dir).map_err(|e| Error::writing(dir, e))?;
    for (name, text) in slurm_scripts(&exe, &dir_abs, shards) {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| Error::writing(&path, e))?;
        make_executable(&path)?;
    }
    Ok(plan)
}

fn make_executable(path: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).map_err(|e| Error::writing(path, e))
}

fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, &serde_json::to_vec_pretty(value).expect("plan files serialise"))
}

/// The batch scripts of a plan. Site settings (partition, time limit, account) go in the
/// `#SBATCH` lines; see the README's "Running on a cluster".
fn slurm_scripts(exe: &Path, dir: &Path, shards: u64) -> [(&'static str, String); 3] {
    let (exe, dir) = (exe.display(), dir.display());
    let array = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name=windload-shard\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --output={dir}/logs/shard-%a.log\n\
         # Site settings, e.g.: #SBATCH --partition=batch  --time=02:00:00  --account=loads\n\
         set -euo pipefail\n\
         exec {exe} run --plan {dir} --shard \"$SLURM_ARRAY_TASK_ID\"\n",
        last = shards - 1
    );
    let merge = format!(
        "#!/bin/bash\n\
         #SBATCH --job-name=windload-merge\n\
         #SBATCH --output={dir}/logs/merge.log\n\
         set -euo pipefail\n\
         exec {exe} merge {dir}\n"
    );
    let submit = format!(
        "#!/bin/bash\n\
         # Submit the shards as a job array, then the merge once every shard has succeeded.\n\
         set -euo pipefail\n\
         mkdir -p {dir}/logs\n\
         array=$(sbatch --parsable {dir}/windload.sbatch)\n\
         merge=$(sbatch --parsable --kill-on-invalid-dep=yes --dependency=afterok:\"${{array%%;*}}\" {dir}/merge.sbatch)\n\
         echo \"$array $merge\"\n"
    );
    [("windload.sbatch", array), ("merge.sbatch", merge), ("submit.sh", submit)]
}

/// A plan read back, with its engine and layout.
pub struct Planned<'a> {
    /// The plan.
    pub plan: Plan,
    /// Its engine.
    pub engine: Engine<'a>,
    /// The layout every shard counts with.
    pub layout: Option<Arc<CellLayout>>,
    /// Its hash, part of the identity of the plan's partials.
    pub layout_hash: String,
}

/// Read `plan.json` and load its config (which must not have changed).
pub fn read_plan(dir: &Path) -> Result<(Plan, Setup)> {
    let path = dir.join(PLAN);
    let text = crate::io::read_input_text(&path)
        .map_err(|e| Error::reading(format_args!("cannot read plan {}", path.display()), e))?;
    let plan: Plan = serde_json::from_str(&text)
        .map_err(|e| Error::reading(format_args!("{}: not a windload plan", path.display()), e))?;
    if plan.format_version != partial::FORMAT_VERSION || plan.spec.engine_version != env!("CARGO_PKG_VERSION") {
        return Err(Error::Input(format!(
            "{}: made by windload {} (format {}), this is {}: plan again",
            path.display(),
            plan.spec.engine_version,
            plan.format_version,
            env!("CARGO_PKG_VERSION")
        )));
    }
    let setup = Setup::load(ConfigSource::File(plan.config.clone()))?;
    if setup.sha256 != plan.spec.config_sha256 {
        return Err(Error::Input(format!(
            "{}: the config {} changed since it was planned (SHA-256 {} then, {} now): plan again",
            path.display(),
            plan.config.display(),
            plan.spec.config_sha256,
            setup.sha256
        )));
    }
    if setup.tables_sha256 != plan.spec.tables_sha256 {
        let tables: Vec<String> = setup.tables.iter().map(|t| t.path.display().to_string()).collect();
        return Err(Error::Input(format!(
            "{}: a vehicle table of {} changed since it was planned (tables SHA-256 {} then, {} now; tables: {}): plan again",
            path.display(),
            plan.config.display(),
            plan.spec.tables_sha256,
            setup.tables_sha256,
            tables.join(", ")
        )));
    }
    Ok((plan, setup))
}

impl<'a> Planned<'a> {
    /// The engine and layout of a plan read by [`read_plan`].
    pub fn new(dir: &Path, plan: Plan, setup: &'a Setup) -> Result<Planned<'a>> {
        let path = dir.join(LAYOUT);
        // Independent, and each a sizeable part of a shard's or merge's start: side by side.
        let (winds, seed) = (plan.spec.winds, plan.spec.seed);
        let (engine, read) = rayon::join(|| Engine::new(setup, Some(winds), Some(seed)), || partial::read_layout(&path));
        let (engine, (layout, layout_hash)) = (engine?, read?);
        let layout = layout.map(Arc::new);
        if layout.is_some() != (engine.blocks.winds > engine.pilot_winds) {
            return Err(Error::Input(format!(
                "{}: the layout does not fit the plan's {} winds: plan again",
                path.display(),
                engine.blocks.winds
            )));
        }
        // A plan's shards are `split` of its blocks; any other ranges (an edited plan.json)
        // would run blocks past the ensemble or leave some out.
        let blocks = engine.blocks.count();
        if plan.shards.is_empty() || plan.shards != split(blocks, plan.shards.len() as u64) {
            return Err(Error::Input(format!(
                "{}: the shards' blocks are not the plan's {blocks} blocks cut into {} shards: plan again",
                dir.join(PLAN).display(),
                plan.shards.len()
            )));
        }
        Ok(Planned { plan, engine, layout, layout_hash })
    }

    /// The job of the plan's blocks `blocks`, counted with its layout, starting at `started`.
    pub fn job(&self, blocks: Vec<u64>, started: Instant) -> Job<'_> {
        Job {
            engine: &self.engine,
            layout: Layout::Planned(self.layout.clone(), self.layout_hash.clone()),
            blocks,
            started,
        }
    }

    /// The blocks of shard `k`.
    pub fn shard_blocks(&self, k: usize) -> Result<Vec<u64>> {
        self.plan.shards.get(k).map(|r| r.clone().collect()).ok_or_else(|| {
            Error::Input(format!("--shard {k}: the plan has shards 0 to {}", self.plan.shards.len() - 1))
        })
    }

    /// The finished shards of the plan in `dir`, for a merge to go on from.
    pub fn finished_shards<'p>(&'p self, dir: &'p Path) -> FinishedShards<'p> {
        FinishedShards { shards: &self.plan.shards, dir }
    }
}

/// The finished shards of a plan as the state a merge goes on from: every block done, so
/// that the merge has none left to run and finishes as a single-process run would.
pub struct FinishedShards<'p> {
    shards: &'p [Range<u64>],
    dir: &'p Path,
}

impl Checkpoint for FinishedShards<'_> {
    /// Every shard's partial, merged; an error names the shards missing or incomplete.
    /// Read on all cores: each thread reads a contiguous run of shards into its own state
    /// (blocks and tails), and the states are then added up. The envelope counts, the
    /// bulk, are added last, one section of the counters at a time across every partial,
    /// so that the counters being added to stay in cache. Counts and tails merge the same
    /// in any order.
    fn resume(&self, identity: &Identity, layout: Option<Arc<CellLayout>>) -> Result<Option<RunState>> {
        use rayon::prelude::*;
        let dir = self.dir;
        let shards: Vec<(usize, &Range<u64>)> = self.shards.iter().enumerate().collect();
        let per_thread = shards.len().div_ceil(rayon::current_num_threads()).max(1);
        let parts: Vec<(RunState, Vec<usize>, Vec<partial::SparseCounts>)> = shards
            .par_chunks(per_thread)
            .map(|group| {
                let mut state = RunState::without_counters(layout.clone());
                let mut missing = Vec::new();
                let mut sparse = Vec::new();
                let mut buffer = Vec::new();
                for &(k, blocks) in group {
                    let path = shard_partial(dir, k);
                    if !path.exists() {
                        missing.push(k);
                        continue;
                    }
                    let before = state.blocks.len();
                    sparse.extend(partial::read_deferred(&path, identity, &mut state, &mut buffer)?);
                    if state.blocks.len() - before != blocks.clone().count()
                        || blocks.clone().any(|b| !state.blocks.contains_key(&b))
                    {
                        missing.push(k);
                    }
                }
                Ok((state, missing, sparse))
            })
            .collect::<Result<_>>()?;
        let mut parts = parts.into_iter();
        let (mut state, mut missing, mut sparse) = parts.next().expect("a plan has shards");
        for (part, part_missing, part_sparse) in parts {
            state.absorb(part);
            missing.extend(part_missing);
            sparse.extend(part_sparse);
        }
        if let (Some(c), Some(layout)) = (state.counts.as_mut(), layout.as_deref()) {
            c.counts = vec![0; layout.counters()];
            let len = c.counts.len();
            let mut sections = Vec::with_capacity(partial::SECTIONS);
            let mut rest = c.counts.as_mut_slice();
            for section in 0..partial::SECTIONS {
                let (this, next) = rest.split_at_mut(partial::section_range(len, section).len());
                sections.push(this);
                rest = next;
            }
            let carried: Vec<Vec<usize>> = sections
                .into_par_iter()
                .enumerate()
                .map(|(section, counts)| {
                    let mut carried = Vec::new();
                    sparse.iter().try_for_each(|p| p.add_section(section, counts, &mut carried))?;
                    Ok(carried)
                })
                .collect::<Result<_>>()?;
            c.add_wraps(layout, carried.into_iter().flatten());
        }
        if !missing.is_empty() {
            return Err(Error::Input(format!(
                "{}: shards {missing:?} of {} have not finished (no complete partial in {}); run them, then merge",
                dir.display(),
                self.shards.len(),
                dir.join("partials").display()
            )));
        }
        Ok(Some(state))
    }

    /// Never: a merge runs no block.
    fn due(&self) -> bool {
        false
    }

    /// Nothing to save: a merge runs no block.
    fn save(&self, _: &Identity, _: &RunState) -> Result<()> {
        Ok(())
    }
}
