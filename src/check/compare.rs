//! Comparing two runs: every percentile of every design load and envelope cell judged,
//! with intervals Bonferroni-corrected within each file; the design loads wind by wind
//! (paired) when the runs share their draws, and the envelope cells too when both runs
//! have `window_peaks.parquet`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use super::bootstrap::{BOOTSTRAP_SEED, Paired, RESAMPLES, bootstrap};
use super::compat::incompatibility;
use super::intervals::{Estimate, Intervals, corrected, interpolate};
use super::load::{EnvelopeCell, Run};
use super::pairing::{Mode, envelope_pairing, pairing};
use super::quantile_pairs::paired_quantile_differences;
use super::verdict::{Counts, DESIGN_LOADS, Difference, ENVELOPES, Verdict, count, judge};
use crate::error::{Error, Result};
use crate::schema::percentile_name;

/// Per-interval confidences, `[baseline, candidate]`, of each file's statistics.
#[derive(Debug, Clone, Serialize)]
pub struct Confidences {
    /// Of the design loads.
    pub design_loads: [f64; 2],
    /// Of the envelope percentiles.
    pub envelopes: [f64; 2],
}

/// The paired bootstrap's settings, reported so that a comparison can be repeated.
#[derive(Debug, Clone, Serialize)]
pub struct BootstrapSettings {
    /// Resamples of the wind indices.
    pub resamples: usize,
    /// Seed of the resamples (ChaCha8, stream = resample number).
    pub seed: u64,
    /// Confidence of each difference's interval: the baseline's, Bonferroni-corrected over
    /// the design-load statistics.
    pub confidence: f64,
}

/// The result of comparing two runs.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Baseline directory.
    pub baseline: PathBuf,
    /// Candidate directory.
    pub candidate: PathBuf,
    /// How the design loads were compared: `paired` or `unpaired`.
    pub mode: Mode,
    /// Why that mode.
    pub mode_reason: String,
    /// Of the paired mode; `null` unpaired.
    pub bootstrap: Option<BootstrapSettings>,
    /// How the envelope cells were compared: `paired` (the runs are, and both have
    /// `window_peaks.parquet`) or `unpaired`.
    pub envelope_mode: Mode,
    /// Why that mode.
    pub envelope_mode_reason: String,
    /// Relative tolerance.
    pub rtol: f64,
    /// Winds of each run (`windload.winds`).
    pub baseline_winds: u64,
    /// Winds of the candidate.
    pub candidate_winds: u64,
    /// Confidence of the baseline's intervals.
    pub baseline_confidence: f64,
    /// Confidence of the candidate's intervals.
    pub candidate_confidence: f64,
    /// The Bonferroni-corrected confidence of each interval, per file.
    pub interval_confidence: Confidences,
    /// `stable` or `changed`.
    pub verdict: &'static str,
    /// Verdict counts over all statistics.
    pub counts: Counts,
    /// Verdict counts of the design loads alone.
    pub design_load_counts: Counts,
    /// The largest minimum detectable change over the design loads whose intervals are
    /// closed (`null` if none).
    pub largest_minimum_detectable_change: Option<f64>,
    /// Design-load statistics with no minimum detectable change: an interval is open (a
    /// tail the run cannot bound), so no change there can be detected.
    pub open_design_loads: usize,
    /// The most significant differences, by separation, most first.
    pub rows: Vec<Difference>,
}

