//! The per-wind hot loop, run on `LANES` winds at once.
//!
//! Winds are laid out structure-of-arrays (`[time][input][lane]`), so every matrix entry
//! loaded for a step serves all lanes and the lane loops compile to vector instructions.
//! The function is compiled for AVX-512, AVX2 and baseline x86-64 and the best one is
//! chosen at run time ([`multiversion`]), so one binary runs on any x86-64 node and uses
//! the wide vectors where they exist. No fused multiply-add is used (Rust does not
//! contract `a * b + c`), so every variant gives the same bits.

use multiversion::multiversion;

use super::Propagator;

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

/// Reusable buffers of one worker thread for a group of `LANES` winds.
#[derive(Debug, Clone)]
pub struct LaneBuffers {
    /// Winds, `[(k · m + input) · LANES + lane]`.
    pub wind: Vec<f64>,
    /// Peaks, `[(output · 4 + {max, max_step, min, min_step}) · LANES + lane]`.
    pub peaks: Vec<f64>,
    /// Window extremes of the envelope outputs, `[((window · E + e) · 2 + {max, min}) · LANES + lane]`.
    pub windows: Vec<f64>,
    /// Whether each lane's state stayed finite.
    pub finite: [bool; LANES],
}

/// Output windows of `window_steps` output steps; the last one also holds the final time.
pub fn window_count(steps: usize, window_steps: usize) -> usize {
    steps.div_ceil(window_steps).max(1)
}

impl LaneBuffers {
    /// Buffers for `prop` with `envelope_outputs` envelopes on windows of `window_steps`.
    pub fn new(prop: &Propagator, envelope_outputs: usize, window_steps: usize) -> LaneBuffers {
        let windows = window_count(prop.grid.steps, window_steps);
        LaneBuffers {
            wind: vec![0.0; prop.times() * prop.m * LANES],
            peaks: vec![0.0; prop.p * 4 * LANES],
            windows: vec![0.0; windows * envelope_outputs * 2 * LANES],
            finite: [true; LANES],
        }
    }

    /// Peak of `output` for `lane`.
    pub fn peak(&self, output: usize, lane: usize) -> Peak {
        let at = |q: usize| self.peaks[(output * 4 + q) * LANES + lane];
        Peak { max: at(0), max_step: at(1) as usize, min: at(2), min_step: at(3) as usize }
    }
}

impl Propagator {
    /// Propagate the `LANES` winds in `buf.wind`, filling peaks, window extremes and the
    /// finiteness flags. `envelope_slot[j]` is the envelope index of output j, if any.
    pub fn run_lanes(
        &self,
        envelope_slot: &[Option<usize>],
        envelopes: usize,
        window_steps: usize,
        buf: &mut LaneBuffers,
    ) {
        buf.finite =
            propagate_lanes(self, envelope_slot, envelopes, window_steps, &buf.wind, &mut buf.peaks, &mut buf.windows);
    }
}

