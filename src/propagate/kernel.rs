//! The per-wind hot loop, run on `LANES` winds at once.
//!
//! Winds are laid out structure-of-arrays (`[time][input][lane]`), so every matrix entry
//! loaded for a step serves all lanes and the lane loops compile to vector instructions.
//! The function is compiled for AVX-512, AVX2 and baseline x86-64 and the best one is
//! chosen at run time ([`multiversion`]), so one binary runs on any x86-64 node and uses
//! the wide vectors where they exist; the inner loops are written against a vector unit
//! ([`super::simd`]: explicit AVX-512 or AVX2 instructions, or portable code). No fused
//! multiply-add is used, so every variant gives the same bits (the tests below compare
//! them).
//!
//! Time is walked window by window (the envelope windows): first the states of the
//! window's steps, then the outputs over the window with their running extremes in
//! registers, so the per-step work stores nothing but states (and the components of
//! resultants). Only the structure's nonzero entries are used ([`super::structure`]): the
//! state update block by block in tiles of rows, and the linear outputs in tasks of up to
//! four that read the same states, so that a state loaded at a step serves them all, as
//! in the register-blocked micro-kernel of a matrix product. Both passes give the
//! processor independent work side by side: the lane groups' state steps are interleaved
//! (each step waits on the one before it), and a tile's rows and a task's outputs are
//! independent chains of additions.
//! A derived output (a resultant) is formed from its components' values at each step,
//! kept by their tasks' walks, and its extremes are the square roots of the extremes of
//! the sum of their squares. docs/performance.md has what each choice measured.

use multiversion::multiversion;

#[cfg(target_arch = "x86_64")]
use super::simd::{Avx2, Avx512};
use super::simd::{Portable, Simd};
use super::structure::{OutputTask, StateRows, TASK_OUTPUTS};
use super::{OutputForm, Propagator};
use crate::vehicle::resultant_squared;
use crate::prefetch::{Hint, LINE_BYTES, prefetch};

/// Winds propagated together.
pub const LANES: usize = 16;

/// What the kernel reports per output: peaks over the window with the output step of each.
/// A run holds one per wind and output until it writes them (15 million on the flexible
/// two-plane vehicle at 100,000 winds), so the steps are 32 bits: 24 bytes a peak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Largest value.
    pub max: f64,
    /// Smallest value.
    pub min: f64,
    /// Output step of the largest value (first one on ties).
    pub max_step: u32,
    /// Output step of the smallest value (first one on ties).
    pub min_step: u32,
}

/// Lane groups run together, window by window: the coefficients of a window, read from
/// memory for the first group, serve the others from cache (the coefficients of a whole
/// flight are megabytes, and read once per window for all groups instead of once per group).
pub const GROUPS: usize = 4;

/// Reusable buffers of one worker thread for up to [`GROUPS`] groups of `LANES` winds.
#[derive(Debug)]
pub struct LaneBuffers {
    /// Winds; group g's are `[(k · m + input) · LANES + lane]` from `g · wind_len`.
    wind: LineAligned,
    /// Peaks; group g's are `[(output · 4 + {max, max_step, min, min_step}) · LANES + lane]`
    /// from `g · peaks_len`.
    pub peaks: Vec<f64>,
    /// Whether each lane's state stayed finite, per group.
    pub finite: [[bool; LANES]; GROUPS],
    wind_len: usize,
    peaks_len: usize,
    windows_len: usize,
}

/// Output windows of `window_steps` output steps; the last one also holds the final time.
pub fn window_count(steps: usize, window_steps: usize) -> usize {
    steps.div_ceil(window_steps).max(1)
}

/// First and last output step of `window` (see [`window_count`]) on a grid of `steps`.
fn window_bounds(window: usize, window_steps: usize, steps: usize) -> (usize, usize) {
    let first = window * window_steps;
    let last = if (window + 1) * window_steps >= steps { steps } else { (window + 1) * window_steps - 1 };
    (first, last)
}

impl LaneBuffers {
    /// Buffers for `prop` with `envelope_outputs` envelopes on windows of `window_steps`.
    pub fn new(prop: &Propagator, envelope_outputs: usize, window_steps: usize) -> LaneBuffers {
        let windows = window_count(prop.grid.steps, window_steps);
        let (wind_len, peaks_len) = (prop.times() * prop.m * LANES, prop.p * 4 * LANES);
        let windows_len = windows * envelope_outputs * 2 * LANES;
        LaneBuffers {
            wind: LineAligned::zeroed(GROUPS * wind_len),
            peaks: vec![0.0; GROUPS * peaks_len],
            finite: [[true; LANES]; GROUPS],
            wind_len,
            peaks_len,
            windows_len,
        }
    }

