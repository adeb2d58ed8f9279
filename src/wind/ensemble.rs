//! The wind ensemble: its config (`[winds]` in TOML), validation, and per-wind generation.
//!
//! ```toml
//! [winds]
//! seed = 20240611           # master seed
//! grid_top_m = 20000.0      # altitude grid of generated profiles (defaults 0-20,000 m
//! grid_step_m = 25.0        #   every 25 m; grid_bottom_m defaults to 0)
//! coverage = "hold"         # what the engine does above a short profile (default "error")
//! max_speed_mps = 150.0     # a faster horizontal wind in any profile is bad input (default 150)
//!
//! [[winds.sources]]
//! kind = "design_sweep"     # peak altitudes × directions (relative to the vehicle's
//!                           # flight azimuth); its size is implied
//! directions = ["head", "tail"]
//!
//! [[winds.sources]]
//! kind = "stochastic"
//! count = 1000              # or weight = 1.0, with the total given to validate
//! jet = { peak_speed_mps = { dist = "normal", mean = 50.0, std_dev = 12.0, min = 0.0 },
//!         peak_altitude_m = { dist = "uniform", min = 9000.0, max = 15000.0 },
//!         thickness_m = { dist = "log_normal", mu = 8.0, sigma = 0.3 } }
//! turbulence = { sigma_mps = 1.0 }
//!
//! [[winds.sources]]
//! kind = "measured"         # profiles of a wind_db, optionally scaled and perturbed
//! wind_db = "wind_db"
//! site = "USM00072210"      # optional selection: the index's site, months, hours and a
//! months = [12, 1, 2]       #   date range (inclusive); the winter ensemble at one site
//! hours = [12]              #   (nominal hours, UTC)
//! from = "1995-01-01"
//! to = "2024-12-31"
//! turbulence = { form = "von_karman", sigma_mps = 0.5 }   # form: "dryden" (default)
//!
//! [[winds.sources]]
//! kind = "file"             # profile files, one wind each
//! paths = ["winds/design_1.csv"]
//! ```
//!
//! Members are numbered 0..len; the sources take contiguous ranges in the order listed.
//! Sizes: `design_sweep` and `file` have an implied size; `stochastic` takes `count` or
//! `weight`; `measured` takes `count`, `weight` or neither (one wind per profile). Weighted
//! sources share what the counted ones leave of the total, by largest remainder.
//!
//! [`Ensemble::profile`] is a pure function of (master seed, index, config): the source
//! comes from the index, and the random stream is ChaCha12 seeded with the master seed
//! (`seed_from_u64`) on stream number `index` (`set_stream`), so any member can be
//! generated alone, in any order, on any thread, and is the same.

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;

use crate::error::{Error, Result};

use super::coverage::Coverage;
use super::date::Date;
use super::db::{DbFilter, WindDb};
use super::design::{DesignModel, DesignProfile, Direction};
use super::grid::AltitudeGrid;
use super::plausible::{SpeedLimit, DEFAULT_MAX_SPEED_MPS};
use super::profile::Profile;
use super::stochastic::{perturb, Dist, Parameters, StochasticWind};
use super::turbulence::Turbulence;

/// The `[winds]` table as written.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindsConfig {
    /// Master seed.
    pub seed: u64,
    /// Bottom of the altitude grid, m; default 0.
    #[serde(default)]
    pub grid_bottom_m: f64,
    /// Top of the altitude grid, m; default 20,000.
    #[serde(default = "default_top")]
    pub grid_top_m: f64,
    /// Grid step, m; default 25 (Jimsphere resolution).
    #[serde(default = "default_step")]
    pub grid_step_m: f64,
    /// Policy for altitudes flown outside a profile.
    #[serde(default)]
    pub coverage: Coverage,
    /// Strongest horizontal wind accepted in any profile, m/s; default 150.
    #[serde(default = "default_max_speed")]
    pub max_speed_mps: f64,
    /// The sources, in member order.
    pub sources: Vec<SourceConfig>,
}

fn default_top() -> f64 {
    20_000.0
}
fn default_step() -> f64 {
    25.0
}
fn default_max_speed() -> f64 {
    DEFAULT_MAX_SPEED_MPS
}

/// One `[[winds.sources]]` entry, by `kind`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SourceConfig {
    /// Synthetic design profiles over peak altitudes × directions.
    DesignSweep(DesignSweepConfig),
    /// Random jets, gusts and turbulence.
    Stochastic(StochasticWind),
    /// Profiles of a wind_db, optionally scaled and with turbulence.
    Measured(MeasuredConfig),
    /// Profile files, one wind each.
    File(FileConfig),
}

