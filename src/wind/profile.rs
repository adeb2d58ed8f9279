//! The one wind-profile type and its components in the vehicle's planes.

use crate::error::Result;
use crate::vehicle::Plane;

/// The wind values of a profile, at its altitudes.
#[derive(Debug, Clone, PartialEq)]
pub enum Components {
    /// A scalar profile already in the pitch plane (m/s), as in the paper's Figure 2.
    InPlane { w_mps: Vec<f64> },
    /// Horizontal wind vector: east (u) and north (v) components of the air's velocity, m/s.
    Horizontal { east_mps: Vec<f64>, north_mps: Vec<f64> },
}

/// Horizontal wind versus altitude, with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Strictly increasing altitudes, m.
    pub altitude_m: Vec<f64>,
    /// Wind at those altitudes.
    pub components: Components,
    /// Where the profile came from (a file path, a generator and its index).
    pub source: String,
}

impl Profile {
    /// Lowest and highest altitude of the profile, m.
    pub fn altitude_range(&self) -> (f64, f64) {
        (self.altitude_m[0], self.altitude_m[self.altitude_m.len() - 1])
    }

    /// The component in `plane` at every altitude, for a flight azimuth in degrees
    /// clockwise from north.
    pub fn plane_component(&self, plane: Plane, azimuth_deg: f64) -> Result<Vec<f64>> {
        match (&self.components, plane) {
            (Components::InPlane { w_mps }, Plane::Pitch) => Ok(w_mps.clone()),
            // A scalar profile is a headwind along the flight direction: it has no component
            // across it, so a yaw-plane input sees no wind.
            (Components::InPlane { w_mps }, Plane::Yaw) => Ok(vec![0.0; w_mps.len()]),
            (Components::Horizontal { east_mps, north_mps }, _) => {
                let (s, c) = azimuth_deg.to_radians().sin_cos();
                Ok(east_mps
                    .iter()
                    .zip(north_mps)
                    .map(|(&u, &v)| match plane {
                        // Headwind: minus the air velocity along the flight direction (sin ψ, cos ψ).
                        Plane::Pitch => -(u * s + v * c),
                        // Toward the right of the flight direction (cos ψ, −sin ψ).
                        Plane::Yaw => u * c - v * s,
                    })
                    .collect())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn projection_signs() {
        // Wind blowing toward the east (from the west), flight toward the east (azimuth 90°):
        // a tailwind, so the headwind component is negative; no crosswind.
        let p = Profile {
            altitude_m: vec![0.0, 1.0],
            components: Components::Horizontal { east_mps: vec![10.0, 10.0], north_mps: vec![0.0, 0.0] },
            source: "test".into(),
        };
        let pitch = p.plane_component(Plane::Pitch, 90.0).unwrap();
        let yaw = p.plane_component(Plane::Yaw, 90.0).unwrap();
        assert!((pitch[0] + 10.0).abs() < 1e-12);
        assert!(yaw[0].abs() < 1e-12);
        // Flying north, an eastward wind blows toward the right.
        let yaw_n = p.plane_component(Plane::Yaw, 0.0).unwrap();
        assert!((yaw_n[0] - 10.0).abs() < 1e-12);
    }

    /// A scalar headwind profile drives the pitch plane as it stands and the yaw plane not at all.
    #[test]
    fn an_in_plane_profile_has_no_crosswind() {
        let p = Profile::parse_in_plane_csv(Path::new("w.csv"), "altitude_m,wind_mps\n0,1\n1000,2\n", crate::wind::SpeedLimit::default()).unwrap();
        assert_eq!(p.plane_component(Plane::Pitch, 72.0).unwrap(), vec![1.0, 2.0]);
        assert_eq!(p.plane_component(Plane::Yaw, 72.0).unwrap(), vec![0.0, 0.0]);
    }
}
