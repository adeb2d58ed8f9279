//! The per-wind hot loop, run on `LANES` winds at once.
//!
//! Winds are laid out structure-of-arrays (`[time][input][lane]`), so every matrix entry
//! loaded for a step serves all lanes and the lane loops compile to vector instructions.
//! The function is compiled for AVX-512, AVX2 and baseline x86-64 and the best one is
//! chosen at run time ([`multiversion`]), so one binary runs on any x86-64 node and uses
//! the wide vectors where they exist. No fused multiply-add is used (Rust does not
//! contract `a * b + c`), so every variant gives the same bits.
//!
//! Time is walked window by window (the envelope windows): first the states of the
//! window's steps, then each output over the window with its running extremes in
//! registers, so the per-step work stores nothing but states; the few dozen states and
//! coefficient rows of a window stay in the first-level cache between the two passes.
//! Both passes give the processor independent work side by side: the lane groups' state
//! steps are interleaved (each step waits on the one before it), and neighbouring outputs
//! are walked in pairs (each output's sum is a chain of dependent additions); the README's
//! Speed section has what that measured. A derived output (a resultant) forms its two
//! components at each step of its walk and tracks the extremes of the sum of their
//! squares, whose square roots are the resultant's extremes.

use multiversion::multiversion;

use super::{OutputForm, Propagator};
use crate::vehicle::resultant_squared;

/// Winds propagated together.
pub const LANES: usize = 16;

/// What the kernel reports per output: peaks over the window with the output step of each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Largest value.
    pub max: f64,
    /// Output step of the largest value (first one on ties).
    pub max_step: usize,
    /// Smallest value.
    pub min: f64,
    /// Output step of the smallest value (first one on ties).
    pub min_step: usize,
}

/// Lane groups run together, window by window: the coefficients of a window, read from
/// memory for the first group, serve the others from cache (the coefficients of a whole
/// flight are megabytes, and read once per window for all groups instead of once per group).
pub const GROUPS: usize = 4;

/// Reusable buffers of one worker thread for up to [`GROUPS`] groups of `LANES` winds.
#[derive(Debug, Clone)]
pub struct LaneBuffers {
    /// Winds; group g's are `[(k · m + input) · LANES + lane]` from `g · wind_len`.
    pub wind: Vec<f64>,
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
            wind: vec![0.0; GROUPS * wind_len],
            peaks: vec![0.0; GROUPS * peaks_len],
            finite: [[true; LANES]; GROUPS],
            wind_len,
            peaks_len,
            windows_len,
        }
    }

    /// The winds of group `g`.
    pub fn wind_mut(&mut self, g: usize) -> &mut [f64] {
        &mut self.wind[g * self.wind_len..(g + 1) * self.wind_len]
    }

    /// Values of the window extremes of one group (see [`Propagator::run_lanes`]).
    pub fn windows_len(&self) -> usize {
        self.windows_len
    }

    /// Peak of `output` for `lane` of group `g`.
    pub fn peak(&self, g: usize, output: usize, lane: usize) -> Peak {
        let at = |q: usize| self.peaks[g * self.peaks_len + (output * 4 + q) * LANES + lane];
        Peak { max: at(0), max_step: at(1) as usize, min: at(2), min_step: at(3) as usize }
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
        propagate_lanes(self, envelope_slot, envelopes, window_steps, groups, lens, &buf.wind, out);
    }
}

/// Where the kernel writes.
struct Out<'a> {
    peaks: &'a mut [f64],
    windows: &'a mut [f64],
    finite: &'a mut [[bool; LANES]; GROUPS],
}

type Lanes = [f64; LANES];

/// The first [`LANES`] values of `s`: one vector of the structure-of-arrays layout.
#[inline(always)]
fn lanes(s: &[f64]) -> Lanes {
    s[..LANES].try_into().expect("LANES values")
}

/// The running maximum and minimum of an output over a window, per lane.
type Extremes = (Lanes, Lanes);

/// A matrix dimension: known when the kernel is compiled (small loops unroll and stay in
/// registers) or read at run time.
trait Dim: Copy {
    fn get(self) -> usize;
}

/// A dimension fixed at compile time.
#[derive(Clone, Copy)]
struct Fixed<const N: usize>;
impl<const N: usize> Dim for Fixed<N> {
    #[inline(always)]
    fn get(self) -> usize {
        N
    }
}

