//! Configuration: TOML parsed into serde structs (unknown keys refused), then validated
//! once into a [`Setup`] that the commands use.
//!
//! Paths inside a config are relative to the config file's folder.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};

use crate::allowables::{Allowables, RawAllowables, mach_column};
use crate::error::{Error, Result};
use crate::propagate::{Construction, Grid, Method, Propagator, Schedule, Segment};
use crate::resources::MemoryLimit;
use crate::table::read::Table;
use crate::vehicle::{Dynamics, LtvModel, OutputSpec, Plane, RigidBody, Signal, TabulatedStateSpace};
use crate::wind::{Ensemble, SpeedLimit, WindsConfig};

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
    /// The wind ensemble (`windload run`, `winds export`, `simulate --wind-index`).
    pub winds: Option<WindsConfig>,
    /// Settings of `windload run`.
    #[serde(default)]
    pub run: RawRun,
}

/// `[run]`: the batch job.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRun {
    /// Ensemble size N (default: the sources' counts; `--winds` overrides).
    pub winds: Option<u64>,
    /// Winds per block, the unit of work, merging and resuming (default 1024).
    pub block_size: Option<u64>,
    /// Percentiles of design loads and envelopes, as fractions (default P50, P90, P95, P99, P99.865).
    pub percentiles: Option<Vec<f64>>,
    /// Confidence of the one-sided upper bounds on design loads (default 0.9).
    pub confidence: Option<f64>,
    /// Envelope time window, s (default 0.5; a whole number of output steps).
    pub envelope_window_s: Option<f64>,
    /// Quantities with envelopes over time (default: every output).
    pub envelope_quantities: Option<Vec<String>>,
    /// Largest fraction of failed winds before the run ends non-zero (default 0).
    pub max_failure_fraction: Option<f64>,
    /// Also write every wind's envelope-window extremes, `window_peaks.parquet` (default
    /// false: about cells × winds × 4 bytes), which `windload check` pairs wind by wind.
    pub window_peaks: Option<bool>,
}

/// `[run]` validated.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Configured ensemble size, if any.
    pub winds: Option<u64>,
    /// Winds per block.
    pub block_size: u64,
    /// Percentiles, as fractions in (0, 1), increasing.
    pub percentiles: Vec<f64>,
    /// Confidence of the upper bounds.
    pub confidence: f64,
    /// Envelope window, in output steps.
    pub envelope_steps: usize,
    /// Indices of the outputs with envelopes.
    pub envelope_outputs: Vec<usize>,
    /// Largest accepted fraction of failed winds.
    pub max_failure_fraction: f64,
    /// Whether `window_peaks.parquet` is written.
    pub window_peaks: bool,
}

/// Default percentiles: P50, P90, P95, P99 and P99.865 (3σ).
pub const DEFAULT_PERCENTILES: [f64; 5] = [0.5, 0.9, 0.95, 0.99, 0.99865];

