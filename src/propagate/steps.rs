//! The matrices of one output step, `Z_{k+1} = Φ Z_k + Γ0 w_k + Γ1 w_{k+1}`, and the
//! error-controlled construction that the default method (`auto`) uses.
//!
//! Forcing terms come from one augmented matrix exponential (Van Loan 1978) for a wind
//! linear over the interval (first-order hold) and B linear over it. For `auto`, each
//! output step is cut into 2^d equal sub-steps; on each, fourth-order Magnus applied to the
//! whole Van Loan generator gives one exponential holding the sub-step's `e^Ω` and its
//! forcing, both fourth order in A's variation and exact for a constant A, and the
//! sub-steps compose exactly (the wind stays linear over the step). The depth d is chosen per output step by step doubling: the step
//! on 2^d sub-steps is compared with the step on 2^{d+1}, in state units balanced so that
//! no state's unit hides its error, until the difference is within the local tolerance.
//! Everything here is wind-independent, so its cost is paid once per run.

use nalgebra::DMatrix;

use crate::vehicle::LtvModel;

/// Transition and forcing of one interval for a wind linear over it.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct StepMatrices {
    /// Φ, n×n.
    pub phi: DMatrix<f64>,
    /// Γ0 (weight of the wind at the interval's start), n×m.
    pub gamma0: DMatrix<f64>,
    /// Γ1 (weight of the wind at its end), n×m.
    pub gamma1: DMatrix<f64>,
}

impl StepMatrices {
    /// The interval of length `h` for the constant generator `g`, with B going linearly from
    /// `b0` to `b1`: the top block row of
    /// `expm([[g h, E h, 0, 0], [0, 0, I, 0], [0, 0, 0, I], [0, 0, 0, 0]])`, `E = [b0 b1]`,
    /// is `[Φ, F1 E, F2 E, F3 E]` with `F_j = h ∫_0^1 e^{g h (1−σ)} σ^{j−1}/(j−1)! dσ`. The
    /// products of the wind's and B's hats are the quadratics `(1−σ)², σ(1−σ), σ²`, so
    /// `Γ0 = (F1 − 2F2 + 2F3) b0 + (F2 − 2F3) b1` and `Γ1 = (F2 − 2F3) b0 + 2F3 b1`, exact
    /// for a constant generator. The exponential is `n + 6m` square, where the identity
    /// form `[g h, I h, …]` would be `4n`.
    pub fn van_loan(g: &DMatrix<f64>, b0: &DMatrix<f64>, b1: &DMatrix<f64>, h: f64) -> StepMatrices {
        let (n, m) = (g.nrows(), b0.ncols());
        let e = 2 * m;
        let size = n + 3 * e;
        let mut aug = DMatrix::zeros(size, size);
        aug.view_mut((0, 0), (n, n)).copy_from(&(g * h));
        aug.view_mut((0, n), (n, m)).copy_from(&(b0 * h));
        aug.view_mut((0, n + m), (n, m)).copy_from(&(b1 * h));
        for i in 0..2 * e {
            aug[(n + i, n + e + i)] = 1.0;
        }
        let x = aug.exp();
        // F_j applied to b0 (first m columns of block j) and to b1 (the next m).
        let f = |j: usize, which: usize| x.view((0, n + (j - 1) * e + which * m), (n, m)).into_owned();
        let (f1b0, f2b0, f3b0) = (f(1, 0), f(2, 0), f(3, 0));
        let (f2b1, f3b1) = (f(2, 1), f(3, 1));
        let cross_b0 = &f2b0 - &f3b0 * 2.0;
        let gamma0 = &f1b0 - &f2b0 * 2.0 + &f3b0 * 2.0 + &f2b1 - &f3b1 * 2.0;
        let gamma1 = cross_b0 + f3b1 * 2.0;
        StepMatrices { phi: x.view((0, 0), (n, n)).into_owned(), gamma0, gamma1 }
    }

