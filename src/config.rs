//! Configuration: TOML parsed into serde structs (unknown keys refused), then validated
//! once into a [`Setup`] that the commands use.
//!
//! Paths inside a config are relative to the config file's folder. The default config,
//! `configs/saturn_v_rigid.toml`, and its tables are also embedded in the binary.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};
use crate::propagate::{Grid, Method, Propagator, Schedule, Segment};
use crate::table::CsvTable;
use crate::vehicle::{Dynamics, LtvModel, OutputSpec, RigidBody, Signal, TabulatedStateSpace};
use crate::wind::Plane;

/// The whole config file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// The vehicle model.
    pub vehicle: RawVehicle,
    /// The analysis window.
    pub analysis: RawAnalysis,
    /// How the propagators are built.
    #[serde(default)]
    pub propagator: RawPropagator,
    /// Settings of `windload validate`.
    #[serde(default)]
    pub validate: RawValidate,
}

/// `[vehicle]`: which model, and its tables.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum RawVehicle {
    /// The paper's rigid-body pitch plane (eqs. 24-26).
    RigidBody(RawRigidBody),
    /// A tabulated state-space model of any order.
    StateSpace(RawStateSpace),
}

/// `[vehicle]` with `model = "rigid_body"`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRigidBody {
    /// Coefficient table (`t_s, altitude_m, velocity_mps, dynamic_pressure_pa, K1..b0`).
    pub coefficients: PathBuf,
    /// Station table (`t_s, station_m, M_gamma_Nm_per_rad, M_delta_Nm_per_rad`).
    pub stations: PathBuf,
    /// Optional reference loads (`t_s, station_m, M_ref_Nm`), added to the bending moment.
    pub reference_loads: Option<PathBuf>,
    /// Flight azimuth, degrees clockwise from north.
    pub flight_azimuth_deg: f64,
}

/// `[vehicle]` with `model = "state_space"`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStateSpace {
    /// Long table of matrix entries (`t_s, matrix, row, col, value`).
    pub matrices: PathBuf,
    /// Reference trajectory (`t_s, altitude_m`).
    pub trajectory: PathBuf,
    /// States, in order.
    pub states: Vec<Signal>,
    /// Plane of each wind input, in order (`"pitch"` or `"yaw"`).
    pub inputs: Vec<Plane>,
    /// Outputs, in order.
    pub outputs: Vec<RawOutput>,
    /// Flight azimuth, degrees clockwise from north.
    pub flight_azimuth_deg: f64,
}

/// One output of a state-space model.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutput {
    /// Quantity name.
    pub quantity: String,
    /// Unit.
    pub unit: String,
    /// Station, m from the nose, for station outputs.
    pub station_m: Option<f64>,
}

/// `[analysis]`: the time regime studied.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAnalysis {
    /// Window start, s.
    pub start_s: f64,
    /// Window end, s.
    pub end_s: f64,
    /// Output step h, s.
    pub output_step_s: f64,
    /// State at the window start, in state order and units (default zero).
    pub initial_state: Option<Vec<f64>>,
}

/// `[propagator]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPropagator {
    /// `mean`, `second` or `magnus4`.
    pub method: Option<Method>,
    /// Uniform subinterval length, s.
    pub subinterval_s: Option<f64>,
    /// Subintervals by segments (exclusive with `subinterval_s`).
    pub segments: Option<Vec<Segment>>,
    /// Last power of s kept in the second approximation's series ψ (method `second` only;
    /// default 2, eq. 22 as printed).
    pub series_order: Option<usize>,
}

/// `[validate]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawValidate {
    /// Largest accepted relative difference from the reference solution.
    pub tolerance: Option<f64>,
}

/// Default method when the config names none.
pub const DEFAULT_METHOD: Method = Method::Magnus4;
/// Default uniform subinterval, s.
pub const DEFAULT_SUBINTERVAL_S: f64 = 0.5;
/// Default series order of the second approximation (the paper's eq. 22).
pub const DEFAULT_SERIES_ORDER: usize = 2;
/// Default validation tolerance (relative to each output's peak).
pub const DEFAULT_TOLERANCE: f64 = 1e-4;

/// Where a config and its tables are read from.
#[derive(Debug, Clone)]
pub enum ConfigSource {
    /// A file on disk; its tables are relative to its folder.
    File(PathBuf),
    /// The default config embedded in the binary.
    Embedded,
}