    /// The winds of group `g`.
    pub fn wind_mut(&mut self, g: usize) -> &mut [f64] {
        let len = self.wind_len;
        &mut self.winds_mut()[g * len..(g + 1) * len]
    }

    /// The winds of every group (see [`LaneBuffers::wind_mut`]).
    pub fn winds_mut(&mut self) -> &mut [f64] {
        self.wind.values_mut()
    }

    /// Values of the window extremes of one group (see [`Propagator::run_lanes`]).
    pub fn windows_len(&self) -> usize {
        self.windows_len
    }

    /// Peak of `output` for `lane` of group `g`.
    pub fn peak(&self, g: usize, output: usize, lane: usize) -> Peak {
        let at = |q: usize| self.peaks[g * self.peaks_len + (output * 4 + q) * LANES + lane];
        Peak { max: at(0), max_step: at(1) as u32, min: at(2), min_step: at(3) as u32 }
    }
}

impl Propagator {
    /// Propagate the first `groups` lane groups in `buf.wind`, filling their peaks and
    /// finiteness flags, and their window extremes into `windows` (wherever the caller
    /// keeps them: group g's are `[((window · E + e) · 2 + {max, min}) · LANES + lane]` from
    /// `g · buf.windows_len()`). `envelope_slot[j]` is the envelope index of output j, if any.
    pub fn run_lanes(
        &self,
        envelope_slot: &[Option<usize>],
        envelopes: usize,
        window_steps: usize,
        groups: usize,
        buf: &mut LaneBuffers,
        windows: &mut [f64],
    ) {
        assert!(groups <= GROUPS, "at most {GROUPS} lane groups");
        assert!(windows.len() >= groups * buf.windows_len, "room for the window extremes of {groups} groups");
        let lens = [buf.wind_len, buf.peaks_len, buf.windows_len];
        let out = Out { peaks: &mut buf.peaks, windows, finite: &mut buf.finite };
        propagate_lanes(self, envelope_slot, envelopes, window_steps, groups, lens, buf.wind.values(), out);
    }
}

/// Where the kernel writes.
struct Out<'a> {
    peaks: &'a mut [f64],
    windows: &'a mut [f64],
    finite: &'a mut [[bool; LANES]; GROUPS],
}

type Lanes = [f64; LANES];

/// Zeroed values whose first starts on a cache line, so that every vector of lanes the
/// kernel loads or stores lies inside one line. The allocator gives large buffers 16 bytes
/// past a page, where half of the 256-bit loads of a vector of lanes would cross a line.
/// docs/performance.md has what it measured, with [`each`].
#[derive(Debug)]
struct LineAligned {
    values: Vec<f64>,
    at: usize,
    len: usize,
}

impl LineAligned {
    /// Values per cache line.
    const LINE: usize = LINE_BYTES / std::mem::size_of::<f64>();

    fn zeroed(len: usize) -> LineAligned {
        let values = vec![0.0; len + Self::LINE];
        // A misaligned start would still be correct, only slower.
        let at = values.as_ptr().align_offset(LINE_BYTES).min(Self::LINE);
        LineAligned { values, at, len }
    }

    fn values(&self) -> &[f64] {
        &self.values[self.at..self.at + self.len]
    }

    fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values[self.at..self.at + self.len]
    }

    /// The values as vectors of lanes (`len` is a multiple of [`LANES`]).
    fn lanes_mut(&mut self) -> &mut [Lanes] {
        self.values_mut().as_chunks_mut::<LANES>().0
    }
}

/// The first [`LANES`] values of `s`: one vector of the structure-of-arrays layout.
#[inline(always)]
fn lanes(s: &[f64]) -> Lanes {
    s[..LANES].try_into().expect("LANES values")
}

/// The running maximum and minimum of an output over a window, per lane.
type Extremes = (Lanes, Lanes);

/// The length of a row's columns or inputs: known when the kernel is compiled (small loops
/// unroll and stay in registers) or read from the row's structure at run time.
trait Dim: Copy {
    fn len(self, actual: usize) -> usize;
}

/// A length fixed at compile time (every block and task of the propagator has it).
#[derive(Clone, Copy)]
struct Fixed<const N: usize>;
impl<const N: usize> Dim for Fixed<N> {
    #[inline(always)]
    fn len(self, actual: usize) -> usize {
        debug_assert_eq!(N, actual, "a uniform structure");
        N
    }
}

/// A length read at run time.
#[derive(Clone, Copy)]
struct Runtime;
impl Dim for Runtime {
    #[inline(always)]
    fn len(self, actual: usize) -> usize {
        actual
    }
}

