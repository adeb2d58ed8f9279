//! The output schema: the names of a run's files, of their columns, of the values that key
//! their rows, and of the two extremes every statistic is given for.
//!
//! The Parquet writers ([`crate::batch::outputs`]) and the reader that compares runs
//! ([`crate::check`]) both spell every name through this module, so that a file written by
//! one version is read back by the same names; renaming a column here renames it for both.

/// Per-wind peaks: one row per wind and output.
pub const PEAKS_FILE: &str = "peaks.parquet";
/// Design loads: one row per output and extreme.
pub const DESIGN_LOADS_FILE: &str = "design_loads.parquet";
/// Envelopes: one row per envelope output, window and extreme.
pub const ENVELOPES_FILE: &str = "envelopes.parquet";
/// Exceedance of the allowables: one row per output with an allowable, then one overall
/// (written only when the config has allowables).
pub const EXCEEDANCE_FILE: &str = "exceedance.parquet";
/// Every wind's window extremes of every envelope output: one row per wind and window
/// (written only with `[run] window_peaks = true`).
pub const WINDOW_PEAKS_FILE: &str = "window_peaks.parquet";

/// Column names of the run's files.
pub mod column {
    /// Index of the wind in the ensemble (`peaks.parquet`).
    pub const WIND_INDEX: &str = "wind_index";
    /// Label of the wind's source (`peaks.parquet`).
    pub const SOURCE: &str = "source";
    /// [`super::STATUS_OK`] or [`super::STATUS_FAILED`] (`peaks.parquet`).
    pub const STATUS: &str = "status";
    /// Why a wind failed, null for good winds (`peaks.parquet`).
    pub const FAILURE: &str = "failure";
    /// The output's quantity.
    pub const QUANTITY: &str = "quantity";
    /// The output's station, m (null for vehicle-level quantities).
    pub const STATION_M: &str = "station_m";
    /// The unit of the row's values.
    pub const UNIT: &str = "unit";
    /// Which extreme a statistics row is about ([`super::Extreme::name`]).
    pub const EXTREME: &str = "extreme";
    /// The largest value: a wind's peak maximum, or an envelope cell's largest value.
    pub const MAX: &str = "max";
    /// Time of a wind's peak maximum, s (`peaks.parquet`).
    pub const MAX_TIME_S: &str = "max_time_s";
    /// The smallest value: a wind's peak minimum, or an envelope cell's smallest value.
    pub const MIN: &str = "min";
    /// Time of a wind's peak minimum, s (`peaks.parquet`).
    pub const MIN_TIME_S: &str = "min_time_s";
    /// Winds a statistic is over (failed winds excluded).
    pub const N_WINDS: &str = "n_winds";
    /// Start of an envelope window, s.
    pub const WINDOW_START_S: &str = "window_start_s";
    /// End of an envelope window, s.
    pub const WINDOW_END_S: &str = "window_end_s";
    /// Mean of an envelope cell.
    pub const MEAN: &str = "mean";
    /// Sample standard deviation of an envelope cell.
    pub const STD: &str = "std";
    /// The bound on an envelope row's percentile rank errors, as a fraction of `n_winds`.
    pub const RANK_ERROR: &str = "rank_error";
    /// A wind's margin on its output's allowable, `allowable / |peak| − 1` (`peaks.parquet`,
    /// with allowables only; null without an allowable or for a failed wind).
    pub const MARGIN: &str = "margin";
    /// Winds with a negative margin (`exceedance.parquet`).
    pub const EXCEEDING: &str = "exceeding";
    /// `exceeding / n_winds` (`exceedance.parquet`).
    pub const FRACTION: &str = "fraction";
    /// Lower end of the fraction's two-sided Clopper–Pearson interval (`exceedance.parquet`).
    pub const FRACTION_LOWER: &str = "fraction_lower";
    /// Upper end of the fraction's two-sided Clopper–Pearson interval (`exceedance.parquet`).
    pub const FRACTION_UPPER: &str = "fraction_upper";
    /// The fraction's one-sided Clopper–Pearson upper bound (`exceedance.parquet`).
    pub const FRACTION_UPPER_BOUND: &str = "fraction_upper_bound";
    /// Smallest margin over the winds (`exceedance.parquet`).
    pub const MIN_MARGIN: &str = "min_margin";
}

