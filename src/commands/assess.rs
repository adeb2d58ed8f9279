//! `windload assess vehicle.cache --wind SOUNDING [--json]`: one measured profile judged
//! with a prepared vehicle: per output the peak loads, the allowable and the margin, and
//! GO (exit 0) or NO-GO (exit 1); see [`crate::launch`].

use std::path::PathBuf;

use clap::Args;

use super::{Status, out, outln};
use crate::error::Result;
use crate::launch::{Assessment, PreparedVehicle, assess, cache};
use crate::wind::{Coverage, SpeedLimit, read_sounding};

/// The arguments of `windload assess`.
#[derive(Args)]
pub struct AssessArgs {
    /// The vehicle cache `windload prepare` wrote.
    cache: PathBuf,
    /// The sounding: a profile CSV, a University of Wyoming TEXT:LIST or CSV sounding, or
    /// an IGRA 2 station file.
    #[arg(long)]
    wind: PathBuf,
    /// The sounding of an IGRA 2 station file to take, by its id STATION_YYYY-MM-DD_HHz
    /// (default: the latest).
    #[arg(long, value_name = "ID")]
    sounding: Option<String>,
    /// Refuse the cache unless this config is the one it was made from (the recorded
    /// config is checked too, where it still is).
    #[arg(long, value_name = "CONFIG")]
    config: Option<PathBuf>,
    /// Altitudes flown outside the profile: error, hold or taper:LENGTH_M (default: the
    /// config's winds.coverage, as the cache recorded it).
    #[arg(long)]
    coverage: Option<Coverage>,
    /// Strongest horizontal wind accepted, m/s (default: the config's winds.max_speed_mps).
    #[arg(long)]
    max_speed_mps: Option<f64>,
    /// Print the result as one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// A number for the table: `-` for none.
fn cell(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.4e}"))
}

/// The verdict in words: GO or NO-GO, and the smallest margin and where.
fn verdict_line(a: &Assessment) -> String {
    let worst = a.governing().expect("a prepared vehicle has allowables");
    let at = match worst.output.station_m {
        Some(x) => format!("{} at station {x} m", worst.output.quantity),
        None => worst.output.quantity.clone(),
    };
    let margin = worst.margin.expect("the governing output has a margin");
    let judged = a.loads.iter().filter(|l| l.margin.is_some()).count();
    if a.go() {
        format!("GO: every one of {judged} outputs within its allowable; smallest margin {margin:.4} ({at})")
    } else {
        format!("NO-GO: {} of {judged} outputs exceed their allowables; smallest margin {margin:.4} ({at})", a.exceeding())
    }
}

/// The assessment as one JSON object (an infinite margin, for no load, is `null`).
fn to_json(a: &Assessment, vehicle: &PreparedVehicle, args: &AssessArgs, layout: &str, id: Option<&str>) -> serde_json::Value {
    let outputs: Vec<serde_json::Value> = a
        .loads
        .iter()
        .map(|l| {
            serde_json::json!({
                "quantity": l.output.quantity,
                "station_m": l.output.station_m,
                "unit": l.output.unit,
                "max": l.peak.max,
                "max_time_s": l.max_time_s,
                "min": l.peak.min,
                "min_time_s": l.min_time_s,
                "peak_abs": l.peak_abs(),
                "allowable": l.allowable,
                "margin": l.margin.filter(|m| m.is_finite()),
                "exceeds": l.margin.map(|m| m < 0.0),
            })
        })
        .collect();
    let worst = a.governing();
    serde_json::json!({
        "verdict": if a.go() { "GO" } else { "NO-GO" },
        "wind": a.wind,
        "layout": layout,
        "sounding": id,
        "coverage_invented": a.extension,
        "cache": args.cache.display().to_string(),
        "config_path": vehicle.config_path.display().to_string(),
        "config_sha256": vehicle.config_sha256,
        "engine_version": vehicle.provenance.get("engine_version"),
        "exceeding": a.exceeding(),
        "min_margin": worst.and_then(|l| l.margin).filter(|m| m.is_finite()),
        "governing": worst.map(|l| serde_json::json!({ "quantity": l.output.quantity, "station_m": l.output.station_m })),
        "outputs": outputs,
    })
}

/// Run `windload assess`.
pub fn run(args: AssessArgs) -> Result<Status> {
    let limit = args.max_speed_mps.map(|v| SpeedLimit::new(v, "--max-speed-mps")).transpose()?;
    let vehicle = cache::read(&args.cache, args.config.as_deref())?;
    let sounding = read_sounding(&args.wind, limit.unwrap_or(vehicle.limit), args.sounding.as_deref())?;
    let a = assess(&vehicle, &sounding.profile, args.coverage, limit)?;
    if let Some(extension) = &a.extension {
        eprintln!("warning: {extension}");
    }
    let verdict = verdict_line(&a);
    if args.json {
        outln!("{}", to_json(&a, &vehicle, &args, sounding.layout, sounding.id.as_deref()));
    } else {
        let id = sounding.id.map_or(String::new(), |id| format!(", sounding {id}"));
        outln!("assess: {} ({}{id}) with vehicle cache {}", a.wind, sounding.layout, args.cache.display());
        outln!(
            "{:<24} {:>10} {:<8} {:>12} {:>9} {:>12} {:>9} {:>12} {:>9}",
            "quantity", "station_m", "unit", "max", "max_t_s", "min", "min_t_s", "allowable", "margin"
        );
        for l in &a.loads {
            let station = l.output.station_m.map_or("-".into(), |x| x.to_string());
            out!(
                "{:<24} {station:>10} {:<8} {:>12} {:>9.2} {:>12} {:>9.2} {:>12} ",
                l.output.quantity,
                l.output.unit,
                cell(Some(l.peak.max)),
                l.max_time_s,
                cell(Some(l.peak.min)),
                l.min_time_s,
                cell(l.allowable)
            );
            outln!("{:>9}{}", l.margin.map_or("-".into(), |m| format!("{m:.4}")), if l.margin.is_some_and(|m| m < 0.0) { "  EXCEEDS" } else { "" });
        }
        outln!("{verdict}");
    }
    Ok(if a.go() { Status::Passed } else { Status::Failed(verdict) })
}
