//! windload: Monte Carlo launch-vehicle wind loads.
//!
//! The method is that of Ryan, Coffin and Fontenot (NASA MSFC), "Dynamic loads of a launch
//! vehicle due to inflight winds": the linear perturbation equations about a reference
//! trajectory, `dZ/dt = A(t)Z + B(t)w`, `U = C(t)Z + D(t)w`, solved piecewise with the
//! mean matrix α_i on each subinterval. Everything that does not depend on the wind is
//! computed once ([`propagate::Propagator`]) and shared read-only by every wind.

pub mod error;
pub mod table;
pub mod wind;

pub use error::{Error, Result};
pub mod config;
pub mod io;
pub mod profiles;
pub mod prefetch;
pub mod propagate;
pub mod reference;
pub mod resources;
pub mod simulate;
pub mod validate;
pub mod accuracy;
pub mod allowables;
pub mod launch;
pub mod vehicle;
pub mod commands;
pub mod reduce;
pub mod schema;
pub mod batch;
pub mod check;
pub mod plot;
pub mod report;
pub mod availability;
