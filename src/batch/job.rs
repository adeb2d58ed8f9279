//! The one run sequence: pilot → identity → resume → blocks with checkpoints → finish →
//! write.
//!
//! `windload run`, a shard of a plan, `windload merge` and the library's
//! [`Engine::run`] are this one job with different parts:
//!
//! - where the envelope layout comes from ([`Layout`]): the pilot, run first, or a plan's
//!   `layout.bin`, so that every shard counts alike;
//! - which blocks it runs: every block, or a shard's;
//! - where its state is kept between runs of it ([`Checkpoint`]): a partial file that a
//!   crashed run or shard goes on from and saves to ([`PartialFile`]), the finished shards
//!   of a plan (a merge, which has no block left to run), or nowhere;
//! - who is told how far it is ([`Progress`]).
//!
//! The state a job ends with is the same whatever the saves, threads or scheduling, and
//! a job resumed or merged ends with the state of one that ran in one go.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::outputs;
use super::partial::{self, Identity};
use super::run::{Engine, RunResult, RunState};
use crate::accuracy::AccuracyCheck;
use crate::error::Result;
use crate::reduce::envelope::CellLayout;
use crate::reduce::{DesignLoad, Exceedance};
use crate::resources::DiskEstimate;
use crate::schema::{DESIGN_LOADS_FILE, ENVELOPES_FILE, EXCEEDANCE_FILE, PEAKS_FILE, WINDOW_PEAKS_FILE};

/// Who is told how far a job is. Asked from the worker threads, hence `Sync`.
pub trait Progress: Sync {
    /// The blocks start to run, `done` of the job's `blocks` blocks already done (resumed).
    fn begin(&self, done: usize, blocks: usize) {
        let _ = (done, blocks);
    }
    /// `winds` winds of the ensemble are done, those done before the job resumed included.
    fn advanced(&self, winds: u64);
    /// The blocks are done.
    fn finished(&self) {}
}

/// Progress as a function of the winds done, for callers that want that alone.
pub struct ProgressFn<'f>(pub &'f (dyn Fn(u64) + Sync));

impl Progress for ProgressFn<'_> {
    fn advanced(&self, winds: u64) {
        (self.0)(winds)
    }
}

/// Where a job's state is kept between runs of it: the state to go on from, and when and
/// where the state is saved while the blocks run. Asked from the worker threads, hence
/// `Sync` and `&self` (an implementation keeps what it must remember behind a lock).
pub trait Checkpoint: Sync {
    /// The state to go on from, checked to belong to `identity`; `None` to start afresh.
    fn resume(&self, identity: &Identity, layout: Option<Arc<CellLayout>>) -> Result<Option<RunState>>;
    /// Whether a save is due now (asked by the workers after every block).
    fn due(&self) -> bool;
    /// Save `state` of the job `identity`, which is then up to date with every block run.
    fn save(&self, identity: &Identity, state: &RunState) -> Result<()>;
}

/// Start afresh, never save: the library's [`Engine::run`].
pub struct NoCheckpoint;

impl Checkpoint for NoCheckpoint {
    fn resume(&self, _: &Identity, _: Option<Arc<CellLayout>>) -> Result<Option<RunState>> {
        Ok(None)
    }
    fn due(&self) -> bool {
        false
    }
    fn save(&self, _: &Identity, _: &RunState) -> Result<()> {
        Ok(())
    }
}

/// Least time between saves, in multiples of the last save's duration: a save holds every
/// worker and costs more as blocks are done (it holds their per-wind peaks), so without
/// this a long run would spend ever more of its time saving; with it, under 5 %.
const SAVE_SPACING: f64 = 19.0;

/// A partial file ([`partial`]) that a job goes on from, when there is one, and saves to
/// at most every `every_s` seconds ([`PartialFile::new`]) and at most every 19 times the
/// last save's duration (`SAVE_SPACING`).
pub struct PartialFile {
    path: PathBuf,
    resume: bool,
    every_s: f64,
    /// When the last save ended, and how long it took (s).
    last_save: Mutex<(Instant, f64)>,
}

