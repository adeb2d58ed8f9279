//! `windload simulate CONFIG (--wind FILE | --wind-index K) [--coverage C] --out FILE.parquet`:
//! one wind through the vehicle, the time history of every output to Parquet.

use std::path::{Path, PathBuf};

use clap::{ArgGroup, Args};

use super::{MemoryArgs, Status, accepted};
use crate::accuracy::AccuracyCheck;
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::io::Provenance;
use crate::simulate::write_history;
use crate::wind::{Coverage, Extension, SpeedLimit, plane_wind, read_sounding};

/// The arguments of `windload simulate`.
#[derive(Args)]
#[command(group(ArgGroup::new("which_wind").required(true).args(["wind", "wind_index"])))]
pub struct SimulateArgs {
    /// The config (TOML).
    config: PathBuf,
    /// Wind profile file (CSV: altitude_m,u_mps,v_mps | altitude_m,speed_mps,direction_deg |
    /// altitude_m,wind_mps), or a sounding: University of Wyoming TEXT:LIST or CSV, IGRA 2
    /// station file.
    #[arg(long)]
    wind: Option<PathBuf>,
    /// The sounding of an IGRA 2 station file to take, by its id STATION_YYYY-MM-DD_HHz
    /// (default: the latest).
    #[arg(long, value_name = "ID", requires = "wind")]
    sounding: Option<String>,
    /// Member K of the config's [winds] ensemble, instead of a file.
    #[arg(long)]
    wind_index: Option<u64>,
    /// Altitudes flown outside the profile: error, hold or taper:LENGTH_M
    /// (default: the config's winds.coverage, else error).
    #[arg(long)]
    coverage: Option<Coverage>,
    /// Strongest horizontal wind accepted, m/s (default: the config's winds.max_speed_mps,
    /// else 150): a faster one is refused as a unit or data error.
    #[arg(long)]
    max_speed_mps: Option<f64>,
    /// Output Parquet file.
    #[arg(long)]
    out: PathBuf,
    /// Write even when the accuracy check finds the propagator beyond validate.tolerance
    /// (recorded in the output's provenance).
    #[arg(long)]
    allow_inaccurate: bool,
    #[command(flatten)]
    memory: MemoryArgs,
}

/// The wind `simulate` runs: a profile file, or a member of the config's ensemble.
#[derive(Debug, Clone, PartialEq)]
enum WindChoice {
    /// `--wind FILE`: a profile or sounding in any layout of [`read_sounding`].
    File(PathBuf),
    /// `--wind-index K`: member K of the `[winds]` ensemble.
    Index(u64),
}

impl SimulateArgs {
    /// The wind chosen (clap requires exactly one of `--wind` and `--wind-index`).
    fn wind(&self) -> WindChoice {
        match (&self.wind, self.wind_index) {
            (_, Some(k)) => WindChoice::Index(k),
            (Some(file), None) => WindChoice::File(file.clone()),
            (None, None) => unreachable!("clap requires --wind or --wind-index"),
        }
    }
}

/// The coverage policy when the command line gives none: the config's `[winds].coverage`,
/// so that one wind simulated alone is treated as the ensemble treats it; `error` for a
/// config without `[winds]`.
fn configured_coverage(setup: &Setup) -> Result<Coverage> {
    let coverage = setup.raw.winds.as_ref().map_or(Coverage::Error, |w| w.coverage);
    coverage.validate(&format!("{}: winds.coverage", setup.source.display()))?;
    Ok(coverage)
}

/// `--out` must not be one of the command's own inputs: the history would replace the
/// config or the wind it was computed from.
fn check_out_is_not_an_input(args: &SimulateArgs) -> Result<()> {
    let same = |input: &Path| match (std::fs::canonicalize(input), std::fs::canonicalize(&args.out)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    for (flag, input) in [("CONFIG", Some(&args.config)), ("--wind", args.wind.as_ref())] {
        if let Some(input) = input.filter(|i| same(i)) {
            return Err(Error::Input(format!(
                "--out {} is the {flag} file {}: writing the history would replace it; choose another --out",
                args.out.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// Run `windload simulate`.
pub fn run(args: SimulateArgs) -> Result<Status> {
    check_out_is_not_an_input(&args)?;
    let memory = args.memory.resolve()?;
    let wind = args.wind();
    let setup = Setup::load(ConfigSource::File(args.config))?.with_memory_limit(memory);
    let coverage = match args.coverage {
        Some(c) => c,
        None => configured_coverage(&setup)?,
    };
    let limit = match args.max_speed_mps {
        Some(v) => SpeedLimit::new(v, "--max-speed-mps")?,
        None => setup.speed_limit()?,
    };
    let mut prov = Provenance::new("simulate", &setup.sha256, &setup.text);
    prov.push("tables_sha256", &setup.tables_sha256);
    let profile = match wind {
        WindChoice::File(path) => read_sounding(&path, limit, args.sounding.as_deref())?.profile,
        WindChoice::Index(k) => {
            let ensemble = setup.ensemble(None, None)?;
            let member = ensemble.member(k).map_err(|e| Error::Input(format!("--wind-index: {e}")))?;
            prov.push("wind_index", k);
            prov.push("seed", ensemble.seed());
            member.profile
        }
    };
    let plane = plane_wind(&setup.model, &setup.grid, &profile, coverage, limit)?;
    let extension = Extension::of(&setup.model, &setup.grid, &profile.source, profile.altitude_range(), coverage);
    if let Some(extension) = &extension {
        eprintln!("warning: {extension}");
    }
    let propagator = setup.propagator(setup.method)?;
    let check = AccuracyCheck::measure(&setup, &propagator, &plane, profile.source.clone());
    let accuracy = match accepted(&setup, check.verdict(&setup, args.allow_inaccurate)) {
        Ok(accuracy) => accuracy,
        Err(refused) => return Ok(refused),
    };
    let values = propagator.response(&plane);
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        let p = setup.model.p();
        return Err(Error::Computation(format!(
            "the response to {} is not finite at t = {} s ({}): nothing written",
            profile.source,
            setup.grid.time(k / p),
            setup.model.outputs[k % p].quantity
        )));
    }
    prov.push("wind_source", &profile.source);
    prov.push("coverage", coverage.cli_name());
    if let Some(extension) = &extension {
        prov.push("coverage_invented", extension.to_string());
    }
    prov.push("method", setup.method.name());
    prov.push("propagator", propagator.report.to_json());
    prov.push("accuracy_check", accuracy.to_json());
    write_history(&args.out, &setup, &values, &prov)?;
    Ok(Status::Passed)
}