/// `kind = "design_sweep"`: member `j` has peak altitude number `j / n_directions` and
/// direction number `j % n_directions`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSweepConfig {
    /// First peak altitude, m; default 8000.
    #[serde(default = "default_peak_from")]
    pub peak_altitude_from_m: f64,
    /// Last peak altitude, m (included when on the step); default 16,000.
    #[serde(default = "default_peak_to")]
    pub peak_altitude_to_m: f64,
    /// Step, m; default 500.
    #[serde(default = "default_peak_step")]
    pub peak_altitude_step_m: f64,
    /// Directions; default head, tail, cross_right, cross_left.
    #[serde(default = "default_directions")]
    pub directions: Vec<Direction>,
    /// Envelope, shear and gust numbers (defaults illustrative).
    #[serde(default)]
    pub design: DesignProfile,
}

fn default_peak_from() -> f64 {
    8_000.0
}
fn default_peak_to() -> f64 {
    16_000.0
}
fn default_peak_step() -> f64 {
    500.0
}
fn default_directions() -> Vec<Direction> {
    vec![Direction::Head, Direction::Tail, Direction::CrossRight, Direction::CrossLeft]
}

fn default_scale() -> Dist {
    Dist::fixed(1.0)
}

/// `kind = "measured"`: member `j` uses profile `ids[j % ids.len()]`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasuredConfig {
    /// Number of members (default: one per profile).
    #[serde(default)]
    pub count: Option<u64>,
    /// Share of the total (instead of `count`).
    #[serde(default)]
    pub weight: Option<f64>,
    /// The wind_db directory, relative to the config file.
    pub wind_db: PathBuf,
    /// Profiles to use, in order (default: all, in index order).
    #[serde(default)]
    pub ids: Option<Vec<String>>,
    /// Only the profiles of this `site` of the index.
    #[serde(default)]
    pub site: Option<String>,
    /// Only the profiles of these months, 1-12 (`[12, 1, 2]`: the winter ensemble).
    #[serde(default)]
    pub months: Option<Vec<u8>>,
    /// Only the profiles of these nominal hours, UTC, 0-23 (`[12]`: the 12Z soundings).
    #[serde(default)]
    pub hours: Option<Vec<u8>>,
    /// Only the profiles from this day on, `YYYY-MM-DD`, inclusive.
    #[serde(default)]
    pub from: Option<String>,
    /// Only the profiles up to this day, `YYYY-MM-DD`, inclusive.
    #[serde(default)]
    pub to: Option<String>,
    /// Factor on the measured wind; default fixed 1.
    #[serde(default = "default_scale")]
    pub scale: Dist,
    /// Turbulence added to the measured wind.
    #[serde(default)]
    pub turbulence: Option<Turbulence>,
}

impl MeasuredConfig {
    /// The selection by site, months, hours and dates, checked (`key` names the source).
    fn filter(&self, key: &str) -> Result<DbFilter> {
        if let Some(months) = &self.months
            && (months.is_empty() || months.iter().any(|m| !(1..=12).contains(m)))
        {
            return Err(Error::Input(format!(
                "{key}.months = {months:?}: list months from 1 (January) to 12 (December), e.g. [12, 1, 2]"
            )));
        }
        let date = |name: &str, text: &Option<String>| {
            text.as_deref().map(|t| Date::parse(&format!("{key}.{name}"), t).map_err(Error::Input)).transpose()
        };
        let (from, to) = (date("from", &self.from)?, date("to", &self.to)?);
        if let (Some(f), Some(t)) = (from, to)
            && f > t
        {
            return Err(Error::Input(format!("{key}: from = {f} is after to = {t}; give from ≤ to")));
        }
        if let Some(hours) = &self.hours
            && (hours.is_empty() || hours.iter().any(|h| *h > 23))
        {
            return Err(Error::Input(format!(
                "{key}.hours = {hours:?}: list nominal hours from 0 to 23 (UTC), e.g. [0, 12]"
            )));
        }
        Ok(DbFilter { site: self.site.clone(), months: self.months.clone(), from, to, hours: self.hours.clone() })
    }
}

/// `kind = "file"`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileConfig {
    /// Profile files (any layout of [`Profile::read_csv`]), relative to the config file.
    pub paths: Vec<PathBuf>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct WindsDocument {
    winds: WindsConfig,
}

impl WindsConfig {
    /// `[winds]` with `sources` and every other key at its default, for a command that
    /// builds its own ensemble from a config without a `[winds]` section.
    pub fn with_defaults(seed: u64, sources: Vec<SourceConfig>) -> WindsConfig {
        WindsConfig {
            seed,
            grid_bottom_m: 0.0,
            grid_top_m: default_top(),
            grid_step_m: default_step(),
            coverage: Coverage::default(),
            max_speed_mps: default_max_speed(),
            sources,
        }
    }

