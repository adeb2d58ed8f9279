//! The vehicle cache file of `windload prepare`, and its refusals.
//!
//! Layout ([`crate::io::bytes`], little-endian):
//!
//! | part | content |
//! | --- | --- |
//! | magic | the 16 bytes [`MAGIC`] |
//! | format version | `u64`, [`FORMAT_VERSION`] |
//! | header | the provenance entries `(key, value)`: engine, engine version, config path, hash and text, seed, ensemble size, method, propagator, accuracy check, allowables |
//! | payload length | `u64`, bytes |
//! | payload | the propagator, outputs, flight path, coverage, speed limit, allowables |
//! | checksum | SHA-256 of every byte before it (32 bytes) |
//!
//! A cache is refused, with the reason and the fix (make it again with `windload
//! prepare`), when it is not one (magic), was written in another layout (format version) or
//! by another engine version (whose propagator could differ), is cut short, fails its
//! checksum, or when the config it was made from has changed since (its recorded path, or
//! the `--config` given, holds a text of another SHA-256), or one of the vehicle's tables
//! has (the header records each table's path and SHA-256: a config's hash covers its text,
//! not the tables it names).

use std::path::Path;

use sha2::{Digest, Sha256};

use super::PreparedVehicle;
use crate::allowables::Allowables;
use crate::config::{TableHash, file_sha256, hex};
use crate::error::{Error, Result};
use crate::io::Provenance;
use crate::io::bytes::{Decoder, Encoder, Truncated};
use crate::propagate::{Propagator, Unstored};
use crate::table::linear::LinearTable;
use crate::vehicle::{OutputSpec, Plane};
use crate::wind::{Coverage, SpeedLimit};

/// The first bytes of every vehicle cache.
pub const MAGIC: &[u8; 16] = b"windload-vehicle";
/// The layout this engine writes and reads; raised whenever the layout changes.
pub const FORMAT_VERSION: u64 = 1;
/// Bytes of the checksum.
const CHECKSUM_BYTES: usize = 32;

/// The advice every refusal ends with.
const FIX: &str = "run windload prepare again";

/// The payload: what [`PreparedVehicle`] holds beyond its provenance.
fn payload(vehicle: &PreparedVehicle) -> Vec<u8> {
    let mut e = Encoder::default();
    vehicle.propagator.store(&mut e);
    e.seq(&vehicle.outputs, |e, o| {
        e.str(&o.quantity);
        e.str(&o.unit);
        e.opt_f64(o.station_m);
    });
    e.seq(&vehicle.inputs, |e, plane| e.bool(*plane == Plane::Yaw));
    e.f64(vehicle.flight_azimuth_deg);
    vehicle.altitude.store(&mut e);
    e.str(&vehicle.coverage.cli_name());
    e.f64(vehicle.limit.max_speed_mps());
    vehicle.allowables.store(&mut e);
    e.bytes
}

/// The cache's bytes.
fn to_bytes(vehicle: &PreparedVehicle) -> Vec<u8> {
    let mut e = Encoder::default();
    e.bytes.extend_from_slice(MAGIC);
    e.u64(FORMAT_VERSION);
    e.seq(&vehicle.provenance.entries, |e, (k, v)| {
        e.str(k);
        e.str(v);
    });
    let payload = payload(vehicle);
    e.usize(payload.len());
    e.bytes.extend_from_slice(&payload);
    let checksum = Sha256::digest(&e.bytes);
    e.bytes.extend_from_slice(&checksum);
    e.bytes
}

/// Write the cache to `path` (atomically: a failed write leaves no partial cache); its
/// size in bytes.
pub fn write(path: &Path, vehicle: &PreparedVehicle) -> Result<usize> {
    let bytes = to_bytes(vehicle);
    crate::io::write_atomic(path, &bytes)?;
    Ok(bytes.len())
}

