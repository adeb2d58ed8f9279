//! Vehicle models in one linear time-varying form.
//!
//! Every model — the paper's rigid-body pitch plane (eqs. 24-26) or a general state-space
//! table of any order — is evaluated as `dZ/dt = A(t)Z + B(t)w`, `U = C(t)Z + D(t)w + U_ref(t)`
//! (paper eqs. 7 and 26, with eq. 5's reference load `a^T X*` as `U_ref`), so one
//! propagator serves every model. Tables are linear in time between rows; `A(t)` is
//! built from the coefficients interpolated at `t`.
//!
//! A model's outputs are its linear outputs (rows of C and D) followed by derived ones:
//! the resultant `√(u_a² + u_b²)` of two linear outputs, e.g. the bending moment of a
//! two-plane vehicle from its pitch and yaw components. A resultant is not linear in the
//! state (the peak of the resultant is not the resultant of the peaks), so it is formed
//! from its components at every output time, by [`resultant`] wherever outputs are
//! evaluated.

mod rigid_body;
mod state_space;

use nalgebra::{DMatrix, DVector};

pub use rigid_body::RigidBody;
pub use state_space::TabulatedStateSpace;

use crate::table::linear::LinearTable;

/// A named quantity with its unit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Signal {
    /// Name, e.g. `pitch_rate`.
    pub name: String,
    /// Unit, e.g. `rad/s`.
    pub unit: String,
}

/// One output of the model: a quantity, its unit, and its station if it has one.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputSpec {
    /// Quantity name (`bending_moment`, `angle_of_attack`, ...).
    pub quantity: String,
    /// Unit of the quantity.
    pub unit: String,
    /// Vehicle station, m from the nose; `None` for vehicle-level quantities.
    pub station_m: Option<f64>,
}

/// The model matrices at one instant.
#[derive(Debug, Clone)]
pub struct Matrices {
    /// State matrix, n×n.
    pub a: DMatrix<f64>,
    /// Wind input matrix, n×m.
    pub b: DMatrix<f64>,
    /// Output matrix, p_linear×n (the linear outputs only; see [`LtvModel::p_linear`]).
    pub c: DMatrix<f64>,
    /// Wind feed-through, p_linear×m.
    pub d: DMatrix<f64>,
    /// Output offset (reference loads), p_linear.
    pub offset: DVector<f64>,
}

/// A plane of the vehicle's motion that a model wind input lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Plane {
    /// Pitch plane: the vertical plane containing the flight azimuth. The in-plane wind is
    /// the headwind component, positive when the wind blows from the direction of flight.
    Pitch,
    /// Yaw plane: horizontal and normal to the flight azimuth. The in-plane wind is
    /// positive when the wind blows toward the right of the flight direction.
    Yaw,
}

/// Where the model's matrices come from.
#[derive(Debug, Clone)]
pub enum Dynamics {
    /// The paper's rigid-body pitch plane.
    RigidBody(RigidBody),
    /// A tabulated state-space model.
    Tabulated(TabulatedStateSpace),
}

/// A vehicle flying its reference trajectory, as a linear time-varying system.
#[derive(Debug, Clone)]
pub struct LtvModel {
    /// States, in order.
    pub states: Vec<Signal>,
    /// The plane of each wind input (columns of B and D).
    pub inputs: Vec<Plane>,
    /// Outputs, in order: the linear ones (rows of C and D), then the derived ones.
    pub outputs: Vec<OutputSpec>,
    /// The components `[a, b]` (linear outputs) of each derived output: output
    /// `p_linear + i` is `√(u_a² + u_b²)` of `resultants[i]`.
    pub resultants: Vec<[usize; 2]>,
    /// Reference-trajectory altitude: one column, m, versus time, s.
    pub altitude: LinearTable,
    /// Flight azimuth, degrees clockwise from north: projects horizontal winds onto the planes.
    pub flight_azimuth_deg: f64,
    /// Times (s) at which some table has a row: the coefficients have kinks there.
    pub knots: Vec<f64>,
    /// First and last time at which every table is defined.
    pub time_range: (f64, f64),
    /// The coefficients.
    pub dynamics: Dynamics,
}

impl LtvModel {
    /// Number of states n.
    pub fn n(&self) -> usize {
        self.states.len()
    }
    /// Number of wind inputs m.
    pub fn m(&self) -> usize {
        self.inputs.len()
    }
    /// Number of outputs p, linear and derived.
    pub fn p(&self) -> usize {
        self.outputs.len()
    }
    /// Number of linear outputs (rows of C and D); the derived ones follow them.
    pub fn p_linear(&self) -> usize {
        self.outputs.len() - self.resultants.len()
    }

    /// The model with derived outputs appended: `(spec, [a, b])` is the resultant of the
    /// linear outputs a and b (validated by the caller, which knows the config's keys).
    pub fn with_resultants(mut self, derived: Vec<(OutputSpec, [usize; 2])>) -> LtvModel {
        for (spec, components) in derived {
            self.outputs.push(spec);
            self.resultants.push(components);
        }
        self
    }

    /// Outputs `u` (all p) with the linear ones `u[..p_linear]` given: the derived ones
    /// written after them. For everything that evaluates outputs from [`Self::eval`].
    pub fn complete_outputs(&self, u: &mut [f64]) {
        let (linear, derived) = u.split_at_mut(self.p_linear());
        for (out, &[a, b]) in derived.iter_mut().zip(&self.resultants) {
            *out = resultant(linear[a], linear[b]);
        }
    }

    /// The matrices at time `t` (inside `time_range`), for the linear outputs.
    pub fn eval(&self, t: f64) -> Matrices {
        match &self.dynamics {
            Dynamics::RigidBody(r) => r.eval(t),
            Dynamics::Tabulated(s) => s.eval(t),
        }
    }

    /// A and B at time `t`: what the propagation needs, without the output rows.
    pub fn eval_dynamics(&self, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        match &self.dynamics {
            Dynamics::RigidBody(r) => {
                let m = r.eval(t);
                (m.a, m.b)
            }
            Dynamics::Tabulated(s) => s.eval_dynamics(t),
        }
    }

    /// Reference altitude at time `t`, m.
    pub fn altitude_at(&self, t: f64) -> f64 {
        self.altitude.eval(0, t)
    }
}

/// The resultant of two perpendicular components, `√(a² + b²)`: the square root of
/// [`resultant_squared`]. Every path that forms a derived output (the lane kernel, the
/// single-wind propagation, the reference integrator) goes through these two functions,
/// without fused multiply-adds, so they give the same bits for the same components.
#[inline(always)]
pub fn resultant(a: f64, b: f64) -> f64 {
    resultant_squared(a, b).sqrt()
}

/// `a² + b²`, added so. The square root is correctly rounded and never decreases, so the
/// largest (smallest) resultant over any set of steps is, bit for bit, the square root of
/// the largest (smallest) of these: the lane kernel tracks them and takes one square root
/// per window, not one per step.
#[inline(always)]
pub fn resultant_squared(a: f64, b: f64) -> f64 {
    a * a + b * b
}

/// Sorted union of several time grids, without repeats.
pub(crate) fn union_of_knots<'a>(grids: impl IntoIterator<Item = &'a [f64]>) -> Vec<f64> {
    let mut all: Vec<f64> = grids.into_iter().flatten().copied().collect();
    all.sort_by(f64::total_cmp);
    all.dedup();
    all
}
