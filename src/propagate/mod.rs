//! Propagators shared by every wind (paper eqs. 19-23; docs/method.md).
//!
//! On each output step `[t_k, t_k + h]` the state is carried by
//! `Z_{k+1} = Φ_k Z_k + Γ0_k w_k + Γ1_k w_{k+1}` and the outputs are
//! `U_k = C(t_k) Z_k + D(t_k) w_k + U_ref(t_k)`. Nothing here depends on the wind: the
//! matrices are computed once per run and shared read-only by every wind, so a wind
//! costs a few small matrix-vector products per step.
//!
//! `Φ_k` comes from the chosen [`Method`] on the step's subinterval. The forcing terms are
//! exact for a wind linear over the step (first-order hold) and B linear over the step,
//! from one augmented matrix exponential (Van Loan 1978); their generator is α_i for the
//! mean method and A at the step's midpoint otherwise.

mod input;
mod kernel;
mod sampling;
mod schedule;
mod simd;
mod steps;
mod stored;
mod structure;

use nalgebra::DMatrix;
use rayon::prelude::*;

pub use input::PlaneWind;
pub use kernel::{GROUPS, LANES, LaneBuffers, Peak, window_count};
pub use sampling::{GridSampling, OnGrid};
pub use schedule::{Grid, Schedule, Segment};
pub use stored::Unstored;

use crate::error::{Error, Result};
use crate::vehicle::{LtvModel, Matrices, resultant};
use steps::{StepFailure, StepMatrices};
use structure::{OutputRows, StateRows};

/// How the step matrices are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The default: error-controlled. Every output step on its own, cut into as many
    /// sub-steps of fourth-order Magnus as step doubling needs for the local tolerance
    /// ([`Construction::Controlled`]); no subinterval schedule.
    Auto,
    /// The paper's first approximation (eqs. 20-21): A replaced by its mean α_i over the
    /// subinterval (Simpson's rule), `Φ = e^{α_i h}` on every step. Error O(τ²).
    Mean,
    /// The paper's second approximation (eqs. 22-23): `H = e^{α_i s} ψ_i(s)` with the
    /// series ψ_i = I + β_i s + [β_i² + β_i α_i − α_i β_i + β̇_i] s²/2 + … about the
    /// subinterval start, β linear (eq. 23). The series is carried to the construction's
    /// `series_order` (2 is eq. 22 as printed); its local error is O(τ^{order+1}), so the
    /// global error falls as τ^order.
    Second,
    /// Fourth-order Magnus over the subinterval: from its start to each output time,
    /// `Ω = (s/6)(A0 + 4Am + A1) + (s²/12)[A1, A0]` on the Simpson samples of that span.
    /// Only as good as the expansion: it fails once ‖A‖·τ is large (stiff bending modes).
    Magnus4,
}

impl Method {
    /// All methods, for comparisons.
    pub const ALL: [Method; 4] = [Method::Auto, Method::Mean, Method::Second, Method::Magnus4];

    /// The name used in configs and reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Auto => "auto",
            Method::Mean => "mean",
            Method::Second => "second",
            Method::Magnus4 => "magnus4",
        }
    }
}

/// A method with what it needs.
#[derive(Debug, Clone, PartialEq)]
pub enum Construction {
    /// [`Method::Auto`]: each output step to `local_tolerance` (balanced state units, per
    /// step), by step doubling.
    Controlled {
        /// Largest accepted step-doubling estimate per output step.
        local_tolerance: f64,
    },
    /// One of the subinterval methods on an explicit schedule.
    Scheduled {
        /// [`Method::Mean`], [`Method::Second`] or [`Method::Magnus4`].
        method: Method,
        /// The subintervals.
        schedule: Schedule,
        /// Last power of s kept in the second approximation's series ψ.
        series_order: usize,
    },
}

impl Construction {
    /// The method it builds.
    pub fn method(&self) -> Method {
        match self {
            Construction::Controlled { .. } => Method::Auto,
            Construction::Scheduled { method, .. } => *method,
        }
    }
}

