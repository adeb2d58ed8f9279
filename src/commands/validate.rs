//! `windload validate CONFIG --wind FILE [--tolerance T]`: the propagators against the
//! reference integrator for one wind; exit code 1 when the configured method's largest
//! difference exceeds the tolerance.

use std::path::PathBuf;

use clap::Args;

use super::{Status, out, outln};
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::validate::{MethodReport, validate};
use crate::wind::{Coverage, Profile, plane_wind};

/// The arguments of `windload validate`.
#[derive(Args)]
pub struct ValidateArgs {
    /// The config (TOML).
    config: PathBuf,
    /// Wind profile file (CSV).
    #[arg(long)]
    wind: PathBuf,
    /// Largest accepted relative difference (default: the config's validate.tolerance).
    #[arg(long)]
    tolerance: Option<f64>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

/// Run `windload validate`.
pub fn run(args: ValidateArgs) -> Result<Status> {
    if let Some(t) = args.tolerance.filter(|t| !(*t > 0.0)) {
        return Err(Error::Input(format!("--tolerance {t}: it must be positive")));
    }
    let setup = Setup::load(ConfigSource::File(args.config))?;
    let tolerance = args.tolerance.unwrap_or(setup.tolerance);
    let limit = setup.speed_limit()?;
    let profile = Profile::read_csv(&args.wind, limit)?;
    let plane = plane_wind(&setup.model, &setup.grid, &profile, Coverage::Error, limit)?;
    let (_, reports) = validate(&setup, &plane)?;
    if args.json {
        let doc = serde_json::json!({ "tolerance": tolerance, "configured": setup.method.name(), "methods": reports });
        outln!("{}", serde_json::to_string_pretty(&doc).expect("report serialises"));
    } else {
        print_table(&setup, &reports);
    }
    let worst = reports[0].worst();
    if worst > tolerance {
        return Ok(Status::Failed(format!(
            "method {} differs from the reference by {worst:.3e}, above the tolerance {tolerance:.1e}",
            reports[0].method
        )));
    }
    Ok(Status::Passed)
}

/// Every output's differences, method by method, and each method's largest.
fn print_table(setup: &Setup, reports: &[MethodReport]) {
    outln!(
        "validate: output step {} s; auto to {:.1e} per step, the subinterval methods on {} subintervals; \
         difference relative to each output's peak",
        setup.grid.step_s,
        setup.local_tolerance(),
        setup.schedule.lengths.len()
    );
    let width = reports[0].outputs.iter().map(|o| o.quantity.len()).max().unwrap_or(0).max(18);
    out!("{:<width$} {:>10}", "quantity", "station_m");
    for r in reports {
        out!(" {:>12} {:>12}", format!("{}", r.method), format!("{} peak", r.method));
    }
    outln!();
    for (j, o) in reports[0].outputs.iter().enumerate() {
        let station = o.station_m.map_or("-".to_string(), |s| format!("{s}"));
        out!("{:<width$} {:>10}", o.quantity, station);
        for r in reports {
            match r.outputs.get(j) {
                Some(e) => out!(" {:>12.3e} {:>12.3e}", e.history, e.peak),
                None => out!(" {:>12} {:>12}", "-", "-"),
            }
        }
        outln!();
    }
    for r in reports {
        match &r.unavailable {
            None => outln!("{:<8} largest difference {:.3e}", r.method, r.worst()),
            Some(why) => outln!("{:<8} unavailable: {why}", r.method),
        }
    }
}