#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
#[allow(clippy::too_many_arguments)]
fn propagate_lanes(
    t: &Propagator,
    envelope_slot: &[Option<usize>],
    envelopes: usize,
    window_steps: usize,
    groups: usize,
    lens: [usize; 3],
    wind: &[f64],
    out: Out,
) {
    // The rigid-body pitch plane (every row reads 3 states and 1 wind) gets its own
    // unrolled copy.
    // Vectors of lanes an output task walks at a time (NV), so that its sums and running
    // extremes stay in registers: all 16 lanes with AVX-512's 32 registers of 8 values, 8
    // with AVX2's 16 of 4; the rigid body's outputs, walked one at a time, measured best
    // with all 16. Vectors of lanes a tile of state rows is formed for at a time (NS): the
    // [`STATE_TILE`] rows' sums take 8 registers either way.
    let args = (t, envelope_slot, envelopes, window_steps, groups, lens, wind, out);
    let rigid = t.uniform_structure() == Some((3, 1));
    #[cfg(target_arch = "x86_64")]
    {
        use multiversion::target::target_cfg_f;
        if let Some(s) = Avx512::detect().filter(|_| target_cfg_f!(target_feature = "avx512f")) {
            return match rigid {
                true => kernel::<_, _, _, 2, 2>(s, Fixed::<3>, Fixed::<1>, args),
                false => kernel::<_, _, _, 2, 2>(s, Runtime, Runtime, args),
            };
        }
        if let Some(s) = Avx2::detect().filter(|_| target_cfg_f!(target_feature = "avx2")) {
            return match rigid {
                true => kernel::<_, _, _, 4, 2>(s, Fixed::<3>, Fixed::<1>, args),
                false => kernel::<_, _, _, 2, 2>(s, Runtime, Runtime, args),
            };
        }
    }
    match rigid {
        true => kernel::<_, _, _, 2, 2>(Portable, Fixed::<3>, Fixed::<1>, args),
        false => kernel::<_, _, _, 2, 2>(Portable, Runtime, Runtime, args),
    }
}

/// What [`propagate_lanes`] passes on to [`kernel`].
type KernelArgs<'a> = (&'a Propagator, &'a [Option<usize>], usize, usize, usize, [usize; 3], &'a [f64], Out<'a>);

#[inline(always)]
fn kernel<S: Simd, DC: Dim, DQ: Dim, const NV: usize, const NS: usize>(
    s: S,
    dc: DC,
    dq: DQ,
    (t, envelope_slot, envelopes, window_steps, groups, [wind_len, peaks_len, windows_len], wind, out): KernelArgs,
) {
    let (n, m, p) = (t.n, t.m, t.p);
    let steps = t.grid.steps;
    let window_total = window_count(steps, window_steps);
    // Per group: the states of the current window's steps (`[(k − first) · n + i]`), the
    // state at the start of every window (to find the step of each peak afterwards), and
    // the running peaks of every output with the window of each (as f64, like the lanes).
    let span = (window_steps + 2) * n;
    let mut states = LineAligned::zeroed(groups * span * LANES);
    let states = states.lanes_mut();
    for g in 0..groups {
        states[g * span..g * span + n].iter_mut().zip(&t.z0).for_each(|(s, &v)| *s = [v; LANES]);
    }
    let mut window_start: Vec<Vec<Lanes>> = vec![Vec::with_capacity(window_total * n); groups];
    let mut peak = vec![[[0.0; LANES]; 4]; groups * p];
    for pk in &mut peak {
        (pk[0], pk[2]) = ([f64::NEG_INFINITY; LANES], [f64::INFINITY; LANES]);
    }
    // A window's values of the resultants' components, `[slot · (window_steps + 1) + i]`.
    let component_span = window_steps + 1;
    let mut components = LineAligned::zeroed(t.component_slot.iter().flatten().count() * component_span * LANES);
    let components = components.lanes_mut();
    for window in 0..window_total {
        // A window holds `window_steps` output steps; the last one also the final time.
        let (first, last) = window_bounds(window, window_steps, steps);
        let len = last - first + 1;
        // The window's states first (and the next window's first state), every group's
        // step k before step k + 1 (the groups' chains of dependent steps interleave), then
        // the outputs over the window with their extremes in registers.
        for g in 0..groups {
            window_start[g].extend_from_slice(&states[g * span..g * span + n]);
        }
        for k in first..(last + 1).min(steps) {
            let i = k - first;
            for g in 0..groups {
                let wind = &wind[g * wind_len..(g + 1) * wind_len];
                let (now, next) = states[g * span + i * n..g * span + (i + 2) * n].split_at_mut(n);
                next_state::<_, _, _, NS>(s, dc, dq, &t.state, k, now, &wind[k * m * LANES..], &wind[(k + 1) * m * LANES..], next);
            }
        }
        for g in 0..groups {
            let wind = &wind[g * wind_len..(g + 1) * wind_len];
            let states = &mut states[g * span..(g + 1) * span];
            let ws = &wind[first * m * LANES..];
            let walk = Walk { first, len, n, m, states, wind: ws, component_span, fetch_ahead: g == 0 };
            let mut sink = Sink {
                window,
                envelopes,
                envelope_slot,
                windows: &mut out.windows[g * windows_len..(g + 1) * windows_len],
                peak: &mut peak[g * p..(g + 1) * p],
            };
            window_extremes::<_, _, _, NV>(s, dc, dq, t, &walk, components, &mut sink);
            // The next window starts from the state after this one's last step.
            if last < steps {
                let (head, tail) = states.split_at_mut(len * n);
                head[..n].copy_from_slice(&tail[..n]);
            }
        }
    }
    // After the final time: finiteness, and the step of every peak.
    // The final state's place in the last window's states.
    let (end_first, _) = window_bounds(window_total - 1, window_steps, steps);
    let end = steps - end_first;
    for g in 0..groups {
        let mut finite = [true; LANES];
        for zi in &states[g * span + end * n..g * span + (end + 1) * n] {
            for l in 0..LANES {
                finite[l] &= zi[l].is_finite();
            }
        }
        out.finite[g] = finite;
    }
    let at = peak_steps(t, window_steps, &window_start, wind, wind_len, &peak[..groups * p]);
    for g in 0..groups {
        let peaks = &mut out.peaks[g * peaks_len..(g + 1) * peaks_len];
        for (j, pk) in peak[g * p..(g + 1) * p].iter().enumerate() {
            for l in 0..LANES {
                let slot = peak_slot(g, l, p, j);
                let (max_step, min_step) = (at[slot] as f64, at[slot + 1] as f64);
                for (q, v) in [pk[0][l], max_step, pk[2][l], min_step].into_iter().enumerate() {
                    peaks[(j * 4 + q) * LANES + l] = v;
                }
            }
        }
    }
}