/// What the construction of a propagator found, for the provenance of its outputs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BuildReport {
    /// The method.
    pub method: Method,
    /// For `auto`: the most sub-steps any output step needed.
    pub max_substeps: Option<u32>,
    /// For `auto`: the largest step-doubling estimate accepted, and the local tolerance.
    pub largest_estimate: Option<f64>,
    /// For `auto`: the local tolerance per output step.
    pub local_tolerance: Option<f64>,
}

impl BuildReport {
    /// The provenance entry (JSON).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("the report serialises")
    }
}

/// Everything wind-independent, precomputed once: immutable, `Send + Sync`.
#[derive(Debug, Clone)]
pub struct Propagator {
    /// The output grid.
    pub grid: Grid,
    /// States n, wind inputs m, outputs p (linear and derived).
    pub n: usize,
    pub m: usize,
    pub p: usize,
    /// Reference altitude at each output time, m (where the wind is sampled).
    pub altitude_m: Vec<f64>,
    /// State at the window start.
    pub z0: Vec<f64>,
    /// Per step k < K: Φ_k, Γ0_k and Γ1_k without their structural zeros.
    state: StateRows,
    /// The rows `[C_kj, D_kj, offset_kj]` of the linear outputs formed as combinations,
    /// without their structural zeros, task by task so that the kernel, which walks a
    /// task's outputs over the steps of a window, reads one stream. Derived outputs have no
    /// rows: they are formed from their components' (see [`OutputForm`]).
    rows: OutputRows,
    /// Per linear output: its slot among the components of resultants, if it is one.
    component_slot: Vec<Option<usize>>,
    /// What each output is over the whole grid (see [`OutputForm`]).
    forms: Vec<OutputForm>,
    /// How the step matrices were made.
    pub report: BuildReport,
    /// Wall seconds the construction took (for reports; not in any output file).
    pub build_s: f64,
}

/// An output whose rows are, at every output time, one state or one wind input alone
/// (coefficient exactly 1, every other entry and the offset exactly 0) is that value
/// itself: the kernel reads it as `0 + x` instead of forming the combination. The
/// combination adds only zeros to x, which leaves a finite x as it is except that −0
/// becomes +0, as `0 + x` does; so the bits are the same (a lane that is not finite is a
/// failed wind, whose values are not kept).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum OutputForm {
    /// `C z + D w + offset` in general.
    Combination,
    /// State i.
    State(usize),
    /// Wind input q.
    Wind(usize),
    /// A derived output, the [`resultant`] of linear outputs a and b, each formed as the
    /// combination of its rows whatever its own form (the same bits, as above).
    Resultant(usize, usize),
}

impl OutputForm {
    /// The form of rows `[C (n), D (m), offset]` (all output times of one output).
    fn of(rows: &[f64], n: usize, m: usize) -> OutputForm {
        let mut rows = rows.chunks_exact(n + m + 1);
        let Some(first) = rows.next() else { return OutputForm::Combination };
        // The one entry equal to 1 (bits of +1.0) with every other +0.0 or −0.0, the
        // offset +0.0 (the combination starts from it, and +0 + −0 is +0).
        let unit = |row: &[f64]| -> Option<usize> {
            let one = row[..n + m].iter().position(|&v| v == 1.0)?;
            let rest_zero = row[..n + m].iter().enumerate().all(|(i, &v)| i == one || v == 0.0);
            (rest_zero && row[n + m].to_bits() == 0).then_some(one)
        };
        match unit(first) {
            Some(one) if rows.all(|row| unit(row) == Some(one)) => {
                if one < n {
                    OutputForm::State(one)
                } else {
                    OutputForm::Wind(one - n)
                }
            }
            _ => OutputForm::Combination,
        }
    }
}

