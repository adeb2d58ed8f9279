//! The text reports of a comparison and of a convergence check (their JSON is their
//! serialisation).

use std::fmt::Write as _;

use super::intervals::Estimate;
use super::{Comparison, Convergence, Mode};

fn station_text(s: Option<f64>) -> String {
    s.map_or("-".to_string(), |s| format!("{s}"))
}

fn interval_text(e: &Estimate) -> String {
    let end = |v: f64| if v.is_finite() { format!("{v:.4e}") } else { "open".to_string() };
    format!("[{}, {}]", end(e.lower), end(e.upper))
}

/// A relative change as a signed percentage.
fn percent(x: f64) -> String {
    if x.is_finite() { format!("{:+.2}%", 100.0 * x) } else { "-".to_string() }
}

/// A minimum detectable change as a percentage, `-` where there is none.
fn mdc_text(m: Option<f64>) -> String {
    m.map_or("-".to_string(), |m| format!("{:.2}%", 100.0 * m))
}

impl Comparison {
    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let c = &self.counts;
        let _ = writeln!(
            s,
            "check: {} ({} winds, confidence {}) vs {} ({} winds, confidence {}), rtol {}",
            self.baseline.display(),
            self.baseline_winds,
            self.baseline_confidence,
            self.candidate.display(),
            self.candidate_winds,
            self.candidate_confidence,
            self.rtol
        );
        let _ = writeln!(s, "mode: {} ({})", self.mode.name(), self.mode_reason);
        let _ = writeln!(s, "envelopes: {} ({})", self.envelope_mode.name(), self.envelope_mode_reason);
        match &self.bootstrap {
            Some(b) => {
                let envelopes = match self.envelope_mode {
                    Mode::Paired => "asymptotic standard error of each cell's difference of quantiles",
                    Mode::Unpaired => "each run's intervals",
                };
                let _ = writeln!(
                    s,
                    "design loads: paired bootstrap of each difference over the wind indices ({} resamples, seed {:#x}), intervals at confidence {:.6}; envelopes: {envelopes} at {:.8}",
                    b.resamples, b.seed, b.confidence, self.interval_confidence.envelopes[0]
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "each run's intervals at confidence {:.6} (design loads) and {:.8} (envelopes), corrected for the number of statistics",
                    self.interval_confidence.design_loads[0], self.interval_confidence.envelopes[0]
                );
            }
        }
        let _ = writeln!(
            s,
            "{} statistics: {} changed, {} beyond the noise within the tolerance, {} within the noise (design loads: {} changed of {})",
            c.compared, c.changed, c.within_tolerance, c.within_noise, self.design_load_counts.changed, self.design_load_counts.compared
        );
        let _ = writeln!(
            s,
            "minimum detectable change (mdc) of the design loads: at most {}; {} of {} with an open interval, where no change can be detected",
            mdc_text(self.largest_minimum_detectable_change),
            self.open_design_loads,
            self.design_load_counts.compared
        );
        let _ = writeln!(
            s,
            "{:<16} {:>9} {:>13} {:>4} {:>9} {:>11} {:>11} {:>8} {:>6}  {:<16} {:>7}  {}",
            "quantity", "station_m", "window_s", "ext", "stat", "baseline", "candidate", "change", "sep", "verdict", "mdc", "intervals"
        );
        for r in &self.rows {
            let window = match (r.window_start_s, r.window_end_s) {
                (Some(a), Some(b)) => format!("{a}-{b}"),
                _ => "peak".to_string(),
            };
            let intervals = match &r.difference {
                Some(d) => format!("difference {}", interval_text(d)),
                None => format!("{} {}", interval_text(&r.baseline), interval_text(&r.candidate)),
            };
            let _ = writeln!(
                s,
                "{:<16} {:>9} {:>13} {:>4} {:>9} {:>11.4e} {:>11.4e} {:>8} {:>6.2}  {:<16} {:>7}  {intervals}",
                r.quantity,
                station_text(r.station_m),
                window,
                r.extreme.name(),
                r.statistic,
                r.baseline.value,
                r.candidate.value,
                percent(r.relative_change),
                r.separation,
                r.verdict.name(),
                mdc_text(r.minimum_detectable_change),
            );
        }
        let _ = writeln!(s, "verdict: {}", self.verdict);
        s
    }
}

impl Convergence {
    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "check --convergence: {} ({} winds in halves A and B by a hash of the wind index; confidence {}, halves {:.6}), precision {}",
            self.run.display(),
            self.winds,
            self.confidence,
            self.half_confidence,
            self.precision
        );
        let _ = writeln!(
            s,
            "{:<16} {:>9} {:>4} {:>9} {:>11} {:>11} {:>11} {:>6} {:>9} {:>14}",
            "quantity", "station_m", "ext", "stat", "all", "half A", "half B", "sep", "rel_hw", "N_needed (est)"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "{:<16} {:>9} {:>4} {:>9} {:>11.4e} {:>11.4e} {:>11.4e} {:>6.2} {:>9.2e} {:>14}",
                r.quantity,
                station_text(r.station_m),
                r.extreme.name(),
                r.statistic,
                r.all.value,
                r.half_a.value,
                r.half_b.value,
                r.separation,
                r.relative_half_width,
                r.needed_winds_estimate.map_or("-".to_string(), |n| n.to_string())
            );
        }
        let needed = self.needed_winds_estimate.map_or("-".to_string(), |n| n.to_string());
        let _ = writeln!(
            s,
            "halves {}: {} of {} statistics disagree; estimated winds for precision {} everywhere: {needed}",
            if self.agree { "agree" } else { "disagree" },
            self.disagreeing,
            self.rows.len(),
            self.precision
        );
        s
    }
}