impl PartialFile {
    /// The partial at `path`, gone on from when `resume` and it exists.
    pub fn new(path: PathBuf, resume: bool, every_s: f64) -> PartialFile {
        PartialFile { path, resume, every_s, last_save: Mutex::new((Instant::now(), 0.0)) }
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Checkpoint for PartialFile {
    fn resume(&self, identity: &Identity, layout: Option<Arc<CellLayout>>) -> Result<Option<RunState>> {
        if self.resume && self.path.exists() { partial::read(&self.path, identity, layout).map(Some) } else { Ok(None) }
    }
    fn due(&self) -> bool {
        let (last, last_save_s) = *self.last_save.lock().expect("save times");
        last.elapsed().as_secs_f64() >= self.every_s.max(SAVE_SPACING * last_save_s)
    }
    fn save(&self, identity: &Identity, state: &RunState) -> Result<()> {
        let start = Instant::now();
        let saved = partial::write(&self.path, identity, state);
        *self.last_save.lock().expect("save times") = (Instant::now(), start.elapsed().as_secs_f64());
        saved
    }
}

/// Where a job's envelope layout comes from.
pub enum Layout {
    /// The pilot, run first ([`Engine::layout`]).
    Pilot,
    /// A plan's, read from its `layout.bin`, with its hash ([`partial::read_layout`]).
    Planned(Option<Arc<CellLayout>>, String),
}

/// One job: the engine's blocks `blocks`, counted with the envelope layout of `layout`.
pub struct Job<'a> {
    /// What runs the blocks.
    pub engine: &'a Engine<'a>,
    /// Where the envelope layout comes from.
    pub layout: Layout,
    /// The blocks of the job, increasing.
    pub blocks: Vec<u64>,
    /// When the job's wall time starts (a merge counts the reading of its plan).
    pub started: Instant,
}

/// A job whose blocks are done.
pub struct Ran<'a> {
    /// What ran them.
    pub engine: &'a Engine<'a>,
    /// What its partials carry.
    pub identity: Identity,
    /// Its state: every block of the job done.
    pub state: RunState,
    /// Wall time of the pilot, s (0 with a planned layout).
    pub pilot_s: f64,
    /// When the job's wall time started.
    pub started: Instant,
}

impl<'a> Job<'a> {
    /// Every block of the ensemble, with the pilot's layout, starting now.
    pub fn whole(engine: &'a Engine<'a>) -> Job<'a> {
        Job { engine, layout: Layout::Pilot, blocks: (0..engine.blocks.count()).collect(), started: Instant::now() }
    }

    /// Run the job: its layout (the pilot, timed), its identity, the state `checkpoint`
    /// goes on from, then the blocks not yet done, saved to `checkpoint` as it asks.
    pub fn run(
        self,
        threads: &rayon::ThreadPool,
        checkpoint: &dyn Checkpoint,
        progress: &dyn Progress,
    ) -> Result<Ran<'a>> {
        let Job { engine, layout, blocks, started } = self;
        let (layout, layout_hash, pilot_s) = match layout {
            Layout::Pilot => {
                let start = Instant::now();
                let layout = engine.layout(threads);
                let hash = partial::layout_hash(layout.as_deref());
                (layout, hash, start.elapsed().as_secs_f64())
            }
            Layout::Planned(layout, hash) => (layout, hash, 0.0),
        };
        let identity = partial::identity(engine, layout_hash);
        let mut state = match checkpoint.resume(&identity, layout.clone())? {
            Some(state) => state,
            None => RunState::new(layout),
        };
        progress.begin(state.blocks.len(), blocks.len());
        let mut save = |state: &RunState| checkpoint.save(&identity, state);
        engine.run_blocks(threads, &blocks, &mut state, &|| checkpoint.due(), &mut save, &|w| progress.advanced(w))?;
        progress.finished();
        Ok(Ran { engine, identity, state, pilot_s, started })
    }
}