    /// Parse a TOML document whose only table is `[winds]` (`path` is for messages).
    pub fn from_toml(path: &Path, text: &str) -> Result<WindsConfig> {
        toml::from_str::<WindsDocument>(text)
            .map(|d| d.winds)
            .map_err(|e| Error::reading(format_args!("{}: invalid wind config", path.display()), e))
    }

    /// The checked `max_speed_mps`.
    pub fn speed_limit(&self) -> Result<SpeedLimit> {
        SpeedLimit::new(self.max_speed_mps, "winds.max_speed_mps")
    }
}

/// A validated source.
#[derive(Debug, Clone)]
enum Source {
    DesignSweep { model: DesignModel, peaks_m: Vec<f64>, directions: Vec<Direction>, azimuth_deg: f64 },
    Stochastic(StochasticWind),
    Measured { profiles: Vec<Profile>, scale: Dist, turbulence: Option<Turbulence> },
    File(Vec<Profile>),
}

/// One generated wind and what was drawn for it.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    /// Member index.
    pub index: u64,
    /// Number of its source in `[[winds.sources]]`.
    pub source: usize,
    /// The wind.
    pub profile: Profile,
    /// Drawn or swept parameters, named with units, for export.
    pub parameters: Parameters,
}

/// A profile the members of a source are built on (see [`Ensemble::base_profiles`]).
#[derive(Debug, Clone, PartialEq)]
pub struct BaseProfile {
    /// The source's label and the profile's own source.
    pub name: String,
    /// Lowest and highest altitude, m.
    pub covered_m: (f64, f64),
    /// Members built on it.
    pub winds: u64,
}

/// A validated, immutable wind ensemble (`Send + Sync`: share it by reference).
#[derive(Debug, Clone)]
pub struct Ensemble {
    seed: u64,
    grid: AltitudeGrid,
    coverage: Coverage,
    speed_limit: SpeedLimit,
    sources: Vec<(String, Source)>,
    /// `starts[s]` is the first member of source `s`; `starts[n]` is the length.
    starts: Vec<u64>,
}

/// Size of a source as written: a count, a weight, or implied.
enum Size {
    Count(u64),
    Weight(f64),
}

fn size_of(key: &str, count: Option<u64>, weight: Option<f64>, implied: Option<u64>) -> Result<Size> {
    match (count, weight, implied) {
        (Some(_), Some(_), _) => Err(Error::Input(format!("{key}: give `count` or `weight`, not both"))),
        (Some(c), None, _) => Ok(Size::Count(c)),
        (None, Some(w), _) if w.is_finite() && w > 0.0 => Ok(Size::Weight(w)),
        (None, Some(w), _) => Err(Error::Input(format!("{key}.weight = {w}: must be a positive number"))),
        (None, None, Some(n)) => Ok(Size::Count(n)),
        (None, None, None) => Err(Error::Input(format!("{key}: give `count` (members) or `weight` (share of the total)"))),
    }
}

/// Split `remaining` members among weights by largest remainder (ties to the earlier source).
fn share(remaining: u64, weights: &[f64]) -> Vec<u64> {
    let total: f64 = weights.iter().sum();
    let exact: Vec<f64> = weights.iter().map(|w| remaining as f64 * w / total).collect();
    let mut counts: Vec<u64> = exact.iter().map(|e| e.floor() as u64).collect();
    let mut left = remaining - counts.iter().sum::<u64>();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor())).then(a.cmp(&b)));
    for &i in order.iter().cycle() {
        if left == 0 {
            break;
        }
        counts[i] += 1;
        left -= 1;
    }
    counts
}

