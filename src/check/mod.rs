//! `windload check`: is a change in the loads real, or Monte Carlo noise?
//!
//! # Comparing two runs (`--baseline DIR --candidate DIR`)
//!
//! Every percentile of every design load (`design_loads.parquet`) and of every envelope cell
//! (`envelopes.parquet`) is compared. A difference is **changed** only when both hold:
//!
//! * it is beyond the noise: the two runs' two-sided confidence intervals of the statistic,
//!   each at its own run's `windload.confidence` γ corrected for the number of statistics
//!   (see *Multiplicity*), do not overlap;
//! * it is beyond the tolerance: `|candidate − baseline| > rtol·|baseline|`.
//!
//! A difference beyond the noise but within the tolerance is `within_tolerance`; one whose
//! intervals overlap is `within_noise`. Each row carries its **separation**, the gap between
//! the values over the interval half-widths facing each other,
//! `(c − b) / ((b_upper − b) + (c − c_lower))` when `c ≥ b` (mirrored otherwise): it exceeds
//! 1 exactly when the intervals are disjoint, and the report is sorted by it.
//!
//! **Design loads** are recomputed from `peaks.parquet`, which holds every wind's peak, so
//! their intervals are exact and distribution-free: the sorted peaks of the winds that did
//! not fail, the percentile by [`percentile_sorted`](crate::reduce::percentile_sorted) (and checked against the value in
//! `design_loads.parquet`, so that the files are known to come from one run), and the
//! interval `[X_(lo), X_(hi)]` of [`interval_indices`](crate::reduce::interval_indices), each side a one-sided bound at
//! `(1 + γ)/2`. For a `min` row percentile q is the lower tail, level 1 − q, as in the run.
//! A side that N winds cannot bound (too few winds for that tail) is open, which makes the
//! row `within_noise` on that side.
//!
//! **Envelopes** keep no per-wind values, only each cell's `min`, percentiles and `max`.
//! The interval is found in ranks the same way — the order-statistic indices `lo`, `hi` at
//! the cell's `n_winds`, as levels `lo/(N − 1)` and `hi/(N − 1)` (numpy's linear convention),
//! widened by the cell's `rank_error` when the run counted the envelope by sketch — and
//! mapped to values with the cell's own points of its quantile function
//! `(0, min), (q_k, p_k), (1, max)`: each side's width in level times the **steeper** of
//! the two chords adjacent to the percentile. Plain interpolation through the points is
//! not conservative: where the quantile function is convex (the upper tail of maxima) the
//! chord toward the centre is flatter than the function next to the percentile, and two
//! seeds of one config were judged different by 11 % at P90. For a quantile function
//! that is convex or concave around the percentile the steeper chord bounds its slope on
//! both sides, so the interval is conservative; where it has an inflection it is an
//! approximation. The envelope verdicts are therefore a screen; the design loads carry the
//! exact test. `min`, `max`, `mean` and `std` are not compared.
//!
//! **Multiplicity.** Under no change, two independent γ = 0.9 intervals of a roughly
//! normal estimate are disjoint with probability about 2 %, per statistic. A comparison
//! covers thousands of statistics (190 design-load percentiles and 42,000 envelope
//! percentiles for the default config), so at the run's γ itself noise alone is called a
//! change somewhere nearly every time: two seeds of one config at 2000 winds differed by
//! 12 % in sixteen P90 envelope cells, beyond their intervals and `--rtol`. The intervals
//! are therefore Bonferroni-corrected within each file: with `m` statistics compared in
//! it, each interval is at confidence `1 − (1 − γ)/m`, so a false change anywhere in the
//! file has probability below about `1 − γ`. The price: a tail that the run cannot bound at
//! that confidence (P99.865 from a few thousand winds) stays open, and only a change in
//! the percentiles the run resolves is detected. The confidences used are in the report.
//!
//! **Comparability.** Two runs are compared only when they share the engine's major
//! version (for 0.x versions, the minor too, as semver has it), the percentiles, the
//! quantities and their units, the stations of each quantity, the columns of
//! `design_loads.parquet`, and the envelope cells (quantities, stations, time windows).
//! Otherwise the check stops with one message naming the first difference (exit 2). The
//! configs and seeds may differ: that is what is being checked.
//!
//! # Convergence of one run (`--convergence DIR`)
//!
//! The winds are split in two halves, A and B, by a hash of `wind_index` (the top bit of
//! its SplitMix64 mix, [`half_of`]). The obvious splits are biased: sources are contiguous
//! ranges of indices, so first versus second half puts different sources in each half; and
//! sources cycle through their members, so even versus odd does too — the design sweep's
//! member `j` has direction `j % n_directions`, and with the four default directions the
//! even indices get every head wind and the odd ones every tail wind, which are the
//! ensemble's largest loads of opposite sign. A hash is deterministic and unrelated to any
//! such period. The design-load percentiles of each half are recomputed with their
//! order-statistic intervals, and the halves agree when every pair of intervals overlaps.
//! Unlike a comparison there is no tolerance to absorb the few pairs that noise alone puts
//! beyond their intervals (about 2 % each at γ = 0.9), so the halves' intervals are
//! Bonferroni-corrected over the `m` statistics reported: each is at confidence
//! `1 − (1 − γ)/m`, and a disagreement anywhere has probability below about `1 − γ` when the
//! halves come from one distribution. The price is that a tail the half cannot bound at that
//! confidence stays open and cannot disagree; the report shows each half's interval.
//!
//! The winds needed for a relative precision ε are an **estimate**: the interval's
//! half-width in ranks is about `z·√(q(1 − q)N)`, so in value it is about
//! `z·√(q(1 − q)/N)·ξ'(q)`, shrinking as `1/√N` while the quantile density `ξ'(q)` stays
//! what it is. With `h` the half-width of the full run's interval,
//! `N_needed ≈ N·(h / (ε·|value|))²`. It is an extrapolation from the run's own tail (and
//! for a tail the run barely reaches, from a few order statistics); it is `null` where the
//! run's interval is open or the value is zero.

mod compare;
mod compat;
mod convergence;
mod intervals;
mod load;
mod parquet;
mod report;
mod verdict;

pub use compare::{Comparison, Confidences, compare};
pub use convergence::{Convergence, HalfAgreement, convergence, half_of};
pub use intervals::Estimate;
pub use verdict::{Counts, Difference, Verdict};
