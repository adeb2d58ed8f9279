//! Discrete gusts: a bump of wind speed over a short altitude band.
//!
//! Apollo and Shuttle design practice used a 9 m/s quasi-square gust with wavelengths of
//! 60-300 m; later practice the 1-cosine shape of MIL-F-8785C. Both are defined here over
//! altitude, centred on `center_altitude_m`, of total length `length_m`:
//!
//! - 1-cosine: `g(x) = A/2 · (1 − cos(2πx/L))` for `0 ≤ x ≤ L`, with `x = h − (h_c − L/2)`;
//! - quasi-square: linear from 0 to A over `edge_m`, flat at A, linear back to 0 over
//!   `edge_m` (`g(x) = A · min(1, x/e, (L−x)/e)`); the edges are part of `L`, and an edge
//!   longer than `L/2` is taken as `L/2` (a triangle).
//!
//! Outside the band the gust is zero.

use std::f64::consts::PI;

/// The shape of a discrete gust.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum GustShape {
    /// `A/2 (1 − cos 2πx/L)` (`shape = "one_minus_cosine"`).
    OneMinusCosine,
    /// Flat top with linear edges (`shape = { quasi_square = { edge_m = 15.0 } }`).
    QuasiSquare {
        /// Length of each linear edge, m (≥ 0).
        edge_m: f64,
    },
}

/// Points per 1-cosine gust in the profiles built from it: enough that linear
/// interpolation is within 0.5 % of the amplitude of the exact shape.
const COSINE_POINTS: usize = 32;

/// One discrete gust.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gust {
    /// Shape.
    pub shape: GustShape,
    /// Peak speed added, m/s.
    pub amplitude_mps: f64,
    /// Total length in altitude, m (> 0).
    pub length_m: f64,
    /// Altitude of the gust's centre, m.
    pub center_altitude_m: f64,
}

impl Gust {
    fn start_m(&self) -> f64 {
        self.center_altitude_m - 0.5 * self.length_m
    }

    fn edge_m(&self) -> f64 {
        match self.shape {
            GustShape::OneMinusCosine => 0.0,
            GustShape::QuasiSquare { edge_m } => edge_m.min(0.5 * self.length_m),
        }
    }

    /// Gust speed at altitude `h_m`, m/s.
    pub fn speed_mps(&self, h_m: f64) -> f64 {
        let x = h_m - self.start_m();
        let l = self.length_m;
        if !(x > 0.0 && x < l) {
            return 0.0;
        }
        match self.shape {
            GustShape::OneMinusCosine => 0.5 * self.amplitude_mps * (1.0 - (2.0 * PI * x / l).cos()),
            GustShape::QuasiSquare { .. } => {
                let e = self.edge_m();
                let ramp = if e > 0.0 { (x / e).min((l - x) / e) } else { 1.0 };
                self.amplitude_mps * ramp.min(1.0)
            }
        }
    }

    /// Altitudes a piecewise-linear profile needs to show the gust as defined: the corners
    /// of a quasi-square gust, or evenly spaced points along a 1-cosine one.
    pub fn breakpoints_m(&self) -> Vec<f64> {
        let s = self.start_m();
        let l = self.length_m;
        match self.shape {
            GustShape::OneMinusCosine => (0..=COSINE_POINTS).map(|i| s + l * i as f64 / COSINE_POINTS as f64).collect(),
            GustShape::QuasiSquare { .. } => {
                let e = self.edge_m();
                vec![s, s + e, s + l - e, s + l]
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_match_their_definitions() {
        let g = Gust { shape: GustShape::OneMinusCosine, amplitude_mps: 9.0, length_m: 200.0, center_altitude_m: 1000.0 };
        assert_eq!(g.speed_mps(1000.0), 9.0);
        assert!((g.speed_mps(950.0) - 4.5).abs() < 1e-12); // quarter length: A/2
        assert_eq!((g.speed_mps(900.0), g.speed_mps(1100.0), g.speed_mps(1200.0)), (0.0, 0.0, 0.0));
        let q = Gust { shape: GustShape::QuasiSquare { edge_m: 20.0 }, ..g };
        assert_eq!(q.speed_mps(910.0), 4.5); // half-way up the edge
        assert_eq!((q.speed_mps(920.0), q.speed_mps(1000.0), q.speed_mps(1080.0)), (9.0, 9.0, 9.0));
        assert_eq!(q.speed_mps(1095.0), 2.25);
        assert_eq!(q.breakpoints_m(), vec![900.0, 920.0, 1080.0, 1100.0]);
        let tri = Gust { shape: GustShape::QuasiSquare { edge_m: 500.0 }, ..g };
        assert_eq!((tri.speed_mps(950.0), tri.speed_mps(1000.0)), (4.5, 9.0));
    }
}
