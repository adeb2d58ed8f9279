//! Running blocks of winds through the shared propagator on a rayon pool.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;

use super::job::{Job, NoCheckpoint, ProgressFn};
use super::peaks::{BlockPeaks, PEAKS_HELD_MAX, PeakSpill};
use super::plan::Blocks;
use crate::resources::{Estimate, return_free_memory};
use crate::config::{RunSettings, Setup};
use crate::accuracy::{AccuracyCheck, Verdict};
use crate::error::{Error, Result};
use crate::propagate::{GROUPS, GridSampling, LANES, LaneBuffers, Peak, PlaneWind, Propagator, window_count};
use crate::reduce::envelope::{
    CellLayout, CountScratch, CountShards, EnvelopeCounts, EnvelopeData, PILOT_WINDS, Pending, PilotChunk, PilotValues,
    pilot_passes,
};
use crate::reduce::moments::MomentSums;
use crate::reduce::{DesignLoad, design_loads};
use crate::reduce::staged::Staged;
use crate::wind::{ensemble_extensions, plane_wind, Ensemble, Extension};

/// Where the time of a run goes, summed over worker threads.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timing {
    /// Generating profiles, projecting and sampling them on the output grid, s.
    pub wind_s: f64,
    /// The propagation kernel, s.
    pub propagate_s: f64,
    /// Gathering the staged window extremes cell by cell and counting them into the
    /// envelope statistics, s.
    pub reduce_s: f64,
}

impl Timing {
    /// Add another's times.
    pub fn add(&mut self, other: &Timing) {
        self.wind_s += other.wind_s;
        self.propagate_s += other.propagate_s;
        self.reduce_s += other.reduce_s;
    }
}

/// Everything shared read-only by the workers of a run.
pub struct Engine<'a> {
    /// The validated config.
    pub setup: &'a Setup,
    /// The wind ensemble.
    pub ensemble: Ensemble,
    /// The one precomputed propagator.
    pub propagator: Propagator,
    /// The propagator's altitudes located on the ensemble's grid, once.
    pub grid_sampling: Option<GridSampling>,
    /// The ensemble in blocks.
    pub blocks: Blocks,
    /// Run settings.
    pub settings: RunSettings,
    /// Envelope index of each output, if it has one.
    pub envelope_slot: Vec<Option<usize>>,
    /// Number of envelope windows.
    pub windows: usize,
    /// Winds in the pilot; an ensemble no larger keeps every envelope value (exact).
    pub pilot_winds: u64,
    /// Whether finished blocks keep their peaks on disk ([`PeakSpill`]) instead of in memory.
    pub peaks_on_disk: bool,
}

/// One block's results, merged later in block order.
#[derive(Debug, Clone)]
pub struct BlockOutcome {
    /// Block number.
    pub block: u64,
    /// Source number of each wind.
    pub sources: Vec<u32>,
    /// Peaks, wind-major (`wind · p + output`) where held; NaN for failed winds.
    pub peaks: BlockPeaks,
    /// Failed winds: index and reason.
    pub failures: Vec<(u64, String)>,
    /// With `[run] window_peaks`: every wind's value of every cell, wind-major
    /// (`wind · cells + cell`), rounded to f32 (NaN for failed winds); empty otherwise.
    /// Taken here, where the kernel's window extremes of a wind are still together, because
    /// the reducer keeps only each cell's statistics.
    pub window_peaks: Vec<f32>,
}

/// Scratch of one worker thread: its lane buffers, its stage, and what it counts one
/// cell's values with (see [`CountShards`]).
struct Scratch {
    lanes: LaneBuffers,
    staged: Staged,
    counting: CountScratch,
}

/// What one worker thread of [`Engine::run_blocks`] holds: its scratch and the times of
/// the blocks it ran (their counts go into the run's one set).
struct Worker {
    timing: Timing,
    scratch: Scratch,
}

/// Where [`Engine::simulate`] puts the window extremes of the lane groups it runs: the
/// kernel writes them straight into the room a sink gives (no copy per group).
trait Sink {
    /// Room for the window extremes of `groups` lane groups.
    fn room(&mut self, groups: usize, timing: &mut Timing) -> &mut [f64];
    /// The groups last given room are written; `ok[g][lane]`: whether the lane holds a good wind.
    fn filled(&mut self, ok: &[[bool; LANES]]);
}

