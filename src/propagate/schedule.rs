//! The output grid and the subinterval schedule on it.
//!
//! Output times are `t_k = start + k·h`. Subintervals (the paper's `τ_i`) are whole
//! numbers of output steps, so every subinterval boundary is an output time: uniform
//! (`subinterval_s`) or by segments like the paper's "5 s up to 60 s, then 2 s".

use crate::error::{Error, Result};

/// The analysis window and its output grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// First output time, s.
    pub start_s: f64,
    /// Output step h, s.
    pub step_s: f64,
    /// Number of steps K; there are K + 1 output times.
    pub steps: usize,
}

impl Grid {
    /// Build a grid; `end - start` must be a whole number of steps.
    pub fn new(start_s: f64, end_s: f64, step_s: f64) -> Result<Grid> {
        if !(step_s > 0.0) {
            return Err(Error::Input(format!("analysis.output_step_s = {step_s}: it must be positive")));
        }
        if !(end_s > start_s) {
            return Err(Error::Input(format!(
                "analysis.start_s = {start_s} and analysis.end_s = {end_s}: the window must end after it starts"
            )));
        }
        let steps = whole_steps(end_s - start_s, step_s).ok_or_else(|| {
            Error::Input(format!(
                "analysis window {start_s}-{end_s} s is not a whole number of output steps of {step_s} s: \
                 change end_s or output_step_s"
            ))
        })?;
        Ok(Grid { start_s, step_s, steps })
    }

    /// Output time k, s.
    pub fn time(&self, k: usize) -> f64 {
        self.start_s + k as f64 * self.step_s
    }

    /// Last output time, s.
    pub fn end_s(&self) -> f64 {
        self.time(self.steps)
    }
}

/// `len / step` when it is a whole number (to 1e-9 relative), else `None`.
fn whole_steps(len: f64, step: f64) -> Option<usize> {
    let r = len / step;
    let n = r.round();
    ((r - n).abs() <= 1e-9 * n.max(1.0) && n >= 1.0).then_some(n as usize)
}

/// One segment of a schedule: subintervals of `subinterval_s` until `until_s`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// The segment ends at this flight time, s.
    pub until_s: f64,
    /// Subinterval length inside the segment, s.
    pub subinterval_s: f64,
}

/// Subintervals as runs of output steps: `lengths[i]` steps each, summing to the grid's K.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Length of each subinterval, in output steps.
    pub lengths: Vec<usize>,
}

impl Schedule {
    /// Uniform subintervals of `subinterval_s`; the last one ends at the window's end and
    /// may be shorter.
    pub fn uniform(grid: &Grid, subinterval_s: f64) -> Result<Schedule> {
        Schedule::segments(grid, &[Segment { until_s: f64::INFINITY, subinterval_s }])
    }

    /// Subintervals by segments, each starting where the previous ended (the first at the
    /// window start). Segments ending before the window are skipped; the last segment must
    /// reach the window end.
    pub fn segments(grid: &Grid, segments: &[Segment]) -> Result<Schedule> {
        if segments.is_empty() {
            return Err(Error::Input("propagator.segments is empty: give at least one segment".into()));
        }
        let mut lengths = Vec::new();
        let mut k = 0usize;
        let mut previous_until = f64::NEG_INFINITY;
        for (i, seg) in segments.iter().enumerate() {
            if !(seg.until_s > previous_until) {
                return Err(Error::Input(format!(
                    "propagator.segments[{i}].until_s = {}: segments must end at increasing times",
                    seg.until_s
                )));
            }
            previous_until = seg.until_s;
            let per = whole_steps(seg.subinterval_s, grid.step_s).ok_or_else(|| {
                Error::Input(format!(
                    "propagator subinterval_s = {} (segment {i}) is not a positive whole number of output steps of {} s",
                    seg.subinterval_s, grid.step_s
                ))
            })?;
            let end_k = if seg.until_s >= grid.end_s() {
                grid.steps
            } else if seg.until_s <= grid.start_s {
                continue;
            } else {
                whole_steps(seg.until_s - grid.start_s, grid.step_s).ok_or_else(|| {
                    Error::Input(format!(
                        "propagator.segments[{i}].until_s = {} is not on the output grid ({} s from {} s)",
                        seg.until_s, grid.step_s, grid.start_s
                    ))
                })?
            };
            while k < end_k {
                let len = per.min(end_k - k);
                lengths.push(len);
                k += len;
            }
            if k == grid.steps {
                break;
            }
        }
        if k < grid.steps {
            return Err(Error::Input(format!(
                "propagator.segments end at {} s, before the analysis window ends at {} s: extend the last until_s",
                previous_until,
                grid.end_s()
            )));
        }
        Ok(Schedule { lengths })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn papers_schedule_on_the_window() {
        let g = Grid::new(10.0, 150.0, 0.01).unwrap();
        assert_eq!(g.steps, 14_000);
        let s = Schedule::segments(
            &g,
            &[Segment { until_s: 60.0, subinterval_s: 5.0 }, Segment { until_s: 150.0, subinterval_s: 2.0 }],
        )
        .unwrap();
        assert_eq!(s.lengths.len(), 10 + 45);
        assert_eq!(s.lengths[0], 500);
        assert_eq!(s.lengths[10], 200);
        assert_eq!(s.lengths.iter().sum::<usize>(), 14_000);
    }

    #[test]
    fn uniform_with_short_last() {
        let g = Grid::new(0.0, 1.05, 0.01).unwrap();
        let s = Schedule::uniform(&g, 0.5).unwrap();
        assert_eq!(s.lengths, vec![50, 50, 5]);
    }

    #[test]
    fn refuses_off_grid() {
        let g = Grid::new(0.0, 1.0, 0.01).unwrap();
        assert!(Schedule::uniform(&g, 0.015).is_err());
        assert!(Grid::new(0.0, 1.005, 0.01).is_err());
        assert!(Schedule::segments(&g, &[Segment { until_s: 0.5, subinterval_s: 0.1 }]).is_err());
    }
}
