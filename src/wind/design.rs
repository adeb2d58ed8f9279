//! Synthetic design wind profiles, after the seed paper's Figure 2: a quasi-steady speed
//! envelope, a shear build-up to a peak and back-off above it, and a discrete gust at the
//! peak.
//!
//! # Definition
//!
//! For a peak altitude `H`, the speed at altitude `h` is
//!
//! ```text
//! V(h) = max( F(h), min( E(h), E(H) − S_ref · (|h − H| / Δh_ref)^k ) ) + G(h)
//! ```
//!
//! - `E(h)`: the quasi-steady speed envelope, piecewise linear in the table
//!   (`envelope_altitude_m`, `envelope_speed_mps`), held at its end values outside it;
//! - `S_ref · (Δh/Δh_ref)^k`: the shear build-up (below `H`) and back-off (above `H`):
//!   the speed change over a layer of thickness Δh grows as Δh^k with `k = 0.7` (Fichtl
//!   1972), scaled so that it is `shear_ref_mps` over `shear_ref_thickness_m`;
//! - `min(E(h), ·)`: the profile never exceeds the envelope;
//! - `F(h)`: a floor (table `floor_altitude_m`, `floor_speed_mps`; zero when absent);
//! - `G(h)`: a discrete gust centred on `H` ([`Gust`]).
//!
//! At `h = H` the speed is `E(H) + A`. The profile is sampled on the ensemble's altitude
//! grid plus `H` and the gust's breakpoints, so the model sees the peak and the gust as
//! defined, and it is a horizontal wind along one direction relative to the flight
//! ([`Direction`]), so that its projection gives the intended plane component.
//!
//! **The default numbers are illustrative, not a criteria document.** A site's design
//! envelope and shear build-up (e.g. the 95 % quasi-steady envelope and 99 % build-up at a
//! launch site) belong in a program's criteria document; every number here can be replaced
//! from the config.

use crate::error::{Error, Result};
use crate::table::linear::LinearTable;

use super::checks::{finite, non_negative, positive};
use super::gust::{Gust, GustShape};
use super::profile::Profile;

/// Where the design wind blows, relative to the flight azimuth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// From the direction of flight: a positive pitch-plane (headwind) component.
    Head,
    /// From behind: a negative pitch-plane component.
    Tail,
    /// Toward the right of the flight direction: a positive yaw-plane component.
    CrossRight,
    /// Toward the left: a negative yaw-plane component.
    CrossLeft,
}

impl Direction {
    /// Meteorological direction the wind blows from, degrees clockwise from north, for a
    /// flight azimuth `azimuth_deg`.
    pub fn from_deg(self, azimuth_deg: f64) -> f64 {
        let offset = match self {
            Direction::Head => 0.0,
            Direction::Tail => 180.0,
            Direction::CrossRight => 270.0,
            Direction::CrossLeft => 90.0,
        };
        (azimuth_deg + offset).rem_euclid(360.0)
    }
}

/// The design gust at the peak.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignGust {
    /// Shape; default quasi-square with 15 m edges (illustrative).
    #[serde(default = "default_gust_shape")]
    pub shape: GustShape,
    /// Amplitude, m/s; default 9 (Apollo and Shuttle practice). 0 means no gust.
    #[serde(default = "default_gust_amplitude")]
    pub amplitude_mps: f64,
    /// Total length in altitude, m; default 150 (illustrative; practice spans 60-300 m).
    #[serde(default = "default_gust_length")]
    pub length_m: f64,
}

fn default_gust_shape() -> GustShape {
    GustShape::QuasiSquare { edge_m: 15.0 }
}
fn default_gust_amplitude() -> f64 {
    9.0
}
fn default_gust_length() -> f64 {
    150.0
}

impl Default for DesignGust {
    fn default() -> Self {
        DesignGust { shape: default_gust_shape(), amplitude_mps: default_gust_amplitude(), length_m: default_gust_length() }
    }
}