impl RawRun {
    fn validate(&self, model: &LtvModel, grid: &Grid) -> Result<RunSettings> {
        let block_size = self.block_size.unwrap_or(1024);
        if block_size == 0 {
            return Err(Error::Input("run.block_size = 0: a block needs at least one wind".into()));
        }
        if self.winds == Some(0) {
            return Err(Error::Input("run.winds = 0: the ensemble needs at least one wind".into()));
        }
        let percentiles = self.percentiles.clone().unwrap_or_else(|| DEFAULT_PERCENTILES.to_vec());
        if percentiles.is_empty() {
            return Err(Error::Input("run.percentiles is empty: list at least one, e.g. [0.99865]".into()));
        }
        for (i, &p) in percentiles.iter().enumerate() {
            if !(p > 0.0 && p < 1.0) {
                return Err(Error::Input(format!(
                    "run.percentiles[{i}] = {p}: percentiles are fractions between 0 and 1 (0.99865 for P99.865)"
                )));
            }
            if i > 0 && p <= percentiles[i - 1] {
                return Err(Error::Input(format!("run.percentiles[{i}] = {p}: list them increasing, without repeats")));
            }
        }
        let confidence = self.confidence.unwrap_or(0.9);
        if !(confidence > 0.0 && confidence < 1.0) {
            return Err(Error::Input(format!("run.confidence = {confidence}: a fraction between 0 and 1, e.g. 0.9")));
        }
        let window = self.envelope_window_s.unwrap_or(0.5);
        let steps = window / grid.step_s;
        let envelope_steps = steps.round() as usize;
        if !(window > 0.0) || (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) || envelope_steps == 0 {
            return Err(Error::Input(format!(
                "run.envelope_window_s = {window}: it must be a positive whole number of output steps of {} s",
                grid.step_s
            )));
        }
        let envelope_outputs = match &self.envelope_quantities {
            None => (0..model.p()).collect(),
            Some(names) => {
                let mut out = Vec::new();
                for name in names {
                    let found: Vec<usize> =
                        model.outputs.iter().enumerate().filter(|(_, o)| &o.quantity == name).map(|(j, _)| j).collect();
                    if found.is_empty() {
                        let mut known: Vec<&str> = model.outputs.iter().map(|o| o.quantity.as_str()).collect();
                        known.dedup();
                        return Err(Error::Input(format!(
                            "run.envelope_quantities: `{name}` is not an output of the model ({})",
                            known.join(", ")
                        )));
                    }
                    out.extend(found);
                }
                out.sort_unstable();
                out.dedup();
                out
            }
        };
        let max_failure_fraction = self.max_failure_fraction.unwrap_or(0.0);
        if !(0.0..=1.0).contains(&max_failure_fraction) {
            return Err(Error::Input(format!("run.max_failure_fraction = {max_failure_fraction}: a fraction from 0 to 1")));
        }
        Ok(RunSettings {
            winds: self.winds,
            block_size,
            percentiles,
            confidence,
            envelope_steps,
            envelope_outputs,
            max_failure_fraction,
            window_peaks: self.window_peaks.unwrap_or(false),
        })
    }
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

impl RawVehicle {
    /// The tables the vehicle is read from, with their keys, as the config names them.
    pub fn tables(&self) -> Vec<(&'static str, &Path)> {
        let mut tables = match self {
            RawVehicle::RigidBody(r) => {
                let mut t = vec![("vehicle.coefficients", r.coefficients.as_path()), ("vehicle.stations", &r.stations)];
                t.extend(r.reference_loads.as_deref().map(|p| ("vehicle.reference_loads", p)));
                t
            }
            RawVehicle::StateSpace(s) => {
                vec![("vehicle.matrices", s.matrices.as_path()), ("vehicle.trajectory", &s.trajectory)]
            }
        };
        let moment_table = self.allowables().and_then(|a| a.moment_table.as_deref());
        tables.extend(moment_table.map(|p| ("vehicle.allowables.moment_table", p)));
        tables
    }

    /// `[vehicle.allowables]`, whichever the model.
    pub fn allowables(&self) -> Option<&RawAllowables> {
        match self {
            RawVehicle::RigidBody(r) => r.allowables.as_ref(),
            RawVehicle::StateSpace(s) => s.allowables.as_ref(),
        }
    }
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
    /// Optional structural allowables, against which each wind's margins are given.
    pub allowables: Option<RawAllowables>,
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
    /// Derived outputs, each the resultant of two components (default none).
    #[serde(default)]
    pub resultants: Vec<RawResultant>,
    /// Flight azimuth, degrees clockwise from north.
    pub flight_azimuth_deg: f64,
    /// Optional structural allowables, against which each wind's margins are given.
    pub allowables: Option<RawAllowables>,
}

/// One entry of `vehicle.resultants`: `quantity` is `√(a² + b²)` of the outputs of the two
/// quantities `of = [a, b]`, paired by station.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawResultant {
    /// Quantity name of the derived outputs.
    pub quantity: String,
    /// The two component quantities (a list, so that a wrong count gets its own message).
    pub of: Vec<String>,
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
    /// `auto` (default), `mean`, `second` or `magnus4`.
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

/// Default method when the config names none: error-controlled.
pub const DEFAULT_METHOD: Method = Method::Auto;
/// Default uniform subinterval of the subinterval methods, s.
pub const DEFAULT_SUBINTERVAL_S: f64 = 0.5;
/// Default series order of the second approximation (the paper's eq. 22).
pub const DEFAULT_SERIES_ORDER: usize = 2;
/// Default validation tolerance (relative to each output's peak).
pub const DEFAULT_TOLERANCE: f64 = 1e-4;

/// Where a config is read from; its tables are relative to its folder.
#[derive(Debug, Clone)]
pub enum ConfigSource {
    /// A file on disk.
    File(PathBuf),
}

impl ConfigSource {
    /// The config's name as shown in messages.
    pub fn display(&self) -> String {
        match self {
            ConfigSource::File(p) => p.display().to_string(),
        }
    }

