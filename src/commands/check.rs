//! `windload check --baseline DIR --candidate DIR [--unpaired]`: two runs' design loads and
//! envelopes compared beyond Monte Carlo noise, wind by wind when the runs share their draws
//! (exit code 1 when changed, 2 when not comparable); or
//! `windload check --convergence DIR`: one run's halves compared (exit code 1 when they
//! disagree). See [`crate::check`].

use std::path::PathBuf;

use clap::{ArgGroup, Args};

use super::{Status, out, outln};
use crate::error::Result;

/// The arguments of `windload check`.
#[derive(Args)]
#[command(group(ArgGroup::new("mode").required(true).args(["baseline", "convergence"])))]
pub struct CheckArgs {
    /// The reference run directory.
    #[arg(long, requires = "candidate")]
    baseline: Option<PathBuf>,
    /// The run directory judged against the baseline.
    #[arg(long, requires = "baseline")]
    candidate: Option<PathBuf>,
    /// One run directory: split its winds in two halves (by a hash of the wind index) and compare them.
    #[arg(long, conflicts_with_all = ["baseline", "candidate", "rtol", "top"])]
    convergence: Option<PathBuf>,
    /// Smallest relative difference that counts as a change.
    #[arg(long, default_value_t = 0.02)]
    rtol: f64,
    /// Compare each run's own intervals even when the runs share their seed, size and
    /// sources (by default such runs are compared wind by wind).
    #[arg(long, conflicts_with = "convergence")]
    unpaired: bool,
    /// Relative precision for the needed-winds estimate (--convergence).
    #[arg(long, default_value_t = 0.01, requires = "convergence")]
    precision: f64,
    /// Rows of the report, the most significant first.
    #[arg(long, default_value_t = 20)]
    top: usize,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// What `windload check` compares.
enum CheckChoice {
    /// A candidate run against a baseline run.
    Runs { baseline: PathBuf, candidate: PathBuf, rtol: f64, top: usize, unpaired: bool },
    /// The two halves of one run.
    Convergence { dir: PathBuf, precision: f64 },
}

impl CheckArgs {
    /// Which comparison (clap requires `--baseline` with `--candidate`, or `--convergence`).
    fn resolve(self) -> CheckChoice {
        match (self.convergence, self.baseline, self.candidate) {
            (Some(dir), _, _) => CheckChoice::Convergence { dir, precision: self.precision },
            (None, Some(baseline), Some(candidate)) => {
                CheckChoice::Runs { baseline, candidate, rtol: self.rtol, top: self.top, unpaired: self.unpaired }
            }
            _ => unreachable!("clap requires --baseline with --candidate, or --convergence"),
        }
    }
}

/// Run `windload check`.
pub fn run(args: CheckArgs) -> Result<Status> {
    let json = args.json;
    match args.resolve() {
        CheckChoice::Runs { baseline, candidate, rtol, top, unpaired } => {
            let comparison = crate::check::compare(&baseline, &candidate, rtol, top, unpaired)?;
            if json {
                outln!("{}", serde_json::to_string_pretty(&comparison).expect("comparison serialises"));
            } else {
                out!("{}", comparison.table());
            }
            if comparison.counts.changed > 0 {
                return Ok(Status::Failed(format!(
                    "{} of {} statistics changed beyond the noise and --rtol {rtol} ({} comparison)",
                    comparison.counts.changed,
                    comparison.counts.compared,
                    comparison.mode.name()
                )));
            }
        }
        CheckChoice::Convergence { dir, precision } => {
            let report = crate::check::convergence(&dir, precision)?;
            if json {
                outln!("{}", serde_json::to_string_pretty(&report).expect("report serialises"));
            } else {
                out!("{}", report.table());
            }
            if !report.agree {
                return Ok(Status::Failed(format!(
                    "the halves of {} disagree beyond the noise in {} of {} design-load statistics",
                    dir.display(),
                    report.disagreeing,
                    report.rows.len()
                )));
            }
        }
    }
    Ok(Status::Passed)
}