/// One lane group's window: `len` output steps from `first`, their states
/// (`[(k − first) · n + i]`) and winds (`[((k − first) · m + input) · LANES + lane]`);
/// whether it is the first group's, which asks for the next window's output coefficients.
struct Walk<'a> {
    first: usize,
    len: usize,
    n: usize,
    m: usize,
    states: &'a [Lanes],
    wind: &'a [f64],
    component_span: usize,
    fetch_ahead: bool,
}

/// Where one lane group's extremes over a window go, as each output's are found: its
/// window extremes (for the outputs with envelopes) and its running peaks. Taken from the
/// registers of the walk that found them, they pass through no array of every output's
/// extremes (on W2 the loop over such an array, writing the window extremes and peaks,
/// had 13 % of the kernel's samples; recorded so, 6 %).
struct Sink<'a> {
    window: usize,
    envelopes: usize,
    envelope_slot: &'a [Option<usize>],
    /// The group's window extremes (see [`Propagator::run_lanes`]).
    windows: &'a mut [f64],
    /// The group's running peaks per output: max, its window, min, its window.
    peak: &'a mut [[Lanes; 4]],
}

impl Sink<'_> {
    /// Output j's extremes over the window for lanes `l0..l0 + w` (of `max`, `min`).
    #[inline(always)]
    fn record(&mut self, j: usize, l0: usize, w: usize, max: &Lanes, min: &Lanes) {
        let lanes = l0..l0 + w;
        if let Some(e) = self.envelope_slot[j] {
            let at = (self.window * self.envelopes + e) * 2 * LANES;
            self.windows[at + l0..at + l0 + w].copy_from_slice(&max[lanes.clone()]);
            self.windows[at + LANES + l0..at + LANES + l0 + w].copy_from_slice(&min[lanes.clone()]);
        }
        // A later window with an equal extreme does not replace the first.
        let (pk, wf) = (&mut self.peak[j], self.window as f64);
        for l in lanes {
            let up = max[l] > pk[0][l];
            pk[0][l] = if up { max[l] } else { pk[0][l] };
            pk[1][l] = if up { wf } else { pk[1][l] };
            let down = min[l] < pk[2][l];
            pk[2][l] = if down { min[l] } else { pk[2][l] };
            pk[3][l] = if down { wf } else { pk[3][l] };
        }
    }
}

