//! Plausibility of wind speeds: the one check every reader and the engine apply.
//!
//! The strongest jet-stream winds measured are about 110 m/s. A faster horizontal wind in
//! a profile is almost always a unit or data error (knots read as m/s, a missing-value code
//! such as 9999 read as a speed), and it would run: a profile of 1e300 m/s gives loads of
//! 1e306 N·m. So a speed above the limit (default [`DEFAULT_MAX_SPEED_MPS`], set by
//! `[winds] max_speed_mps`, or `--max-speed-mps` where a command has no config) is bad
//! input. Readers check every level as they read it, with [`SpeedLimit::check_level`], so
//! the message names the file and the line; the engine checks every profile it projects
//! (generated ones included) with [`SpeedLimit::check_profile`].

use std::path::Path;

use crate::error::{Error, Result};
use crate::table::read::At;

use super::profile::{Components, Profile};

/// Default strongest horizontal wind accepted, m/s: above the strongest jet-stream winds
/// measured (about 110 m/s) with room to spare.
pub const DEFAULT_MAX_SPEED_MPS: f64 = 150.0;

/// The strongest horizontal wind accepted, m/s (finite and > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimit {
    max_speed_mps: f64,
}

impl Default for SpeedLimit {
    fn default() -> Self {
        SpeedLimit { max_speed_mps: DEFAULT_MAX_SPEED_MPS }
    }
}

impl SpeedLimit {
    /// A limit of `max_speed_mps`; `key` names where it was given (`winds.max_speed_mps`,
    /// `--max-speed-mps`) in the message when it is not a positive number.
    pub fn new(max_speed_mps: f64, key: &str) -> Result<SpeedLimit> {
        if max_speed_mps.is_finite() && max_speed_mps > 0.0 {
            Ok(SpeedLimit { max_speed_mps })
        } else {
            Err(Error::Input(format!("{key} = {max_speed_mps}: must be a positive number of m/s (default {DEFAULT_MAX_SPEED_MPS})")))
        }
    }

    /// The limit, m/s.
    pub fn max_speed_mps(&self) -> f64 {
        self.max_speed_mps
    }

    /// What is wrong with a horizontal speed at an altitude, if anything: a speed above the
    /// limit, or one that is not a number. The one rule, which both checks below apply.
    fn excess(&self, speed_mps: f64, altitude_m: f64) -> Option<String> {
        (!(speed_mps <= self.max_speed_mps)).then(|| {
            format!(
                "a horizontal wind of {speed_mps:.4e} m/s at {altitude_m} m, above the {} m/s limit (the strongest \
                 jet-stream winds measured are about 110 m/s): check the units (knots or m/s) and missing-value \
                 codes, or raise the limit (`max_speed_mps` in [winds], --max-speed-mps on the command line)",
                self.max_speed_mps
            )
        })
    }

    /// Refuse one level of a file being read: the horizontal speed `speed_mps` at
    /// `altitude_m`, found at `at` (a line) of `file`. Every reader of wind files calls this
    /// for every level it keeps, so that the message names the file and the line.
    pub fn check_level(&self, file: &Path, at: At, altitude_m: f64, speed_mps: f64) -> Result<()> {
        match self.excess(speed_mps, altitude_m) {
            None => Ok(()),
            Some(msg) => Err(at.error(file, msg)),
        }
    }

    /// Refuse a profile with a horizontal speed above the limit (or not a number) at any of
    /// its altitudes, naming the profile's source, the altitude and the speed: for profiles
    /// that were made rather than read (generated, scaled, with turbulence added).
    pub fn check_profile(&self, profile: &Profile) -> Result<()> {
        let speed = |i: usize| match &profile.components {
            Components::InPlane { w_mps } => w_mps[i].abs(),
            Components::Horizontal { east_mps, north_mps } => east_mps[i].hypot(north_mps[i]),
        };
        for (i, &h) in profile.altitude_m.iter().enumerate() {
            if let Some(msg) = self.excess(speed(i), h) {
                return Err(Error::Input(format!("wind profile {}: {msg}", profile.source)));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_above_the_limit_or_not_numbers_are_refused() {
        let limit = SpeedLimit::default();
        let file = Path::new("w.csv");
        assert!(limit.check_level(file, At::Line(3), 1000.0, 150.0).is_ok());
        let e = limit.check_level(file, At::Line(3), 1000.0, 150.5).unwrap_err();
        assert!(matches!(e, Error::Input(_)));
        let msg = e.to_string();
        assert!(msg.starts_with("w.csv, line 3: a horizontal wind of 1.5050e2 m/s at 1000 m"), "{msg}");
        assert!(msg.contains("above the 150 m/s limit") && msg.contains("max_speed_mps"), "{msg}");
        assert!(limit.check_level(file, At::Line(4), 0.0, f64::NAN).is_err());
        let raised = SpeedLimit::new(200.0, "winds.max_speed_mps").unwrap();
        assert!(raised.check_level(file, At::Line(3), 1000.0, 199.0).is_ok());
        for bad in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            let e = SpeedLimit::new(bad, "--max-speed-mps").unwrap_err().to_string();
            assert!(e.starts_with("--max-speed-mps = ") && e.contains("positive"), "{e}");
        }
    }

    #[test]
    fn a_profile_is_checked_at_every_altitude() {
        let p = Profile {
            altitude_m: vec![0.0, 500.0],
            components: Components::Horizontal { east_mps: vec![3.0, 120.0], north_mps: vec![4.0, 90.0] },
            source: "generated 7".into(),
        };
        // 150 m/s at 500 m (120² + 90² = 150²) is accepted; a bit more is not.
        SpeedLimit::default().check_profile(&p).unwrap();
        let e = SpeedLimit::new(149.0, "k").unwrap().check_profile(&p).unwrap_err().to_string();
        assert!(e.starts_with("wind profile generated 7: a horizontal wind of 1.5000e2 m/s at 500 m"), "{e}");
    }
}