/// The numbers of a synthetic design profile (see the module documentation).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignProfile {
    /// Envelope altitudes, m, strictly increasing. Default illustrative.
    #[serde(default = "default_envelope_altitude")]
    pub envelope_altitude_m: Vec<f64>,
    /// Envelope speeds at those altitudes, m/s. Default illustrative.
    #[serde(default = "default_envelope_speed")]
    pub envelope_speed_mps: Vec<f64>,
    /// Speed change over the reference layer, m/s; default 25 (illustrative).
    #[serde(default = "default_shear_ref")]
    pub shear_ref_mps: f64,
    /// Reference layer thickness, m; default 1000.
    #[serde(default = "default_shear_thickness")]
    pub shear_ref_thickness_m: f64,
    /// Exponent of the build-up law; default 0.7.
    #[serde(default = "default_shear_exponent")]
    pub shear_exponent: f64,
    /// Floor altitudes, m (empty: a zero floor).
    #[serde(default)]
    pub floor_altitude_m: Vec<f64>,
    /// Floor speeds, m/s.
    #[serde(default)]
    pub floor_speed_mps: Vec<f64>,
    /// Gust at the peak.
    #[serde(default)]
    pub gust: DesignGust,
}

fn default_envelope_altitude() -> Vec<f64> {
    vec![0.0, 1_000.0, 5_000.0, 10_000.0, 14_000.0, 16_000.0, 20_000.0, 25_000.0]
}
fn default_envelope_speed() -> Vec<f64> {
    vec![10.0, 20.0, 45.0, 75.0, 75.0, 60.0, 30.0, 25.0]
}
fn default_shear_ref() -> f64 {
    25.0
}
fn default_shear_thickness() -> f64 {
    1000.0
}
fn default_shear_exponent() -> f64 {
    0.7
}

impl Default for DesignProfile {
    fn default() -> Self {
        DesignProfile {
            envelope_altitude_m: default_envelope_altitude(),
            envelope_speed_mps: default_envelope_speed(),
            shear_ref_mps: default_shear_ref(),
            shear_ref_thickness_m: default_shear_thickness(),
            shear_exponent: default_shear_exponent(),
            floor_altitude_m: Vec::new(),
            floor_speed_mps: Vec::new(),
            gust: DesignGust::default(),
        }
    }
}

/// Check a speed-versus-altitude table given as two arrays.
fn speed_table(key: &str, alt_name: &str, alt: &[f64], speed_name: &str, speed: &[f64]) -> Result<LinearTable> {
    if alt.len() != speed.len() || alt.len() < 2 {
        return Err(Error::Input(format!(
            "{key}: {alt_name} has {} values and {speed_name} {}; they must have the same length, at least 2",
            alt.len(),
            speed.len()
        )));
    }
    for (i, (&h, &v)) in alt.iter().zip(speed).enumerate() {
        finite(key, &format!("{alt_name}[{i}]"), h)?;
        non_negative(key, &format!("{speed_name}[{i}]"), v)?;
        if i > 0 && h <= alt[i - 1] {
            return Err(Error::Input(format!(
                "{key}.{alt_name}[{i}] = {h} after {}: altitudes must be strictly increasing",
                alt[i - 1]
            )));
        }
    }
    Ok(LinearTable::new(alt.to_vec(), vec![speed.to_vec()]))
}

/// A validated design profile, ready to evaluate.
#[derive(Debug, Clone)]
pub struct DesignModel {
    envelope: LinearTable,
    floor: Option<LinearTable>,
    shear_ref_mps: f64,
    shear_ref_thickness_m: f64,
    shear_exponent: f64,
    gust: DesignGust,
}