/// A dimension read at run time.
#[derive(Clone, Copy)]
struct Runtime(usize);
impl Dim for Runtime {
    #[inline(always)]
    fn get(self) -> usize {
        self.0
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
    // The rigid-body pitch plane (3 states, 1 wind) gets its own unrolled copy.
    match (t.n, t.m) {
        (3, 1) => kernel(Fixed::<3>, Fixed::<1>, t, envelope_slot, envelopes, window_steps, groups, lens, wind, out),
        (n, m) => kernel(Runtime(n), Runtime(m), t, envelope_slot, envelopes, window_steps, groups, lens, wind, out),
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn kernel<DN: Dim, DM: Dim>(
    dn: DN,
    dm: DM,
    t: &Propagator,
    envelope_slot: &[Option<usize>],
    envelopes: usize,
    window_steps: usize,
    groups: usize,
    [wind_len, peaks_len, windows_len]: [usize; 3],
    wind: &[f64],
    out: Out,
) {
    let (n, m, p) = (dn.get(), dm.get(), t.p);
    let steps = t.grid.steps;
    let window_total = window_count(steps, window_steps);
    // Per group: the states of the current window's steps (`[(k − first) · n + i]`), the
    // state at the start of every window (to find the step of each peak afterwards), and
    // the running peaks of every output with the window of each (as f64, like the lanes).
    let span = (window_steps + 2) * n;
    let mut states: Vec<Lanes> = vec![[0.0; LANES]; groups * span];
    for g in 0..groups {
        states[g * span..g * span + n].iter_mut().zip(&t.z0).for_each(|(s, &v)| *s = [v; LANES]);
    }
    let mut window_start: Vec<Vec<Lanes>> = vec![Vec::with_capacity(window_total * n); groups];
    let mut peak = vec![[[0.0; LANES]; 4]; groups * p];
    for pk in &mut peak {
        (pk[0], pk[2]) = ([f64::NEG_INFINITY; LANES], [f64::INFINITY; LANES]);
    }
    for window in 0..window_total {
        // A window holds `window_steps` output steps; the last one also the final time.
        let (first, last) = window_bounds(window, window_steps, steps);
        let len = last - first + 1;
        // The window's states first (and the next window's first state), every group's
        // step k before step k + 1 (the groups' chains of dependent steps interleave), then
        // each output over the window with its extremes in registers.
        for g in 0..groups {
            window_start[g].extend_from_slice(&states[g * span..g * span + n]);
        }
        for k in first..(last + 1).min(steps) {
            let i = k - first;
            for g in 0..groups {
                let wind = &wind[g * wind_len..(g + 1) * wind_len];
                let (now, next) = states[g * span + i * n..g * span + (i + 2) * n].split_at_mut(n);
                next_state(dn, dm, t, k, now, &wind[k * m * LANES..], &wind[(k + 1) * m * LANES..], next);
            }
        }
        for g in 0..groups {
            let wind = &wind[g * wind_len..(g + 1) * wind_len];
            let states = &mut states[g * span..(g + 1) * span];
            // The outputs over the window: neighbouring combinations two at a time (their
            // two independent chains of additions overlap, and the states and winds loaded
            // for a step serve both), the others alone.
            let ws = &wind[first * m * LANES..];
            let mut j = 0;
            while j < p {
                let pair = matches!(t.forms.get(j..j + 2), Some([OutputForm::Combination, OutputForm::Combination]));
                let (count, extremes) = if pair {
                    (2, combinations(dn, dm, t, [j, j + 1], first, len, states, ws))
                } else {
                    let one = match t.forms[j] {
                        OutputForm::State(i) => {
                            extremes_of(states.chunks_exact(n).take(len).map(|z| z[i].map(|v| 0.0 + v)))
                        }
                        OutputForm::Wind(q) => extremes_of(
                            ws.chunks_exact(m * LANES).take(len).map(|wk| lanes(&wk[q * LANES..]).map(|v| 0.0 + v)),
                        ),
                        OutputForm::Combination => combinations(dn, dm, t, [j], first, len, states, ws)[0],
                        OutputForm::Resultant(a, b) => resultant_extremes(dn, dm, t, [a, b], first, len, states, ws),
                    };
                    (1, [one; 2])
                };
                for (jj, (max, min)) in (j..j + count).zip(extremes) {
                    if let Some(e) = envelope_slot[jj] {
                        let at = g * windows_len + ((window * envelopes + e) * 2) * LANES;
                        out.windows[at..at + LANES].copy_from_slice(&max);
                        out.windows[at + LANES..at + 2 * LANES].copy_from_slice(&min);
                    }
                    // A later window with an equal extreme does not replace the first.
                    let (pk, wf) = (&mut peak[g * p + jj], window as f64);
                    for l in 0..LANES {
                        let up = max[l] > pk[0][l];
                        pk[0][l] = if up { max[l] } else { pk[0][l] };
                        pk[1][l] = if up { wf } else { pk[1][l] };
                        let down = min[l] < pk[2][l];
                        pk[2][l] = if down { min[l] } else { pk[2][l] };
                        pk[3][l] = if down { wf } else { pk[3][l] };
                    }
                }
                j += count;
            }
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

/// The extremes of a window's values of an output that is a state or a wind.
#[inline(always)]
fn extremes_of(values: impl Iterator<Item = Lanes>) -> Extremes {
    let (mut max, mut min) = ([f64::NEG_INFINITY; LANES], [f64::INFINITY; LANES]);
    for u in values {
        track(&mut max, &mut min, &u);
    }
    (max, min)
}

/// The extremes over a window of `len` steps from `first` of the combination outputs `js`,
/// walked together so each step's states and winds are loaded once for all of them.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn combinations<DN: Dim, DM: Dim, const R: usize>(
    dn: DN,
    dm: DM,
    t: &Propagator,
    js: [usize; R],
    first: usize,
    len: usize,
    states: &[Lanes],
    wind: &[f64],
) -> [Extremes; R] {
    let (n, m) = (dn.get(), dm.get());
    let row_len = n + m + 1;
    let mut ext = [([f64::NEG_INFINITY; LANES], [f64::INFINITY; LANES]); R];
    let rows = window_rows(t, js, first, len);
    for (k, (z, wk)) in states.chunks_exact(n).zip(wind.chunks_exact(m * LANES)).take(len).enumerate() {
        for r in 0..R {
            let (max, min) = &mut ext[r];
            track(max, min, &combination(dn, dm, &rows[r][k * row_len..], z, wk));
        }
    }
    ext
}

/// The extremes over a window of the resultant `√(a² + b²)` of linear outputs a and b.
/// Both components are formed at each step, while their rows are in cache, as
/// combinations whatever their own form (the same bits as a state or wind read alone).
/// The extremes of `a² + b²` are tracked and their square roots taken at the end, which
/// gives the extremes of the resultant bit for bit ([`resultant_squared`]) at one square
/// root per window. No closure in the step loop: a closure is compiled on its own,
/// without the kernel's vector instructions (measured: twice the kernel's time).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn resultant_extremes<DN: Dim, DM: Dim>(
    dn: DN,
    dm: DM,
    t: &Propagator,
    components: [usize; 2],
    first: usize,
    len: usize,
    states: &[Lanes],
    wind: &[f64],
) -> Extremes {
    let (n, m) = (dn.get(), dm.get());
    let row_len = n + m + 1;
    let (mut max, mut min) = ([f64::NEG_INFINITY; LANES], [f64::INFINITY; LANES]);
    let [ra, rb] = window_rows(t, components, first, len);
    for (k, (z, wk)) in states.chunks_exact(n).zip(wind.chunks_exact(m * LANES)).take(len).enumerate() {
        let ua = combination(dn, dm, &ra[k * row_len..], z, wk);
        let ub = combination(dn, dm, &rb[k * row_len..], z, wk);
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

/// The rows of the linear outputs `js` over a window of `len` steps from `first`.
#[inline(always)]
fn window_rows<const R: usize>(t: &Propagator, js: [usize; R], first: usize, len: usize) -> [&[f64]; R] {
    let row_len = t.output_row_len();
    js.map(|j| &t.outputs[t.output_row(first, j)..t.output_row(first, j) + len * row_len])
}

/// One linear output at one step for all lanes from its row `[C (n), D (m), offset]`:
/// `offset + Σ C z + Σ D w`, added in that order (as [`Propagator::output_one`] adds).
#[inline(always)]
fn combination<DN: Dim, DM: Dim>(dn: DN, dm: DM, row: &[f64], z: &[Lanes], wk: &[f64]) -> Lanes {
    let (n, m) = (dn.get(), dm.get());
    let (cj, dj) = (&row[..n], &row[n..n + m]);
    let mut u = [row[n + m]; LANES];
    for (&cji, zi) in cj.iter().zip(z) {
        for l in 0..LANES {
            u[l] += cji * zi[l];
        }
    }
    for (&djq, wq) in dj.iter().zip(wk.chunks_exact(LANES)) {
        let wq = lanes(wq);
        for l in 0..LANES {
            u[l] += djq * wq[l];
        }
    }
    u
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
fn track(max: &mut Lanes, min: &mut Lanes, u: &Lanes) {
    for l in 0..LANES {
        max[l] = if u[l] > max[l] { u[l] } else { max[l] };
        min[l] = if u[l] < min[l] { u[l] } else { min[l] };
    }
}

/// One state step for all lanes: `next = Φ_k z + Γ0_k w_k + Γ1_k w_{k+1}`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn next_state<DN: Dim, DM: Dim>(
    dn: DN,
    dm: DM,
    t: &Propagator,
    k: usize,
    z: &[Lanes],
    wk: &[f64],
    wn: &[f64],
    next: &mut [Lanes],
) {
    let (n, m) = (dn.get(), dm.get());
    let zs = &z[..n];
    let phi = t.phi[k * n * n..(k + 1) * n * n].chunks_exact(n);
    let g0 = t.gamma0[k * n * m..(k + 1) * n * m].chunks_exact(m);
    let g1 = t.gamma1[k * n * m..(k + 1) * n * m].chunks_exact(m);
    for ((out, (phi_i, g0_i)), g1_i) in next[..n].iter_mut().zip(phi.zip(g0)).zip(g1) {
        let mut acc = [0.0; LANES];
        for (&a, zq) in phi_i[..n].iter().zip(zs) {
            for l in 0..LANES {
                acc[l] += a * zq[l];
            }
        }
        for q in 0..m {
            let (a0, a1) = (g0_i[q], g1_i[q]);
            let (w0, w1) = (lanes(&wk[q * LANES..]), lanes(&wn[q * LANES..]));
            for l in 0..LANES {
                acc[l] += a0 * w0[l] + a1 * w1[l];
            }
        }
        *out = acc;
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
