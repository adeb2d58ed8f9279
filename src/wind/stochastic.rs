//! Stochastic wind generators: random jets, random discrete gusts, Dryden or von Kármán
//! turbulence, and perturbations of measured profiles.
//!
//! Every random number is a draw from a [`Dist`] (or a standard normal for turbulence) on a
//! random stream the caller gives; the ensemble gives each wind its own stream, so a wind
//! depends on its index and the master seed alone. Draws happen in a fixed order, listed on
//! each generator.
//!
//! A jet is a bell of speed along one direction: with peak speed `V`, peak altitude `H` and
//! thickness `T` (full width at half maximum), `s(h) = V · exp(−4 ln 2 · ((h − H)/T)²)`.
//! Gusts ([`Gust`]) add to the speed along the same direction; turbulence ([`Turbulence`]) is
//! added to the east and north components independently.

use rand::{Rng, RngExt};
use rand_distr::StandardNormal;

use crate::error::{Error, Result};
use crate::table::linear::LinearTable;

use super::grid::AltitudeGrid;
use super::gust::{Gust, GustShape};
use super::profile::{Components, Profile};
use super::turbulence::Turbulence;

/// ln(1e-15): where the jet's Gaussian falls below this exponent it is taken as zero.
const JET_NEGLIGIBLE_EXPONENT: f64 = -34.538776394910684;

/// A distribution for one drawn parameter, written in TOML as e.g.
/// `{ dist = "normal", mean = 50.0, std_dev = 10.0, min = 0.0 }`.
///
/// `min` and `max` truncate a normal or lognormal (by rejection: the draw is repeated
/// until it falls inside; validation refuses a truncation keeping under 0.1 % of the mass).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
pub enum Dist {
    /// Always `value`.
    Fixed { value: f64 },
    /// Uniform on `[min, max)`.
    Uniform { min: f64, max: f64 },
    /// Normal with `mean` and `std_dev`, optionally truncated to `[min, max]`.
    Normal {
        mean: f64,
        std_dev: f64,
        #[serde(default)]
        min: Option<f64>,
        #[serde(default)]
        max: Option<f64>,
    },
    /// `exp(N(mu, sigma²))`: `mu` and `sigma` are those of the logarithm; optionally truncated.
    LogNormal {
        mu: f64,
        sigma: f64,
        #[serde(default)]
        min: Option<f64>,
        #[serde(default)]
        max: Option<f64>,
    },
}

/// Smallest truncation mass validation accepts (so rejection needs ~1000 tries at most on average).
const MIN_TRUNCATED_MASS: f64 = 1e-3;
/// Rejection attempts before giving up (unreachable in practice above [`MIN_TRUNCATED_MASS`]).
const MAX_ATTEMPTS: usize = 1_000_000;

/// Standard normal cumulative distribution (Abramowitz and Stegun 7.1.26 for erf,
/// absolute error below 1.5e-7).
pub fn standard_normal_cdf(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-x * x).exp();
    if z >= 0.0 { 0.5 * (1.0 + erf) } else { 0.5 * (1.0 - erf) }
}

impl Dist {
    /// The shorthand for a fixed value.
    pub fn fixed(value: f64) -> Dist {
        Dist::Fixed { value }
    }

    /// Truncation bounds (−∞, +∞ when absent; a lognormal is positive anyway).
    fn bounds(&self) -> (f64, f64) {
        match *self {
            Dist::Fixed { value } => (value, value),
            Dist::Uniform { min, max } => (min, max),
            Dist::Normal { min, max, .. } | Dist::LogNormal { min, max, .. } => {
                (min.unwrap_or(f64::NEG_INFINITY), max.unwrap_or(f64::INFINITY))
            }
        }
    }

