//! The judgement of one statistic compared between two runs: changed only when beyond
//! both the noise and the tolerance. The noise is the two runs' intervals overlapping
//! (unpaired) or the paired difference's interval holding zero (paired).

use serde::Serialize;

use super::intervals::{Estimate, separation};
use super::load::RowKey;
use crate::schema::Extreme;

/// What a compared statistic is judged to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Beyond the noise and beyond the tolerance (paired: the whole interval of the
    /// difference beyond it).
    Changed,
    /// Beyond the noise, within the tolerance.
    WithinTolerance,
    /// The intervals overlap (unpaired), or the difference's interval holds zero (paired).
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
    /// `candidate − baseline` from the paired sample with its interval (paired design
    /// loads and envelope cells; `null` otherwise).
    pub difference: Option<Estimate>,
    /// candidate / baseline.
    pub ratio: f64,
    /// The estimated change relative to the baseline, signed: `difference / |baseline|`
    /// when paired, `(candidate − baseline) / |baseline|` otherwise.
    pub relative_change: f64,
    /// |relative_change|.
    pub relative_difference: f64,
    /// Of design loads and paired envelope cells: the smallest relative change this
    /// comparison could tell from noise at its confidence (see the module documentation of
    /// [`crate::check`]); `null` for unpaired envelope cells and where an interval is open.
    pub minimum_detectable_change: Option<f64>,
    /// See [`separation`](super::intervals::separation): above 1 when the intervals are
    /// disjoint, or when the paired difference's interval excludes zero.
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

/// The `file` of design-load rows, which carry a minimum detectable change.
pub(super) const DESIGN_LOADS: &str = "design_loads";
/// The `file` of envelope rows.
pub(super) const ENVELOPES: &str = "envelopes";

/// A [`Difference`] from the two runs' estimates and, when paired, the estimate of the
/// difference itself, which then decides.
pub(super) fn judge(
    file: &'static str,
    key: &RowKey,
    statistic: String,
    [b, c]: [Estimate; 2],
    difference: Option<Estimate>,
    rtol: f64,
) -> Difference {
    let scale = b.value.abs();
    let (separation, change, noise) = match difference {
        // A paired difference is separated from zero, a zero-wide estimate at zero.
        Some(d) => (separation(&Estimate { value: 0.0, lower: 0.0, upper: 0.0 }, &d), d.value, d.half_width()),
        None => (separation(&b, &c), c.value - b.value, b.half_width() + c.half_width()),
    };
    let relative_change = if change == 0.0 { 0.0 } else { change / scale };
    let relative_difference = relative_change.abs();
    // Unpaired, the estimate beyond the tolerance; paired, the whole interval, so that a
    // change within the tolerance is called changed with no more than the interval's error.
    let beyond_tolerance = match difference {
        Some(d) => d.lower > rtol * scale || d.upper < -rtol * scale,
        None => relative_difference > rtol,
    };
    let verdict = if separation <= 1.0 {
        Verdict::WithinNoise
    } else if beyond_tolerance {
        Verdict::Changed
    } else {
        Verdict::WithinTolerance
    };
    let detectable = noise / scale;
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
        difference,
        ratio: c.value / b.value,
        relative_change,
        relative_difference,
        minimum_detectable_change: ((file == DESIGN_LOADS || difference.is_some()) && detectable.is_finite())
            .then_some(detectable),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::load::Output;

    fn paired(difference: Estimate, rtol: f64) -> Difference {
        let key = RowKey {
            output: Output { quantity: "bending_moment".into(), station_bits: Some(60f64.to_bits()) },
            unit: "N*m".into(),
            extreme: Extreme::Max,
            window: None,
        };
        let b = Estimate { value: 100.0, lower: 90.0, upper: 110.0 };
        let c = Estimate { value: 100.0 + difference.value, ..b };
        judge(DESIGN_LOADS, &key, "p90".into(), [b, c], Some(difference), rtol)
    }

    #[test]
    fn a_paired_change_is_changed_only_with_its_whole_interval_beyond_the_tolerance() {
        let e = |value, lower, upper| Estimate { value, lower, upper };
        // +3 % with an interval of ±1.5 %: detected but not surely beyond 2 %.
        let d = paired(e(3.0, 1.5, 4.5), 0.02);
        assert_eq!((d.verdict, d.relative_change, d.minimum_detectable_change), (Verdict::WithinTolerance, 0.03, Some(0.015)));
        assert_eq!(paired(e(3.0, 1.5, 4.5), 0.01).verdict, Verdict::Changed);
        assert_eq!(paired(e(-3.0, -4.5, -1.5), 0.01).verdict, Verdict::Changed);
        // An interval holding zero is noise whatever the estimate.
        assert_eq!(paired(e(3.0, -0.1, 6.1), 0.0).verdict, Verdict::WithinNoise);
        // Identical runs: an exact zero with a zero-wide interval.
        let zero = paired(e(0.0, 0.0, 0.0), 0.0);
        assert_eq!((zero.verdict, zero.separation, zero.minimum_detectable_change), (Verdict::WithinNoise, 0.0, Some(0.0)));
    }
}