/// The extremes of every output over one window, into `sink`: the tasks of linear
/// outputs walked one after the other (their components of resultants kept per step),
/// then the outputs read as they are, then the resultants from their kept components.
#[inline(always)]
fn window_extremes<S: Simd, DC: Dim, DQ: Dim, const NV: usize>(
    s: S,
    dc: DC,
    dq: DQ,
    t: &Propagator,
    walk: &Walk,
    components: &mut [Lanes],
    sink: &mut Sink,
) {
    let (n, m, len) = (walk.n, walk.m, walk.len);
    for task in &t.rows.tasks {
        let coefs = &t.rows.coefs[task.at + walk.first * task.per_time()..][..len * task.per_time()];
        if walk.fetch_ahead {
            // The task's rows for the next window follow these; asked for now, they
            // arrive in the second-level cache while this window is walked. A task's rows
            // for a window are a few kilobytes of their own (7.2 kB for W2's bending
            // moments), read from memory by a worker's first group and from cache by the
            // others, and the rows of one task after another are too short a stream for
            // the hardware prefetcher to find in time: on W2 one group of 16 winds took
            // 20.5-21.9 ms waiting for them, 14.1-16.5 ms with each task's rows asked for
            // a window ahead.
            let next = (walk.first + len).min(t.times());
            let until = (next + len).min(t.times());
            prefetch(&t.rows.coefs[task.at + next * task.per_time()..task.at + until * task.per_time()], Hint::L2);
        }
        match task.outputs.len() {
            1 => task_extremes::<_, _, _, 1, NV>(s, dc, dq, t, task, coefs, walk, components, sink),
            2 => task_extremes::<_, _, _, 2, NV>(s, dc, dq, t, task, coefs, walk, components, sink),
            3 => task_extremes::<_, _, _, 3, NV>(s, dc, dq, t, task, coefs, walk, components, sink),
            _ => task_extremes::<_, _, _, TASK_OUTPUTS, NV>(s, dc, dq, t, task, coefs, walk, components, sink),
        }
    }
    for (j, form) in t.forms.iter().enumerate() {
        let (max, min) = match *form {
            _ if t.rows.place.get(j).is_some_and(Option::is_some) => continue,
            OutputForm::State(i) => extremes_of(walk.states.chunks_exact(n).take(len).map(|z| z[i].map(|v| 0.0 + v))),
            OutputForm::Wind(q) => extremes_of(
                walk.wind.chunks_exact(m * LANES).take(len).map(|wk| lanes(&wk[q * LANES..]).map(|v| 0.0 + v)),
            ),
            OutputForm::Resultant(a, b) => {
                let slot = |c: usize| t.component_slot[c].expect("a resultant's component is kept") * walk.component_span;
                let (ua, ub) = (&components[slot(a)..][..len], &components[slot(b)..][..len]);
                resultant_extremes(ua, ub)
            }
            OutputForm::Combination => unreachable!("every combination is in a task"),
        };
        sink.record(j, 0, LANES, &max, &min);
    }
}

/// The extremes over a window of the `B` outputs of a task, walked together: at each step
/// the states and winds the task reads are loaded once for all of them, each formed as
/// `offset + Σ C z + Σ D w` in that order (as [`Propagator::output_one`] adds). The lanes
/// are walked `NV` vectors at a time, so that the sums and their running extremes stay in
/// the vector registers. The values of outputs that are components of resultants are kept
/// in `components`. A step's rows are cut into each output's columns and inputs before
/// the loops over them, which then index nothing they have not bounded.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn task_extremes<S: Simd, DC: Dim, DQ: Dim, const B: usize, const NV: usize>(
    s: S,
    dc: DC,
    dq: DQ,
    t: &Propagator,
    task: &OutputTask,
    coefs: &[f64],
    walk: &Walk,
    components: &mut [Lanes],
    sink: &mut Sink,
) {
    let (c, q) = (dc.len(task.cols.len()), dq.len(task.inputs.len()));
    let row_len = c + q + 1;
    let (cols, inputs) = (&task.cols[..c], &task.inputs[..q]);
    let outputs = &task.outputs[..B];
    let slots: [Option<usize>; B] = each(None, |r| t.component_slot[outputs[r]]);
    let w = NV * S::LANES;
    for l0 in (0..LANES).step_by(w) {
        let mut max = [[s.splat(f64::NEG_INFINITY); NV]; B];
        let mut min = [[s.splat(f64::INFINITY); NV]; B];
        let steps = walk.states.chunks_exact(walk.n).zip(walk.wind.chunks_exact(walk.m * LANES));
        for (i, ((z, wk), rows)) in steps.zip(coefs.chunks_exact(B * row_len)).take(walk.len).enumerate() {
            let cz: [&[f64]; B] = each(&[][..], |r| &rows[r * row_len..][..c]);
            let dw: [&[f64]; B] = each(&[][..], |r| &rows[r * row_len + c..][..q]);
            let mut u: [[S::V; NV]; B] = each([s.splat(0.0); NV], |r| [s.splat(rows[r * row_len + c + q]); NV]);
            for (ci, &col) in cols.iter().enumerate() {
                let x: [S::V; NV] = each(s.splat(0.0), |v| s.load(&z[col][l0 + v * S::LANES..]));
                for r in 0..B {
                    let a = s.splat(cz[r][ci]);
                    for v in 0..NV {
                        u[r][v] = s.add_product(u[r][v], a, x[v]);
                    }
                }
            }
            for (qi, &input) in inputs.iter().enumerate() {
                let x: [S::V; NV] = each(s.splat(0.0), |v| s.load(&wk[input * LANES + l0 + v * S::LANES..]));
                for r in 0..B {
                    let d = s.splat(dw[r][qi]);
                    for v in 0..NV {
                        u[r][v] = s.add_product(u[r][v], d, x[v]);
                    }
                }
            }
            for r in 0..B {
                for v in 0..NV {
                    (max[r][v], min[r][v]) = (s.max(u[r][v], max[r][v]), s.min(u[r][v], min[r][v]));
                }
                if let Some(slot) = slots[r] {
                    let kept = &mut components[slot * walk.component_span + i];
                    for v in 0..NV {
                        s.store(u[r][v], &mut kept[l0 + v * S::LANES..]);
                    }
                }
            }
        }
        for (r, &j) in outputs.iter().enumerate() {
            let (mut mx, mut mn) = ([0.0; LANES], [0.0; LANES]);
            for v in 0..NV {
                s.store(max[r][v], &mut mx[l0 + v * S::LANES..]);
                s.store(min[r][v], &mut mn[l0 + v * S::LANES..]);
            }
            sink.record(j, l0, w, &mx, &mn);
        }
    }
}

