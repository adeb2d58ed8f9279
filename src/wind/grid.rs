//! The altitude grid generated profiles are sampled on.

use crate::error::{Error, Result};

/// Evenly spaced altitudes from `bottom_m` to `top_m` (the top always included).
#[derive(Debug, Clone, PartialEq)]
pub struct AltitudeGrid {
    /// The grid points, m, strictly increasing.
    points_m: Vec<f64>,
}

impl AltitudeGrid {
    /// Build a grid; `key` names the config table in messages.
    pub fn new(bottom_m: f64, top_m: f64, step_m: f64, key: &str) -> Result<AltitudeGrid> {
        if !(bottom_m.is_finite() && top_m.is_finite() && top_m > bottom_m) {
            return Err(Error::Input(format!(
                "{key}: grid_bottom_m = {bottom_m}, grid_top_m = {top_m}: the top must be a finite altitude above the bottom"
            )));
        }
        if !(step_m.is_finite() && step_m > 0.0 && (top_m - bottom_m) / step_m <= 1e7) {
            return Err(Error::Input(format!(
                "{key}: grid_step_m = {step_m} must be positive and give at most 10^7 points between {bottom_m} and {top_m} m"
            )));
        }
        let n = ((top_m - bottom_m) / step_m * (1.0 + 1e-12)).floor() as usize;
        let mut points_m: Vec<f64> = (0..=n).map(|i| bottom_m + step_m * i as f64).collect();
        if top_m - points_m[n] > 1e-9 * step_m {
            points_m.push(top_m);
        }
        Ok(AltitudeGrid { points_m })
    }

    /// The grid points, m.
    pub fn points_m(&self) -> &[f64] {
        &self.points_m
    }

    /// The grid with extra altitudes merged in (those inside the grid's range), sorted,
    /// repeats removed: so a feature narrower than the grid step (a gust's corners, a
    /// measured point) is represented exactly.
    pub fn with_points(&self, extra_m: &[f64]) -> Vec<f64> {
        self.merged(self.points_m[0], self.points_m[self.points_m.len() - 1], extra_m)
    }

    /// Grid points and `extra_m` inside `[lo_m, hi_m]`, merged and sorted, repeats removed.
    pub fn merged(&self, lo_m: f64, hi_m: f64, extra_m: &[f64]) -> Vec<f64> {
        let mut extra: Vec<f64> = extra_m.iter().copied().filter(|&h| h >= lo_m && h <= hi_m).collect();
        extra.sort_by(f64::total_cmp);
        extra.dedup();
        // The grid is sorted already: copy the runs of grid points between the few extra
        // points, found by bisection.
        let points = &self.points_m;
        let grid = &points[points.partition_point(|&h| h < lo_m)..points.partition_point(|&h| h <= hi_m)];
        let mut all = Vec::with_capacity(grid.len() + extra.len());
        let mut from = 0;
        for e in extra {
            let below = from + grid[from..].partition_point(|&h| h < e);
            all.extend_from_slice(&grid[from..below]);
            from = below;
            if grid.get(from) != Some(&e) {
                all.push(e);
            }
        }
        all.extend_from_slice(&grid[from..]);
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_and_merging() {
        let g = AltitudeGrid::new(0.0, 100.0, 30.0, "winds").unwrap();
        assert_eq!(g.points_m(), &[0.0, 30.0, 60.0, 90.0, 100.0]);
        assert_eq!(g.with_points(&[45.0, 30.0, 150.0]), vec![0.0, 30.0, 45.0, 60.0, 90.0, 100.0]);
        assert_eq!(g.merged(10.0, 70.0, &[10.0, 70.0, 65.0]), vec![10.0, 30.0, 60.0, 65.0, 70.0]);
        assert_eq!(AltitudeGrid::new(0.0, 20000.0, 25.0, "w").unwrap().points_m().len(), 801);
        assert!(AltitudeGrid::new(0.0, 100.0, 0.0, "winds").unwrap_err().to_string().contains("grid_step_m = 0"));
    }
}
