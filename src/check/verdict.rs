//! The judgement of one statistic compared between two runs: changed only when beyond
//! both the noise (disjoint intervals) and the tolerance.

use serde::Serialize;

use super::intervals::{Estimate, separation};
use super::load::RowKey;
use crate::schema::Extreme;

/// What a compared statistic is judged to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Beyond the noise and beyond the tolerance.
    Changed,
    /// Beyond the noise, within the tolerance.
    WithinTolerance,
    /// The intervals overlap.
    WithinNoise,
}

impl Verdict {
    pub(super) fn name(self) -> &'static str {
        match self {
            Verdict::Changed => "changed",
            Verdict::WithinTolerance => "within_tolerance",
            Verdict::WithinNoise => "within_noise",
        }
    }
}

/// One statistic of one output compared between the runs.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    /// `design_loads` or `envelopes`.
    pub file: &'static str,
    /// Quantity.
    pub quantity: String,
    /// Station, m (`null` for vehicle-level quantities).
    pub station_m: Option<f64>,
    /// Unit.
    pub unit: String,
    /// `max` or `min`.
    pub extreme: Extreme,
    /// Envelope window start, s (`null` for design loads: the peak over the flight).
    pub window_start_s: Option<f64>,
    /// Envelope window end, s.
    pub window_end_s: Option<f64>,
    /// Percentile column, e.g. `p99_865`.
    pub statistic: String,
    /// Baseline value and interval.
    pub baseline: Estimate,
    /// Candidate value and interval.
    pub candidate: Estimate,
    /// candidate / baseline.
    pub ratio: f64,
    /// |candidate − baseline| / |baseline|.
    pub relative_difference: f64,
    /// See [`separation`](super::intervals::separation): above 1 when the intervals are disjoint.
    pub separation: f64,
    /// The judgement.
    pub verdict: Verdict,
}

/// Counts of the verdicts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Counts {
    /// Statistics compared.
    pub compared: usize,
    /// Judged changed.
    pub changed: usize,
    /// Beyond the noise, within the tolerance.
    pub within_tolerance: usize,
    /// Within the noise.
    pub within_noise: usize,
}

/// A [`Difference`] from the two estimates.
pub(super) fn judge(file: &'static str, key: &RowKey, statistic: String, b: Estimate, c: Estimate, rtol: f64) -> Difference {
    let separation = separation(&b, &c);
    let relative_difference = if b.value == c.value { 0.0 } else { (c.value - b.value).abs() / b.value.abs() };
    let verdict = if separation <= 1.0 {
        Verdict::WithinNoise
    } else if relative_difference > rtol {
        Verdict::Changed
    } else {
        Verdict::WithinTolerance
    };
    Difference {
        file,
        quantity: key.output.quantity.clone(),
        station_m: key.output.station(),
        unit: key.unit.clone(),
        extreme: key.extreme,
        window_start_s: key.window.map(|w| w.0),
        window_end_s: key.window.map(|w| w.1),
        statistic,
        baseline: b,
        candidate: c,
        ratio: c.value / b.value,
        relative_difference,
        separation,
        verdict,
    }
}

pub(super) fn count(rows: &[Difference]) -> Counts {
    let mut c = Counts { compared: rows.len(), ..Counts::default() };
    for r in rows {
        match r.verdict {
            Verdict::Changed => c.changed += 1,
            Verdict::WithinTolerance => c.within_tolerance += 1,
            Verdict::WithinNoise => c.within_noise += 1,
        }
    }
    c
}