impl Ran<'_> {
    /// The statistics of a job that ran every block of the ensemble.
    pub fn finish(self) -> RunResult {
        let mut result = self.engine.finish(self.state);
        result.pilot_s = self.pilot_s;
        result.run_s = self.started.elapsed().as_secs_f64();
        result
    }
}

/// The disk space of a job of the engine's `blocks`: its checkpoint or partial, saved to
/// `checkpoint` (`None`: never saved; a checkpoint already there is replaced), and, with
/// `outputs`, the output files written at its end.
pub fn disk_estimate(engine: &Engine, blocks: &[u64], checkpoint: Option<&Path>, outputs: bool) -> DiskEstimate {
    DiskEstimate {
        outputs: if outputs { outputs::bytes_bound(engine) } else { 0 },
        checkpoints: checkpoint.map_or(0, |_| partial::bytes_bound(engine, blocks.iter().copied())),
        replaced: checkpoint.and_then(|c| std::fs::metadata(c).ok()).map_or(0, |m| m.len()),
    }
}

/// What writing a finished job's outputs gave.
pub struct Written {
    /// The design loads, as written to `design_loads.parquet`.
    pub loads: Vec<DesignLoad>,
    /// The exceedance of the allowables, as written to `exceedance.parquet` (none, and no
    /// file, without allowables).
    pub exceedance: Vec<Exceedance>,
    /// Wall time of the writing, s.
    pub write_s: f64,
}

/// Remove an optional output that this run does not write: a file of an earlier run
/// (`--force`) would be read as this run's.
fn remove_stale(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(crate::error::Error::writing(path, e)),
        _ => Ok(()),
    }
}

/// Write a finished job's outputs into `out`: `peaks.parquet`, `design_loads.parquet`,
/// `envelopes.parquet`, with allowables `exceedance.parquet` and with `[run] window_peaks`
/// `window_peaks.parquet`, with the provenance of
/// `windload run` (a merge writes the same files as a run). They are independent: written
/// side by side on `threads`. `extra`: provenance entries after the run's (how a run
/// until converged stopped).
pub fn write_outputs(
    engine: &Engine,
    accuracy: &AccuracyCheck,
    result: &RunResult,
    out: &Path,
    threads: &rayon::ThreadPool,
    extra: &[(String, String)],
) -> Result<Written> {
    let start = Instant::now();
    let mut prov = outputs::provenance(engine, "run", accuracy);
    for (key, value) in extra {
        prov.push(key, value);
    }
    let window_peaks = |path: &Path| {
        if engine.settings.window_peaks {
            outputs::write_window_peaks(path, engine, result, &prov)
        } else {
            remove_stale(path)
        }
    };
    let (peaks, (loads, (envelopes, exceedance))) = threads.install(|| {
        rayon::join(
            || {
                let (peaks, window_peaks) = rayon::join(
                    || outputs::write_peaks(&out.join(PEAKS_FILE), engine, result, &prov),
                    || window_peaks(&out.join(WINDOW_PEAKS_FILE)),
                );
                peaks.and(window_peaks)
            },
            || {
                rayon::join(
                    || {
                        let loads = result.design_loads(engine)?;
                        outputs::write_design_loads(&out.join(DESIGN_LOADS_FILE), engine, &loads, &prov)
                            .map(|()| loads)
                    },
                    || {
                        rayon::join(
                            || outputs::write_envelopes(&out.join(ENVELOPES_FILE), engine, result, &prov),
                            || {
                                let rows = outputs::exceedance(engine, result)?;
                                if rows.is_empty() {
                                    return remove_stale(&out.join(EXCEEDANCE_FILE)).map(|()| rows);
                                }
                                outputs::write_exceedance(&out.join(EXCEEDANCE_FILE), &rows, &prov).map(|()| rows)
                            },
                        )
                    },
                )
            },
        )
    });
    peaks?;
    let loads = loads?;
    envelopes?;
    let exceedance = exceedance?;
    Ok(Written { loads, exceedance, write_s: start.elapsed().as_secs_f64() })
}