    /// Cumulative distribution of the untruncated law.
    fn base_cdf(&self, x: f64) -> f64 {
        match *self {
            Dist::Fixed { value } => f64::from(u8::from(x >= value)),
            Dist::Uniform { min, max } => ((x - min) / (max - min)).clamp(0.0, 1.0),
            Dist::Normal { mean, std_dev, .. } => standard_normal_cdf((x - mean) / std_dev),
            Dist::LogNormal { mu, sigma, .. } => {
                if x <= 0.0 {
                    0.0
                } else {
                    standard_normal_cdf((x.ln() - mu) / sigma)
                }
            }
        }
    }

    /// Cumulative distribution function of the (truncated) law: what the draws follow.
    pub fn cdf(&self, x: f64) -> f64 {
        let (lo, hi) = self.bounds();
        match self {
            Dist::Normal { .. } | Dist::LogNormal { .. } => {
                let (a, b) = (self.base_cdf(lo), self.base_cdf(hi));
                ((self.base_cdf(x.clamp(lo, hi)) - a) / (b - a)).clamp(0.0, 1.0)
            }
            _ => self.base_cdf(x),
        }
    }

    /// Smallest value a draw can take.
    pub fn lower_bound(&self) -> f64 {
        match self {
            Dist::LogNormal { .. } => self.bounds().0.max(0.0),
            _ => self.bounds().0,
        }
    }

    /// Check the parameters; `key` names the parameter in messages.
    pub fn validate(&self, key: &str) -> Result<()> {
        let bad = |msg: String| Err(Error::Input(format!("{key} = {self:?}: {msg}")));
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match *self {
            Dist::Fixed { value } if !value.is_finite() => return bad("the value must be finite".into()),
            Dist::Uniform { min, max } if !(finite(&[min, max]) && max > min) => {
                return bad("a uniform needs finite min < max".into());
            }
            Dist::Normal { mean: m, std_dev: s, .. } | Dist::LogNormal { mu: m, sigma: s, .. }
                if !(finite(&[m, s]) && s > 0.0) =>
            {
                return bad("the location must be finite and the spread positive".into());
            }
            _ => {}
        }
        let (lo, hi) = self.bounds();
        if lo.is_nan() || hi.is_nan() || lo > hi || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
            return bad(format!("min {lo} and max {hi} must be numbers with min ≤ max"));
        }
        if matches!(self, Dist::Normal { .. } | Dist::LogNormal { .. }) {
            let mass = self.base_cdf(hi) - self.base_cdf(lo);
            if !(mass >= MIN_TRUNCATED_MASS) {
                return bad(format!(
                    "the truncation to [{lo}, {hi}] keeps {mass:.2e} of the distribution; widen it to keep at least {MIN_TRUNCATED_MASS}"
                ));
            }
        }
        Ok(())
    }

    /// Check the parameters and that every draw is > 0 (a length, a thickness).
    pub fn validate_positive(&self, key: &str) -> Result<()> {
        self.validate(key)?;
        let lo = self.lower_bound();
        if lo > 0.0 || (matches!(self, Dist::LogNormal { .. }) && lo >= 0.0) {
            Ok(())
        } else {
            Err(Error::Input(format!("{key} = {self:?}: draws must be > 0; set min above 0")))
        }
    }

    /// Check the parameters and that every draw is ≥ 0 (a speed, an amplitude).
    pub fn validate_non_negative(&self, key: &str) -> Result<()> {
        self.validate(key)?;
        if self.lower_bound() >= 0.0 {
            Ok(())
        } else {
            Err(Error::Input(format!("{key} = {self:?}: draws must be ≥ 0; set min = 0 (or above)")))
        }
    }

    /// One draw (the distribution must have been validated).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<f64> {
        let (lo, hi) = self.bounds();
        let (location, spread, log) = match *self {
            Dist::Fixed { value } => return Ok(value),
            Dist::Uniform { min, max } => return Ok(min + (max - min) * rng.random::<f64>()),
            Dist::Normal { mean, std_dev, .. } => (mean, std_dev, false),
            Dist::LogNormal { mu, sigma, .. } => (mu, sigma, true),
        };
        for _ in 0..MAX_ATTEMPTS {
            let z: f64 = rng.sample(StandardNormal);
            let x = if log { (location + spread * z).exp() } else { location + spread * z };
            if x >= lo && x <= hi {
                return Ok(x);
            }
        }
        Err(Error::Input(format!(
            "{self:?}: no draw fell in [{lo}, {hi}] in {MAX_ATTEMPTS} tries; widen the truncation"
        )))
    }
}