/// Derivatives ψ^{(j)}(0), j = 0..=order, of the paper's ψ (eqs. 12-14, 22) for
/// β(s) = β0 + β̇ s: with μ = e^{−αs} β e^{αs}, μ^{(i)}(0) = L^i β0 + i L^{i−1} β̇ where
/// L X = Xα − αX, and ψ' = μψ gives ψ^{(j+1)} = Σ_i C(j, i) μ^{(i)} ψ^{(j−i)} (Leibniz).
/// Order 2 reproduces eq. 22: ψ'' = β0² + β0α − αβ0 + β̇.
fn psi_derivatives(
    alpha: &DMatrix<f64>,
    beta0: &DMatrix<f64>,
    beta_dot: &DMatrix<f64>,
    order: usize,
) -> Vec<DMatrix<f64>> {
    let n = alpha.nrows();
    let bracket = |x: &DMatrix<f64>| x * alpha - alpha * x;
    // L^i β0 and L^i β̇ for i = 0..order.
    let mut l_beta0 = vec![beta0.clone()];
    let mut l_beta_dot = vec![beta_dot.clone()];
    for i in 1..=order {
        l_beta0.push(bracket(&l_beta0[i - 1]));
        l_beta_dot.push(bracket(&l_beta_dot[i - 1]));
    }
    let mu: Vec<DMatrix<f64>> =
        (0..order).map(|i| if i == 0 { beta0.clone() } else { &l_beta0[i] + &l_beta_dot[i - 1] * i as f64 }).collect();
    let mut psi = vec![DMatrix::identity(n, n)];
    for j in 0..order {
        let mut next = DMatrix::zeros(n, n);
        let mut binomial = 1.0;
        for i in 0..=j {
            next += &mu[i] * &psi[j - i] * binomial;
            binomial = binomial * (j - i) as f64 / (i + 1) as f64;
        }
        psi.push(next);
    }
    psi
}

/// The dense output rows `[C (n), D (m), offset]` of `model`'s linear outputs at every
/// output time (`at_times`: the matrices at output time k), output-major, and the form of
/// every output, the linear ones' read from their rows and then the derived ones'.
fn output_rows(model: &LtvModel, at_times: &[Matrices]) -> (Vec<f64>, Vec<OutputForm>) {
    let (n, m, p) = (model.n(), model.m(), model.p_linear());
    let (row, times) = (n + m + 1, at_times.len());
    let mut outputs = vec![0.0; p * times * row];
    for (k, mats) in at_times.iter().enumerate() {
        for j in 0..p {
            let at = (j * times + k) * row;
            let out = &mut outputs[at..at + row];
            (0..n).for_each(|i| out[i] = mats.c[(j, i)]);
            (0..m).for_each(|q| out[n + q] = mats.d[(j, q)]);
            out[n + m] = mats.offset[j];
        }
    }
    let linear = outputs.chunks_exact(times * row).map(|rows| OutputForm::of(rows, n, m));
    let derived = model.resultants.iter().map(|&[a, b]| OutputForm::Resultant(a, b));
    let forms = linear.chain(derived).collect();
    (outputs, forms)
}

fn push_row_major(out: &mut Vec<f64>, m: &DMatrix<f64>) {
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            out.push(m[(i, j)]);
        }
    }
}

/// Per-step matrices in time order, row-major: Φ_k (n×n), Γ0_k and Γ1_k (n×m).
struct Steps {
    phi: Vec<f64>,
    gamma0: Vec<f64>,
    gamma1: Vec<f64>,
}

impl Steps {
    fn with_capacity(steps: usize, n: usize, m: usize) -> Steps {
        Steps {
            phi: Vec::with_capacity(steps * n * n),
            gamma0: Vec::with_capacity(steps * n * m),
            gamma1: Vec::with_capacity(steps * n * m),
        }
    }

    fn push(&mut self, step: &StepMatrices) {
        push_row_major(&mut self.phi, &step.phi);
        push_row_major(&mut self.gamma0, &step.gamma0);
        push_row_major(&mut self.gamma1, &step.gamma1);
    }