impl DesignProfile {
    /// Check every number; `key` names the config table in messages.
    pub fn validate(&self, key: &str) -> Result<DesignModel> {
        let envelope =
            speed_table(key, "envelope_altitude_m", &self.envelope_altitude_m, "envelope_speed_mps", &self.envelope_speed_mps)?;
        let floor = if self.floor_altitude_m.is_empty() && self.floor_speed_mps.is_empty() {
            None
        } else {
            Some(speed_table(key, "floor_altitude_m", &self.floor_altitude_m, "floor_speed_mps", &self.floor_speed_mps)?)
        };
        non_negative(key, "shear_ref_mps", self.shear_ref_mps)?;
        positive(key, "shear_ref_thickness_m", self.shear_ref_thickness_m)?;
        positive(key, "shear_exponent", self.shear_exponent)?;
        let gust_key = format!("{key}.gust");
        non_negative(&gust_key, "amplitude_mps", self.gust.amplitude_mps)?;
        positive(&gust_key, "length_m", self.gust.length_m)?;
        if let GustShape::QuasiSquare { edge_m } = self.gust.shape {
            non_negative(&gust_key, "shape.quasi_square.edge_m", edge_m)?;
        }
        Ok(DesignModel {
            envelope,
            floor,
            shear_ref_mps: self.shear_ref_mps,
            shear_ref_thickness_m: self.shear_ref_thickness_m,
            shear_exponent: self.shear_exponent,
            gust: self.gust,
        })
    }
}

impl DesignModel {
    /// The quasi-steady envelope `E(h)`, m/s.
    pub fn envelope_mps(&self, h_m: f64) -> f64 {
        self.envelope.eval(0, h_m)
    }

    /// The build-up (or back-off) over a layer of thickness `dh_m`: `S_ref (Δh/Δh_ref)^k`, m/s.
    pub fn shear_mps(&self, dh_m: f64) -> f64 {
        self.shear_ref_mps * (dh_m.abs() / self.shear_ref_thickness_m).powf(self.shear_exponent)
    }

    /// The gust centred on `peak_altitude_m`.
    pub fn gust(&self, peak_altitude_m: f64) -> Gust {
        Gust {
            shape: self.gust.shape,
            amplitude_mps: self.gust.amplitude_mps,
            length_m: self.gust.length_m,
            center_altitude_m: peak_altitude_m,
        }
    }

    /// Speed `V(h)` of the design profile peaking at `peak_altitude_m`, m/s.
    pub fn speed_mps(&self, peak_altitude_m: f64, h_m: f64) -> f64 {
        let built = self.envelope_mps(peak_altitude_m) - self.shear_mps(h_m - peak_altitude_m);
        let floor = self.floor.as_ref().map_or(0.0, |f| f.eval(0, h_m));
        floor.max(built.min(self.envelope_mps(h_m))) + self.gust(peak_altitude_m).speed_mps(h_m)
    }