/// The pilot's sink: every value of every cell, written into the worker's chunk of the
/// pilot where the kernel leaves it.
struct PilotSink {
    windows: Vec<f64>,
    windows_len: usize,
    chunk: PilotChunk,
    /// Winds of the chunk not yet given room.
    left: usize,
}

impl Sink for PilotSink {
    fn room(&mut self, groups: usize, _: &mut Timing) -> &mut [f64] {
        &mut self.windows[..groups * self.windows_len]
    }

    fn filled(&mut self, ok: &[[bool; LANES]]) {
        for (g, ok) in ok.iter().enumerate() {
            let winds = self.left.min(LANES);
            let windows = &self.windows[g * self.windows_len..(g + 1) * self.windows_len];
            self.chunk.push_group(windows, LANES, &ok[..winds]);
            self.left -= winds;
        }
    }
}

/// A block's sink: values are staged, then counted into the run's envelope counts
/// (or kept, without a layout).
struct BlockCount<'a, 's> {
    staged: &'a mut Staged,
    counting: &'a mut CountScratch,
    /// The run's counts, with their layout, and which of `workers` workers counts.
    counts: Option<(&'a CountShards<'s>, &'a CellLayout)>,
    worker: usize,
    workers: usize,
    kept: Vec<Vec<f64>>,
}

impl BlockCount<'_, '_> {
    /// Count what is staged and empty the stage; `last`: the staged groups end a batch
    /// (see [`Staged::count_before`]).
    fn count(&mut self, timing: &mut Timing, last: bool) {
        if self.staged.is_empty() {
            return;
        }
        let t = Instant::now();
        let BlockCount { staged, counting, counts, worker, workers, kept } = self;
        match counts {
            Some((shards, layout)) => shards.each(*worker, *workers, |cells| {
                staged.read(cells.cells(), last, |cell, values, part| cells.count_part(layout, cell, values, counting, part))
            }),
            None => staged.read(0..kept.len(), last, |cell, values, _| kept[cell].extend_from_slice(values)),
        }
        staged.clear(last);
        timing.reduce_s += t.elapsed().as_secs_f64();
    }
}

impl Sink for BlockCount<'_, '_> {
    fn room(&mut self, groups: usize, timing: &mut Timing) -> &mut [f64] {
        if let Some(last) = self.staged.count_before(groups) {
            self.count(timing, last);
        }
        self.staged.room(groups)
    }

    fn filled(&mut self, ok: &[[bool; LANES]]) {
        self.staged.filled(ok);
    }
}

/// A sink that keeps nothing: for runs that want the peaks only.
struct Discard {
    windows: Vec<f64>,
}

impl Sink for Discard {
    fn room(&mut self, groups: usize, _: &mut Timing) -> &mut [f64] {
        let per_group = self.windows.len() / GROUPS;
        &mut self.windows[..groups * per_group]
    }