    /// Pieces built side by side, laid out in time order.
    fn concat(pieces: Vec<Steps>, steps: usize, n: usize, m: usize) -> Steps {
        let mut all = Steps::with_capacity(steps, n, m);
        for piece in pieces {
            all.phi.extend(piece.phi);
            all.gamma0.extend(piece.gamma0);
            all.gamma1.extend(piece.gamma1);
        }
        all
    }
}

/// Output steps built together by one task of [`controlled_steps`].
const STEPS_PER_TASK: usize = 64;

/// Every output step by [`steps::controlled_step`], side by side; the first failure in
/// time order is the error.
fn controlled_steps(model: &LtvModel, grid: &Grid, local_tolerance: f64) -> Result<(Steps, BuildReport)> {
    let (n, m) = (model.n(), model.m());
    let h = grid.step_s;
    let tasks: Vec<Result<(Steps, u32, f64), (usize, StepFailure)>> = (0..grid.steps.div_ceil(STEPS_PER_TASK))
        .into_par_iter()
        .map(|task| {
            let range = task * STEPS_PER_TASK..((task + 1) * STEPS_PER_TASK).min(grid.steps);
            let mut steps = Steps::with_capacity(range.len(), n, m);
            let (mut most, mut largest) = (1u32, 0.0f64);
            for k in range {
                let step = steps::controlled_step(model, grid.time(k), h, local_tolerance).map_err(|e| (k, e))?;
                steps.push(&step.matrices);
                most = most.max(step.substeps);
                largest = largest.max(step.estimate);
            }
            Ok((steps, most, largest))
        })
        .collect();
    let (mut pieces, mut most, mut largest) = (Vec::with_capacity(tasks.len()), 1u32, 0.0f64);
    for task in tasks {
        let (piece, task_most, task_largest) = task.map_err(|(k, failure)| step_error(grid, k, failure, local_tolerance))?;
        pieces.push(piece);
        most = most.max(task_most);
        largest = largest.max(task_largest);
    }
    let report = BuildReport {
        method: Method::Auto,
        max_substeps: Some(most),
        largest_estimate: Some(largest),
        local_tolerance: Some(local_tolerance),
    };
    Ok((Steps::concat(pieces, grid.steps, n, m), report))
}

/// The message for an output step that could not be built.
fn step_error(grid: &Grid, k: usize, failure: StepFailure, local_tolerance: f64) -> Error {
    // Grid times to the microsecond: 73.99, not 73.99000000000001.
    let [t0, t1] = [k, k + 1].map(|k| (grid.time(k) * 1e6).round() / 1e6);
    match failure {
        StepFailure::NotFinite => Error::Input(format!(
            "the vehicle model between t = {t0} s and {t1} s gives a transition matrix that is not finite: \
             a coefficient is too large for the matrix exponential; check the table rows near t = {t0} s"
        )),
        StepFailure::NoConvergence(estimate) => Error::Input(format!(
            "the vehicle model between t = {t0} s and {t1} s: the output step cannot be built to the local \
             tolerance {local_tolerance:.1e} even on {} sub-steps (estimate {estimate:.1e}); its coefficients \
             are too large or vary too fast there: check the table rows near t = {t0} s, or loosen \
             validate.tolerance",
            1u32 << steps::MAX_DEPTH
        )),
        StepFailure::TooStiff(reach) => Error::Input(format!(
            "the vehicle model between t = {t0} s and {t1} s: ‖A‖·h = {reach:.3e} (balanced, h = {} s) is beyond \
             the {:.0} the matrix exponential can take; a coefficient is far too large or a divisor (velocity, \
             mass, inertia) far too small: check the table rows near t = {t0} s",
            grid.step_s,
            steps::MAX_REACH
        )),
    }
}

