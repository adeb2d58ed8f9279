//! The integration tests, one crate (so the library and its Arrow/Parquet stack are linked
//! once): each module drives the library or the `windload` binary on real config files, and
//! `common` holds the helpers they share.
//!
//! Run one module's tests with a filter on its path, e.g.
//! `cargo test --release --test integration convergence:: -- --nocapture`.

mod common;

mod allowables;
mod availability;
mod analytic;
mod archives;
mod bad_input;
mod check;
mod convergence;
mod flexible;
mod fuzz;
mod hostile;
mod launch_day;
mod resultant;
mod run;
mod report;
mod shards;
mod simulate;
mod tables;
mod until;
mod window_peaks;
mod winds;