/// Compare the design loads and envelopes of two run directories, paired when they share
/// their draws unless `unpaired`; `top` rows are kept.
///
/// # Errors
/// [`Error::Input`] when a file is missing or unreadable, or the runs are not comparable.
pub fn compare(baseline: &Path, candidate: &Path, rtol: f64, top: usize, unpaired: bool) -> Result<Comparison> {
    if !(rtol >= 0.0 && rtol.is_finite()) {
        return Err(Error::Input(format!("--rtol {rtol}: a relative tolerance must be zero or positive")));
    }
    let base = Run::read(baseline)?;
    let cand = Run::read(candidate)?;
    if let Some(reason) = incompatibility(&base, &cand) {
        return Err(Error::Input(format!(
            "{} and {} are not comparable: {reason}",
            baseline.display(),
            candidate.display()
        )));
    }
    let names: Vec<String> = base.percentiles.iter().map(|&q| percentile_name(q)).collect();
    let mut rows = Vec::new();
    let mut cache = Intervals::default();
    let design_family = base.design.len() * names.len();
    let envelope_family = base.envelopes.len() * names.len();
    let (bd, cd) = (corrected(base.confidence, design_family), corrected(cand.confidence, design_family));
    let (be, ce) = (corrected(base.confidence, envelope_family), corrected(cand.confidence, envelope_family));
    let (mut mode, mut mode_reason) = pairing(&base, &cand, unpaired);
    let levels: Vec<Vec<f64>> =
        base.design.iter().map(|(key, _)| base.percentiles.iter().map(|&q| key.extreme.level(q)).collect()).collect();
    let differences = if mode == Mode::Paired {
        let series = base
            .design
            .iter()
            .zip(&levels)
            .map(|((key, _), l)| {
                let (b, c) = base.paired_peaks(&cand, key)?;
                Ok((!b.is_empty()).then(|| Paired::new(&b, &c, l)))
            })
            .collect::<Result<Option<Vec<_>>>>()?;
        if series.is_none() {
            (mode, mode_reason) = (Mode::Unpaired, "no wind is good in both runs".to_string());
        }
        series.map(|s| bootstrap(&s, RESAMPLES))
    } else {
        None
    };
    let cand_design: HashMap<_, _> = cand.design.iter().map(|(k, _)| (k.id(), k)).collect();
    for (row, (key, _)) in base.design.iter().enumerate() {
        let ckey = cand_design[&key.id()];
        let (bs, cs) = (base.sorted_peaks(key, |_| true)?, cand.sorted_peaks(ckey, |_| true)?);
        for (k, (&l, name)) in levels[row].iter().zip(&names).enumerate() {
            let b = Estimate::order_statistics(&bs, l, bd, &mut cache);
            let c = Estimate::order_statistics(&cs, l, cd, &mut cache);
            let d = differences.as_ref().map(|d| Estimate::paired(d[row][k], bd));
            rows.push(judge(DESIGN_LOADS, key, name.clone(), [b, c], d, rtol));
        }
    }
    let design_load_counts = count(&rows);
    let largest_minimum_detectable_change =
        rows.iter().filter_map(|r| r.minimum_detectable_change).max_by(f64::total_cmp);
    let open_design_loads = rows.iter().filter(|r| r.minimum_detectable_change.is_none()).count();
    let cand_cells: HashMap<_, _> = cand.envelopes.iter().enumerate().map(|(i, c)| (c.key.id(), i)).collect();
    let (envelope_mode, envelope_mode_reason) = envelope_pairing(mode, &base, &cand);
    match (envelope_mode, &base.window_peaks, &cand.window_peaks) {
        (Mode::Paired, Some(bw), Some(cw)) => {
            let judged: Vec<Vec<_>> = base
                .envelopes
                .par_iter()
                .zip(bw)
                .map_init(Intervals::default, |cache, (bc, bv)| {
                    let cv = &cw[cand_cells[&bc.key.id()]];
                    let levels: Vec<f64> = base.percentiles.iter().map(|&q| bc.key.extreme.level(q)).collect();
                    let (pb, pc): (Vec<f64>, Vec<f64>) =
                        bv.iter().zip(cv).filter(|(b, c)| !b.is_nan() && !c.is_nan()).map(|(&b, &c)| (b as f64, c as f64)).unzip();
                    let differences = paired_quantile_differences(&pb, &pc, &levels, be, cache);
                    let sorted = |v: &[f32]| {
                        let mut s: Vec<f64> = v.iter().filter(|x| !x.is_nan()).map(|&x| x as f64).collect();
                        s.sort_by(f64::total_cmp);
                        s
                    };
                    let (sb, sc) = (sorted(bv), sorted(cv));
                    levels
                        .iter()
                        .zip(&names)
                        .zip(differences)
                        .map(|((&l, name), d)| {
                            let b = Estimate::order_statistics(&sb, l, be, cache);
                            let c = Estimate::order_statistics(&sc, l, ce, cache);
                            judge(ENVELOPES, &bc.key, name.clone(), [b, c], Some(Estimate::paired(d, be)), rtol)
                        })
                        .collect()
                })
                .collect();
            rows.extend(judged.into_iter().flatten());
        }
        _ => {
            for bc in &base.envelopes {
                let cc = &cand.envelopes[cand_cells[&bc.key.id()]];
                for (&q, name) in base.percentiles.iter().zip(&names) {
                    let l = bc.key.extreme.level(q);
                    let value = |cell: &EnvelopeCell| interpolate(&cell.points, l);
                    let b = Estimate::envelope(bc, l, value(bc), be, &mut cache);
                    let c = Estimate::envelope(cc, l, value(cc), ce, &mut cache);
                    rows.push(judge(ENVELOPES, &bc.key, name.clone(), [b, c], None, rtol));
                }
            }
        }
    }
    let counts = count(&rows);
    // Changed first, then by separation; ties (open intervals) by the relative difference.
    rows.sort_by(|a, b| {
        (b.verdict == Verdict::Changed)
            .cmp(&(a.verdict == Verdict::Changed))
            .then(b.separation.total_cmp(&a.separation))
            .then(b.relative_difference.total_cmp(&a.relative_difference))
    });
    rows.truncate(top);
    Ok(Comparison {
        baseline: baseline.to_path_buf(),
        candidate: candidate.to_path_buf(),
        mode,
        mode_reason,
        bootstrap: differences.is_some().then_some(BootstrapSettings { resamples: RESAMPLES, seed: BOOTSTRAP_SEED, confidence: bd }),
        envelope_mode,
        envelope_mode_reason,
        rtol,
        baseline_winds: base.winds,
        candidate_winds: cand.winds,
        baseline_confidence: base.confidence,
        candidate_confidence: cand.confidence,
        interval_confidence: Confidences { design_loads: [bd, cd], envelopes: [be, ce] },
        verdict: if counts.changed > 0 { "changed" } else { "stable" },
        counts,
        design_load_counts,
        largest_minimum_detectable_change,
        open_design_loads,
        rows,
    })
}