/// The subinterval methods on `schedule`, subintervals side by side.
fn scheduled_steps(model: &LtvModel, grid: &Grid, method: Method, schedule: &Schedule, series_order: usize) -> Result<Steps> {
    let (n, m) = (model.n(), model.m());
    let h = grid.step_s;
    let a_at = |t: f64| model.eval_dynamics(t).0;
    let starts: Vec<(usize, usize)> = schedule
        .lengths
        .iter()
        .scan(0usize, |k0, &len| {
            let start = *k0;
            *k0 += len;
            Some((start, len))
        })
        .collect();
    let pieces: Vec<Steps> = starts
        .into_par_iter()
        .map(|(k0, len)| {
            let mut steps = Steps::with_capacity(len, n, m);
            let t0 = grid.time(k0);
            let tau = len as f64 * h;
            let a0 = a_at(t0);
            let a_mid = a_at(t0 + 0.5 * tau);
            let a1 = a_at(t0 + tau);
            let reach = [&a0, &a_mid, &a1].map(|a| steps::reach(a, tau)).into_iter().fold(0.0, f64::max);
            if !(reach <= steps::MAX_REACH) {
                return Err(Error::Input(format!(
                    "method {}: the vehicle model on the subinterval {t0} s to {} s: ‖A‖·τ = {reach:.3e} (balanced) \
                     is beyond the {:.0} the matrix exponential can take; a coefficient is far too large or a \
                     divisor (velocity, mass, inertia) far too small: check the table rows near t = {t0} s",
                    method.name(),
                    t0 + tau,
                    steps::MAX_REACH
                )));
            }
            // α_i = (1/τ)∫A dt by Simpson's rule (paper, after eq. 21).
            let alpha = (&a0 + &a_mid * 4.0 + &a1) / 6.0;
            let psi_taylor = if method == Method::Second {
                psi_derivatives(&alpha, &(&a0 - &alpha), &((&a1 - &a0) / tau), series_order)
            } else {
                Vec::new()
            };
            // Homogeneous transition from the subinterval start to s = j·h, j = 0..=len.
            let from_start = |j: usize| -> DMatrix<f64> {
                let s = j as f64 * h;
                match method {
                    Method::Second => {
                        let mut psi = DMatrix::identity(n, n);
                        let mut power = 1.0;
                        for (j, coefficient) in psi_taylor.iter().enumerate().skip(1) {
                            power *= s / j as f64;
                            psi += coefficient * power;
                        }
                        (&alpha * s).exp() * psi
                    }
                    Method::Magnus4 => steps::magnus4(&a0, &a_at(t0 + 0.5 * s), &a_at(t0 + s), s).exp(),
                    Method::Mean | Method::Auto => unreachable!("built step by step"),
                }
            };
            let mut h_prev = DMatrix::identity(n, n);
            let mut b_start = model.eval_dynamics(t0).1;
            for j in 0..len {
                let tk = grid.time(k0 + j);
                let b_end = model.eval_dynamics(tk + h).1;
                let step = if method == Method::Mean {
                    StepMatrices::van_loan(&alpha, &b_start, &b_end, h)
                } else {
                    // Φ_k = H(s+h) H(s)^{-1}: products over a subinterval telescope, so
                    // every output time carries the method's accuracy from its start.
                    let h_next = from_start(j + 1);
                    let inverse = h_prev.clone().try_inverse();
                    let forcing = StepMatrices::van_loan(&a_at(tk + 0.5 * h), &b_start, &b_end, h);
                    let phi = inverse.map(|inv| &h_next * inv).unwrap_or_else(|| DMatrix::from_element(n, n, f64::NAN));
                    h_prev = h_next;
                    StepMatrices { phi, ..forcing }
                };
                steps.push(&step);
                b_start = b_end;
            }
            Ok(steps)
        })
        .collect::<Result<_>>()?;
    let steps = Steps::concat(pieces, grid.steps, n, m);
    let not_finite = |values: &[f64], per_step: usize| values.iter().position(|v| !v.is_finite()).map(|i| i / per_step);
    let first = [not_finite(&steps.phi, n * n), not_finite(&steps.gamma0, n * m), not_finite(&steps.gamma1, n * m)];
    if let Some(k) = first.into_iter().flatten().min() {
        return Err(Error::Input(format!(
            "method {}: the transition matrix of the output step from t = {} s is not finite: the subintervals \
             are too long for the model (or a coefficient too large for the exponential); shorten \
             propagator.subinterval_s or use method \"auto\"",
            method.name(),
            grid.time(k)
        )));
    }
    Ok(steps)
}

