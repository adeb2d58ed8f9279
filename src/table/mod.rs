//! Tables: reading them from files, and interpolating between their rows.
//!
//! The two are kept apart so that each layer takes only what it needs: [`read`] is I/O
//! (CSV and Parquet, messages naming the line or row), used where a model or a profile is
//! loaded; [`linear`] is numerics, used by the propagator, the models' coefficients and the
//! winds, and imports nothing from [`read`].

pub mod linear;
pub mod read;