/// Random jet: its three parameters' distributions.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JetDist {
    /// Peak speed, m/s (draws ≥ 0).
    pub peak_speed_mps: Dist,
    /// Altitude of the peak, m.
    pub peak_altitude_m: Dist,
    /// Full width at half maximum, m (draws > 0).
    pub thickness_m: Dist,
}

/// Random discrete gust.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustDist {
    /// Shape; default 1-cosine.
    #[serde(default = "default_gust_shape")]
    pub shape: GustShape,
    /// Amplitude, m/s (draws ≥ 0).
    pub amplitude_mps: Dist,
    /// Total length, m (draws > 0).
    pub length_m: Dist,
    /// Altitude of the centre, m.
    pub altitude_m: Dist,
}

fn default_gust_shape() -> GustShape {
    GustShape::OneMinusCosine
}

fn default_direction() -> Dist {
    Dist::fixed(270.0)
}

/// A stochastic wind source (`kind = "stochastic"`): an optional jet, an optional gust and
/// optional turbulence, and the source's size in the ensemble.
/// Draw order: direction; jet speed, altitude, thickness; gust amplitude, length,
/// altitude; turbulence east then north.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StochasticWind {
    /// Number of winds of this source in an ensemble.
    #[serde(default)]
    pub count: Option<u64>,
    /// Share of the ensemble's total (instead of `count`).
    #[serde(default)]
    pub weight: Option<f64>,
    /// Direction the jet and gust blow from, degrees clockwise from north; default fixed 270
    /// (a westerly, blowing toward the east).
    #[serde(default = "default_direction")]
    pub direction_from_deg: Dist,
    /// Random jet.
    #[serde(default)]
    pub jet: Option<JetDist>,
    /// Random discrete gust.
    #[serde(default)]
    pub gust: Option<GustDist>,
    /// Turbulence on both horizontal components.
    #[serde(default)]
    pub turbulence: Option<Turbulence>,
}

/// Named drawn parameters of one wind, for export next to its loads.
pub type Parameters = Vec<(String, f64)>;

impl StochasticWind {
    /// Check every distribution; `key` names the config table.
    pub fn validate(&self, key: &str) -> Result<()> {
        if self.jet.is_none() && self.gust.is_none() && self.turbulence.is_none() {
            return Err(Error::Input(format!(
                "{key}: a stochastic source needs at least one of `jet`, `gust`, `turbulence`; as written its winds are zero"
            )));
        }
        self.direction_from_deg.validate(&format!("{key}.direction_from_deg"))?;
        if let Some(j) = &self.jet {
            j.peak_speed_mps.validate_non_negative(&format!("{key}.jet.peak_speed_mps"))?;
            j.peak_altitude_m.validate(&format!("{key}.jet.peak_altitude_m"))?;
            j.thickness_m.validate_positive(&format!("{key}.jet.thickness_m"))?;
        }
        if let Some(g) = &self.gust {
            g.amplitude_mps.validate_non_negative(&format!("{key}.gust.amplitude_mps"))?;
            g.length_m.validate_positive(&format!("{key}.gust.length_m"))?;
            g.altitude_m.validate(&format!("{key}.gust.altitude_m"))?;
            if let GustShape::QuasiSquare { edge_m } = g.shape {
                super::checks::non_negative(&format!("{key}.gust"), "shape.quasi_square.edge_m", edge_m)?;
            }
        }
        if let Some(t) = &self.turbulence {
            t.validate(&format!("{key}.turbulence"))?;
        }
        Ok(())
    }