/// A refusal of the cache at `path`: the reason, then the fix.
fn refused(path: &Path, why: impl std::fmt::Display) -> Error {
    Error::Input(format!("vehicle cache {}: {why}; {FIX}", path.display()))
}

/// Read the cache at `path`, refusing it as the module documentation says; `config` is a
/// config to check it against besides the recorded one.
pub fn read(path: &Path, config: Option<&Path>) -> Result<PreparedVehicle> {
    let bytes = crate::io::check_regular_file(path)
        .and_then(|()| std::fs::read(path))
        .map_err(|e| Error::reading(format_args!("cannot read vehicle cache {}", path.display()), e))?;
    let vehicle = from_bytes(path, &bytes)?;
    check_config(path, &vehicle, config)?;
    Ok(vehicle)
}

/// The vehicle of a cache's bytes (`path` is for messages), refused as the module
/// documentation says but for the config check.
pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<PreparedVehicle> {
    let cut = |_: Truncated| refused(path, format!("the file is truncated ({} bytes): it ends inside its header", bytes.len()));
    if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) && !bytes.is_empty() {
        return Err(cut(Truncated));
    }
    if !bytes.starts_with(MAGIC) {
        return Err(refused(path, "it is not a windload vehicle cache (wrong magic bytes at its start)"));
    }
    let mut d = Decoder::new(&bytes[MAGIC.len()..]);
    let version = d.u64().map_err(cut)?;
    if version != FORMAT_VERSION {
        return Err(refused(
            path,
            format!("format version {version}, but this windload reads format version {FORMAT_VERSION}"),
        ));
    }
    let entries = d.seq(|d| Ok((d.str()?, d.str()?))).map_err(cut)?;
    let provenance = Provenance { entries };
    let engine = (provenance.get("engine"), provenance.get("engine_version"));
    let ours = env!("CARGO_PKG_VERSION");
    if engine != (Some("windload"), Some(ours)) {
        return Err(refused(
            path,
            format!(
                "made by engine {} version {}, but this is windload {ours}: its propagator may differ",
                engine.0.unwrap_or("(none)"),
                engine.1.unwrap_or("(none)")
            ),
        ));
    }
    let payload_len = d.usize().map_err(cut)?;
    let expected = bytes.len() - d.remaining() + payload_len.saturating_add(CHECKSUM_BYTES);
    if d.remaining() < payload_len.saturating_add(CHECKSUM_BYTES) {
        return Err(refused(path, format!("the file is truncated ({} of {expected} bytes)", bytes.len())));
    }
    if d.remaining() > payload_len + CHECKSUM_BYTES {
        return Err(refused(path, format!("the file has {} bytes, {expected} expected: it is damaged", bytes.len())));
    }
    let (body, checksum) = bytes.split_at(bytes.len() - CHECKSUM_BYTES);
    // The payload is decoded while the checksum is computed, side by side (each takes a
    // good part of a big vehicle's assessment); decoding checks every length and index,
    // so damaged bytes give an error there, never a panic, and only a matching checksum
    // lets the vehicle through.
    let (sound, decoded) = rayon::join(|| Sha256::digest(body).as_slice() == checksum, || decode(&body[body.len() - payload_len..]));
    if !sound {
        return Err(refused(path, "the checksum does not match its content: the file is damaged"));
    }
    let decoded = decoded.map_err(|what| refused(path, format!("its {what} cannot be read although its checksum matches")))?;
    let (propagator, outputs, inputs, flight_azimuth_deg, altitude, coverage, limit, allowables) = decoded;
    Ok(PreparedVehicle {
        config_path: provenance.get("config_path").unwrap_or_default().into(),
        config_sha256: provenance.get("config_sha256").unwrap_or_default().to_string(),
        provenance,
        propagator,
        outputs,
        inputs,
        flight_azimuth_deg,
        altitude,
        coverage,
        limit,
        allowables,
    })
}

