//! `windload winds import | export`: University of Wyoming soundings into a wind_db, and
//! an ensemble's profiles out to Parquet.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::{Status, Threads, outln};
use crate::config::{ConfigSource, Setup};
use crate::error::Result;
use crate::profiles::{export_ensemble, import_sounding};
use crate::wind::{SpeedLimit, DEFAULT_MAX_SPEED_MPS};

/// The arguments of `windload winds`.
#[derive(Args)]
pub struct WindsArgs {
    #[command(subcommand)]
    command: WindsCommand,
}

#[derive(Subcommand)]
enum WindsCommand {
    /// Add a University of Wyoming TEXT:LIST sounding to a wind_db.
    Import(ImportArgs),
    /// Write the ensemble's profiles (and parameters, to <stem>_parameters.parquet) to Parquet.
    Export(ExportArgs),
}

/// The arguments of `windload winds import`.
#[derive(Args)]
struct ImportArgs {
    /// The sounding (text).
    file: PathBuf,
    /// The wind_db directory (created if it has no index.csv).
    #[arg(long)]
    db: PathBuf,
    /// Id of the new profile (letters, digits, `.`, `_`, `-`).
    #[arg(long)]
    id: String,
    /// Launch site or station.
    #[arg(long, default_value = "")]
    site: String,
    /// Date and time of the sounding, e.g. 2016-05-20T00Z.
    #[arg(long, default_value = "")]
    date: String,
    /// Strongest horizontal wind accepted, m/s: a faster one is refused as a unit or data
    /// error, naming its line.
    #[arg(long, default_value_t = DEFAULT_MAX_SPEED_MPS)]
    max_speed_mps: f64,
}

/// The arguments of `windload winds export`.
#[derive(Args)]
struct ExportArgs {
    /// The config (TOML) with a [winds] section.
    config: PathBuf,
    /// Output Parquet file of profiles.
    #[arg(long)]
    out: PathBuf,
    /// Members 0 to N-1 (default: all).
    #[arg(long)]
    count: Option<u64>,
    /// Worker threads (default: one per core); the output does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

/// Run `windload winds import` or `windload winds export`.
pub fn run(args: WindsArgs) -> Result<Status> {
    match args.command {
        WindsCommand::Import(import) => run_import(import),
        WindsCommand::Export(export) => run_export(export),
    }
}

/// The sounding into the wind_db, with the importer's report.
fn run_import(args: ImportArgs) -> Result<Status> {
    let ImportArgs { file, db, id, site, date, max_speed_mps } = args;
    let limit = SpeedLimit::new(max_speed_mps, "--max-speed-mps")?;
    let (entry, report) = import_sounding(&file, &db, &id, &site, &date, limit)?;
    outln!("{}: {report}", file.display());
    let lines = |l: &[u64]| l.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    if !report.skipped_no_wind_lines.is_empty() {
        outln!("skipped without wind: lines {}", lines(&report.skipped_no_wind_lines));
    }
    if !report.skipped_no_height_lines.is_empty() {
        outln!("skipped without height: lines {}", lines(&report.skipped_no_height_lines));
    }
    outln!("added id {} to wind_db {} as {}", entry.id, db.display(), db.join(&entry.file).display());
    Ok(Status::Passed)
}

/// Members 0 to N-1 of the config's ensemble to Parquet.
fn run_export(args: ExportArgs) -> Result<Status> {
    let threads = Threads::resolve(args.threads)?;
    let setup = Setup::load(ConfigSource::File(args.config))?;
    let ensemble = setup.ensemble(None, None)?;
    let pool = threads.pool()?;
    let out = &args.out;
    let summary = export_ensemble(&setup, &ensemble, args.count.unwrap_or(ensemble.len()), &pool, out)?;
    outln!(
        "winds export: {} of {} winds (seed {}): {} profile rows to {}, {} parameter rows to {}",
        summary.members,
        ensemble.len(),
        ensemble.seed(),
        summary.profile_rows,
        out.display(),
        summary.parameter_rows,
        summary.parameters_path.display()
    );
    Ok(Status::Passed)
}