    /// `self` on the first half of an interval, then `next` on the second: the wind at the
    /// midpoint is the mean of the ends (it is linear over the whole interval), so
    /// `Γ0 = Φ_b Γ0_a + (Φ_b Γ1_a + Γ0_b)/2` and `Γ1 = (Φ_b Γ1_a + Γ0_b)/2 + Γ1_b`.
    fn then(&self, next: &StepMatrices) -> StepMatrices {
        let middle = (&next.phi * &self.gamma1 + &next.gamma0) * 0.5;
        StepMatrices {
            phi: &next.phi * &self.phi,
            gamma0: &next.phi * &self.gamma0 + &middle,
            gamma1: middle + &next.gamma1,
        }
    }

    /// Whether every entry is a finite number.
    pub fn is_finite(&self) -> bool {
        [&self.phi, &self.gamma0, &self.gamma1].iter().all(|m| m.iter().all(|v| v.is_finite()))
    }
}

/// The fourth-order Magnus exponent over `[a, b]` from A at both ends and the midpoint:
/// `Ω = (δ/6)(A_a + 4 A_m + A_b) + (δ²/12)[A_b, A_a]`.
pub(super) fn magnus4(a_start: &DMatrix<f64>, a_mid: &DMatrix<f64>, a_end: &DMatrix<f64>, span: f64) -> DMatrix<f64> {
    (a_start + a_mid * 4.0 + a_end) * (span / 6.0) + (a_end * a_start - a_start * a_end) * (span * span / 12.0)
}

/// A and B at one time.
type Dynamics = (DMatrix<f64>, DMatrix<f64>);

/// A and B at the ends and midpoints of the `2^depth` equal sub-steps of `[t, t + h]`:
/// `t + i h / 2^{depth+1}`, i = 0..=2^{depth+1}. The points of the depth before are every
/// other point of these, so they are taken over instead of evaluated again.
fn sample_points(model: &LtvModel, t: f64, h: f64, depth: u32, before: Vec<Dynamics>) -> Vec<Dynamics> {
    let count = 1usize << (depth + 1);
    let mut before = before.into_iter();
    (0..=count)
        .map(|i| match if i % 2 == 0 { before.next() } else { None } {
            Some(known) => known,
            None => model.eval_dynamics(t + h * (i as f64 / count as f64)),
        })
        .collect()
}

/// An interval on the equal sub-steps whose points `samples` holds (ends and midpoints,
/// `2^{d+1} + 1` of them), each by fourth-order Magnus with `e^Ω` and its forcing from one
/// exponential: halves composed with [`StepMatrices::then`] down to single sub-steps.
fn substeps(samples: &[Dynamics], h: f64) -> StepMatrices {
    if let [(a0, b0), (am, _), (a1, b1)] = samples {
        // Fourth-order Magnus on the whole Van Loan generator `[[h A(σ), h E, …], [0, N]]`
        // (only A varies): its commutator term adds `[A1, A0] h²/12` to the top left and
        // `(A1 − A0) h/12 · h E` beside it, so the forcing is fourth order in A's variation as
        // e^Ω is, and still exact for a constant A.
        let lift = DMatrix::identity(a0.nrows(), a0.nrows()) + (a1 - a0) * (h / 12.0);
        return StepMatrices::van_loan(&(magnus4(a0, am, a1, h) / h), &(&lift * b0), &(&lift * b1), h);
    }
    let middle = (samples.len() - 1) / 2;
    substeps(&samples[..=middle], h / 2.0).then(&substeps(&samples[middle..], h / 2.0))
}

/// Deepest sub-division tried: 2^12 sub-steps per output step.
pub(super) const MAX_DEPTH: u32 = 12;

/// An output step built to the local tolerance.
#[derive(Debug, Clone)]
pub(super) struct Controlled {
    pub matrices: StepMatrices,
    /// Sub-steps used, `2^depth`.
    pub substeps: u32,
    /// The step-doubling estimate of the error of the coarser of the two last constructions
    /// (the finer one, kept, is more accurate still).
    pub estimate: f64,
}

/// Why an output step could not be built to the tolerance.
#[derive(Debug, Clone)]
pub(super) enum StepFailure {
    /// The exponential gave a non-finite entry (a coefficient too large for it).
    NotFinite,
    /// [`MAX_DEPTH`] was reached with this estimate still above the tolerance.
    NoConvergence(f64),
    /// `‖A‖·h` (balanced) is beyond [`MAX_REACH`]: even the deepest sub-division could not
    /// bring a sub-step inside the Magnus expansion's reach, so the step is refused before
    /// any exponential is spent on it.
    TooStiff(f64),
}