    /// One wind on `grid` (plus the jet's peak and the gust's breakpoints), with its drawn
    /// parameters.
    pub fn generate<R: Rng + ?Sized>(
        &self,
        grid: &AltitudeGrid,
        rng: &mut R,
        source: String,
    ) -> Result<(Profile, Parameters)> {
        let from_deg = self.direction_from_deg.sample(rng)?;
        let mut params = vec![("wind_from_deg".to_string(), from_deg)];
        let mut extra = Vec::new();
        let jet = match &self.jet {
            Some(j) => {
                let (v, h, t) =
                    (j.peak_speed_mps.sample(rng)?, j.peak_altitude_m.sample(rng)?, j.thickness_m.sample(rng)?);
                params.extend([
                    ("jet_peak_speed_mps".into(), v),
                    ("jet_peak_altitude_m".into(), h),
                    ("jet_thickness_m".into(), t),
                ]);
                extra.push(h);
                Some((v, h, t))
            }
            None => None,
        };
        let gust = match &self.gust {
            Some(g) => {
                let gust = Gust {
                    shape: g.shape,
                    amplitude_mps: g.amplitude_mps.sample(rng)?,
                    length_m: g.length_m.sample(rng)?,
                    center_altitude_m: g.altitude_m.sample(rng)?,
                };
                params.extend([
                    ("gust_amplitude_mps".into(), gust.amplitude_mps),
                    ("gust_length_m".into(), gust.length_m),
                    ("gust_altitude_m".into(), gust.center_altitude_m),
                ]);
                extra.extend(gust.breakpoints_m());
                Some(gust)
            }
            None => None,
        };
        let altitude_m = grid.with_points(&extra);
        let speed: Vec<f64> = altitude_m
            .iter()
            .map(|&h| {
                let jet_mps = jet.map_or(0.0, |(v, hp, t)| {
                    let exponent = -4.0 * std::f64::consts::LN_2 * ((h - hp) / t).powi(2);
                    // Below 1e-15 of its peak the jet is dropped: it would change no wind by
                    // more than an ulp, and most of the grid lies there (one exponential
                    // per point is most of the profile's cost).
                    if exponent < JET_NEGLIGIBLE_EXPONENT { 0.0 } else { v * exponent.exp() }
                });
                jet_mps + gust.map_or(0.0, |g| g.speed_mps(h))
            })
            .collect();
        // One direction for the whole profile: its unit vector once, not a sine per point.
        let (east, north) = super::east_north_from(1.0, from_deg);
        let components = Components::Horizontal {
            east_mps: speed.iter().map(|s| s * east).collect(),
            north_mps: speed.iter().map(|s| s * north).collect(),
        };
        let mut profile = Profile { altitude_m, components, source };
        if let Some(t) = &self.turbulence {
            add_turbulence(&mut profile, t, rng);
        }
        Ok((profile, params))
    }
}

/// Add independent turbulence realisations to each component (east then north).
fn add_turbulence<R: Rng + ?Sized>(profile: &mut Profile, turbulence: &Turbulence, rng: &mut R) {
    let h = &profile.altitude_m;
    match &mut profile.components {
        Components::InPlane { w_mps } => turbulence.add_to(h, [w_mps.as_mut_slice()], rng),
        Components::Horizontal { east_mps, north_mps } => {
            turbulence.add_to(h, [east_mps.as_mut_slice(), north_mps.as_mut_slice()], rng)
        }
    }
}