/// What [`payload`] wrote, in its order.
type Payload = (Propagator, Vec<OutputSpec>, Vec<Plane>, f64, LinearTable, Coverage, SpeedLimit, Allowables);

/// The payload read back and checked against itself; what cannot be read, in words.
fn decode(payload: &[u8]) -> std::result::Result<Payload, String> {
    let mut d = Decoder::new(payload);
    let propagator = Propagator::load(&mut d).map_err(|e| match e {
        Unstored::Truncated => "propagator".to_string(),
        Unstored::Malformed(what) => format!("propagator ({what})"),
    })?;
    let vehicle = || "vehicle".to_string();
    let rest = (|| -> std::result::Result<_, Truncated> {
        let outputs = d.seq(|d| Ok(OutputSpec { quantity: d.str()?, unit: d.str()?, station_m: d.opt_f64()? }))?;
        let inputs = d.seq(|d| Ok(if d.bool()? { Plane::Yaw } else { Plane::Pitch }))?;
        let azimuth = d.f64()?;
        let altitude = LinearTable::load(&mut d)?;
        let coverage = d.str()?;
        let max_speed_mps = d.f64()?;
        let allowables = Allowables::load(&mut d)?;
        Ok((outputs, inputs, azimuth, altitude, coverage, max_speed_mps, allowables, d.remaining()))
    })()
    .map_err(|_| vehicle())?;
    let (outputs, inputs, azimuth, altitude, coverage, max_speed_mps, allowables, left) = rest;
    let coverage: Coverage = coverage.parse().map_err(|_| "coverage policy".to_string())?;
    let limit = SpeedLimit::new(max_speed_mps, "max_speed_mps").map_err(|_| "speed limit".to_string())?;
    let (Some(altitude), Some(allowables)) = (altitude, allowables) else { return Err(vehicle()) };
    let p = propagator.p;
    if left != 0
        || outputs.len() != p
        || inputs.len() != propagator.m
        || allowables.per_output.len() != p
        || altitude.columns.len() != 1
    {
        return Err(vehicle());
    }
    Ok((propagator, outputs, inputs, azimuth, altitude, coverage, limit, allowables))
}

/// Refuse the cache when the config it was made from has changed: the recorded file, if
/// it is still there, and `config`, if given (which must be readable); or when a recorded
/// vehicle table that is still there has other bytes.
fn check_config(path: &Path, vehicle: &PreparedVehicle, config: Option<&Path>) -> Result<()> {
    let tables: Vec<TableHash> = vehicle
        .provenance
        .get("tables")
        .and_then(|t| serde_json::from_str(t).ok())
        .ok_or_else(|| refused(path, "its record of the vehicle's tables is missing or cannot be read"))?;
    for table in tables.iter().filter(|t| t.path.exists()) {
        let now = file_sha256(&table.path)
            .map_err(|e| Error::reading(format_args!("cannot read the vehicle table {}", table.path.display()), e))?;
        if now != table.sha256 {
            return Err(refused(
                path,
                format!(
                    "the vehicle table {} ({}) has changed since the cache was made from it (SHA-256 {} then)",
                    table.path.display(),
                    table.key,
                    table.sha256
                ),
            ));
        }
    }
    let recorded = vehicle.config_path.as_path();
    let candidates = [config.map(|c| (c, true)), recorded.exists().then_some((recorded, false))];
    for (file, given) in candidates.into_iter().flatten() {
        let text = crate::io::read_input_text(file).map_err(|e| {
            let what = if given { "--config" } else { "the config the cache was made from," };
            Error::reading(format_args!("cannot read {what} {}", file.display()), e)
        })?;
        if hex(&Sha256::digest(text.as_bytes())) != vehicle.config_sha256 {
            return Err(refused(
                path,
                format!(
                    "the config {} has changed since the cache was made from it (SHA-256 {} then)",
                    file.display(),
                    vehicle.config_sha256
                ),
            ));
        }
    }
    Ok(())
}