impl Propagator {
    /// Precompute every step's matrices for `model` on `grid` by `construction`. The caller
    /// has validated that the grid lies inside the model's tables. Bad input: a model whose
    /// steps cannot be built to the tolerance, or whose matrices are not finite.
    pub fn build(model: &LtvModel, grid: Grid, construction: &Construction, z0: Vec<f64>) -> Result<Propagator> {
        let start = std::time::Instant::now();
        let (n, m, p) = (model.n(), model.m(), model.p());
        let k_total = grid.steps;
        let (Steps { phi, gamma0, gamma1 }, report) = match construction {
            Construction::Controlled { local_tolerance } => controlled_steps(model, &grid, *local_tolerance)?,
            Construction::Scheduled { method, schedule, series_order } => {
                let steps = scheduled_steps(model, &grid, *method, schedule, *series_order)?;
                let report =
                    BuildReport { method: *method, max_substeps: None, largest_estimate: None, local_tolerance: None };
                (steps, report)
            }
        };
        // The model at every output time (side by side), then its rows output-major.
        let (at_times, altitude_m): (Vec<_>, Vec<_>) = (0..=k_total)
            .into_par_iter()
            .map(|k| (model.eval(grid.time(k)), model.altitude_at(grid.time(k))))
            .unzip();
        let (outputs, forms) = output_rows(model, &at_times);
        let state = StateRows::pack(&phi, &gamma0, &gamma1, k_total, n, m);
        let p_linear = model.p_linear();
        let (mut component_slot, mut slots) = (vec![None; p_linear], 0);
        for c in model.resultants.iter().flatten() {
            if component_slot[*c].is_none() {
                component_slot[*c] = Some(slots);
                slots += 1;
            }
        }
        // Combinations, and the components of resultants whatever their own form (the
        // same bits, see [`OutputForm`]), are formed from their rows.
        let combined: Vec<bool> =
            (0..p_linear).map(|j| forms[j] == OutputForm::Combination || component_slot[j].is_some()).collect();
        let rows = OutputRows::pack(&outputs, k_total + 1, n, m, &combined);
        let build_s = start.elapsed().as_secs_f64();
        Ok(Propagator { grid, n, m, p, altitude_m, z0, state, rows, component_slot, forms, report, build_s })
    }

    /// The lengths (columns, inputs) every state block and output task shares, if they
    /// all share them: the kernel then knows them when it is compiled.
    pub(crate) fn uniform_structure(&self) -> Option<(usize, usize)> {
        let blocks = self.state.blocks.iter().map(|b| (b.cols.len(), b.inputs.len()));
        let tasks = self.rows.tasks.iter().map(|t| (t.cols.len(), t.inputs.len()));
        let mut all = blocks.chain(tasks);
        let first = all.next()?;
        all.all(|s| s == first).then_some(first)
    }

    /// Floating-point operations the kernel does per wind: the multiply-adds of every step
    /// and output time without the structural zeros, two operations each (the window
    /// extremes and resultants not counted).
    pub fn flop_per_wind(&self) -> f64 {
        let per_step = self.state.multiply_adds() as f64;
        let per_time = self.rows.multiply_adds() as f64;
        2.0 * (per_step * self.grid.steps as f64 + per_time * self.times() as f64)
    }

    /// Number of output times K + 1.
    pub fn times(&self) -> usize {
        self.grid.steps + 1
    }