impl Ensemble {
    /// Validate a config: check every number, load measured and file profiles once
    /// (paths relative to `base_dir`), and fix each source's member range. `total`, when
    /// given, is the ensemble size: counted sources take their counts and weighted ones
    /// share the rest; without it the size is the sum of the counts. Design directions
    /// are relative to the vehicle's `flight_azimuth_deg`.
    pub fn validate(raw: &WindsConfig, base_dir: &Path, total: Option<u64>, flight_azimuth_deg: f64) -> Result<Ensemble> {
        let grid = AltitudeGrid::new(raw.grid_bottom_m, raw.grid_top_m, raw.grid_step_m, "winds")?;
        raw.coverage.validate("winds.coverage")?;
        let speed_limit = raw.speed_limit()?;
        if raw.sources.is_empty() {
            return Err(Error::Input("winds.sources is empty: add at least one [[winds.sources]]".into()));
        }
        let mut sources = Vec::new();
        let mut sizes = Vec::new();
        for (i, s) in raw.sources.iter().enumerate() {
            let key = format!("winds.sources[{i}]");
            let (source, size) = match s {
                SourceConfig::DesignSweep(c) => {
                    let model = c.design.validate(&format!("{key}.design"))?;
                    super::checks::finite(&key, "peak_altitude_from_m", c.peak_altitude_from_m)?;
                    super::checks::positive(&key, "peak_altitude_step_m", c.peak_altitude_step_m)?;
                    let (from, to, step) = (c.peak_altitude_from_m, c.peak_altitude_to_m, c.peak_altitude_step_m);
                    if !(to.is_finite() && to >= from) {
                        return Err(Error::Input(format!(
                            "{key}.peak_altitude_to_m = {to}: must be ≥ peak_altitude_from_m = {from}"
                        )));
                    }
                    let n = ((to - from) / step * (1.0 + 1e-12)).floor() as u64 + 1;
                    let peaks_m: Vec<f64> = (0..n).map(|k| from + step * k as f64).collect();
                    if c.directions.is_empty() {
                        return Err(Error::Input(format!("{key}.directions is empty: list at least one of head, tail, cross_right, cross_left")));
                    }
                    let size = n * c.directions.len() as u64;
                    let src = Source::DesignSweep {
                        model,
                        peaks_m,
                        directions: c.directions.clone(),
                        azimuth_deg: flight_azimuth_deg,
                    };
                    (src, Size::Count(size))
                }
                SourceConfig::Stochastic(c) => {
                    c.validate(&key)?;
                    (Source::Stochastic(c.clone()), size_of(&key, c.count, c.weight, None)?)
                }
                SourceConfig::Measured(c) => {
                    c.scale.validate(&format!("{key}.scale"))?;
                    if let Some(t) = &c.turbulence {
                        t.validate(&format!("{key}.turbulence"))?;
                    }
                    let db = WindDb::open(&base_dir.join(&c.wind_db))
                        .map_err(|e| Error::Input(format!("{key}.wind_db = {:?}: {e}", c.wind_db)))?;
                    let filter = c.filter(&key)?;
                    let ids: Vec<String> = match &c.ids {
                        Some(ids) => ids.clone(),
                        None => db.ids().into_iter().map(str::to_string).collect(),
                    };
                    if ids.is_empty() {
                        return Err(Error::Input(format!("{key}: wind_db {} has no profiles to use", db.dir().display())));
                    }
                    let ids: Vec<String> = if filter == DbFilter::default() {
                        ids
                    } else {
                        let kept: std::collections::HashSet<&str> = db.select(&filter).into_iter().collect();
                        let ids: Vec<String> = ids.into_iter().filter(|id| kept.contains(id.as_str())).collect();
                        if ids.is_empty() {
                            return Err(Error::Input(format!(
                                "{key}: no profile of wind_db {} has {}; widen the selection or import more soundings",
                                db.dir().display(),
                                filter.describe()
                            )));
                        }
                        ids
                    };
                    let profiles = ids
                        .iter()
                        .map(|id| db.get(id, speed_limit).map_err(|e| Error::Input(format!("{key}: {e}"))))
                        .collect::<Result<Vec<_>>>()?;
                    let size = size_of(&key, c.count, c.weight, Some(profiles.len() as u64))?;
                    (Source::Measured { profiles, scale: c.scale, turbulence: c.turbulence.clone() }, size)
                }
                SourceConfig::File(c) => {
                    if c.paths.is_empty() {
                        return Err(Error::Input(format!("{key}.paths is empty: list at least one profile file")));
                    }
                    let read = |p| Profile::read_csv(&base_dir.join(p), speed_limit).map_err(|e| Error::Input(format!("{key}.paths: {e}")));
                    let profiles = c.paths.iter().map(read).collect::<Result<Vec<_>>>()?;
                    let n = profiles.len() as u64;
                    (Source::File(profiles), Size::Count(n))
                }
            };
            let label = format!("{key} {}", match s {
                SourceConfig::DesignSweep(_) => "design_sweep",
                SourceConfig::Stochastic(_) => "stochastic",
                SourceConfig::Measured(_) => "measured",
                SourceConfig::File(_) => "file",
            });
            sources.push((label, source));
            sizes.push(size);
        }
        let counted: u64 = sizes.iter().map(|s| if let Size::Count(c) = s { *c } else { 0 }).sum();
        let weights: Vec<f64> = sizes.iter().filter_map(|s| if let Size::Weight(w) = s { Some(*w) } else { None }).collect();
        let mut shares = match (total, weights.is_empty()) {
            (None, false) => {
                return Err(Error::Input(
                    "winds.sources: a source has a `weight`, which needs the ensemble's total number of winds; give it, or use `count`".into(),
                ));
            }
            (Some(t), _) if counted > t => {
                return Err(Error::Input(format!("winds.sources: the counts add up to {counted}, more than the {t} winds asked for")));
            }
            (Some(t), true) if counted != t => {
                return Err(Error::Input(format!(
                    "winds.sources: the counts add up to {counted} but {t} winds were asked for; change a count or give a source a weight"
                )));
            }
            (Some(t), false) => share(t - counted, &weights),
            (_, true) => Vec::new(),
        }
        .into_iter();
        let mut starts = vec![0u64];
        for size in &sizes {
            let n = match size {
                Size::Count(c) => *c,
                Size::Weight(_) => shares.next().unwrap_or(0),
            };
            let last = starts[starts.len() - 1];
            starts.push(last.checked_add(n).ok_or_else(|| Error::Input("winds.sources: the sizes overflow".into()))?);
        }
        Ok(Ensemble { seed: raw.seed, grid, coverage: raw.coverage, speed_limit, sources, starts })
    }