    /// Folder that relative paths in the config are resolved against.
    pub fn base_dir(&self) -> PathBuf {
        match self {
            ConfigSource::File(p) => p.parent().map(Path::to_path_buf).unwrap_or_default(),
        }
    }

    fn read_config(&self) -> Result<String> {
        match self {
            ConfigSource::File(p) => crate::io::read_input_text(p)
                .map_err(|e| Error::reading(format_args!("cannot read config {}", p.display()), e)),
        }
    }

    /// Read a table the config names at `key`: Parquet when its name ends in `.parquet`,
    /// CSV otherwise.
    pub fn read_table(&self, key: &str, rel: &Path) -> Result<Table> {
        let path = self.base_dir().join(rel);
        Table::read(&path, |e| {
            let what = format!("{}: {key} = \"{}\": cannot read {}", self.display(), rel.display(), path.display());
            Error::reading(what, e)
        })
    }
}

/// One vehicle table: the config key that names it, where it is (absolute) and the
/// SHA-256 of its bytes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, Deserialize)]
pub struct TableHash {
    /// The config key that names it.
    pub key: String,
    /// Where it was read (absolute).
    pub path: PathBuf,
    /// SHA-256 of its bytes, hex.
    pub sha256: String,
}

/// SHA-256 of the file at `path`, hex.
pub fn file_sha256(path: &Path) -> std::io::Result<String> {
    Ok(hex(&Sha256::digest(std::fs::read(path)?)))
}

/// The [`TableHash`] of every table `vehicle` is read from.
fn table_hashes(source: &ConfigSource, vehicle: &RawVehicle) -> Result<Vec<TableHash>> {
    let base = source.base_dir();
    vehicle
        .tables()
        .into_iter()
        .map(|(key, rel)| {
            let joined = base.join(rel);
            let path = std::fs::canonicalize(&joined).unwrap_or(joined);
            let sha256 = file_sha256(&path).map_err(|e| {
                Error::reading(format_args!("{}: {key} = \"{}\": cannot read", source.display(), rel.display()), e)
            })?;
            Ok(TableHash { key: key.to_string(), path, sha256 })
        })
        .collect()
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
    /// The vehicle's tables, each with its SHA-256 ([`TableHash`]): a config's hash covers
    /// its text, not the tables it names.
    pub tables: Vec<TableHash>,
    /// SHA-256 over the tables' keys and hashes, hex: with [`Self::sha256`], what the
    /// vehicle is.
    pub tables_sha256: String,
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
    /// The wind ensemble, if the config has `[winds]` and can be sized without a total.
    pub ensemble: Option<Ensemble>,
    /// Settings of `windload run`.
    pub run: RunSettings,
    /// The structural allowables, if the config has `[vehicle.allowables]`.
    pub allowables: Option<Allowables>,
    /// Wall seconds reading and validating the config and its tables took (for reports).
    pub load_s: f64,
    /// The most memory a job of this setup may take besides what the machine has free
    /// (`--max-memory`; none as loaded, see [`Setup::with_memory_limit`]).
    pub memory: MemoryLimit,
}

impl Setup {
    /// Read, parse and validate a config.
    pub fn load(source: ConfigSource) -> Result<Setup> {
        let start = std::time::Instant::now();
        let text = source.read_config()?;
        // The message on one line, with the line and column of the span, not the toml
        // crate's multi-line snippet.
        let raw: RawConfig = toml::from_str(&text).map_err(|e| {
            let at = e.span().map(|s| line_col(&text, s.start));
            let msg = e.message().trim().replace('\n', " ");
            let message = match at {
                Some((l, c)) => format!("{}, line {l}, column {c}: {msg}", source.display()),
                None => format!("{}: {msg}", source.display()),
            };
            Error::Unreadable { message, source: e.into() }
        })?;
        let sha256 = hex(&Sha256::digest(text.as_bytes()));
        let model = build_model(&source, &raw.vehicle)?;
        let a = &raw.analysis;
        let grid = Grid::new(a.start_s, a.end_s, a.output_step_s).map_err(|e| match e {
            Error::Input(msg) => Error::Input(format!("{}: {msg}", source.display())),
            other => other,
        })?;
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
        let tolerance = raw.validate.tolerance.unwrap_or(DEFAULT_TOLERANCE);
        if !(tolerance > 0.0 && tolerance.is_finite()) {
            return Err(Error::Input(format!(
                "{}: validate.tolerance = {tolerance}: it must be a positive number, e.g. 1e-4",
                source.display()
            )));
        }
        let p = &raw.propagator;
        let method = p.method.unwrap_or(DEFAULT_METHOD);
        if method == Method::Auto && (p.subinterval_s.is_some() || p.segments.is_some()) {
            let key = if p.subinterval_s.is_some() { "subinterval_s" } else { "segments" };
            return Err(Error::Input(format!(
                "{}: propagator.{key} applies to the subinterval methods (mean, second, magnus4); method \"auto\" \
                 chooses its own sub-steps: remove {key}, or name the method that should use it",
                source.display()
            )));
        }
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
        let run = raw.run.validate(&model, &grid).map_err(|e| Error::Input(format!("{}: {e}", source.display())))?;
        let allowables = match raw.vehicle.allowables() {
            Some(a) => Some(crate::allowables::validate(a, &source, &model, &grid, || match &raw.vehicle {
                RawVehicle::RigidBody(r) => {
                    mach_column(&source.read_table("vehicle.coefficients", &r.coefficients)?, "vehicle.coefficients")
                }
                RawVehicle::StateSpace(s) => {
                    mach_column(&source.read_table("vehicle.trajectory", &s.trajectory)?, "vehicle.trajectory")
                }
            })?),
            None => None,
        };
        let base = source.base_dir();
        let ensemble = match &raw.winds {
            Some(w) if run.winds.is_some() || !winds_need_total(w) => Some(
                Ensemble::validate(w, &base, run.winds, model.flight_azimuth_deg)
                    .map_err(|e| Error::Input(format!("{}: {e}", source.display())))?,
            ),
            _ => None,
        };
        let tables = table_hashes(&source, &raw.vehicle)?;
        let tables_sha256 = {
            let mut h = Sha256::new();
            for t in &tables {
                h.update(format!("{}\n{}\n", t.key, t.sha256));
            }
            hex(&h.finalize())
        };
        Ok(Setup {
            source,
            text,
            sha256,
            tables,
            tables_sha256,
            raw: raw.clone(),
            model,
            grid,
            schedule,
            method,
            series_order,
            z0,
            tolerance,
            ensemble,
            run,
            allowables,
            load_s: start.elapsed().as_secs_f64(),
            memory: MemoryLimit::NONE,
        })
    }

