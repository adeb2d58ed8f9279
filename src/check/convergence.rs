//! The convergence of one run: its winds split in two halves by a hash of the wind index,
//! the halves' design loads compared, and the winds a precision needs estimated.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::intervals::{Estimate, Intervals, corrected, separation};
use super::load::Run;
use crate::error::{Error, Result};
use crate::schema::{Extreme, percentile_name};

/// One design-load percentile of a run and of its two halves.
#[derive(Debug, Clone, Serialize)]
pub struct HalfAgreement {
    /// Quantity.
    pub quantity: String,
    /// Station, m.
    pub station_m: Option<f64>,
    /// Unit.
    pub unit: String,
    /// `max` or `min`.
    pub extreme: Extreme,
    /// Percentile column.
    pub statistic: String,
    /// The whole run.
    pub all: Estimate,
    /// The winds of half A ([`half_of`] false).
    pub half_a: Estimate,
    /// The winds of half B.
    pub half_b: Estimate,
    /// Of the halves' intervals (above 1: disjoint).
    pub separation: f64,
    /// The halves' intervals overlap.
    pub agree: bool,
    /// The whole run's interval half-width over |value|.
    pub relative_half_width: f64,
    /// Estimated winds for the requested precision (see the module documentation);
    /// `null` where the interval is open or the value zero.
    pub needed_winds_estimate: Option<u64>,
}

/// The convergence report of one run.
#[derive(Debug, Clone, Serialize)]
pub struct Convergence {
    /// Run directory.
    pub run: PathBuf,
    /// Winds in the run (`windload.winds`).
    pub winds: u64,
    /// Confidence of the whole run's intervals (the run's), which the needed winds refer to.
    pub confidence: f64,
    /// Confidence of each half's intervals, Bonferroni-corrected over the statistics.
    pub half_confidence: f64,
    /// Requested relative precision.
    pub precision: f64,
    /// Every pair of halves agrees.
    pub agree: bool,
    /// Statistics whose halves disagree.
    pub disagreeing: usize,
    /// The largest needed-winds estimate over all statistics (`null` if none).
    pub needed_winds_estimate: Option<u64>,
    /// Per design load and percentile.
    pub rows: Vec<HalfAgreement>,
}

/// Which half of the split a wind belongs to: the top bit of SplitMix64's finaliser of its
/// index, a fixed pseudo-random assignment that no ordering of sources or members follows.
pub fn half_of(wind_index: u64) -> bool {
    let mut z = wind_index.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) >> 63 == 1
}

/// Split the run's winds in two halves by [`half_of`] and compare the halves' design loads.
///
/// # Errors
/// [`Error::Input`] when a file is missing or unreadable or `precision` is not positive.
pub fn convergence(dir: &Path, precision: f64) -> Result<Convergence> {
    if !(precision > 0.0 && precision.is_finite()) {
        return Err(Error::Input(format!("--precision {precision}: a relative precision must be positive")));
    }
    let run = Run::read(dir)?;
    let mut rows = Vec::new();
    let mut cache = Intervals::default();
    let half_confidence = corrected(run.confidence, run.design.len() * run.percentiles.len());
    for (key, _) in &run.design {
        let all = run.sorted_peaks(key, |_| true)?;
        let half_a = run.sorted_peaks(key, |i| !half_of(i))?;
        let half_b = run.sorted_peaks(key, half_of)?;
        for &q in &run.percentiles {
            let l = key.extreme.level(q);
            let a = Estimate::order_statistics(&all, l, run.confidence, &mut cache);
            let a_half = Estimate::order_statistics(&half_a, l, half_confidence, &mut cache);
            let b_half = Estimate::order_statistics(&half_b, l, half_confidence, &mut cache);
            let separation = separation(&a_half, &b_half);
            let relative_half_width = a.half_width() / a.value.abs();
            let needed = (relative_half_width.is_finite())
                .then(|| (all.len() as f64 * (relative_half_width / precision).powi(2)).ceil() as u64);
            rows.push(HalfAgreement {
                quantity: key.output.quantity.clone(),
                station_m: key.output.station(),
                unit: key.unit.clone(),
                extreme: key.extreme,
                statistic: percentile_name(q),
                all: a,
                half_a: a_half,
                half_b: b_half,
                separation,
                agree: separation <= 1.0,
                relative_half_width,
                needed_winds_estimate: needed,
            });
        }
    }
    let disagreeing = rows.iter().filter(|r| !r.agree).count();
    Ok(Convergence {
        run: dir.to_path_buf(),
        winds: run.winds,
        confidence: run.confidence,
        half_confidence,
        precision,
        agree: disagreeing == 0,
        disagreeing,
        needed_winds_estimate: rows.iter().filter_map(|r| r.needed_winds_estimate).max(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halves_are_balanced_and_not_periodic() {
        let b: Vec<bool> = (0..10_000u64).map(half_of).collect();
        let share = b.iter().filter(|&&x| x).count();
        assert!((4800..=5200).contains(&share), "{share} of 10000 in half B");
        // Every residue of a period a source might cycle with is split too.
        for period in [2usize, 4, 9] {
            for r in 0..period {
                let class: Vec<bool> = b.iter().skip(r).step_by(period).copied().collect();
                let share = class.iter().filter(|&&x| x).count() as f64 / class.len() as f64;
                assert!((0.4..=0.6).contains(&share), "period {period} residue {r}: {share}");
            }
        }
    }
}