type Lanes = [f64; LANES];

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
fn propagate_lanes(
    t: &Propagator,
    envelope_slot: &[Option<usize>],
    envelopes: usize,
    window_steps: usize,
    wind: &[f64],
    peaks: &mut [f64],
    windows: &mut [f64],
) -> [bool; LANES] {
    // The rigid-body pitch plane (3 states, 1 wind) gets its own unrolled copy.
    match (t.n, t.m) {
        (3, 1) => kernel(Fixed::<3>, Fixed::<1>, t, envelope_slot, envelopes, window_steps, wind, peaks, windows),
        (n, m) => kernel(Runtime(n), Runtime(m), t, envelope_slot, envelopes, window_steps, wind, peaks, windows),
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
    wind: &[f64],
    peaks: &mut [f64],
    windows: &mut [f64],
) -> [bool; LANES] {
    let (n, m, p) = (dn.get(), dm.get(), t.p);
    let window_count = window_count(t.grid.steps, window_steps);
    let mut z: Vec<Lanes> = t.z0.iter().map(|&v| [v; LANES]).collect();
    let mut next: Vec<Lanes> = vec![[0.0; LANES]; n];
    // The state at the start of every window, to find the step of each peak afterwards.
    let mut window_start: Vec<Lanes> = Vec::with_capacity(window_count * n);
    // Extremes of every output inside the current window, and the running peaks with the
    // window they occurred in. Per step only max and min are updated; the window of a peak
    // is noted when a window closes.
    let mut win_max: Vec<Lanes> = vec![[f64::NEG_INFINITY; LANES]; p];
    let mut win_min: Vec<Lanes> = vec![[f64::INFINITY; LANES]; p];
    let mut peak_max: Vec<Lanes> = vec![[f64::NEG_INFINITY; LANES]; p];
    let mut peak_min: Vec<Lanes> = vec![[f64::INFINITY; LANES]; p];
    let mut peak_max_w: Vec<Lanes> = vec![[0.0; LANES]; p];
    let mut peak_min_w: Vec<Lanes> = vec![[0.0; LANES]; p];
    let lanes = |s: &[f64]| -> Lanes { s[..LANES].try_into().expect("LANES values") };
    let mut window = 0usize;
    window_start.extend_from_slice(&z);
    for k in 0..=t.grid.steps {
        let wk = &wind[k * m * LANES..(k + 1) * m * LANES];
        let zs = &z[..n];
        let rows = t.c[k * p * n..(k + 1) * p * n].chunks_exact(n);
        let feeds = t.d[k * p * m..(k + 1) * p * m].chunks_exact(m);
        let offsets = &t.offset[k * p..(k + 1) * p];
        for (j, ((cj, dj), &off)) in rows.zip(feeds).zip(offsets).enumerate() {
            let mut u = [off; LANES];
            for (&cji, zi) in cj[..n].iter().zip(zs) {
                for l in 0..LANES {
                    u[l] += cji * zi[l];
                }
            }
            for (i, &dji) in dj[..m].iter().enumerate() {
                let wi = lanes(&wk[i * LANES..]);
                for l in 0..LANES {
                    u[l] += dji * wi[l];
                }
            }
            // Copies in and out keep the lane loops free of aliasing, so they stay vector
            // selects (written as comparisons: `f64::max` would add NaN handling).
            let (mut wmax, mut wmin) = (win_max[j], win_min[j]);
            for l in 0..LANES {
                wmax[l] = if u[l] > wmax[l] { u[l] } else { wmax[l] };
                wmin[l] = if u[l] < wmin[l] { u[l] } else { wmin[l] };
            }
            (win_max[j], win_min[j]) = (wmax, wmin);
        }
        // A window closes after its last step; the final time joins the last window.
        let closes = k == t.grid.steps || ((k + 1) % window_steps == 0 && k + 1 < t.grid.steps);
        if closes {
            let wf = window as f64;
            for j in 0..p {
                let (wmax, wmin) = (win_max[j], win_min[j]);
                if let Some(e) = envelope_slot[j] {
                    let at = ((window * envelopes + e) * 2) * LANES;
                    windows[at..at + LANES].copy_from_slice(&wmax);
                    windows[at + LANES..at + 2 * LANES].copy_from_slice(&wmin);
                }
                let (mut pmax, mut pmin, mut pmax_w, mut pmin_w) =
                    (peak_max[j], peak_min[j], peak_max_w[j], peak_min_w[j]);
                for l in 0..LANES {
                    let up = wmax[l] > pmax[l];
                    pmax[l] = if up { wmax[l] } else { pmax[l] };
                    pmax_w[l] = if up { wf } else { pmax_w[l] };
                    let down = wmin[l] < pmin[l];
                    pmin[l] = if down { wmin[l] } else { pmin[l] };
                    pmin_w[l] = if down { wf } else { pmin_w[l] };
                }
                (peak_max[j], peak_min[j], peak_max_w[j], peak_min_w[j]) = (pmax, pmin, pmax_w, pmin_w);
                win_max[j] = [f64::NEG_INFINITY; LANES];
                win_min[j] = [f64::INFINITY; LANES];
            }
            window += 1;
            if k < t.grid.steps {
                window_start.extend_from_slice(next_state(
                    dn,
                    dm,
                    t,
                    k,
                    &z,
                    wk,
                    &wind[(k + 1) * m * LANES..],
                    &mut next,
                ));
                std::mem::swap(&mut z, &mut next);
                continue;
            }
        }
        if k == t.grid.steps {
            break;
        }
        next_state(dn, dm, t, k, &z, wk, &wind[(k + 1) * m * LANES..], &mut next);
        std::mem::swap(&mut z, &mut next);
    }
    let mut finite = [true; LANES];
    for zi in &z {
        for l in 0..LANES {
            finite[l] &= zi[l].is_finite();
        }
    }
    for l in 0..LANES {
        let lane_peaks: Vec<[f64; 4]> =
            (0..p).map(|j| [peak_max[j][l], peak_max_w[j][l], peak_min[j][l], peak_min_w[j][l]]).collect();
        let steps = peak_steps(t, window_steps, &window_start, wind, l, &lane_peaks);
        for (j, &[max, _, min, _]) in lane_peaks.iter().enumerate() {
            for (q, v) in [max, steps[2 * j] as f64, min, steps[2 * j + 1] as f64].into_iter().enumerate() {
                peaks[(j * 4 + q) * LANES + l] = v;
            }
        }
    }
    finite
}

/// One state step for all lanes: `next = Φ_k z + Γ0_k w_k + Γ1_k w_{k+1}`; returns `next`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn next_state<'a, DN: Dim, DM: Dim>(
    dn: DN,
    dm: DM,
    t: &Propagator,
    k: usize,
    z: &[Lanes],
    wk: &[f64],
    wn: &[f64],
    next: &'a mut [Lanes],
) -> &'a [Lanes] {
    let (n, m) = (dn.get(), dm.get());
    let lanes = |s: &[f64]| -> Lanes { s[..LANES].try_into().expect("LANES values") };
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
    next
}

/// The output step of every peak of lane `l` (`peaks[j]`: max, its window, min, its
/// window): each peak's window is re-run from its stored start state with the same
/// arithmetic as the main pass, so the peak value recurs bit for bit at its first step;
/// a window's re-run stops once all its peaks are found. Returns `[max_step, min_step]`
/// per output.
fn peak_steps(
    t: &Propagator,
    window_steps: usize,
    window_start: &[Lanes],
    wind: &[f64],
    l: usize,
    peaks: &[[f64; 4]],
) -> Vec<usize> {
    let (n, m) = (t.n, t.m);
    let mut steps = vec![usize::MAX; 2 * peaks.len()];
    // (window, output, value, slot in `steps`), grouped by window.
    let mut targets: Vec<(usize, usize, f64, usize)> = peaks
        .iter()
        .enumerate()
        .flat_map(|(j, &[max, max_w, min, min_w])| {
            [(max_w as usize, j, max, 2 * j), (min_w as usize, j, min, 2 * j + 1)]
        })
        .collect();
    targets.sort_unstable_by_key(|&(w, _, _, slot)| (w, slot));
    let mut z = vec![0.0; n];
    let mut next = vec![0.0; n];
    for group in targets.chunk_by(|a, b| a.0 == b.0) {
        let w = group[0].0;
        for i in 0..n {
            z[i] = window_start[w * n + i][l];
        }
        let first = w * window_steps;
        let last = if (w + 1) * window_steps >= t.grid.steps { t.grid.steps } else { (w + 1) * window_steps - 1 };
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