/// Balanced `‖A‖·h`: infinite where A is not finite.
pub(super) fn reach(a: &DMatrix<f64>, h: f64) -> f64 {
    if !a.iter().all(|v| v.is_finite()) {
        return f64::INFINITY;
    }
    let d = osborne(a);
    let n = a.nrows();
    (0..n).map(|i| (0..n).map(|j| (a[(i, j)] * d[j] / d[i]).abs()).sum::<f64>()).fold(0.0, f64::max) * h
}

/// Largest balanced `‖A‖·h` of an output step or a subinterval: at [`MAX_DEPTH`] each sub-step would still
/// have `‖A‖τ` of 1 (the Magnus series converges for `∫‖A‖ < π`). A 1 kHz mode at a 0.01 s
/// output step is about 60; coefficients this far out are a table error, not stiffness.
pub(super) const MAX_REACH: f64 = (1u32 << MAX_DEPTH) as f64;

/// Output step `[t, t + h]` by step doubling from one sub-step, to `tolerance` in the
/// balanced units of [`Scales`] (at the step's midpoint).
pub(super) fn controlled_step(model: &LtvModel, t: f64, h: f64, tolerance: f64) -> Result<Controlled, StepFailure> {
    let mut samples = sample_points(model, t, h, 0, Vec::new());
    // The ends as well as the midpoint: A is linear between table rows, and a row with a
    // wild coefficient at an output time would otherwise pass unseen into the exponential.
    let reach = samples.iter().map(|(a, _)| reach(a, h)).fold(0.0, f64::max);
    if !(reach <= MAX_REACH) {
        return Err(StepFailure::TooStiff(reach));
    }
    let scales = Scales::balancing(&samples[1]);
    let mut coarse = substeps(&samples, h);
    let mut estimate = f64::INFINITY;
    for depth in 1..=MAX_DEPTH {
        samples = sample_points(model, t, h, depth, samples);
        let fine = substeps(&samples, h);
        if !fine.is_finite() {
            return Err(StepFailure::NotFinite);
        }
        estimate = scales.difference(&coarse, &fine);
        if estimate <= tolerance {
            return Ok(Controlled { matrices: fine, substeps: 1 << depth, estimate });
        }
        coarse = fine;
    }
    Err(StepFailure::NoConvergence(estimate))
}

/// Units for comparing step matrices: state i measured in `state[i]`, wind input q in
/// `wind[q]`. The state scales balance A (Osborne's iteration in powers of two: row and
/// column sums of `|D⁻¹ A D|` off the diagonal made alike), so a state whose unit is small
/// (m/s beside rad) weighs like the others; the wind scales make each input's column of
/// `D⁻¹ B` as large as the largest entry of the balanced A.
#[derive(Debug, Clone)]
pub(super) struct Scales {
    state: Vec<f64>,
    wind: Vec<f64>,
}