const EMBEDDED_NAME: &str = "configs/saturn_v_rigid.toml";
const EMBEDDED_CONFIG: &str = include_str!("../configs/saturn_v_rigid.toml");
const EMBEDDED_TABLES: [(&str, &str); 2] = [
    ("saturn_v_rigid/coefficients.csv", include_str!("../configs/saturn_v_rigid/coefficients.csv")),
    ("saturn_v_rigid/stations.csv", include_str!("../configs/saturn_v_rigid/stations.csv")),
];

impl ConfigSource {
    /// The config's name as shown in messages.
    pub fn display(&self) -> String {
        match self {
            ConfigSource::File(p) => p.display().to_string(),
            ConfigSource::Embedded => format!("{EMBEDDED_NAME} (embedded)"),
        }
    }

    /// Folder that relative paths in the config are resolved against.
    pub fn base_dir(&self) -> PathBuf {
        match self {
            ConfigSource::File(p) => p.parent().map(Path::to_path_buf).unwrap_or_default(),
            ConfigSource::Embedded => PathBuf::from("configs"),
        }
    }

    fn read_config(&self) -> Result<String> {
        match self {
            ConfigSource::File(p) => std::fs::read_to_string(p)
                .map_err(|e| Error::Input(format!("cannot read config {}: {e}", p.display()))),
            ConfigSource::Embedded => Ok(EMBEDDED_CONFIG.to_string()),
        }
    }

    /// Read a table the config names at `key`.
    pub fn read_table(&self, key: &str, rel: &Path) -> Result<CsvTable> {
        let path = self.base_dir().join(rel);
        let text = match self {
            ConfigSource::File(_) => std::fs::read_to_string(&path).map_err(|e| {
                Error::Input(format!(
                    "{}: {key} = \"{}\": cannot read {}: {e}",
                    self.display(),
                    rel.display(),
                    path.display()
                ))
            })?,
            ConfigSource::Embedded => EMBEDDED_TABLES
                .iter()
                .find(|(name, _)| Path::new(name) == rel)
                .map(|(_, text)| text.to_string())
                .ok_or_else(|| Error::Input(format!("{}: {key}: no embedded table {}", self.display(), rel.display())))?,
        };
        CsvTable::parse(&path, &text)
    }
}

/// Line and column (1-based) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(before.len(), |i| before.len() - i - 1) + 1;
    (line, col)
}

/// A config read, parsed and validated: the model, the grid, how to propagate.
#[derive(Debug, Clone)]
pub struct Setup {
    /// Where it came from.
    pub source: ConfigSource,
    /// The config's text, as read.
    pub text: String,
    /// SHA-256 of the config text, hex.
    pub sha256: String,
    /// The parsed config.
    pub raw: RawConfig,
    /// The vehicle model.
    pub model: LtvModel,
    /// The output grid.
    pub grid: Grid,
    /// The subinterval schedule.
    pub schedule: Schedule,
    /// The propagation method.
    pub method: Method,
    /// Series order of the second approximation.
    pub series_order: usize,
    /// State at the window start.
    pub z0: Vec<f64>,
    /// Validation tolerance.
    pub tolerance: f64,
}