    /// Number of winds.
    pub fn len(&self) -> u64 {
        self.starts[self.starts.len() - 1]
    }

    /// Whether the ensemble has no winds.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The master seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The coverage policy the engine applies to every wind.
    pub fn coverage(&self) -> Coverage {
        self.coverage
    }

    /// The strongest horizontal wind accepted.
    pub fn speed_limit(&self) -> SpeedLimit {
        self.speed_limit
    }

    /// The profiles the members are built on, before any coverage policy, with the
    /// altitudes they cover and how many members each makes: one per profile of a measured
    /// or file source, one per generated source (its winds all span the grid). A member
    /// covers what its profile covers: scaling and turbulence keep a measured profile's
    /// altitudes, and generated profiles span the grid.
    pub fn base_profiles(&self) -> Vec<BaseProfile> {
        let mut rows = Vec::new();
        for (s, (label, source)) in self.sources.iter().enumerate() {
            let size = self.starts[s + 1] - self.starts[s];
            let grid = self.grid.points_m();
            let generated = || BaseProfile {
                name: format!("{label} (generated on the grid)"),
                covered_m: (grid[0], grid[grid.len() - 1]),
                winds: size,
            };
            let measured = |profiles: &[Profile], winds: &dyn Fn(usize) -> u64| {
                profiles
                    .iter()
                    .enumerate()
                    .map(|(k, p)| BaseProfile { name: format!("{label}: {}", p.source), covered_m: p.altitude_range(), winds: winds(k) })
                    .collect::<Vec<_>>()
            };
            match source {
                Source::DesignSweep { .. } | Source::Stochastic(_) => rows.push(generated()),
                // Member j of the source uses profile j % n.
                Source::Measured { profiles, .. } => {
                    let n = profiles.len() as u64;
                    rows.extend(measured(profiles, &|k| size / n + u64::from((k as u64) < size % n)));
                }
                Source::File(profiles) => rows.extend(measured(profiles, &|_| 1)),
            }
        }
        rows.retain(|p| p.winds > 0);
        rows
    }

    /// The altitude grid of generated profiles.
    pub fn grid(&self) -> &AltitudeGrid {
        &self.grid
    }

    /// Number of sources.
    pub fn source_count(&self) -> usize {
        self.sources.len()
    }

    /// Label of source `s` (e.g. `winds.sources[1] stochastic`).
    pub fn source_label(&self, s: usize) -> &str {
        &self.sources[s].0
    }

    /// Member range of source `s`.
    pub fn source_range(&self, s: usize) -> std::ops::Range<u64> {
        self.starts[s]..self.starts[s + 1]
    }

    /// The source of member `index`.
    pub fn source_of(&self, index: u64) -> Result<usize> {
        if index >= self.len() {
            return Err(Error::Input(format!(
                "wind index {index} is outside the ensemble of {} winds (indices 0 to {})",
                self.len(),
                self.len().saturating_sub(1)
            )));
        }
        Ok(self.starts.partition_point(|&s| s <= index) - 1)
    }

    /// The random stream of member `index`: ChaCha12 on the master seed, stream `index`.
    fn rng(&self, index: u64) -> ChaCha12Rng {
        let mut rng = ChaCha12Rng::seed_from_u64(self.seed);
        rng.set_stream(index);
        rng
    }

