//! Whether two runs can be compared wind by wind: the same master seed, the same number of
//! winds and the same member identities (the source of every wind index). Then wind K is
//! the same random draw in both runs whatever the sources' parameters, and the two runs'
//! peaks of wind K differ only by what changed.

use serde::Serialize;

use super::load::Run;
use crate::schema::WINDOW_PEAKS_FILE;

/// How the two runs are compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Wind by wind: a paired bootstrap of each design load's difference, and of each
    /// envelope cell's the asymptotic standard error of its quantiles' difference.
    Paired,
    /// Each run's own intervals, which must not overlap.
    Unpaired,
}

impl Mode {
    /// The mode as the report names it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Paired => "paired",
            Mode::Unpaired => "unpaired",
        }
    }
}

/// The mode of comparing `base` with `cand`, and why; `unpaired` forces [`Mode::Unpaired`].
pub(super) fn pairing(base: &Run, cand: &Run, unpaired: bool) -> (Mode, String) {
    let unpaired_because = |why: String| (Mode::Unpaired, why);
    if unpaired {
        return unpaired_because("--unpaired was given".to_string());
    }
    let (Some(bs), Some(cs)) = (&base.seed, &cand.seed) else {
        return unpaired_because("a run does not record its seed (`windload.seed`)".to_string());
    };
    if bs != cs {
        return unpaired_because(format!("the seeds differ ({bs} and {cs}): wind K is another draw in each run"));
    }
    if base.winds != cand.winds {
        return unpaired_because(format!("the numbers of winds differ ({} and {})", base.winds, cand.winds));
    }
    let differing = base.members.iter().zip(&cand.members).find(|(b, c)| b != c);
    if let Some(((bi, b), (ci, c))) = differing {
        let why = if bi == ci {
            format!("wind {bi} is from {b} in the baseline but from {c} in the candidate: the ensembles' sources differ")
        } else {
            format!("wind {} is in one run's peaks only", bi.min(ci))
        };
        return unpaired_because(why);
    }
    if base.members.len() != cand.members.len() {
        return unpaired_because(format!(
            "the runs' peaks hold {} and {} winds",
            base.members.len(),
            cand.members.len()
        ));
    }
    (
        Mode::Paired,
        format!(
            "the same seed ({bs}), {} winds and the same source for every wind: wind K is the same draw in both runs",
            base.winds
        ),
    )
}

/// How the envelope cells are compared, and why: paired when the runs are and both have
/// every wind's window extremes (`window_peaks.parquet`), each run's own intervals otherwise.
pub(super) fn envelope_pairing(mode: Mode, base: &Run, cand: &Run) -> (Mode, String) {
    let missing = |run: &str| {
        (
            Mode::Unpaired,
            format!("the {run} has no {WINDOW_PEAKS_FILE}, every wind's window extremes (written with `[run] window_peaks = true`)"),
        )
    };
    match (mode, &base.window_peaks, &cand.window_peaks) {
        (Mode::Unpaired, _, _) => (Mode::Unpaired, "the runs are compared unpaired".to_string()),
        (Mode::Paired, None, _) => missing("baseline"),
        (Mode::Paired, _, None) => missing("candidate"),
        (Mode::Paired, Some(_), Some(_)) => {
            (Mode::Paired, format!("both runs have {WINDOW_PEAKS_FILE}: each cell's values are paired by wind"))
        }
    }
}