    /// The setup with its jobs held to `memory` (the command's `--max-memory`): every
    /// memory estimate made for it is checked against that limit too.
    pub fn with_memory_limit(self, memory: MemoryLimit) -> Setup {
        Setup { memory, ..self }
    }

    /// The ensemble with `total` winds (weighted sources share what the counted ones
    /// leave) and master `seed`, or as the config has them where `None`.
    pub fn ensemble(&self, total: Option<u64>, seed: Option<u64>) -> Result<Ensemble> {
        let raw = self.raw.winds.as_ref().ok_or_else(|| {
            Error::Input(format!("{}: the config has no [winds] section: add one to describe the ensemble", self.source.display()))
        })?;
        match (total, seed, &self.ensemble) {
            (None, None, Some(e)) => Ok(e.clone()),
            _ => {
                let mut raw = raw.clone();
                raw.seed = seed.unwrap_or(raw.seed);
                Ensemble::validate(&raw, &self.source.base_dir(), total.or(self.run.winds), self.model.flight_azimuth_deg)
                    .map_err(|e| Error::Input(format!("{}: {e}", self.source.display())))
            }
        }
    }

    /// The strongest horizontal wind accepted in a profile: the config's
    /// `[winds].max_speed_mps`, or the default for a config without `[winds]`.
    pub fn speed_limit(&self) -> Result<SpeedLimit> {
        self.raw.winds.as_ref().map_or(Ok(SpeedLimit::default()), |w| {
            w.speed_limit().map_err(|e| Error::Input(format!("{}: {e}", self.source.display())))
        })
    }