    /// Member `index` with its parameters: a pure function of (seed, index, config).
    pub fn member(&self, index: u64) -> Result<Member> {
        let s = self.source_of(index)?;
        let local = index - self.starts[s];
        let (label, source) = &self.sources[s];
        let name = |detail: &str| format!("winds seed {} member {index} ({label}{detail})", self.seed);
        let mut rng = self.rng(index);
        let (profile, parameters) = match source {
            Source::DesignSweep { model, peaks_m, directions, azimuth_deg } => {
                let nd = directions.len() as u64;
                let peak = peaks_m[(local / nd) as usize];
                let dir = directions[(local % nd) as usize];
                let from = dir.from_deg(*azimuth_deg);
                let profile = model.profile(&self.grid, peak, dir, *azimuth_deg, name(&format!(": peak {peak} m, {dir:?}")));
                let params = vec![
                    ("peak_altitude_m".into(), peak),
                    ("peak_speed_mps".into(), model.speed_mps(peak, peak)),
                    ("wind_from_deg".into(), from),
                ];
                (profile, params)
            }
            Source::Stochastic(wind) => wind.generate(&self.grid, &mut rng, name(""))?,
            Source::Measured { profiles, scale, turbulence } => {
                let k = (local % profiles.len() as u64) as usize;
                let measured = &profiles[k];
                let (profile, mut params) =
                    perturb(measured, &self.grid, scale, turbulence.as_ref(), &mut rng, name(&format!(": {}", measured.source)))?;
                params.insert(0, ("profile_number".into(), k as f64));
                (profile, params)
            }
            Source::File(profiles) => {
                let mut profile = profiles[local as usize].clone();
                profile.source = name(&format!(": {}", profile.source));
                (profile, vec![("file_number".into(), local as f64)])
            }
        };
        Ok(Member { index, source: s, profile, parameters })
    }