/// Osborne's balancing of A in powers of two: the diagonal D that makes the row and column
/// sums of `|D⁻¹ A D|` off the diagonal alike.
fn osborne(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    let mut d = vec![1.0f64; n];
    for _sweep in 0..64 {
        let mut changed = false;
        for i in 0..n {
            let (mut col, mut row) = (0.0, 0.0);
            for j in (0..n).filter(|&j| j != i) {
                col += a[(j, i)].abs() * d[i] / d[j];
                row += a[(i, j)].abs() * d[j] / d[i];
            }
            if col == 0.0 || row == 0.0 || !(col + row).is_finite() {
                continue;
            }
            // Scaling d_i by f multiplies column i by f and divides row i by f.
            let f = 2f64.powi(((row / col).log2() / 2.0).round() as i32);
            if col * f + row / f < 0.95 * (col + row) {
                d[i] *= f;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    d
}

impl Scales {
    fn balancing((a, b): &Dynamics) -> Scales {
        let n = a.nrows();
        let d = osborne(a);
        let largest = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| (a[(i, j)] * d[j] / d[i]).abs())
            .fold(0.0, f64::max);
        let wind = (0..b.ncols())
            .map(|q| {
                let column = (0..n).map(|i| (b[(i, q)] / d[i]).abs()).fold(0.0, f64::max);
                if column > 0.0 && largest > 0.0 { largest / column } else { 1.0 }
            })
            .collect();
        Scales { state: d, wind }
    }

    /// `‖S⁻¹ (fine − coarse) S‖∞` over the rows of `[Φ, Γ0, Γ1]`, relative to the same norm of
    /// `fine` where that exceeds 1 (Φ is close to the identity over a short step).
    fn difference(&self, coarse: &StepMatrices, fine: &StepMatrices) -> f64 {
        let n = self.state.len();
        let row_norm = |m: &StepMatrices, other: Option<&StepMatrices>, i: usize| -> f64 {
            let entry = |x: &DMatrix<f64>, y: Option<&DMatrix<f64>>, j: usize| -> f64 {
                (x[(i, j)] - y.map_or(0.0, |y| y[(i, j)])).abs()
            };
            let mut sum = 0.0;
            for j in 0..n {
                sum += entry(&m.phi, other.map(|o| &o.phi), j) * self.state[j];
            }
            for (q, &c) in self.wind.iter().enumerate() {
                sum += (entry(&m.gamma0, other.map(|o| &o.gamma0), q) + entry(&m.gamma1, other.map(|o| &o.gamma1), q)) * c;
            }
            sum / self.state[i]
        };
        let (mut diff, mut size) = (0.0f64, 1.0f64);
        for i in 0..n {
            diff = diff.max(row_norm(fine, Some(coarse), i));
            size = size.max(row_norm(fine, None, i));
        }
        diff / size
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For a constant generator the Van Loan forcing is exact: a scalar decay `z' = −a z + b w`
    /// with w linear from w0 to w1 over h has a closed form.
    #[test]
    fn van_loan_forcing_is_exact_for_a_scalar_decay() {
        let (a, b, h) = (0.7f64, 1.3f64, 0.4f64);
        let s = StepMatrices::van_loan(
            &DMatrix::from_element(1, 1, -a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, b),
            h,
        );
        let e = (-a * h).exp();
        // ∫_0^h e^{−a(h−s)} (1 − s/h) ds and ∫_0^h e^{−a(h−s)} s/h ds.
        let g1 = b * (a * h - 1.0 + e) / (a * a * h);
        let g0 = b * (1.0 - e) / a - g1;
        assert!((s.phi[(0, 0)] - e).abs() < 1e-15);
        assert!((s.gamma0[(0, 0)] - g0).abs() < 1e-15, "{} {g0}", s.gamma0[(0, 0)]);
        assert!((s.gamma1[(0, 0)] - g1).abs() < 1e-15, "{} {g1}", s.gamma1[(0, 0)]);
    }

    /// Two halves composed equal the whole interval for a constant generator.
    #[test]
    fn halves_compose_to_the_whole() {
        let g = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -900.0, -0.6]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 2.0]);
        let h = 0.01;
        let whole = StepMatrices::van_loan(&g, &b, &b, h);
        let half = StepMatrices::van_loan(&g, &b, &b, h / 2.0);
        let composed = half.then(&half);
        for (x, y) in [(&whole.phi, &composed.phi), (&whole.gamma0, &composed.gamma0), (&whole.gamma1, &composed.gamma1)]
        {
            assert!((x - y).amax() <= 1e-14 * x.amax().max(1e-300), "{x} {y}");
        }
    }

    /// Balancing makes a badly scaled pair of states alike: `[[0, 1e-6], [1e6, 0]]` is
    /// `[[0, 1], [1, 0]]` once the second state is measured in units of 1e6 (to a power of two).
    #[test]
    fn balancing_evens_out_units() {
        let at = (DMatrix::from_row_slice(2, 2, &[0.0, 1e-6, 1e6, 0.0]), DMatrix::from_row_slice(2, 1, &[0.0, 1e6]));
        let s = Scales::balancing(&at);
        let ratio = s.state[1] / s.state[0];
        assert!((ratio / 1e6).log2().abs() <= 1.0, "state scales {:?}", s.state);
        assert!(s.wind[0] > 0.0 && s.wind[0].is_finite());
    }
}
