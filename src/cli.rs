//! What each command does, from parsed arguments to files and printed reports.
//! `main.rs` only parses and calls these.

use std::path::{Path, PathBuf};

use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::io::Provenance;
use crate::profiles::{export_ensemble, import_sounding};
use crate::simulate::{plane_wind, response, write_history};
use crate::validate::validate as run_validation;
use crate::wind::{Coverage, Profile};

/// The wind `simulate` runs: a profile file, or a member of the config's ensemble.
#[derive(Debug, Clone, PartialEq)]
pub enum WindChoice {
    /// `--wind FILE`: a profile CSV in any layout of [`Profile::read_csv`].
    File(PathBuf),
    /// `--wind-index K`: member K of the `[winds]` ensemble.
    Index(u64),
}

/// The coverage policy when the command line gives none: the config's `[winds].coverage`,
/// so that one wind simulated alone is treated as the ensemble treats it; `error` for a
/// config without `[winds]`.
fn configured_coverage(setup: &Setup) -> Result<Coverage> {
    let coverage = setup.raw.winds.as_ref().map_or(Coverage::Error, |w| w.coverage);
    coverage.validate(&format!("{}: winds.coverage", setup.source.display()))?;
    Ok(coverage)
}

/// `windload simulate CONFIG (--wind FILE | --wind-index K) [--coverage C] --out FILE.parquet`.
pub fn simulate(config: &Path, wind: &WindChoice, coverage: Option<Coverage>, out: &Path) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    let coverage = match coverage {
        Some(c) => c,
        None => configured_coverage(&setup)?,
    };
    let mut prov = Provenance::new("simulate", &setup.sha256, &setup.text);
    let profile = match wind {
        WindChoice::File(path) => Profile::read_csv(path)?,
        WindChoice::Index(k) => {
            let ensemble = setup.ensemble(None)?;
            let member = ensemble.member(*k).map_err(|e| Error::Input(format!("--wind-index: {e}")))?;
            prov.push("wind_index", k);
            prov.push("seed", ensemble.seed());
            member.profile
        }
    };
    let plane = plane_wind(&setup, &profile, coverage)?;
    let values = response(&setup.propagator(setup.method), &plane);
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        let p = setup.model.p();
        return Err(Error::Check(format!(
            "the response to {} is not finite at t = {} s ({}): nothing written",
            profile.source,
            setup.grid.time(k / p),
            setup.model.outputs[k % p].quantity
        )));
    }
    prov.push("wind_source", &profile.source);
    prov.push("coverage", coverage.cli_name());
    prov.push("method", setup.method.name());
    write_history(out, &setup, &values, &prov)
}

/// `windload winds import FILE --db DIR --id ID`: a University of Wyoming TEXT:LIST
/// sounding into a wind_db, with the importer's report.
pub fn winds_import(file: &Path, db: &Path, id: &str, site: &str, date: &str) -> Result<()> {
    let (entry, report) = import_sounding(file, db, id, site, date)?;
    println!("{}: {report}", file.display());
    let lines = |l: &[u64]| l.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    if !report.skipped_no_wind_lines.is_empty() {
        println!("skipped without wind: lines {}", lines(&report.skipped_no_wind_lines));
    }
    if !report.skipped_no_height_lines.is_empty() {
        println!("skipped without height: lines {}", lines(&report.skipped_no_height_lines));
    }
    println!("added id {} to wind_db {} as {}", entry.id, db.display(), db.join(&entry.file).display());
    Ok(())
}

/// `windload winds export CONFIG --out FILE.parquet [--count N] [--threads T]`.
pub fn winds_export(config: &Path, out: &Path, count: Option<u64>, threads: Option<usize>) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    let ensemble = setup.ensemble(None)?;
    let pool = match threads {
        Some(0) => return Err(Error::Input("--threads 0: give at least 1, or leave it out for one per core".into())),
        Some(t) => rayon::ThreadPoolBuilder::new().num_threads(t),
        None => rayon::ThreadPoolBuilder::new(),
    }
    .build()
    .map_err(|e| Error::Input(format!("--threads: cannot start the threads: {e}")))?;
    let summary = export_ensemble(&setup, &ensemble, count.unwrap_or(ensemble.len()), &pool, out)?;
    println!(
        "winds export: {} of {} winds (seed {}): {} profile rows to {}, {} parameter rows to {}",
        summary.members,
        ensemble.len(),
        ensemble.seed(),
        summary.profile_rows,
        out.display(),
        summary.parameter_rows,
        summary.parameters_path.display()
    );
    Ok(())
}

/// `windload validate CONFIG --wind FILE`: exits 1 when the configured method's largest
/// difference exceeds the tolerance.
pub fn validate(config: &Path, wind: &Path, tolerance: Option<f64>, json: bool) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    let tolerance = match tolerance {
        Some(t) if !(t > 0.0) => return Err(Error::Input(format!("--tolerance {t}: it must be positive"))),
        Some(t) => t,
        None => setup.tolerance,
    };
    let profile = Profile::read_csv(wind)?;
    let plane = plane_wind(&setup, &profile, Coverage::Error)?;
    let (_, reports) = run_validation(&setup, &plane);
    if json {
        let doc = serde_json::json!({ "tolerance": tolerance, "configured": setup.method.name(), "methods": reports });
        println!("{}", serde_json::to_string_pretty(&doc).expect("report serialises"));
    } else {
        println!(
            "validate: {} subintervals, output step {} s; difference relative to each output's peak",
            setup.schedule.lengths.len(),
            setup.grid.step_s
        );
        print!("{:<18} {:>10}", "quantity", "station_m");
        for r in &reports {
            print!(" {:>12} {:>12}", format!("{}", r.method), format!("{} peak", r.method));
        }
        println!();
        for (j, o) in reports[0].outputs.iter().enumerate() {
            let station = o.station_m.map_or("-".to_string(), |s| format!("{s}"));
            print!("{:<18} {:>10}", o.quantity, station);
            for r in &reports {
                print!(" {:>12.3e} {:>12.3e}", r.outputs[j].history, r.outputs[j].peak);
            }
            println!();
        }
        for r in &reports {
            println!("{:<8} largest difference {:.3e}", r.method, r.worst());
        }
    }
    let worst = reports[0].worst();
    if worst > tolerance {
        return Err(Error::Check(format!(
            "method {} differs from the reference by {worst:.3e}, above the tolerance {tolerance:.1e}",
            reports[0].method
        )));
    }
    Ok(())
}
