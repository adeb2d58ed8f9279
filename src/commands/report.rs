//! `windload report RUN_DIR --out report.html [--stations K]`: a run's outputs as one
//! self-contained HTML page (see [`crate::report`]).

use std::path::PathBuf;

use clap::Args;

use super::{Status, outln};
use crate::error::Result;
use crate::report::{DEFAULT_STATIONS, write_report};

/// The arguments of `windload report`.
#[derive(Args)]
pub struct ReportArgs {
    /// The run directory (the --out of `windload run` or `windload merge`).
    run_dir: PathBuf,
    /// The HTML file to write.
    #[arg(long)]
    out: PathBuf,
    /// Stations per quantity whose envelopes are drawn, the most loaded first (every
    /// vehicle-level output is drawn; the design-load chart and table show every station).
    #[arg(long, default_value_t = DEFAULT_STATIONS)]
    stations: usize,
}

/// Run `windload report`.
pub fn run(args: ReportArgs) -> Result<Status> {
    let written = write_report(&args.run_dir, &args.out, args.stations)?;
    outln!(
        "wrote {} ({} bytes): {} design-load rows, {} charts, envelopes of {} of {} outputs",
        args.out.display(),
        written.bytes,
        written.design_rows,
        written.charts,
        written.envelopes_drawn,
        written.envelope_outputs
    );
    Ok(Status::Passed)
}
