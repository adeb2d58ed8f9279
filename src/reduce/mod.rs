//! Statistics of the ensemble.

mod percentile;

pub use percentile::percentile_sorted;
