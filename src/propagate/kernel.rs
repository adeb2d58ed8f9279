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
pub const LANES: usize = 8;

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
    pub fn run_lanes(&self, envelope_slot: &[Option<usize>], envelopes: usize, window_steps: usize, buf: &mut LaneBuffers) {
        let tables = Tables {
            n: self.n,
            m: self.m,
            p: self.p,
            steps: self.grid.steps,
            z0: &self.z0,
            phi: &self.phi,
            gamma0: &self.gamma0,
            gamma1: &self.gamma1,
            c: &self.c,
            d: &self.d,
            offset: &self.offset,
        };
        buf.finite = propagate_lanes(&tables, envelope_slot, envelopes, window_steps, &buf.wind, &mut buf.peaks, &mut buf.windows);
    }
}

/// The propagator's flat tables, borrowed (a multiversioned function cannot take `self`).
struct Tables<'a> {
    n: usize,
    m: usize,
    p: usize,
    steps: usize,
    z0: &'a [f64],
    phi: &'a [f64],
    gamma0: &'a [f64],
    gamma1: &'a [f64],
    c: &'a [f64],
    d: &'a [f64],
    offset: &'a [f64],
}

type Lanes = [f64; LANES];

#[multiversion(targets("x86_64+avx512f+avx512vl", "x86_64+avx2+avx"))]
fn propagate_lanes(
    t: &Tables,
    envelope_slot: &[Option<usize>],
    envelopes: usize,
    window_steps: usize,
    wind: &[f64],
    peaks: &mut [f64],
    windows: &mut [f64],
) -> [bool; LANES] {
    let (n, m, p) = (t.n, t.m, t.p);
    let mut z: Vec<Lanes> = t.z0.iter().map(|&v| [v; LANES]).collect();
    let mut next: Vec<Lanes> = vec![[0.0; LANES]; n];
    let mut peak_max: Vec<Lanes> = vec![[f64::NEG_INFINITY; LANES]; p];
    let mut peak_max_k: Vec<Lanes> = vec![[0.0; LANES]; p];
    let mut peak_min: Vec<Lanes> = vec![[f64::INFINITY; LANES]; p];
    let mut peak_min_k: Vec<Lanes> = vec![[0.0; LANES]; p];
    let mut win_max: Vec<Lanes> = vec![[f64::NEG_INFINITY; LANES]; envelopes];
    let mut win_min: Vec<Lanes> = vec![[f64::INFINITY; LANES]; envelopes];
    let lanes = |s: &[f64]| -> Lanes { s[..LANES].try_into().expect("LANES values") };
    let mut window = 0usize;
    for k in 0..=t.steps {
        let wk = &wind[k * m * LANES..(k + 1) * m * LANES];
        let c = &t.c[k * p * n..(k + 1) * p * n];
        let d = &t.d[k * p * m..(k + 1) * p * m];
        let kf = k as f64;
        for j in 0..p {
            let mut u = [t.offset[k * p + j]; LANES];
            for i in 0..n {
                let cji = c[j * n + i];
                for l in 0..LANES {
                    u[l] += cji * z[i][l];
                }
            }
            for i in 0..m {
                let dji = d[j * m + i];
                let wi = lanes(&wk[i * LANES..]);
                for l in 0..LANES {
                    u[l] += dji * wi[l];
                }
            }
            let (pmax, pmax_k, pmin, pmin_k) = (&mut peak_max[j], &mut peak_max_k[j], &mut peak_min[j], &mut peak_min_k[j]);
            for l in 0..LANES {
                let up = u[l] > pmax[l];
                pmax[l] = if up { u[l] } else { pmax[l] };
                pmax_k[l] = if up { kf } else { pmax_k[l] };
                let down = u[l] < pmin[l];
                pmin[l] = if down { u[l] } else { pmin[l] };
                pmin_k[l] = if down { kf } else { pmin_k[l] };
            }
            if let Some(e) = envelope_slot[j] {
                let (wmax, wmin) = (&mut win_max[e], &mut win_min[e]);
                for l in 0..LANES {
                    wmax[l] = wmax[l].max(u[l]);
                    wmin[l] = wmin[l].min(u[l]);
                }
            }
        }
        // A window closes after its last step; the final time joins the last window.
        let closes = k == t.steps || ((k + 1) % window_steps == 0 && k + 1 < t.steps);
        if closes && envelopes > 0 {
            for e in 0..envelopes {
                let at = ((window * envelopes + e) * 2) * LANES;
                windows[at..at + LANES].copy_from_slice(&win_max[e]);
                windows[at + LANES..at + 2 * LANES].copy_from_slice(&win_min[e]);
                win_max[e] = [f64::NEG_INFINITY; LANES];
                win_min[e] = [f64::INFINITY; LANES];
            }
            window += 1;
        }
        if k == t.steps {
            break;
        }
        let wn = &wind[(k + 1) * m * LANES..(k + 2) * m * LANES];
        let phi = &t.phi[k * n * n..(k + 1) * n * n];
        let g0 = &t.gamma0[k * n * m..(k + 1) * n * m];
        let g1 = &t.gamma1[k * n * m..(k + 1) * n * m];
        for i in 0..n {
            let mut acc = [0.0; LANES];
            for q in 0..n {
                let a = phi[i * n + q];
                for l in 0..LANES {
                    acc[l] += a * z[q][l];
                }
            }
            for q in 0..m {
                let (a0, a1) = (g0[i * m + q], g1[i * m + q]);
                let (w0, w1) = (lanes(&wk[q * LANES..]), lanes(&wn[q * LANES..]));
                for l in 0..LANES {
                    acc[l] += a0 * w0[l] + a1 * w1[l];
                }
            }
            next[i] = acc;
        }
        std::mem::swap(&mut z, &mut next);
    }
    for j in 0..p {
        for (q, src) in [&peak_max[j], &peak_max_k[j], &peak_min[j], &peak_min_k[j]].into_iter().enumerate() {
            peaks[(j * 4 + q) * LANES..(j * 4 + q + 1) * LANES].copy_from_slice(src);
        }
    }
    let mut finite = [true; LANES];
    for zi in &z {
        for l in 0..LANES {
            finite[l] &= zi[l].is_finite();
        }
    }
    finite
}
