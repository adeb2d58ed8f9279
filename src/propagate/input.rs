//! The wind the propagator takes in.
//!
//! Whatever produced a wind (a file, a generator, a coverage policy), the propagator and
//! the reference solution see only its values per model wind input as functions of
//! altitude (paper eq. 24's `w`): the numerics know no wind source, and `wind` produces
//! this type without the propagator depending on it.

use crate::table::linear::LinearTable;

/// The wind a model sees: for each of its wind inputs, a piecewise-linear function of
/// altitude. Evaluated along the trajectory as `w(t) = W(h(t))`.
#[derive(Debug, Clone)]
pub struct PlaneWind {
    /// Altitude (m) as abscissa; one column per model wind input (m/s).
    pub table: LinearTable,
    /// Where the profile came from (for messages).
    pub source: String,
}

impl PlaneWind {
    /// Wind of every input at altitude `h`, m/s.
    pub fn eval_into(&self, h: f64, out: &mut [f64]) {
        self.table.eval_into(h, out);
    }
}