/// `[f(0), …, f(N − 1)]` from a loop the compiler unrolls (`init` is overwritten). In a
/// kernel this large `std::array::from_fn` stayed a call (22 of them in the AVX2 version),
/// its arrays passed through the stack.
#[inline(always)]
fn each<T: Copy, const N: usize>(init: T, mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut a = [init; N];
    for (i, x) in a.iter_mut().enumerate() {
        *x = f(i);
    }
    a
}

/// The extremes of a window's values of an output that is a state or a wind.
#[inline(always)]
fn extremes_of(values: impl Iterator<Item = Lanes>) -> Extremes {
    let (mut max, mut min) = ([f64::NEG_INFINITY; LANES], [f64::INFINITY; LANES]);
    for u in values {
        track(&mut max, &mut min, &u);
    }
    (max, min)
}

/// The extremes over a window of the resultant `√(a² + b²)` of linear outputs a and b,
/// from their values at each step (kept by their tasks' walks, so each component is formed
/// once for its own extremes and every resultant it enters). The extremes of `a² + b²` are
/// tracked and their square roots taken at the end, which gives the extremes of the
/// resultant bit for bit ([`resultant_squared`]) at one square root per window.
#[inline(always)]
fn resultant_extremes(a: &[Lanes], b: &[Lanes]) -> Extremes {
    let (mut max, mut min) = ([f64::NEG_INFINITY; LANES], [f64::INFINITY; LANES]);
    for (ua, ub) in a.iter().zip(b) {
        let mut squared = [0.0; LANES];
        for l in 0..LANES {
            squared[l] = resultant_squared(ua[l], ub[l]);
        }
        track(&mut max, &mut min, &squared);
    }
    for l in 0..LANES {
        (max[l], min[l]) = (max[l].sqrt(), min[l].sqrt());
    }
    (max, min)
}

/// Where [`peak_steps`] puts the max step of output j of lane `l` of group g (the min
/// step follows it); a lane's slots are `2 · p` apart.
fn peak_slot(g: usize, l: usize, p: usize, j: usize) -> usize {
    ((g * LANES + l) * p + j) * 2
}

/// The running extremes of one output over a window, with value `u` added. Written as
/// selects so the lane loops stay vector code (`f64::max` would add NaN handling; a
/// response that is not finite is caught after the final time).
#[inline(always)]
fn track<const W: usize>(max: &mut [f64; W], min: &mut [f64; W], u: &[f64; W]) {
    for l in 0..W {
        max[l] = if u[l] > max[l] { u[l] } else { max[l] };
        min[l] = if u[l] < min[l] { u[l] } else { min[l] };
    }
}

/// Rows of a state block formed together (see [`next_state`]).
const STATE_TILE: usize = 4;