    /// The profile on `grid` (plus the peak and the gust's breakpoints), blowing in
    /// `direction` relative to a flight toward `azimuth_deg`.
    pub fn profile(
        &self,
        grid: &super::grid::AltitudeGrid,
        peak_altitude_m: f64,
        direction: Direction,
        azimuth_deg: f64,
        source: String,
    ) -> Profile {
        let mut extra = self.gust(peak_altitude_m).breakpoints_m();
        extra.push(peak_altitude_m);
        let altitude_m = grid.with_points(&extra);
        let speed: Vec<f64> = altitude_m.iter().map(|&h| self.speed_mps(peak_altitude_m, h)).collect();
        let from = vec![direction.from_deg(azimuth_deg); altitude_m.len()];
        Profile::from_speed_direction(altitude_m, &speed, &from, source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::grid::AltitudeGrid;
    use crate::vehicle::Plane;

    fn model() -> DesignModel {
        DesignProfile::default().validate("winds.sources[0].design").unwrap()
    }

    #[test]
    fn envelope_shear_and_gust_match_their_definitions() {
        let m = model();
        // Envelope: the table at its points, linear between, held beyond.
        assert_eq!(m.envelope_mps(10_000.0), 75.0);
        assert_eq!(m.envelope_mps(3_000.0), 32.5);
        assert_eq!(m.envelope_mps(30_000.0), 25.0);
        // Shear: S_ref (Δh/Δh_ref)^0.7.
        assert_eq!(m.shear_mps(1000.0), 25.0);
        assert!((m.shear_mps(-2000.0) - 25.0 * 2f64.powf(0.7)).abs() < 1e-12);
        // Peak at 12 km: E = 75; a gust of 9 on top.
        let h = 12_000.0;
        assert_eq!(m.speed_mps(h, h), 84.0);
        // 1 km below: 75 − 25 = 50 (below the envelope, above the zero floor, gust zero).
        assert!((m.speed_mps(h, 11_000.0) - 50.0).abs() < 1e-12);
        // 3 km above: 75 − 25·3^0.7 = 21.07..., and the envelope there (15 km) is 67.5.
        assert!((m.speed_mps(h, 15_000.0) - (75.0 - 25.0 * 3f64.powf(0.7))).abs() < 1e-12);
        // Far below the build-up gives 75 − 25·12^0.7 < 0: floored at zero.
        assert_eq!(m.speed_mps(h, 0.0), 0.0);
        // The envelope cap and the floor, on a small table with a 5 m/s floor and no gust.
        let flat = DesignProfile {
            envelope_altitude_m: vec![0.0, 1000.0, 2000.0],
            envelope_speed_mps: vec![40.0, 40.0, 10.0],
            floor_altitude_m: vec![0.0, 2000.0],
            floor_speed_mps: vec![5.0, 5.0],
            gust: DesignGust { amplitude_mps: 0.0, ..DesignGust::default() },
            ..DesignProfile::default()
        }
        .validate("d")
        .unwrap();
        // Peak at 1000 m: at 1900 m the build-up gives 40 − 25·0.9^0.7 = 16.8 > E(1900 m) = 13,
        // so the envelope caps it; at 0 m it gives 40 − 25 = 15, below E(0) = 40 and above the floor.
        assert_eq!(flat.speed_mps(1000.0, 1900.0), flat.envelope_mps(1900.0));
        assert_eq!(flat.speed_mps(1000.0, 0.0), 15.0);
        // Peak at 0 m: at 2000 m the build-up gives 40 − 25·2^0.7 = −0.6: the floor binds.
        assert_eq!(flat.speed_mps(0.0, 2000.0), 5.0);
    }

    #[test]
    fn directions_give_the_intended_plane_component() {
        let m = model();
        let grid = AltitudeGrid::new(0.0, 20_000.0, 25.0, "winds").unwrap();
        let az = 72.0;
        for (dir, plane, sign) in [
            (Direction::Head, Plane::Pitch, 1.0),
            (Direction::Tail, Plane::Pitch, -1.0),
            (Direction::CrossRight, Plane::Yaw, 1.0),
            (Direction::CrossLeft, Plane::Yaw, -1.0),
        ] {
            let p = m.profile(&grid, 12_340.0, dir, az, "t".into());
            let i = p.altitude_m.iter().position(|&h| h == 12_340.0).expect("the peak is a profile point");
            let w = p.plane_component(plane, az).unwrap();
            assert!((w[i] - sign * 84.0).abs() < 1e-9, "{dir:?}: {}", w[i]);
            let other = p.plane_component(if plane == Plane::Pitch { Plane::Yaw } else { Plane::Pitch }, az).unwrap();
            assert!(other[i].abs() < 1e-9);
            // The quasi-square gust's corners are points of the profile.
            for c in [12_265.0, 12_280.0, 12_400.0, 12_415.0] {
                assert!(p.altitude_m.contains(&c), "{c}");
            }
        }
    }

    #[test]
    fn refuses_bad_numbers() {
        let bad = |d: DesignProfile| d.validate("winds.sources[2].design").unwrap_err().to_string();
        let e = bad(DesignProfile { envelope_speed_mps: vec![1.0], ..DesignProfile::default() });
        assert!(e.contains("winds.sources[2].design") && e.contains("same length"), "{e}");
        let e = bad(DesignProfile { shear_exponent: -0.7, ..DesignProfile::default() });
        assert!(e.contains("shear_exponent = -0.7"), "{e}");
        let e = bad(DesignProfile {
            envelope_altitude_m: vec![0.0, 5.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0],
            ..DesignProfile::default()
        });
        assert!(e.contains("envelope_altitude_m[2] = 5"), "{e}");
    }
}