    /// Wind `index`: a pure function of (seed, index, config).
    pub fn profile(&self, index: u64) -> Result<Profile> {
        Ok(self.member(index)?.profile)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::{standard_normal_cdf, Components};
    use rayon::prelude::*;

    fn parse(text: &str) -> WindsConfig {
        WindsConfig::from_toml(Path::new("winds.toml"), text).unwrap()
    }

    const STOCHASTIC: &str = r#"
[winds]
seed = 42
[[winds.sources]]
kind = "design_sweep"
directions = ["head", "cross_right"]
[[winds.sources]]
kind = "stochastic"
count = 13000
jet = { peak_speed_mps = { dist = "normal", mean = 50.0, std_dev = 12.0, min = 0.0 }, peak_altitude_m = { dist = "uniform", min = 9000.0, max = 15000.0 }, thickness_m = { dist = "log_normal", mu = 8.0, sigma = 0.3 } }
gust = { amplitude_mps = { dist = "normal", mean = 9.0, std_dev = 2.0, min = 3.0, max = 15.0 }, length_m = { dist = "uniform", min = 60.0, max = 300.0 }, altitude_m = { dist = "uniform", min = 8000.0, max = 16000.0 } }
turbulence = { sigma_mps = 1.5 }
"#;

    fn ensemble(text: &str, total: Option<u64>) -> Ensemble {
        Ensemble::validate(&parse(text), Path::new("."), total, 90.0).unwrap()
    }

    /// Kolmogorov–Smirnov statistic of `x` against `cdf`.
    fn ks(mut x: Vec<f64>, cdf: impl Fn(f64) -> f64) -> f64 {
        x.sort_by(f64::total_cmp);
        let n = x.len() as f64;
        x.iter().enumerate().map(|(i, &v)| (cdf(v) - i as f64 / n).max((i + 1) as f64 / n - cdf(v))).fold(0.0, f64::max)
    }

    /// The example in the module documentation is a valid config.
    #[test]
    fn documented_example_parses() {
        let source = include_str!("ensemble.rs");
        let example: String = source
            .lines()
            .skip_while(|l| !l.starts_with("//! ```toml"))
            .skip(1)
            .take_while(|l| !l.starts_with("//! ```"))
            .map(|l| format!("{}\n", l.trim_start_matches("//!").trim_start_matches(' ')))
            .collect();
        let raw = parse(&example);
        assert_eq!(raw.sources.len(), 4);
        assert!(matches!(&raw.sources[1], SourceConfig::Stochastic(s) if s.count == Some(1000) && s.jet.is_some()));
        let von_karman = crate::wind::TurbulenceForm::VonKarman;
        assert!(matches!(&raw.sources[2], SourceConfig::Measured(m) if m.turbulence.as_ref().is_some_and(|t| t.form == von_karman)));
    }

    #[test]
    fn ranges_sizes_and_sources() {
        let e = ensemble(STOCHASTIC, None);
        // Sweep 8-16 km every 0.5 km: 17 altitudes × 2 directions.
        assert_eq!(e.source_range(0), 0..34);
        assert_eq!(e.len(), 34 + 13000);
        assert_eq!((e.source_of(33).unwrap(), e.source_of(34).unwrap()), (0, 1));
        assert!(e.source_of(e.len()).unwrap_err().to_string().contains("outside the ensemble of 13034"));
        // Member 3: second altitude (8.5 km), cross_right: the yaw component peaks there.
        let m = e.member(3).unwrap();
        assert_eq!(m.parameters[0], ("peak_altitude_m".to_string(), 8500.0));
        let i = m.profile.altitude_m.iter().position(|&h| h == 8500.0).unwrap();
        let yaw = m.profile.plane_component(crate::vehicle::Plane::Yaw, 90.0).unwrap();
        assert!((yaw[i] - m.parameters[1].1).abs() < 1e-9);
        fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<Ensemble>();
    }

    #[test]
    fn weights_share_the_total() {
        let text = r#"
[winds]
seed = 1
[[winds.sources]]
kind = "stochastic"
count = 10
turbulence = {}
[[winds.sources]]
kind = "stochastic"
weight = 1.0
turbulence = {}
[[winds.sources]]
kind = "stochastic"
weight = 2.0
turbulence = {}
"#;
        let e = ensemble(text, Some(110));
        // 100 left, shared 1:2 = 33.3 : 66.7; the larger remainder gets the last member.
        assert_eq!((e.source_range(1), e.source_range(2)), (10..43, 43..110));
        let err = |total| Ensemble::validate(&parse(text), Path::new("."), total, 90.0).unwrap_err().to_string();
        assert!(err(None).contains("weight"));
        assert!(err(Some(5)).contains("more than the 5"));
        assert_eq!(share(10, &[1.0, 1.0, 1.0]), vec![4, 3, 3]);
    }

    #[test]
    fn errors_name_the_key_and_value() {
        let bad = |text: &str| {
            WindsConfig::from_toml(Path::new("w.toml"), text)
                .and_then(|raw| Ensemble::validate(&raw, Path::new("."), None, 90.0))
                .unwrap_err()
                .to_string()
        };
        let e = bad("[winds]\nseed = 1\ngrid_step_m = -5.0\nsources = []\n");
        assert!(e.contains("grid_step_m = -5"), "{e}");
        let e = bad("[winds]\nseed = 1\n[[winds.sources]]\nkind = \"stochastic\"\ncount = 3\njet = { peak_speed_mps = { dist = \"fixed\", value = 5.0 }, peak_altitude_m = { dist = \"fixed\", value = 5.0 }, thickness_m = { dist = \"uniform\", min = -1.0, max = 5.0 } }\n");
        assert!(e.contains("winds.sources[0].jet.thickness_m") && e.contains("> 0"), "{e}");
        let e = bad("[winds]\nseed = 1\n[[winds.sources]]\nkind = \"stochastic\"\ncount = 3\ntubulence = {}\n");
        assert!(e.contains("w.toml") && e.contains("tubulence"), "{e}");
        let e = bad("[winds]\nseed = 1\n[[winds.sources]]\nkind = \"jimsphere\"\n");
        assert!(e.contains("jimsphere"), "{e}");
        let e = bad("[winds]\nseed = 1\n[[winds.sources]]\nkind = \"measured\"\nwind_db = \"no/such/db\"\n");
        assert!(e.contains("winds.sources[0].wind_db") && e.contains("not a wind_db"), "{e}");
    }

    /// `profile(12345)` is the same alone, inside a forward loop, a reverse loop and a
    /// parallel map over the whole ensemble; another seed gives another wind.
    #[test]
    fn members_are_pure_functions_of_seed_and_index() {
        let e = ensemble(STOCHASTIC, None);
        let alone = e.profile(12345).unwrap();
        let forward: Vec<Profile> = (0..e.len()).map(|i| e.profile(i).unwrap()).collect();
        assert_eq!(forward[12345], alone);
        let reverse = (0..e.len()).rev().map(|i| (i, e.profile(i).unwrap())).find(|(i, _)| *i == 12345).unwrap().1;
        assert_eq!(reverse, alone);
        let parallel: Vec<Profile> = (0..e.len()).into_par_iter().map(|i| e.profile(i).unwrap()).collect();
        assert!(parallel == forward);
        assert_ne!(forward[12345], forward[12346]);
        let other = ensemble(&STOCHASTIC.replace("seed = 42", "seed = 43"), None);
        let Components::Horizontal { east_mps: a, .. } = &alone.components else { panic!() };
        let Components::Horizontal { east_mps: b, .. } = &other.profile(12345).unwrap().components else { panic!() };
        assert!(a.iter().zip(b).filter(|(x, y)| x != y).count() > a.len() / 2);
    }

    /// Drawn jet and gust parameters follow their distributions: the Kolmogorov–Smirnov
    /// statistic over 4000 members (one stream each) is below the 1 % critical value
    /// 1.63/√n = 0.0258, for every parameter.
    #[test]
    fn drawn_parameters_follow_their_distributions() {
        let e = ensemble(STOCHASTIC, None);
        let n = 4000;
        let members: Vec<Member> = (34..34 + n).into_par_iter().map(|i| e.member(i).unwrap()).collect();
        let column = |name: &str| -> Vec<f64> {
            members.iter().map(|m| m.parameters.iter().find(|(k, _)| k == name).unwrap().1).collect()
        };
        let critical = 1.63 / (n as f64).sqrt();
        let normal = |mean: f64, sd: f64, lo: f64, hi: f64| {
            move |x: f64| {
                let (a, b) = (standard_normal_cdf((lo - mean) / sd), standard_normal_cdf((hi - mean) / sd));
                ((standard_normal_cdf((x - mean) / sd) - a) / (b - a)).clamp(0.0, 1.0)
            }
        };
        let uniform = |lo: f64, hi: f64| move |x: f64| ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
        let checks: Vec<(&str, Box<dyn Fn(f64) -> f64>)> = vec![
            ("jet_peak_speed_mps", Box::new(normal(50.0, 12.0, 0.0, f64::INFINITY))),
            ("jet_peak_altitude_m", Box::new(uniform(9000.0, 15000.0))),
            ("jet_thickness_m", Box::new(|x: f64| standard_normal_cdf((x.ln() - 8.0) / 0.3))),
            ("gust_amplitude_mps", Box::new(normal(9.0, 2.0, 3.0, 15.0))),
            ("gust_length_m", Box::new(uniform(60.0, 300.0))),
            ("gust_altitude_m", Box::new(uniform(8000.0, 16000.0))),
        ];
        for (name, cdf) in checks {
            let d = ks(column(name), cdf);
            assert!(d < critical, "{name}: KS {d} ≥ {critical}");
        }
        // The jet and gust are in the profile as drawn: at the jet's peak altitude the speed
        // is the peak speed plus the gust there, up to the turbulence (σ = 1.5 m/s on each
        // component: a 6σ·√2 = 12.7 m/s bound on the vector).
        let m = &members[0];
        let p = |k: &str| m.parameters.iter().find(|(n, _)| n == k).unwrap().1;
        let gust = crate::wind::Gust {
            shape: crate::wind::GustShape::OneMinusCosine,
            amplitude_mps: p("gust_amplitude_mps"),
            length_m: p("gust_length_m"),
            center_altitude_m: p("gust_altitude_m"),
        };
        let h = p("jet_peak_altitude_m");
        let i = m.profile.altitude_m.iter().position(|&a| a == h).unwrap();
        let Components::Horizontal { east_mps, north_mps } = &m.profile.components else { panic!() };
        let expected = p("jet_peak_speed_mps") + gust.speed_mps(h);
        assert!((east_mps[i].hypot(north_mps[i]) - expected).abs() < 12.7);
    }

    #[test]
    fn measured_and_file_sources() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir(d.path().join("db")).unwrap();
        std::fs::write(d.path().join("db/a.csv"), "altitude_m,u_mps,v_mps\n0,1,0\n1000,3,0\n").unwrap();
        std::fs::write(d.path().join("db/b.csv"), "altitude_m,wind_mps\n0,2\n500,2\n").unwrap();
        std::fs::write(d.path().join("db/index.csv"), "id,file,source\na,a.csv,test\nb,b.csv,test\n").unwrap();
        std::fs::write(d.path().join("f.csv"), "altitude_m,wind_mps\n0,5\n100,6\n").unwrap();
        let text = r#"
[winds]
seed = 9
grid_step_m = 100.0
[[winds.sources]]
kind = "measured"
wind_db = "db"
count = 4
scale = { dist = "uniform", min = 0.5, max = 1.5 }
turbulence = { sigma_mps = 0.5 }
[[winds.sources]]
kind = "file"
paths = ["f.csv"]
"#;
        let e = Ensemble::validate(&parse(text), d.path(), None, 90.0).unwrap();
        assert_eq!(e.len(), 5);
        let m2 = e.member(2).unwrap();
        assert_eq!(m2.parameters[0], ("profile_number".to_string(), 0.0));
        assert_eq!(m2.profile.altitude_m.len(), 11);
        assert!(m2.profile.source.contains("id a"));
        assert_ne!(e.profile(0).unwrap(), m2.profile); // same profile, other draws
        let f = e.profile(4).unwrap();
        assert_eq!(f.components, Components::InPlane { w_mps: vec![5.0, 6.0] });
        assert!(f.source.contains("f.csv"));
    }
}