/// One state step for all lanes, block by block: `next = Φ_k z + Γ0_k w_k + Γ1_k w_{k+1}`
/// over each block's nonzero columns and inputs, added in [`Propagator::step_one`]'s order.
/// A block's rows are formed [`STATE_TILE`] at a time, column by column: each state loaded
/// serves all of them, and their sums are independent chains of additions side by side
/// (a row at a time, each 13-term sum on W2 was one chain of dependent additions, and its
/// loop spent more instructions on indices and bounds than on arithmetic). Tiles of 2 and
/// 4 rows measured the same on W2, of 6 rows 13 % slower.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn next_state<S: Simd, DC: Dim, DQ: Dim, const NS: usize>(
    s: S,
    dc: DC,
    dq: DQ,
    rows: &StateRows,
    k: usize,
    z: &[Lanes],
    wk: &[f64],
    wn: &[f64],
    next: &mut [Lanes],
) {
    let coefs = &rows.coefs[k * rows.per_step..(k + 1) * rows.per_step];
    for block in &rows.blocks {
        let (c, q) = (dc.len(block.cols.len()), dq.len(block.inputs.len()));
        let row_len = c + 2 * q;
        let shape = (&block.cols[..c], &block.inputs[..q], row_len);
        let block_coefs = &coefs[block.at..block.at + block.rows.len() * row_len];
        for (tile, coefs) in block.rows.chunks(STATE_TILE).zip(block_coefs.chunks(STATE_TILE * row_len)) {
            for l0 in (0..LANES).step_by(NS * S::LANES) {
                let at = (z, wk, wn, l0);
                match tile.len() {
                    1 => state_tile::<_, 1, NS>(s, shape, tile, coefs, at, next),
                    2 => state_tile::<_, 2, NS>(s, shape, tile, coefs, at, next),
                    3 => state_tile::<_, 3, NS>(s, shape, tile, coefs, at, next),
                    _ => state_tile::<_, STATE_TILE, NS>(s, shape, tile, coefs, at, next),
                }
            }
        }
    }
}

/// The R rows `tile` of a state block (`(cols, inputs, row_len)`) from their
/// coefficients `coefs`, for the `NS` vectors of lanes from `l0` of state `z` and winds
/// `wk`, `wn`.
#[inline(always)]
fn state_tile<S: Simd, const R: usize, const NS: usize>(
    s: S,
    (cols, inputs, row_len): (&[usize], &[usize], usize),
    tile: &[usize],
    coefs: &[f64],
    (z, wk, wn, l0): (&[Lanes], &[f64], &[f64], usize),
    next: &mut [Lanes],
) {
    let (c, q) = (cols.len(), inputs.len());
    let phi: [&[f64]; R] = each(&[][..], |r| &coefs[r * row_len..][..c]);
    let gamma: [&[f64]; R] = each(&[][..], |r| &coefs[r * row_len + c..][..2 * q]);
    let mut acc = [[s.splat(0.0); NS]; R];
    for (ci, &col) in cols.iter().enumerate() {
        let x: [S::V; NS] = each(s.splat(0.0), |v| s.load(&z[col][l0 + v * S::LANES..]));
        for r in 0..R {
            let a = s.splat(phi[r][ci]);
            for v in 0..NS {
                acc[r][v] = s.add_product(acc[r][v], a, x[v]);
            }
        }
    }
    for (qi, &input) in inputs.iter().enumerate() {
        let w0: [S::V; NS] = each(s.splat(0.0), |v| s.load(&wk[input * LANES + l0 + v * S::LANES..]));
        let w1: [S::V; NS] = each(s.splat(0.0), |v| s.load(&wn[input * LANES + l0 + v * S::LANES..]));
        for r in 0..R {
            let (g0, g1) = (s.splat(gamma[r][2 * qi]), s.splat(gamma[r][2 * qi + 1]));
            for v in 0..NS {
                acc[r][v] = s.add(acc[r][v], s.add(s.mul(g0, w0[v]), s.mul(g1, w1[v])));
            }
        }
    }
    for r in 0..R {
        for v in 0..NS {
            s.store(acc[r][v], &mut next[tile[r]][l0 + v * S::LANES..]);
        }
    }
}