    /// The wind at each output time, `w_k = W(h(t_k))`, row-major (K+1)×m.
    pub fn sample_wind(&self, wind: &PlaneWind, out: &mut [f64]) {
        self.sample_winds(None, &[Some(wind)], out);
    }

    /// The trajectory's altitudes located once on `grid` (the ensemble's altitude grid),
    /// for [`Self::sample_winds`]; `None` where the altitudes decrease somewhere.
    pub fn grid_sampling(&self, grid: &[f64]) -> Option<GridSampling> {
        GridSampling::new(grid, &self.altitude_m)
    }

    /// The winds of several lanes at each output time into `out[(k · m + input) · L + lane]`
    /// (L = `winds.len()`; lanes without a wind are left as they are): the
    /// structure-of-arrays layout of [`LaneBuffers::wind_mut`]. A wind whose profile sits on
    /// the grid of `on_grid` (from [`Self::grid_sampling`]) is read at the altitudes located
    /// there once; any other is searched. Time is taken in pieces, each sampled for every
    /// lane before the next, so the piece of `out` being written stays in cache (lane by
    /// lane over the whole flight, every write would touch a new line).
    pub fn sample_winds(&self, on_grid: Option<&GridSampling>, winds: &[Option<&PlaneWind>], out: &mut [f64]) {
        const PIECE: usize = 256;
        let (m, lanes, times) = (self.m, winds.len(), self.times());
        assert!(on_grid.is_none_or(|s| s.len() == times), "grid sampling made for this propagator");
        let placed: Vec<Option<OnGrid>> =
            winds.iter().map(|w| on_grid.zip(w.as_ref()).and_then(|(s, w)| s.on_grid(&w.table.x))).collect();
        // Per lane and input: the search cursor, or the first run of `on_grid` not yet read.
        let mut cursors = vec![0; lanes * m];
        for piece in 0..times.div_ceil(PIECE) {
            let range = piece * PIECE..((piece + 1) * PIECE).min(times);
            let start = range.start * m * lanes;
            for (lane, wind) in winds.iter().enumerate() {
                let Some(wind) = wind else { continue };
                for input in 0..m {
                    let at = start + input * lanes + lane;
                    let cursor = &mut cursors[lane * m + input];
                    match (on_grid, &placed[lane]) {
                        (Some(sampling), Some(on)) => sampling.sample_column(
                            &wind.table,
                            on,
                            input,
                            range.clone(),
                            &mut out[at..],
                            m * lanes,
                            cursor,
                        ),
                        _ => {
                            let xs = &self.altitude_m[range.clone()];
                            *cursor = wind.table.sample_column(input, xs, &mut out[at..], m * lanes, *cursor);
                        }
                    }
                }
            }
        }
    }

    /// Output j at output time k of one wind with state `z` and wind `w(input)`: for a
    /// linear output `offset + Σ C z + Σ D w`, added in that order; for a derived one the
    /// [`resultant`] of its two components formed so. The lane kernel adds in the same
    /// order (and takes the square root of a window's extreme sum of squares, which is the
    /// extreme resultant bit for bit), so every path gives the same bits for the same wind.
    #[inline]
    pub(crate) fn output_one(&self, k: usize, j: usize, z: &[f64], w: impl Fn(usize) -> f64) -> f64 {
        match self.forms[j] {
            OutputForm::Resultant(a, b) => resultant(self.linear_one(k, a, z, &w), self.linear_one(k, b, z, &w)),
            _ => self.linear_one(k, j, z, w),
        }
    }

    /// Linear output j at output time k: `offset + Σ C z + Σ D w` over its nonzero columns
    /// and inputs, added in that order; an output read as a state or a wind is `0 + x`.
    #[inline]
    fn linear_one(&self, k: usize, j: usize, z: &[f64], w: impl Fn(usize) -> f64) -> f64 {
        if self.rows.place[j].is_none() {
            return match self.forms[j] {
                OutputForm::State(i) => 0.0 + z[i],
                OutputForm::Wind(q) => 0.0 + w(q),
                _ => unreachable!("every combination has its rows"),
            };
        }
        let (task, row) = self.rows.row(k, j);
        let (c, q) = (task.cols.len(), task.inputs.len());
        let mut u = row[c + q];
        for (a, &col) in row[..c].iter().zip(&task.cols) {
            u += a * z[col];
        }
        for (d, &input) in row[c..c + q].iter().zip(&task.inputs) {
            u += d * w(input);
        }
        u
    }

