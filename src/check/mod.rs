//! `windload check`: is a change in the loads real, or Monte Carlo noise?
//!
//! # Comparing two runs (`--baseline DIR --candidate DIR [--unpaired]`)
//!
//! Every percentile of every design load (`design_loads.parquet`) and of every envelope cell
//! (`envelopes.parquet`) is compared, in one of two modes; the report says which ran and why.
//!
//! ## Paired (chosen when the runs share their draws)
//!
//! Wind K of a run is a pure function of the master seed and K: its source is fixed by the
//! ensemble's size and the order of its sources, and its random numbers come from ChaCha12
//! stream K of the seed. Two runs with **the same seed, the same number of winds and the
//! same source for every wind index** (`peaks.parquet`'s `source`, e.g.
//! `winds.sources[2] stochastic`; the sources' parameters may differ) therefore draw the same
//! random numbers for wind K, and their peaks of wind K differ only by what changed — a
//! jet 5 % faster makes every stochastic wind's jet 5 % faster (except the rare wind whose
//! truncated draw is kept under one mean and redrawn under the other, which shifts the rest
//! of that wind's draws). The Monte Carlo noise of which winds were drawn is
//! common to both runs, and a comparison of the runs wind by wind cancels it. The mode is
//! chosen automatically when those three agree; `--unpaired` forces the
//! unpaired test.
//!
//! The statistic compared is the **difference** `D = P_q(c) − P_q(b)` of a design load's
//! percentile between candidate and baseline, from the winds good in both runs joined on
//! `wind_index`. Its interval is a **paired bootstrap** (`bootstrap.rs`):
//! B = 2,000 resamples of the wind indices with replacement (ChaCha8 from a fixed seed, stream
//! b for resample b, so a comparison is reproducible), the *same* indices resampled in both
//! runs, and `D* = P_q(c*) − P_q(b*)` recomputed for each (numpy's linear percentile, as the
//! run's). Their standard deviation is the standard error `se` of D, and the interval is
//! `D ± z·se` with `z` the two-sided normal quantile at the corrected confidence (see
//! *Multiplicity*). Why this method:
//!
//! * An exact distribution-free interval, like the order-statistic one of each run, does not
//!   exist for the difference of two *dependent* samples' quantiles: its distribution
//!   depends on the joint distribution of the pairs, which is what changed. The bootstrap
//!   estimates that distribution from the pairs themselves, whatever their correlation —
//!   from identical (D* = 0 always) to independent (the unpaired variance).
//! * A standard error and a normal quantile, not the resamples' own quantiles: the
//!   corrected confidence of 190 design-load statistics at γ = 0.9 is 0.99947, tails of
//!   2.6e-4 each, which a percentile bootstrap resolves only with tens of thousands of
//!   resamples, while 2,000 estimate the standard error to about 1.6 % (`1/√(2B)`). A sample
//!   quantile is asymptotically normal; in a far tail that the run barely reaches (P99.865
//!   from 3,000 winds, four winds beyond it) the interval is an approximation.
//! * Its cost is B × (design-load outputs × 2 extremes) × 2 runs × N steps of a walk up
//!   each run's sorted peaks: 2,000 × 38 × 2 × 3,000 for the default config, about a
//!   second on two cores.
//! * Identical peaks give D* = 0 in every resample: an exact zero with a zero-wide
//!   interval, `within_noise`, and exit 0.
//!
//! Measured on the default config at 3,000 winds: two runs of *different* seeds forced into
//! pairs (independent pairs, the worst case for the bootstrap's calibration), four pairs of
//! seeds, gave no interval excluding zero among the 4 × 190 design loads (largest separation
//! 0.73) at `--rtol 0`.
//!
//! A paired difference is **changed** when its whole interval lies beyond the tolerance:
//! `D_lower > rtol·|b|` or `D_upper < −rtol·|b|`; **within_tolerance** when the interval
//! excludes zero but not the tolerance; **within_noise** when it holds zero. Requiring the
//! interval, not the estimate, beyond the tolerance means that a change truly within the
//! tolerance is called changed with no more than the interval's error probability: at
//! 3,000 winds a jet 2 % faster moved three design loads' estimates past 2 % with
//! intervals reaching to within 0.2 % of zero. A row's **separation** is `|D|` over the
//! interval's half-width on the side facing zero, above 1 exactly when the interval
//! excludes zero.
//!
//! ## Unpaired (`--unpaired`, or runs of other seeds, sizes or sources)
//!
//! A difference is **changed** only when both hold:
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
//! row `within_noise` on that side. Every row, paired or not, carries these two intervals.
//!
//! ## Envelopes: paired with `window_peaks.parquet`, unpaired otherwise
//!
//! `envelopes.parquet` keeps no per-wind values, only each cell's `min`, percentiles and
//! `max`, and `peaks.parquet` holds each wind's peak over the whole flight, not per window.
//! A run made with `[run] window_peaks = true` also writes every wind's value of every cell
//! (`window_peaks.parquet`, f32). When the runs are paired and both have it, each cell's
//! percentiles are compared wind by wind: the difference of the two runs' sample quantiles
//! over the winds good in both, with the asymptotic standard error of its joint influence
//! function, widened to hold the difference of the sorted samples at every rank where the
//! quantile may lie (`quantile_pairs.rs`), the interval `D ± z·se` at the baseline's γ corrected over
//! the envelope statistics, and the paired rule of the design loads (changed only with the
//! whole interval beyond the tolerance). Not the bootstrap: 2,000 resamples of every cell
//! (8,400 cells × 3,000 winds for the default config) would take minutes. The rows' values
//! and intervals of each run are then the exact order statistics of its window peaks
//! (rounded to f32 as stored, in both runs alike), not the sketch's; the file must agree with
//! `envelopes.parquet` on each cell's good winds, minimum and maximum, and with
//! `design_loads.parquet` on the config and seed, so that it is known to be the run's.
//!
//! Otherwise (unpaired runs, or a run without `window_peaks.parquet`) the envelope cells are
//! compared unpaired, as a screen, with no difference and no minimum detectable change; the
//! report's `envelopes:` line says why.
//!
//! The unpaired interval is found in ranks the same way — the order-statistic indices `lo`, `hi` at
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
//! exact test (unpaired) or the paired one. `min`, `max`, `mean` and `std` are not compared.
//!
//! ## Multiplicity
//!
//! Under no change, two independent γ = 0.9 intervals of a roughly
//! normal estimate are disjoint with probability about 2 %, per statistic. A comparison
//! covers thousands of statistics (190 design-load percentiles and 42,000 envelope
//! percentiles for the default config), so at the run's γ itself noise alone is called a
//! change somewhere nearly every time: two seeds of one config at 2000 winds differed by
//! 12 % in sixteen P90 envelope cells, beyond their intervals and `--rtol`. The intervals
//! are therefore Bonferroni-corrected within each file: with `m` statistics compared in
//! it, each interval is at confidence `1 − (1 − γ)/m`, so a false change anywhere in the
//! file has probability below about `1 − γ`. Paired, the differences' intervals are at the
//! baseline's γ corrected the same way over the design loads. The price: a tail that the
//! run cannot bound at that confidence (P99.865 from a few thousand winds) stays open in
//! the unpaired test, and only a change in the percentiles the run resolves is detected.
//! The confidences used are in the report.
//!
//! ## Minimum detectable change
//!
//! Each design-load row states the smallest relative change the comparison could have
//! told from noise at its corrected confidence, `minimum_detectable_change`: paired, the
//! half-width of the difference's interval over the baseline, `z·se / |b|`; unpaired, the
//! sum of the two runs' interval half-widths over the baseline (the gap the two intervals
//! need to be disjoint), `null` where an interval is open. A change is `changed` when it
//! exceeds about `rtol` plus this (paired: the whole interval beyond `rtol`), or the larger
//! of the two (unpaired: disjoint intervals and an estimate beyond `rtol`). Paired, the spread comes from how differently the winds
//! respond to the change, so it belongs to *this* comparison: it grows with the change (the
//! median over the design loads at P90 to P99.865, 3,000 winds: 1.1-1.7 % for a jet 2 %
//! faster, 1.7-4.0 % for 5 % faster) and is exactly zero for identical runs, whose
//! comparison proves that nothing changed at all. Unpaired it is the power against any
//! change: a median of 12-21 % at P90-P99 for two seeds of the default config at 3,000
//! winds, with P99.865 open. The report gives the largest over the design loads and
//! how many have none.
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
mod bootstrap;
mod compat;
mod convergence;
mod intervals;
pub(crate) mod load;
mod pairing;
pub(crate) mod parquet;
mod quantile_pairs;
mod report;
mod verdict;

pub use bootstrap::{BOOTSTRAP_SEED, RESAMPLES};
pub use compare::{BootstrapSettings, Comparison, Confidences, compare};
pub use convergence::{Convergence, HalfAgreement, convergence, half_of};
pub use intervals::Estimate;
pub use pairing::Mode;
pub use verdict::{Counts, Difference, Verdict};
