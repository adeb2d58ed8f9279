//! `windload winds import | export`: radiosonde soundings (University of Wyoming, IGRA 2)
//! into a wind_db, and an ensemble's profiles out to Parquet.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::{Status, Threads, outln};
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::profiles::{export_ensemble, import_soundings, ImportOptions, Imported};
use crate::wind::{Date, Selection, SpeedLimit, DEFAULT_MAX_SPEED_MPS};

/// The arguments of `windload winds`.
#[derive(Args)]
pub struct WindsArgs {
    #[command(subcommand)]
    command: WindsCommand,
}

#[derive(Subcommand)]
enum WindsCommand {
    /// Add soundings to a wind_db: a University of Wyoming sounding (TEXT:LIST or the
    /// current CSV), an IGRA 2 station file (plain or zipped), or a directory of them.
    Import(ImportArgs),
    /// Write the ensemble's profiles (and parameters, to <stem>_parameters.parquet) to Parquet.
    Export(ExportArgs),
}

/// The arguments of `windload winds import`.
#[derive(Args)]
struct ImportArgs {
    /// The sounding, IGRA 2 station file (.txt or .zip) or directory of them.
    file: PathBuf,
    /// The wind_db directory (created if it has no index.csv).
    #[arg(long)]
    db: PathBuf,
    /// Id of a one-sounding file's profile (letters, digits, `.`, `_`, `-`; default: the
    /// file name without its extension). IGRA 2 profiles are named STATION_DATE_HHz.
    #[arg(long)]
    id: Option<String>,
    /// Launch site or station (default for IGRA 2: the station id).
    #[arg(long, default_value = "")]
    site: String,
    /// Date of a Wyoming sounding, YYYY-MM-DD first, e.g. 2016-05-20T00Z (default for the
    /// CSV: its time column).
    #[arg(long, default_value = "")]
    date: String,
    /// IGRA 2: only soundings from this day on (YYYY-MM-DD).
    #[arg(long, value_parser = |t: &str| Date::parse("--from", t))]
    from: Option<Date>,
    /// IGRA 2: only soundings up to this day (YYYY-MM-DD).
    #[arg(long, value_parser = |t: &str| Date::parse("--to", t))]
    to: Option<Date>,
    /// IGRA 2: only soundings of these nominal hours (UTC), e.g. 00,12.
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u8).range(0..=23))]
    hours: Option<Vec<u8>>,
    /// Strongest horizontal wind accepted, m/s: a faster one is refused as a unit or data
    /// error, naming its line.
    #[arg(long, default_value_t = DEFAULT_MAX_SPEED_MPS)]
    max_speed_mps: f64,
}

/// Skipped soundings listed after a station file's summary line; the summary counts them all.
const SKIPPED_SHOWN: usize = 20;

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

/// The soundings into the wind_db: one summary line per file; for one Wyoming sounding
/// also the lines skipped, for a station file the soundings skipped and why.
fn run_import(args: ImportArgs) -> Result<Status> {
    let ImportArgs { file, db, id, site, date, from, to, hours, max_speed_mps } = args;
    if let (Some(f), Some(t)) = (from, to)
        && f > t
    {
        return Err(Error::Input(format!("--from {f} is after --to {t}; give --from ≤ --to")));
    }
    let limit = SpeedLimit::new(max_speed_mps, "--max-speed-mps")?;
    let opts = ImportOptions { id, site, date, selection: Selection { from, to, hours }, limit };
    let imports = import_soundings(&file, &db, &opts)?;
    let lines = |l: &[u64]| l.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    let mut added = 0;
    for import in &imports {
        outln!("{import}");
        match &import.outcome {
            Imported::One { report, .. } => {
                added += 1;
                if imports.len() == 1 && !report.skipped_no_wind_lines.is_empty() {
                    outln!("skipped without wind: lines {}", lines(&report.skipped_no_wind_lines));
                }
                if imports.len() == 1 && !report.skipped_no_height_lines.is_empty() {
                    outln!("skipped without height: lines {}", lines(&report.skipped_no_height_lines));
                }
            }
            Imported::Station { added: n, skipped, .. } => {
                added += n;
                for s in skipped.iter().take(SKIPPED_SHOWN) {
                    outln!("  skipped {} (line {}): {}", s.id.label(), s.id.line, s.reason);
                }
                if skipped.len() > SKIPPED_SHOWN {
                    outln!("  ... and {} more skipped soundings", skipped.len() - SKIPPED_SHOWN);
                }
            }
        }
    }
    if let [import] = &imports[..]
        && let Imported::One { entry, .. } = &import.outcome
    {
        outln!("added id {} to wind_db {} as {}", entry.id, db.display(), db.join(&entry.file).display());
        return Ok(Status::Passed);
    }
    outln!("added {added} profiles from {} files to wind_db {}", imports.len(), db.display());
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