    /// The state after step k of one wind: `Φ_k z + Σ (Γ0_k w_k + Γ1_k w_{k+1})` over the
    /// nonzero columns and inputs, added in the lane kernel's order.
    #[inline]
    pub(crate) fn step_one(
        &self,
        k: usize,
        z: &[f64],
        wk: impl Fn(usize) -> f64,
        wn: impl Fn(usize) -> f64,
        next: &mut [f64],
    ) {
        let s = &self.state;
        let coefs = &s.coefs[k * s.per_step..(k + 1) * s.per_step];
        for block in &s.blocks {
            let c = block.cols.len();
            let rows = coefs[block.at..block.at + block.rows.len() * block.row_len()].chunks_exact(block.row_len());
            for (&i, row) in block.rows.iter().zip(rows) {
                let mut acc = 0.0;
                for (a, &col) in row[..c].iter().zip(&block.cols) {
                    acc += a * z[col];
                }
                for (g, &input) in row[c..].chunks_exact(2).zip(&block.inputs) {
                    acc += g[0] * wk(input) + g[1] * wn(input);
                }
                next[i] = acc;
            }
        }
    }

    /// Propagate one wind: `w` is (K+1)×m row-major, `out` receives (K+1)×p row-major.
    pub fn run(&self, w: &[f64], out: &mut [f64]) {
        let (m, p) = (self.m, self.p);
        let mut z = self.z0.clone();
        let mut next = vec![0.0; self.n];
        for k in 0..self.times() {
            for (j, u) in out[k * p..(k + 1) * p].iter_mut().enumerate() {
                *u = self.output_one(k, j, &z, |i| w[k * m + i]);
            }
            if k == self.grid.steps {
                break;
            }
            self.step_one(k, &z, |q| w[k * m + q], |q| w[(k + 1) * m + q], &mut next);
            std::mem::swap(&mut z, &mut next);
        }
    }

    /// The time history of every output for one wind, (K+1)×p row-major: [`Self::run`] on
    /// the wind sampled at the output times.
    pub fn response(&self, wind: &PlaneWind) -> Vec<f64> {
        let mut w = vec![0.0; self.times() * self.m];
        self.sample_wind(wind, &mut w);
        let mut out = vec![0.0; self.times() * self.p];
        self.run(&w, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::OutputForm;

    /// Rows `[C (3), D (1), offset]` at two output times: a state or the wind alone at
    /// every time is read as itself; anything else (a coefficient or offset not exactly
    /// 1 or 0 at some time, the unit moving between entries) is a combination.
    #[test]
    fn outputs_that_are_a_state_or_the_wind_alone_are_recognised() {
        let of = |rows: [[f64; 5]; 2]| OutputForm::of(rows.as_flattened(), 3, 1);
        assert_eq!(of([[0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 1.0, -0.0, 0.0, 0.0]]), OutputForm::State(1));
        assert_eq!(of([[0.0, 0.0, 0.0, 1.0, 0.0]; 2]), OutputForm::Wind(0));
        let combinations = [
            [[0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 1e-300, 0.0, 0.0]],
            [[0.0, 1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0, 0.0]],
            [[0.0, 0.0, 1.0, 0.0, 2.5]; 2],
            [[0.0, 0.0, 1.0, 0.0, -0.0]; 2],
            [[0.0, 1.0, 1.0, 0.0, 0.0]; 2],
        ];
        for rows in combinations {
            assert_eq!(of(rows), OutputForm::Combination, "{rows:?}");
        }
    }
}