    /// How `method` is built for this setup: `auto` to the local tolerance, the others on
    /// the setup's schedule.
    pub fn construction(&self, method: Method) -> Construction {
        match method {
            Method::Auto => Construction::Controlled { local_tolerance: self.local_tolerance() },
            method => {
                Construction::Scheduled { method, schedule: self.schedule.clone(), series_order: self.series_order }
            }
        }
    }

    /// The local tolerance of `auto` per output step: the validation tolerance shared out
    /// over the window's K steps, so that local errors that add up without any damping stay
    /// inside it (and the finer construction kept is better than its estimate).
    pub fn local_tolerance(&self) -> f64 {
        self.tolerance / self.grid.steps as f64
    }

    /// The propagator of this setup (or of another method on the same schedule).
    pub fn propagator(&self, method: Method) -> Result<Propagator> {
        let (n, m, p) = (self.model.n(), self.model.m(), self.model.p());
        crate::resources::Estimate::propagator(self.grid.steps, n, m, p)
            .check(self.memory, &format!("{}: the propagator", self.source.display()))?;
        Propagator::build(&self.model, self.grid, &self.construction(method), self.z0.clone())
    }

    /// Whether the config chose a subinterval method explicitly (then every run states the
    /// error it measured).
    pub fn explicit_method(&self) -> bool {
        self.method != Method::Auto
    }
}

/// Whether some source is sized by `weight`, so the ensemble needs a total to be sized.
fn winds_need_total(w: &WindsConfig) -> bool {
    use crate::wind::SourceConfig;
    w.sources.iter().any(|s| match s {
        SourceConfig::Stochastic(c) => c.weight.is_some(),
        SourceConfig::Measured(c) => c.weight.is_some(),
        SourceConfig::DesignSweep(_) | SourceConfig::File(_) => false,
    })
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
            let outputs: Vec<OutputSpec> = s
                .outputs
                .iter()
                .map(|o| OutputSpec { quantity: o.quantity.clone(), unit: o.unit.clone(), station_m: o.station_m })
                .collect();
            let derived = resultant_outputs(source, &outputs, &s.resultants)?;
            let model =
                TabulatedStateSpace::model(&matrices, &trajectory, s.states.clone(), s.inputs.clone(), outputs, azimuth)?;
            Ok(model.with_resultants(derived))
        }
    }
}

