//! What each command does, from parsed arguments to files and printed reports.
//! `main.rs` only parses and calls these.

use std::path::Path;

use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::io::Provenance;
use crate::simulate::{plane_wind, response, write_history};
use crate::validate::validate as run_validation;
use crate::wind::{Coverage, Profile};

/// `windload simulate CONFIG --wind FILE --out FILE.parquet`.
pub fn simulate(config: &Path, wind: &Path, out: &Path) -> Result<()> {
    let setup = Setup::load(ConfigSource::File(config.to_path_buf()))?;
    let profile = Profile::read_in_plane_csv(wind)?;
    let plane = plane_wind(&setup, &profile, Coverage::Error)?;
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
    let mut prov = Provenance::new("simulate", &setup.sha256, &setup.text);
    prov.push("wind_source", &profile.source);
    prov.push("method", setup.method.name());
    write_history(out, &setup, &values, &prov)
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
    let profile = Profile::read_in_plane_csv(wind)?;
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