/// A measured profile, scaled and with turbulence added, on its own altitudes merged with
/// the grid points inside its range (so the measured points are kept exactly and the
/// turbulence is resolved at the grid step). Draw order: scale, then turbulence.
/// Outside its measured range nothing is invented; the coverage policy decides.
pub fn perturb<R: Rng + ?Sized>(
    measured: &Profile,
    grid: &AltitudeGrid,
    scale: &Dist,
    turbulence: Option<&Turbulence>,
    rng: &mut R,
    source: String,
) -> Result<(Profile, Parameters)> {
    let k = scale.sample(rng)?;
    let (a, b) = measured.altitude_range();
    let altitude_m = grid.merged(a, b, &measured.altitude_m);
    let columns = match &measured.components {
        Components::InPlane { w_mps } => vec![w_mps.clone()],
        Components::Horizontal { east_mps, north_mps } => vec![east_mps.clone(), north_mps.clone()],
    };
    let table = LinearTable::new(measured.altitude_m.clone(), columns);
    let resampled = |c: usize| altitude_m.iter().map(|&h| k * table.eval(c, h)).collect::<Vec<f64>>();
    let components = match measured.components {
        Components::InPlane { .. } => Components::InPlane { w_mps: resampled(0) },
        Components::Horizontal { .. } => Components::Horizontal { east_mps: resampled(0), north_mps: resampled(1) },
    };
    let mut profile = Profile { altitude_m, components, source };
    if let Some(t) = turbulence {
        add_turbulence(&mut profile, t, rng);
    }
    Ok((profile, vec![("scale".into(), k)]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha12Rng;

    #[test]
    fn normal_cdf_is_accurate() {
        assert!((standard_normal_cdf(0.0) - 0.5).abs() < 1e-9);
        assert!((standard_normal_cdf(1.0) - 0.841_344_746).abs() < 2e-7);
        assert!((standard_normal_cdf(-1.96) - 0.024_997_895).abs() < 2e-7);
    }

    #[test]
    fn toml_and_validation_of_distributions() {
        #[derive(serde::Deserialize)]
        struct T {
            d: Dist,
        }
        let t: T = toml::from_str("d = { dist = \"normal\", mean = 50.0, std_dev = 10.0, min = 0.0 }").unwrap();
        assert_eq!(t.d, Dist::Normal { mean: 50.0, std_dev: 10.0, min: Some(0.0), max: None });
        assert!(toml::from_str::<T>("d = { dist = \"normal\", mean = 5.0, sd = 1.0 }").is_err());
        let e = Dist::Normal { mean: 0.0, std_dev: 1.0, min: Some(5.0), max: None }
            .validate("winds.x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("winds.x") && e.contains("widen"), "{e}");
        let e = Dist::Uniform { min: -1.0, max: 5.0 }.validate_positive("winds.len").unwrap_err().to_string();
        assert!(e.contains("must be > 0"), "{e}");
        assert!(Dist::LogNormal { mu: 0.0, sigma: 1.0, min: None, max: None }.validate_positive("k").is_ok());
    }

    #[test]
    fn truncated_draws_stay_inside() {
        let d = Dist::Normal { mean: 0.0, std_dev: 1.0, min: Some(1.0), max: Some(1.5) };
        let mut rng = ChaCha12Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let x = d.sample(&mut rng).unwrap();
            assert!((1.0..=1.5).contains(&x));
        }
        assert_eq!(d.cdf(1.0), 0.0);
        assert_eq!(d.cdf(1.5), 1.0);
    }

    #[test]
    fn perturbation_keeps_measured_points_and_scales() {
        let measured = Profile::from_speed_direction(vec![10.0, 110.0], &[4.0, 8.0], &[270.0, 270.0], "m".into());
        let grid = AltitudeGrid::new(0.0, 1000.0, 25.0, "winds").unwrap();
        let mut rng = ChaCha12Rng::seed_from_u64(5);
        let (p, params) = perturb(&measured, &grid, &Dist::fixed(1.5), None, &mut rng, "s".into()).unwrap();
        assert_eq!(p.altitude_m, vec![10.0, 25.0, 50.0, 75.0, 100.0, 110.0]);
        let Components::Horizontal { east_mps, .. } = &p.components else { panic!() };
        assert!((east_mps[0] - 6.0).abs() < 1e-12 && (east_mps[5] - 12.0).abs() < 1e-12);
        assert!((east_mps[2] - 1.5 * 5.6).abs() < 1e-12);
        assert_eq!(params, vec![("scale".to_string(), 1.5)]);
    }
}
