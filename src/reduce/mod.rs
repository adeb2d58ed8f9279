//! Statistics of the ensemble: design loads, envelopes, their percentiles and confidence
//! bounds. The batch engine ([`crate::batch`]) runs the winds and feeds these; it neither
//! computes a statistic itself nor needs to know how one is kept.
//!
//! * **Design loads** are percentiles of the distribution of per-wind peaks over the
//!   ensemble (e.g. the 99.865th percentile, "3σ" one-sided, of the peak bending moment).
//!   All N peaks are kept and sorted, so the percentile is exact: [`percentile_sorted`],
//!   numpy's default convention; [`design_loads()`].
//! * **Confidence bounds**: a percentile of N winds is itself uncertain. The
//!   distribution-free one-sided bound from order statistics ([`upper_bound_index`],
//!   [`lower_bound_index`], [`min_n_for_bound`]) is that of Hanson and Beard, "Applying
//!   Monte Carlo Simulation to Launch Vehicle Design and Requirements Analysis",
//!   NASA/TP-2010-216447 (2010).
//! * **Exceedance** of the allowables: the fraction of winds with a negative margin, with
//!   its Clopper–Pearson interval ([`exceedance`]).
//! * **Envelopes** over time, which cannot keep every value, are counted by a sketch:
//!   [`envelope`]; their mean and standard deviation come from per-block [`moments`]. The
//!   window extremes reach both through the [`staged`] buffer, cell by cell.

pub mod confidence;
pub mod design_loads;
pub mod envelope;
pub mod exceedance;
pub mod moments;
pub mod percentile;
pub mod staged;

pub use confidence::{interval_indices, lower_bound_index, min_n_for_bound, min_n_for_rank, upper_bound_index};
pub use design_loads::{DesignLoad, design_loads};
pub use exceedance::{Exceedance, ExceedanceCounts, clopper_pearson, clopper_pearson_upper};
pub use percentile::{percentile_sorted, sort_total};