/// The output step of every peak (`peaks[g · p + j]`: max, its window, min, its window,
/// each per lane of group g): each peak's window is re-run from its stored start state with
/// the same arithmetic as the main pass, so the peak value recurs bit for bit at its first
/// step; a window's re-run stops once all its peaks are found. The re-runs go window by
/// window over every lane, so the coefficient rows of a window, read from memory for the
/// first lane that peaks there, serve the others from cache. Returns
/// `[max_step, min_step]` at [`peak_slot`].
fn peak_steps(
    t: &Propagator,
    window_steps: usize,
    window_start: &[Vec<Lanes>],
    wind: &[f64],
    wind_len: usize,
    peaks: &[[Lanes; 4]],
) -> Vec<usize> {
    let (n, m, p) = (t.n, t.m, t.p);
    let mut steps = vec![usize::MAX; 2 * peaks.len() * LANES];
    // (window, output, value, slot in `steps`), by window and then by lane.
    let mut targets: Vec<(usize, usize, f64, usize)> = Vec::with_capacity(steps.len());
    for (gj, [max, max_window, min, min_window]) in peaks.iter().enumerate() {
        let (g, j) = (gj / p, gj % p);
        for l in 0..LANES {
            let slot = peak_slot(g, l, p, j);
            targets.extend([(max_window[l] as usize, j, max[l], slot), (min_window[l] as usize, j, min[l], slot + 1)]);
        }
    }
    targets.sort_unstable_by_key(|&(w, _, _, slot)| (w, slot));
    let mut z = vec![0.0; n];
    let mut next = vec![0.0; n];
    for group in targets.chunk_by(|a, b| a.0 == b.0 && a.3 / (2 * p) == b.3 / (2 * p)) {
        let (w, lane) = (group[0].0, group[0].3 / (2 * p));
        let (g, l) = (lane / LANES, lane % LANES);
        for i in 0..n {
            z[i] = window_start[g][w * n + i][l];
        }
        let (first, last) = window_bounds(w, window_steps, t.grid.steps);
        let wind = &wind[g * wind_len..(g + 1) * wind_len];
        let lane = |k: usize, q: usize| wind[(k * m + q) * LANES + l];
        let mut left = group.len();
        for k in first..=last {
            for &(_, j, value, slot) in group {
                // Keep the first step that reaches the peak.
                if steps[slot] == usize::MAX && t.output_one(k, j, &z, |q| lane(k, q)) == value {
                    steps[slot] = k;
                    left -= 1;
                }
            }
            if left == 0 || k == t.grid.steps {
                break;
            }
            t.step_one(k, &z, |q| lane(k, q), |q| lane(k + 1, q), &mut next);
            std::mem::swap(&mut z, &mut next);
        }
    }
    // A lane whose response is not finite has no peak to find; its step is 0.
    steps.iter().map(|&k| if k == usize::MAX { 0 } else { k }).collect()
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::config::{ConfigSource, Setup};

    /// Peaks, window extremes and finiteness of every group of `config`'s propagator on
    /// made-up winds, through `unit` with `NV` and `NS` vectors of lanes, as bits.
    fn run_with<S: Simd, const NV: usize, const NS: usize>(setup: &Setup, prop: &Propagator, unit: S) -> Vec<u64> {
        let envelopes = &setup.run.envelope_outputs;
        let mut slot = vec![None; prop.p];
        for (e, &j) in envelopes.iter().enumerate() {
            slot[j] = Some(e);
        }
        let steps = setup.run.envelope_steps;
        let mut buf = LaneBuffers::new(prop, envelopes.len(), steps);
        let mut windows = vec![0.0; GROUPS * buf.windows_len()];
        for (i, w) in buf.winds_mut().iter_mut().enumerate() {
            *w = 10.0 * ((i / LANES) as f64 * 0.01 + (i % LANES) as f64).sin();
        }
        let lens = [buf.wind_len, buf.peaks_len, buf.windows_len];
        let out = Out { peaks: &mut buf.peaks, windows: &mut windows, finite: &mut buf.finite };
        let args = (prop, &slot[..], envelopes.len(), steps, GROUPS, lens, buf.wind.values(), out);
        match prop.uniform_structure() {
            Some((3, 1)) => kernel::<_, _, _, NV, NS>(unit, Fixed::<3>, Fixed::<1>, args),
            _ => kernel::<_, _, _, NV, NS>(unit, Runtime, Runtime, args),
        }
        let finite = buf.finite.iter().flatten().map(|&f| f as u64);
        buf.peaks.iter().chain(&windows).map(|v| v.to_bits()).chain(finite).collect()
    }

    /// Every vector unit the processor has, at each width the dispatch uses, gives the
    /// portable kernel's bits on the rigid body (W1) and the flexible two-plane vehicle
    /// (W2), whose outputs the integration tests compare with the single-wind path.
    #[test]
    fn every_vector_unit_gives_the_portable_bits() {
        for name in ["w1", "w2"] {
            let config = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/{name}.toml"));
            let setup = Setup::load(ConfigSource::File(config)).expect("the benchmark configs load");
            let prop = setup.propagator(setup.method).expect("builds");
            let portable = run_with::<_, 2, 2>(&setup, &prop, Portable);
            #[cfg(target_arch = "x86_64")]
            {
                if let Some(unit) = Avx512::detect() {
                    assert!(run_with::<_, 2, 2>(&setup, &prop, unit) == portable, "{name}: AVX-512");
                }
                if let Some(unit) = Avx2::detect() {
                    assert!(run_with::<_, 2, 2>(&setup, &prop, unit) == portable, "{name}: AVX2");
                    assert!(run_with::<_, 4, 2>(&setup, &prop, unit) == portable, "{name}: AVX2, 16 lanes");
                }
            }
        }
    }
}