/// The derived outputs that `vehicle.resultants` declares on the linear `outputs`: for
/// each output of the first component's quantity (in their order), the resultant with the
/// one output of the second component's quantity at the same station (or both without a
/// station), in their common unit. Every output is a component of one resultant at most,
/// and a resultant's quantity is new, so each derived output has one meaning.
fn resultant_outputs(
    source: &ConfigSource,
    outputs: &[OutputSpec],
    raw: &[RawResultant],
) -> Result<Vec<(OutputSpec, [usize; 2])>> {
    let err = |msg: String| Error::Input(format!("{}: {msg}", source.display()));
    let place = |s: Option<f64>| s.map_or("without a station".to_string(), |x| format!("at station_m = {x}"));
    let mut known: Vec<&str> = Vec::new();
    for o in outputs {
        if !known.contains(&o.quantity.as_str()) {
            known.push(&o.quantity);
        }
    }
    let linear_quantities = known.join(", ");
    // The resultant that uses each output as a component.
    let mut used: Vec<Option<usize>> = vec![None; outputs.len()];
    let mut derived = Vec::new();
    for (i, r) in raw.iter().enumerate() {
        let key = format!("vehicle.resultants[{i}]");
        if known.contains(&r.quantity.as_str()) {
            return Err(err(format!(
                "{key}.quantity = \"{}\" is already an output quantity: give the resultant a name of its own",
                r.quantity
            )));
        }
        let [a, b] = match r.of.as_slice() {
            [a, b] => [a, b],
            other => {
                return Err(err(format!(
                    "{key}.of = {other:?}: name exactly two output quantities, the components \
                     (e.g. [\"bending_moment_pitch\", \"bending_moment_yaw\"])"
                )));
            }
        };
        for (c, name) in [a, b].into_iter().enumerate() {
            if !outputs.iter().any(|o| &o.quantity == name) {
                return Err(err(format!(
                    "{key}.of[{c}] = \"{name}\" is not a quantity of vehicle.outputs ({linear_quantities})"
                )));
            }
        }
        if a == b {
            return Err(err(format!("{key}.of = [\"{a}\", \"{b}\"]: the same quantity twice; name two different ones")));
        }
        // `has` has an output at `station` and `lacks` has none.
        let missing = |has: &str, lacks: &str, station: Option<f64>| {
            err(format!(
                "{key}.of = [\"{a}\", \"{b}\"]: `{has}` has an output {} but `{lacks}` has none there: \
                 list the partner in vehicle.outputs",
                place(station)
            ))
        };
        // The one output of `name` at `station`, where `partner` has one.
        let the_one = |name: &str, partner: &str, station: Option<f64>| -> Result<usize> {
            let found: Vec<usize> = (0..outputs.len())
                .filter(|&j| outputs[j].quantity == name && outputs[j].station_m == station)
                .collect();
            match found[..] {
                [j] => Ok(j),
                [] => Err(missing(partner, name, station)),
                _ => Err(err(format!(
                    "{key}.of = [\"{a}\", \"{b}\"]: `{name}` is listed {} times {} in vehicle.outputs: \
                     one output per component and station",
                    found.len(),
                    place(station)
                ))),
            }
        };
        for ja in (0..outputs.len()).filter(|&j| &outputs[j].quantity == a) {
            let station = outputs[ja].station_m;
            let (ja, jb) = (the_one(a, b, station)?, the_one(b, a, station)?);
            let (ua, ub) = (&outputs[ja].unit, &outputs[jb].unit);
            if ua != ub {
                return Err(err(format!(
                    "{key}.of = [\"{a}\", \"{b}\"]: `{a}` {} is in {ua} but `{b}` in {ub}: \
                     give both components the same unit",
                    place(station)
                )));
            }
            for j in [ja, jb] {
                if let Some(other) = used[j] {
                    return Err(err(format!(
                        "{key}.of = [\"{a}\", \"{b}\"]: `{}` {} is already a component of \
                         vehicle.resultants[{other}]: each output is a component of one resultant at most",
                        outputs[j].quantity,
                        place(station)
                    )));
                }
                used[j] = Some(i);
            }
            derived.push((OutputSpec { quantity: r.quantity.clone(), unit: ua.clone(), station_m: station }, [ja, jb]));
        }
        // A `b` output whose station has no `a` output.
        if let Some(jb) = (0..outputs.len()).find(|&j| &outputs[j].quantity == b && used[j] != Some(i)) {
            return Err(missing(b, a, outputs[jb].station_m));
        }
        known.push(&r.quantity);
    }
    Ok(derived)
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