/// [`column::STATUS`] of a wind that was simulated.
pub const STATUS_OK: &str = "ok";
/// [`column::STATUS`] of a wind that failed.
pub const STATUS_FAILED: &str = "failed";

/// Unit of the value columns of a long-form table, whose rows mix quantities.
pub const UNIT_OF_ROW: &str = "see column `unit`";
/// Unit of a share of a row's winds.
pub const FRACTION_OF_WINDS: &str = "fraction of n_winds";
/// Unit of [`column::RANK_ERROR`].
pub const RANK_ERROR_UNIT: &str = FRACTION_OF_WINDS;
/// Unit of a margin: a ratio, dimensionless.
pub const MARGIN_UNIT: &str = "1";
/// [`column::QUANTITY`] of the overall row of `exceedance.parquet`: the winds that exceed
/// at least one allowable.
pub const ANY_ALLOWABLE: &str = "any_allowable";

/// The two extremes every statistic is given for: the upper tail of the maxima and the
/// lower tail of the minima. Serialised, and written in [`column::EXTREME`], as its
/// [`Extreme::name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Extreme {
    /// The maxima, `max`.
    Max,
    /// The minima, `min`.
    Min,
}

impl Extreme {
    /// Both, in the order rows are written.
    pub const BOTH: [Extreme; 2] = [Extreme::Max, Extreme::Min];

    /// `max` or `min`.
    pub fn name(self) -> &'static str {
        match self {
            Extreme::Max => "max",
            Extreme::Min => "min",
        }
    }

    /// The extreme named `name`, if it is one.
    pub fn parse(name: &str) -> Option<Extreme> {
        Extreme::BOTH.into_iter().find(|x| x.name() == name)
    }

    /// The level of percentile `q` on this extreme's own tail: `q` for maxima, `1 − q` for
    /// minima (the P99 of the minima is the value 1 % of the winds go below).
    pub fn level(self, q: f64) -> f64 {
        match self {
            Extreme::Max => q,
            Extreme::Min => 1.0 - q,
        }
    }
}

/// Column name of a percentile: 0.99865 → `p99_865`.
pub fn percentile_name(q: f64) -> String {
    let text = format!("{:.6}", q * 100.0);
    let text = text.trim_end_matches('0').trim_end_matches('.');
    format!("p{}", text.replace('.', "_"))
}

/// Column name of a design load's one-sided confidence bound at percentile `q`.
pub fn bound_name(q: f64) -> String {
    format!("{}_bound", percentile_name(q))
}

/// Column name of the winds a design load's bound at percentile `q` needs.
pub fn bound_min_n_name(q: f64) -> String {
    format!("{}_bound_min_n", percentile_name(q))
}

/// Column name of an envelope output's window `extreme` in `window_peaks.parquet`:
/// `bending_moment@60m_max`, or `angle_of_attack_max` for a vehicle-level quantity. The
/// name alone keys the column, so a reader finds an envelope cell's column without parsing.
pub fn window_peak_name(quantity: &str, station_m: Option<f64>, extreme: Extreme) -> String {
    match station_m {
        Some(s) => format!("{quantity}@{s}m_{}", extreme.name()),
        None => format!("{quantity}_{}", extreme.name()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_names() {
        assert_eq!(percentile_name(0.5), "p50");
        assert_eq!(percentile_name(0.99865), "p99_865");
        assert_eq!(percentile_name(0.999), "p99_9");
        assert_eq!(percentile_name(0.9), "p90");
    }

    #[test]
    fn extremes_by_name() {
        for x in Extreme::BOTH {
            assert_eq!(Extreme::parse(x.name()), Some(x));
        }
        assert_eq!(Extreme::parse("mean"), None);
        assert_eq!(serde_json::to_string(&Extreme::Min).unwrap(), "\"min\"");
    }
}