    fn filled(&mut self, _: &[[bool; LANES]]) {}
}

/// Winds of the ensemble scanned for the accuracy check's wind.
const CHECK_SCAN: u64 = 256;

impl<'a> Engine<'a> {
    /// Set up a run of `winds` winds (default: the config's) with master `seed`.
    pub fn new(setup: &'a Setup, winds: Option<u64>, seed: Option<u64>) -> Result<Engine<'a>> {
        let ensemble = setup.ensemble(winds, seed)?;
        let settings = setup.run.clone();
        let (n, m, p) = (setup.model.n(), setup.model.m(), setup.model.p());
        let windows = window_count(setup.grid.steps, settings.envelope_steps);
        let cells = settings.envelope_outputs.len() * windows * 2;
        let threads = rayon::current_num_threads();
        let held = Estimate::propagator(setup.grid.steps, n, m, p).run(ensemble.len(), p, cells, threads);
        // Past `PEAKS_HELD_MAX`, or where holding them would not fit, the peaks go to disk;
        // a worker holds the block it runs and one being written.
        let peaks_on_disk = held.peaks > PEAKS_HELD_MAX || !held.fits(setup.memory);
        let mut estimate =
            if peaks_on_disk { held.peaks_on_disk(2 * threads as u64 * settings.block_size, ensemble.len(), p) } else { held };
        if settings.window_peaks {
            estimate = estimate.with_window_peaks(ensemble.len(), cells);
        }
        let what = format!("{}: a run of {} winds", setup.source.display(), ensemble.len());
        estimate.check(setup.memory, &what)?;
        if peaks_on_disk {
            PeakSpill::check_room(ensemble.len(), p, &what)?;
        }
        let propagator = setup.propagator(setup.method)?;
        let mut envelope_slot = vec![None; propagator.p];
        for (e, &j) in settings.envelope_outputs.iter().enumerate() {
            envelope_slot[j] = Some(e);
        }
        let blocks = Blocks { winds: ensemble.len(), block_size: settings.block_size };
        let grid_sampling = propagator.grid_sampling(ensemble.grid().points_m());
        Ok(Engine {
            setup,
            ensemble,
            propagator,
            grid_sampling,
            blocks,
            settings,
            envelope_slot,
            windows,
            pilot_winds: PILOT_WINDS,
            peaks_on_disk,
        })
    }

    /// The profiles whose winds the coverage policy extends over the analysis window, with
    /// the number of winds built on each (see [`ensemble_extensions`]).
    pub fn extensions(&self) -> Vec<(Extension, u64)> {
        ensemble_extensions(&self.ensemble, &self.setup.model, &self.setup.grid)
    }

    /// Number of winds the coverage policy extends.
    pub fn extended_winds(&self) -> u64 {
        self.extensions().iter().map(|(_, winds)| winds).sum()
    }

    /// Number of envelope cells (output × window × {max, min}).
    pub fn cells(&self) -> usize {
        self.settings.envelope_outputs.len() * self.windows * 2
    }

    fn lane_buffers(&self) -> LaneBuffers {
        LaneBuffers::new(&self.propagator, self.settings.envelope_outputs.len(), self.settings.envelope_steps)
    }

    fn scratch(&self) -> Scratch {
        Scratch { lanes: self.lane_buffers(), staged: Staged::new(self.cells(), GROUPS), counting: CountScratch::default() }
    }

    /// Simulate winds `indices` (increasing), [`GROUPS`] groups of `LANES` at a time, the
    /// window extremes of each group (`cells[cell · LANES + lane]`, cells numbered by
    /// [`crate::reduce::envelope::cell_index`]) written into the room `sink` gives.
    fn simulate(
        &self,
        indices: &[u64],
        lanes: &mut LaneBuffers,
        timing: &mut Timing,
        sink: &mut dyn Sink,
    ) -> BlockOutcome {
        let p = self.propagator.p;
        let envelopes = self.settings.envelope_outputs.len();
        let len = indices.len();
        let mut out = BlockOutcome {
            block: indices.first().map_or(0, |i| i / self.blocks.block_size),
            sources: Vec::with_capacity(len),
            peaks: BlockPeaks::Held(Vec::new()),
            failures: Vec::new(),
            window_peaks: Vec::new(),
        };
        let mut peaks = Vec::with_capacity(len * p);
        let cells = if self.settings.window_peaks { self.cells() } else { 0 };
        let nan = Peak { max: f64::NAN, max_step: 0, min: f64::NAN, min_step: 0 };
        let (model, grid) = (&self.setup.model, &self.setup.grid);
        let (coverage, limit) = (self.ensemble.coverage(), self.ensemble.speed_limit());
        for batch in indices.chunks(GROUPS * LANES) {
            let t0 = Instant::now();
            let mut ok = [[false; LANES]; GROUPS];
            for (g, members) in batch.chunks(LANES).enumerate() {
                let mut winds: [Option<PlaneWind>; LANES] = Default::default();
                for (lane, &index) in members.iter().enumerate() {
                    out.sources.push(self.ensemble.source_of(index).expect("index inside the ensemble") as u32);
                    match self.ensemble.member(index).and_then(|m| plane_wind(model, grid, &m.profile, coverage, limit)) {
                        Ok(wind) => {
                            winds[lane] = Some(wind);
                            ok[g][lane] = true;
                        }
                        Err(e) => out.failures.push((index, format!("invalid profile: {e}"))),
                    }
                }
                self.propagator.sample_winds(
                    self.grid_sampling.as_ref(),
                    &winds.each_ref().map(Option::as_ref),
                    lanes.wind_mut(g),
                );
            }
            let groups = batch.len().div_ceil(LANES);
            timing.wind_s += t0.elapsed().as_secs_f64();
            let windows = sink.room(groups, timing);
            let t1 = Instant::now();
            let steps = self.settings.envelope_steps;
            self.propagator.run_lanes(&self.envelope_slot, envelopes, steps, groups, lanes, windows);
            timing.propagate_s += t1.elapsed().as_secs_f64();
            for (g, members) in batch.chunks(LANES).enumerate() {
                let ok = &mut ok[g];
                for (lane, &index) in members.iter().enumerate() {
                    if ok[lane] && !lanes.finite[g][lane] {
                        ok[lane] = false;
                        out.failures.push((index, "response not finite".into()));
                    }
                    if ok[lane] {
                        peaks.extend((0..p).map(|j| lanes.peak(g, j, lane)));
                    } else {
                        peaks.extend(std::iter::repeat_n(nan, p));
                    }
                    // The group's extremes are `cells[cell · LANES + lane]`.
                    let group = &windows[g * cells * LANES..(g + 1) * cells * LANES];
                    let value = |cell: usize| if ok[lane] { group[cell * LANES + lane] as f32 } else { f32::NAN };
                    out.window_peaks.extend((0..cells).map(value));
                }
            }
            sink.filled(&ok[..groups]);
        }
        out.failures.sort_by_key(|f| f.0);
        out.peaks = BlockPeaks::Held(peaks);
        out
    }

    /// The member the accuracy check runs: of up to [`CHECK_SCAN`] winds spread evenly over
    /// the ensemble, the most severe, i.e. the one whose peaks, each relative to the largest
    /// of the scan for its output, add up to most (first on ties). When every scanned wind
    /// failed, the first failure (index and reason) instead. A function of the ensemble
    /// alone, so run, shards and merge agree.
    pub fn check_wind(&self, threads: &rayon::ThreadPool) -> std::result::Result<u64, (u64, String)> {
        let n = self.blocks.winds;
        let count = n.min(CHECK_SCAN);
        let indices: Vec<u64> = (0..count).map(|i| (i as u128 * n as u128 / count as u128) as u64).collect();
        let outcomes: Vec<BlockOutcome> = threads.install(|| {
            indices
                .par_chunks(GROUPS * LANES)
                .map_init(
                    || self.lane_buffers(),
                    |lanes, chunk| {
                        let mut sink = Discard { windows: vec![0.0; GROUPS * lanes.windows_len()] };
                        self.simulate(chunk, lanes, &mut Timing::default(), &mut sink)
                    },
                )
                .collect()
        });
        let p = self.propagator.p;
        let size = |pk: &Peak| pk.max.abs().max(pk.min.abs());
        let peaks: Vec<&Peak> = outcomes.iter().flat_map(|o| o.peaks.held()).collect();
        let mut largest = vec![0.0f64; p];
        for wind in peaks.chunks_exact(p) {
            for (l, pk) in largest.iter_mut().zip(wind) {
                if pk.max.is_finite() {
                    *l = l.max(size(pk));
                }
            }
        }
        let severity = |wind: &[&Peak]| -> f64 {
            wind.iter().zip(&largest).filter(|(_, l)| **l > 0.0).map(|(pk, l)| size(pk) / l).sum()
        };
        peaks
            .chunks_exact(p)
            .zip(&indices)
            .filter(|(wind, _)| wind[0].max.is_finite())
            .map(|(wind, &index)| (severity(wind), index))
            .fold(None, |best: Option<(f64, u64)>, (s, index)| match best {
                Some((b, _)) if b >= s => best,
                _ => Some((s, index)),
            })
            .map(|(_, index)| index)
            .ok_or_else(|| outcomes.iter().flat_map(|o| o.failures.iter()).next().cloned().expect("a failed wind has a reason"))
    }

    /// The accuracy check of this run's propagator on [`Self::check_wind`], as a verdict
    /// ([`AccuracyCheck::verdict`]; `allow`: write anyway above the tolerance).
    pub fn check_accuracy(&self, threads: &rayon::ThreadPool, allow: bool) -> Result<Verdict> {
        let start = Instant::now();
        let index = self.check_wind(threads).map_err(|(first, reason)| {
            Error::Computation(format!(
                "{}: every one of the {} winds scanned over the ensemble failed, so nothing was run or written; \
                 the first, wind {first}: {reason}",
                self.setup.source.display(),
                self.blocks.winds.min(CHECK_SCAN)
            ))
        })?;
        let member = self.ensemble.member(index)?;
        let (coverage, limit) = (self.ensemble.coverage(), self.ensemble.speed_limit());
        let wind = plane_wind(&self.setup.model, &self.setup.grid, &member.profile, coverage, limit)?;
        let source = self.ensemble.source_label(self.ensemble.source_of(index)?);
        let label = format!("wind {index} ({source})");
        let mut check = AccuracyCheck::measure(self.setup, &self.propagator, &wind, label);
        check.cost_s = start.elapsed().as_secs_f64();
        Ok(check.verdict(self.setup, allow))
    }

    /// The pilot winds: evenly spread over the ensemble (sources are contiguous ranges of
    /// indices, so the first winds alone would not represent the mix).
    pub fn pilot_indices(&self) -> Vec<u64> {
        let n = self.blocks.winds;
        let p = n.min(self.pilot_winds);
        (0..p).map(|i| (i as u128 * n as u128 / p as u128) as u64).collect()
    }

    /// The pilot's values of the cells `cells`: of the pilot winds, a chunk per block of them.
    fn pilot(&self, threads: &rayon::ThreadPool, cells: Range<usize>) -> PilotValues {
        let indices = self.pilot_indices();
        let chunks: Vec<PilotChunk> = threads.install(|| {
            indices
                .par_chunks(self.blocks.block_size as usize)
                .map_init(
                    || self.lane_buffers(),
                    |lanes, winds| {
                        let windows_len = lanes.windows_len();
                        let windows = vec![0.0; GROUPS * windows_len];
                        let chunk = PilotChunk::new(cells.clone(), winds.len());
                        let mut sink = PilotSink { windows, windows_len, chunk, left: winds.len() };
                        self.simulate(winds, lanes, &mut Timing::default(), &mut sink);
                        sink.chunk
                    },
                )
                .collect()
        });
        PilotValues::from_chunks(cells, chunks)
    }

    /// The envelope layout from the pilot, or `None` when the ensemble is no larger than
    /// the pilot and every value is kept (exact statistics). The pilot winds are simulated
    /// in as many passes as [`pilot_passes`] cuts their values into.
    pub fn layout(&self, threads: &rayon::ThreadPool) -> Option<Arc<CellLayout>> {
        (self.blocks.winds > self.pilot_winds).then(|| {
            let passes = pilot_passes(self.cells(), self.pilot_indices().len());
            let pilots = passes.into_iter().map(|cells| self.pilot(threads, cells));
            let percentiles = &self.settings.percentiles;
            let (winds, cells) = (self.blocks.winds, self.cells());
            let layout = threads.install(|| CellLayout::from_pilot_passes(pilots, percentiles, winds, cells));
            return_free_memory();
            Arc::new(layout)
        })
    }

    /// Run every block in one go, saving nothing; `progress(winds_done)` is called as
    /// blocks finish.
    ///
    /// An ensemble no larger than the pilot keeps every cell value and its envelope
    /// statistics are exact; a larger one runs the pilot first, then counts values in the
    /// brackets the pilot gives (see [`crate::reduce::envelope`]).
    pub fn run(&self, threads: &rayon::ThreadPool, progress: &(dyn Fn(u64) + Sync)) -> RunResult {
        Job::whole(self).run(threads, &NoCheckpoint, &ProgressFn(progress)).expect("no checkpoint to fail").finish()
    }

    /// Run `blocks` (skipping those `state` has done) and add them to `state`. When a
    /// worker finishes a block and `checkpoint_due()`, the workers start no more blocks; once
    /// the running ones are done, the state is brought up to date and given to `save`, so
    /// an interrupted run loses at most what ran since, and the run goes on.
    /// Without a save the workers never wait for each other before the end (fixed chunks
    /// of blocks would make every chunk wait for its slowest block). Every worker counts
    /// into the state's own counts, shard by shard ([`CountShards`]), so they are held once
    /// whatever the threads. The state is the same whatever the saves, threads or
    /// scheduling.
    pub fn run_blocks(
        &self,
        threads: &rayon::ThreadPool,
        blocks: &[u64],
        state: &mut RunState,
        checkpoint_due: &(dyn Fn() -> bool + Sync),
        save: &mut dyn FnMut(&RunState) -> Result<()>,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<()> {
        let mut todo: Vec<u64> = blocks.iter().copied().filter(|b| !state.blocks.contains_key(b)).collect();
        let done = AtomicU64::new(state.blocks.values().map(|b| b.0.sources.len() as u64).sum());
        let cells = self.cells();
        if todo.is_empty() {
            return Ok(());
        }
        let layout = state.layout.as_deref();
        let worker_count = threads.current_num_threads();
        // One worker per thread, each with its scratch; the bins the workers hold back
        // from the state's counts, held once for all of them.
        let mut idle: Vec<Worker> =
            (0..worker_count).map(|_| Worker { timing: Timing::default(), scratch: self.scratch() }).collect();
        let mut pending = layout.map_or_else(Pending::default, Pending::new);
        let spill = if self.peaks_on_disk { Some(PeakSpill::new()?) } else { None };
        let p = self.propagator.p;
        let save_due = AtomicBool::new(false);
        while !todo.is_empty() {
            save_due.store(false, Ordering::Relaxed);
            let workers: Vec<Mutex<Worker>> = idle.drain(..).map(Mutex::new).collect();
            let mut shards = state.counts.as_mut().zip(layout).map(|(c, l)| CountShards::new(l, c, &mut pending));
            let results: Vec<Option<Result<DoneBlock>>> = threads.install(|| {
                todo.par_iter()
                    .map(|&b| {
                        if save_due.load(Ordering::Relaxed) {
                            return None;
                        }
                        let me = rayon::current_thread_index().expect("inside the pool");
                        let mut guard = workers[me].lock().expect("one worker per thread");
                        let Worker { timing, scratch } = &mut *guard;
                        let Scratch { lanes, staged, counting } = scratch;
                        let mut sink = BlockCount {
                            staged,
                            counting,
                            counts: shards.as_ref().zip(layout),
                            worker: me,
                            workers: worker_count,
                            kept: vec![Vec::new(); if layout.is_none() { cells } else { 0 }],
                        };
                        let indices: Vec<u64> = self.blocks.range(b).collect();
                        let mut outcome = self.simulate(&indices, lanes, timing, &mut sink);
                        // A block ends its last batch.
                        sink.count(timing, true);
                        if let Some(spill) = &spill {
                            match spill.put(outcome.peaks.held(), p) {
                                Ok(peaks) => outcome.peaks = peaks,
                                Err(e) => return Some(Err(e)),
                            }
                        }
                        let BlockCount { kept, .. } = sink;
                        let n = indices.len() as u64;
                        progress(done.fetch_add(n, Ordering::Relaxed) + n);
                        if checkpoint_due() {
                            save_due.store(true, Ordering::Relaxed);
                        }
                        Some(Ok((outcome, kept)))
                    })
                    .collect()
            });
            idle = workers.into_iter().map(|w| w.into_inner().expect("workers finished")).collect();
            for done in results.into_iter().flatten() {
                let (outcome, kept) = done?;
                state.blocks.insert(outcome.block, (outcome, kept));
            }
            todo.retain(|b| !state.blocks.contains_key(b));
            let last = todo.is_empty();
            if last || checkpoint_due() {
                // The held bins are added, shard by shard side by side, before the counts
                // are read.
                if let (Some(shards), Some(layout)) = (shards.as_mut(), layout) {
                    state.timing.reduce_s += threads.install(|| shards.add_held(layout));
                }
                drop(shards);
                for w in &mut idle {
                    state.timing.add(&std::mem::take(&mut w.timing));
                }
                // After the last round the caller has the finished state.
                if !last {
                    save(state)?;
                }
            }
        }
        // The stages and held values are hundreds of megabytes on a large model: given
        // back before the outputs are written, whose tables would otherwise come on top.
        drop((idle, pending));
        return_free_memory();
        Ok(())
    }

    /// The statistics of a state holding every block.
    pub fn finish(&self, state: RunState) -> RunResult {
        let cells = self.cells();
        let mut outcomes = Vec::with_capacity(state.blocks.len());
        let mut exact = state.layout.is_none().then(|| vec![Vec::new(); cells]);
        for (_, (outcome, kept)) in state.blocks {
            if let Some(exact) = exact.as_mut() {
                for (cell, values) in kept.into_iter().enumerate() {
                    exact[cell].extend(values);
                }
            }
            outcomes.push(outcome);
        }
        let envelope = match (state.layout, state.counts, exact) {
            (Some(layout), Some(counts), _) => EnvelopeData::Sketch { layout, counts },
            (_, _, Some(mut values)) => {
                for v in &mut values {
                    v.sort_by(f64::total_cmp);
                }
                EnvelopeData::Exact(values)
            }
            _ => unreachable!("a layout comes with its counts"),
        };
        RunResult { envelope, outcomes, timing: state.timing, pilot_s: 0.0, run_s: 0.0 }
    }
}

impl RunResult {
    /// The design loads of every output of `engine`'s model, over every good wind.
    pub fn design_loads(&self, engine: &Engine) -> Result<Vec<DesignLoad>> {
        let p = engine.propagator.p;
        let winds = self.outcomes.iter().map(|o| o.sources.len()).sum();
        let gather = |outputs: std::ops::Range<usize>, values: &mut [Vec<f64>]| {
            let first = outputs.start;
            self.outcomes.iter().try_for_each(|o| {
                o.peaks.each_output(p, outputs.clone(), |j, peaks| {
                    let (max, min) = values[2 * (j - first)..].split_at_mut(1);
                    max[0].extend(peaks.iter().map(|pk| pk.max).filter(|v| !v.is_nan()));
                    min[0].extend(peaks.iter().map(|pk| pk.min).filter(|v| !v.is_nan()));
                })
            })
        };
        let settings = &engine.settings;
        design_loads(&engine.setup.model.outputs, winds, gather, &settings.percentiles, settings.confidence)
    }
}

/// A done block: its outcome and, without a layout, its kept cell values.
pub type DoneBlock = (BlockOutcome, Vec<Vec<f64>>);

/// What a run (or a shard) has done so far: mergeable, and saved as a partial.
#[derive(Debug, Clone)]
pub struct RunState {
    /// The envelope layout (`None`: exact, every value kept).
    pub layout: Option<Arc<CellLayout>>,
    /// Envelope counts of the done blocks (with a layout).
    pub counts: Option<EnvelopeCounts>,
    /// Done blocks, by number.
    pub blocks: std::collections::BTreeMap<u64, DoneBlock>,
    /// Time per phase so far.
    pub timing: Timing,
}

impl RunState {
    /// Nothing done yet.
    pub fn new(layout: Option<Arc<CellLayout>>) -> RunState {
        let counts = layout.as_deref().map(CellLayout::empty);
        RunState { layout, counts, blocks: Default::default(), timing: Timing::default() }
    }

    /// Nothing done yet, with exact tails but no envelope counters (see
    /// [`crate::batch::partial::read_deferred`]).
    pub fn without_counters(layout: Option<Arc<CellLayout>>) -> RunState {
        let counts = layout.as_deref().map(|l| EnvelopeCounts {
            counts: Vec::new(),
            wraps: vec![Vec::new(); l.tail.len()],
            tails: l.empty_tails(),
            moments: MomentSums::new(l.tail.len()),
        });
        RunState { layout, counts, blocks: Default::default(), timing: Timing::default() }
    }

    /// Add another state of the same layout (shards of one plan read apart).
    pub fn absorb(&mut self, other: RunState) {
        if let (Some(a), Some(b), Some(layout)) = (self.counts.as_mut(), other.counts.as_ref(), self.layout.as_deref())
        {
            a.merge(b, layout);
        }
        self.blocks.extend(other.blocks);
        self.timing.add(&other.timing);
    }
}

/// A finished run, before writing.
pub struct RunResult {
    /// Envelope values.
    pub envelope: EnvelopeData,
    /// Per block, in block order.
    pub outcomes: Vec<BlockOutcome>,
    /// Time per phase, summed over threads.
    pub timing: Timing,
    /// Wall time of the pilot, s.
    pub pilot_s: f64,
    /// Wall time of pilot and main pass, s.
    pub run_s: f64,
}