impl Setup {
    /// Read, parse and validate a config.
    pub fn load(source: ConfigSource) -> Result<Setup> {
        let text = source.read_config()?;
        let raw: RawConfig = toml::from_str(&text).map_err(|e| {
            let at = e.span().map(|s| line_col(&text, s.start));
            let msg = e.message().trim().replace('\n', " ");
            match at {
                Some((l, c)) => Error::Input(format!("{}, line {l}, column {c}: {msg}", source.display())),
                None => Error::Input(format!("{}: {msg}", source.display())),
            }
        })?;
        let sha256 = hex(&Sha256::digest(text.as_bytes()));
        let model = build_model(&source, &raw.vehicle)?;
        let a = &raw.analysis;
        let grid = Grid::new(a.start_s, a.end_s, a.output_step_s)?;
        check_window(&source, &model, &grid)?;
        let z0 = match &a.initial_state {
            None => vec![0.0; model.n()],
            Some(v) if v.len() != model.n() => {
                return Err(Error::Input(format!(
                    "{}: analysis.initial_state has {} values but the model has {} states ({})",
                    source.display(),
                    v.len(),
                    model.n(),
                    model.states.iter().map(|s| format!("{} [{}]", s.name, s.unit)).collect::<Vec<_>>().join(", ")
                )));
            }
            Some(v) => {
                if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                    return Err(Error::Input(format!("{}: analysis.initial_state has {x}", source.display())));
                }
                v.clone()
            }
        };
        let p = &raw.propagator;
        let schedule = match (&p.subinterval_s, &p.segments) {
            (Some(_), Some(_)) => {
                return Err(Error::Input(format!(
                    "{}: [propagator] has both subinterval_s and segments: give one",
                    source.display()
                )));
            }
            (Some(s), None) => Schedule::uniform(&grid, *s),
            (None, Some(segs)) => Schedule::segments(&grid, segs),
            (None, None) => Schedule::uniform(&grid, DEFAULT_SUBINTERVAL_S.max(grid.step_s)),
        }
        .map_err(|e| Error::Input(format!("{}: {e}", source.display())))?;
        let tolerance = raw.validate.tolerance.unwrap_or(DEFAULT_TOLERANCE);
        if !(tolerance > 0.0) {
            return Err(Error::Input(format!("{}: validate.tolerance = {tolerance}: it must be positive", source.display())));
        }
        let method = p.method.unwrap_or(DEFAULT_METHOD);
        let series_order = match (p.series_order, method) {
            (None, _) => DEFAULT_SERIES_ORDER,
            (Some(o), Method::Second) if (1..=8).contains(&o) => o,
            (Some(o), Method::Second) => {
                return Err(Error::Input(format!(
                    "{}: propagator.series_order = {o}: choose 1 to 8 (2 is the paper's eq. 22)",
                    source.display()
                )));
            }
            (Some(_), m) => {
                return Err(Error::Input(format!(
                    "{}: propagator.series_order applies to method \"second\" only, not \"{}\"",
                    source.display(),
                    m.name()
                )));
            }
        };
        Ok(Setup { source, text, sha256, raw: raw.clone(), model, grid, schedule, method, series_order, z0, tolerance })
    }

    /// The propagator of this setup (or of another method on the same schedule).
    pub fn propagator(&self, method: Method) -> Propagator {
        Propagator::build(&self.model, self.grid, &self.schedule, method, self.series_order, self.z0.clone())
    }
}

fn build_model(source: &ConfigSource, v: &RawVehicle) -> Result<LtvModel> {
    let azimuth = match v {
        RawVehicle::RigidBody(r) => r.flight_azimuth_deg,
        RawVehicle::StateSpace(s) => s.flight_azimuth_deg,
    };
    if !azimuth.is_finite() {
        return Err(Error::Input(format!("{}: vehicle.flight_azimuth_deg = {azimuth}", source.display())));
    }
    match v {
        RawVehicle::RigidBody(r) => {
            let coef = source.read_table("vehicle.coefficients", &r.coefficients)?;
            let stations = source.read_table("vehicle.stations", &r.stations)?;
            let reference = match &r.reference_loads {
                Some(p) => Some(source.read_table("vehicle.reference_loads", p)?),
                None => None,
            };
            RigidBody::model(&coef, &stations, reference.as_ref(), azimuth)
        }
        RawVehicle::StateSpace(s) => {
            if s.states.is_empty() || s.inputs.is_empty() || s.outputs.is_empty() {
                return Err(Error::Input(format!(
                    "{}: vehicle.states, vehicle.inputs and vehicle.outputs must each list at least one entry",
                    source.display()
                )));
            }
            let matrices = source.read_table("vehicle.matrices", &s.matrices)?;
            let trajectory = source.read_table("vehicle.trajectory", &s.trajectory)?;
            let outputs = s
                .outputs
                .iter()
                .map(|o| OutputSpec { quantity: o.quantity.clone(), unit: o.unit.clone(), station_m: o.station_m })
                .collect();
            TabulatedStateSpace::model(&matrices, &trajectory, s.states.clone(), s.inputs.clone(), outputs, azimuth)
        }
    }
}

/// The window must lie inside every table, and a rigid-body vehicle must be moving.
fn check_window(source: &ConfigSource, model: &LtvModel, grid: &Grid) -> Result<()> {
    let (lo, hi) = model.time_range;
    let (a, b) = (grid.start_s, grid.end_s());
    if a < lo || b > hi {
        return Err(Error::Input(format!(
            "{}: the analysis window {a}-{b} s is outside the vehicle tables, which cover {lo}-{hi} s: \
             set analysis.start_s and analysis.end_s inside that range",
            source.display()
        )));
    }
    if let Dynamics::RigidBody(r) = &model.dynamics {
        let (v, t) = r.min_velocity(a, b);
        if v <= 0.0 {
            return Err(Error::Input(format!(
                "{}: velocity_mps is {v} at t = {t} s inside the analysis window {a}-{b} s; the model divides by V, \
                 so V must be positive: start the window later",
                source.display()
            )));
        }
    }
    Ok(())
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
