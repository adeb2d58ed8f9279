//! Winds sampled along the trajectory from profiles on the ensemble's altitude grid.
//!
//! Generated profiles (design, stochastic, and measured ones merged with the grid) hold a
//! run of the grid's points with a few others inserted: a jet's peak, a gust's corners,
//! measured points. The trajectory's altitudes are the same for every wind, so where each
//! falls on the grid, and its weight inside its grid interval, is found once per run; a
//! profile then needs only the count of its inserted points below each altitude, instead
//! of a search whose every step waits on the one before. The values are those of
//! [`LinearTable::eval`] bit for bit: the same interval of the profile, and the same weight
//! from the same two altitudes.

use std::ops::Range;

use crate::table::linear::{LinearTable, weighed};

/// The trajectory's altitudes located once on a grid.
#[derive(Debug, Clone)]
pub struct GridSampling {
    grid: Vec<f64>,
    /// The trajectory's altitudes, non-decreasing.
    xs: Vec<f64>,
    /// Grid points at or below each altitude.
    below: Vec<u32>,
    /// Weight of each altitude inside its grid interval (NaN outside the grid).
    weight: Vec<f64>,
}

/// How a profile's altitudes sit on the grid, as runs of the trajectory's altitudes
/// (increasing, covering all of them) that are each read one way.
#[derive(Debug, Clone, PartialEq)]
pub struct OnGrid {
    runs: Vec<(Range<usize>, Read)>,
}

/// How a run of altitudes is read from a profile.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Read {
    /// Row `i` for every altitude (below or above the profile).
    Row(usize),
    /// Grid intervals, each a profile interval: the profile's row is the altitude's grid
    /// point count plus `shift`, its weight the one located once.
    Grid { shift: isize },
    /// Next to an inserted point: searched in the profile.
    Search,
}

impl GridSampling {
    /// Locate `xs` on `grid` (both increasing); `None` when `xs` decreases anywhere (the
    /// cursors of [`LinearTable::sample_column`] serve instead).
    pub fn new(grid: &[f64], xs: &[f64]) -> Option<GridSampling> {
        if !xs.is_sorted() || grid.len() > u32::MAX as usize {
            return None;
        }
        let below: Vec<u32> = xs.iter().map(|&x| grid.partition_point(|&g| g <= x) as u32).collect();
        let weight = xs
            .iter()
            .zip(&below)
            .map(|(&x, &b)| match b as usize {
                b if b >= 1 && b < grid.len() => (x - grid[b - 1]) / (grid[b] - grid[b - 1]),
                _ => f64::NAN,
            })
            .collect();
        Some(GridSampling { grid: grid.to_vec(), xs: xs.to_vec(), below, weight })
    }

    /// Number of altitudes.
    pub fn len(&self) -> usize {
        self.xs.len()
    }

    /// Whether there are no altitudes.
    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// How the increasing altitudes `x` of a profile sit on the grid; `None` when a grid
    /// point inside their range is missing from them.
    pub fn on_grid(&self, x: &[f64]) -> Option<OnGrid> {
        let (bottom, top) = (*x.first()?, *x.last()?);
        let lo = self.grid.partition_point(|&g| g < bottom);
        let mut next = lo;
        // The profile's rows that are not grid points. Long runs of rows are grid points:
        // a run of them is checked at once (a comparison of slices, which vectorises).
        const RUN: usize = 64;
        let mut inserted = Vec::new();
        let mut r = 0;
        while r < x.len() {
            if let (Some(rows), Some(points)) = (x.get(r..r + RUN), self.grid.get(next..next + RUN))
                && rows.iter().zip(points).fold(true, |same, (a, b)| same & (a == b))
            {
                (r, next) = (r + RUN, next + RUN);
                continue;
            }
            for (r, &v) in x.iter().enumerate().skip(r).take(RUN) {
                match self.grid.get(next) {
                    Some(&g) if g == v => next += 1,
                    Some(&g) if g < v => return None,
                    _ => inserted.push(r),
                }
            }
            r += RUN;
        }
        // Altitudes at or below the bottom row, strictly inside, at or above the top row.
        let first_inside = self.xs.partition_point(|&h| h <= bottom);
        let first_above = self.xs.partition_point(|&h| h < top).max(first_inside);
        let mut runs = vec![(0..first_inside, Read::Row(0))];
        // Inside, the altitudes in the two profile intervals next to an inserted row are
        // searched; between those, the profile's row is the grid's shifted by the rows
        // inserted below (minus the grid points below the profile's first).
        let mut from = first_inside;
        for (passed, &r) in inserted.iter().enumerate() {
            let (a, b) = (x[r.saturating_sub(1)], x[(r + 1).min(x.len() - 1)]);
            let search_from = self.xs.partition_point(|&h| h < a).clamp(from, first_above);
            let search_to = self.xs.partition_point(|&h| h < b).clamp(search_from, first_above);
            runs.push((from..search_from, Read::Grid { shift: passed as isize - lo as isize - 1 }));
            runs.push((search_from..search_to, Read::Search));
            from = search_to;
        }
        runs.push((from..first_above, Read::Grid { shift: inserted.len() as isize - lo as isize - 1 }));
        runs.push((first_above..self.xs.len(), Read::Row(x.len() - 1)));
        runs.retain(|(ks, _)| !ks.is_empty());
        Some(OnGrid { runs })
    }

    /// `column` of `table` (whose altitudes sit on the grid as `on` says) at the altitudes
    /// `range` into `out[(k − range.start) · stride]`, the same values as
    /// [`LinearTable::eval`]. `run` is the first of `on`'s runs not yet finished: 0
    /// before the first piece, carried from piece to piece.
    #[allow(clippy::too_many_arguments)]
    pub fn sample_column(
        &self,
        table: &LinearTable,
        on: &OnGrid,
        column: usize,
        range: Range<usize>,
        out: &mut [f64],
        stride: usize,
        run: &mut usize,
    ) {
        let col = &table.columns[column];
        while let Some((ks, read)) = on.runs.get(*run) {
            let ks = ks.start.max(range.start)..ks.end.min(range.end);
            let out = out[(ks.start - range.start) * stride..].iter_mut().step_by(stride);
            match *read {
                Read::Row(i) => out.take(ks.len()).for_each(|o| *o = col[i]),
                Read::Search => out.zip(&self.xs[ks.clone()]).for_each(|(o, &h)| *o = table.eval(column, h)),
                // (A piece can end before the run starts: nothing to read then.)
                Read::Grid { .. } if ks.is_empty() => {}
                Read::Grid { shift } => {
                    let (below, weight) = (&self.below[ks.clone()], &self.weight[ks.clone()]);
                    // The run's rows, from its first altitude's to the one after its last's,
                    // as pairs (row, next row): each altitude's pair is one of them (the `min`
                    // changes none; with the length checked once it spares a check per read).
                    let row = |b: u32| (b as isize + shift) as usize;
                    let first = row(below[0]);
                    let rows = &col[first..=row(below[below.len() - 1]) + 1];
                    let (lower, upper) = (&rows[..rows.len() - 1], &rows[1..]);
                    let pairs = lower.len();
                    assert!(pairs >= 1 && upper.len() == pairs, "a run holds a profile interval");
                    for (o, (&b, &f)) in out.zip(below.iter().zip(weight)) {
                        let i = (row(b) - first).min(pairs - 1);
                        *o = weighed(lower[i], upper[i], f);
                    }
                }
            }
            if on.runs[*run].0.end > range.end {
                break;
            }
            *run += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Profiles on the grid with points inserted (below, between and on the ends of its
    /// run of grid points, and outside the altitudes sampled) give exactly `eval`'s values,
    /// whole and in pieces; a profile missing a grid point is not on the grid.
    #[test]
    fn samples_equal_eval_bit_for_bit() {
        let grid: Vec<f64> = (0..=40).map(|i| 25.0 * i as f64).collect();
        // Repeated, on grid points, between, and beyond both ends.
        let xs: Vec<f64> =
            vec![-10.0, 0.0, 3.0, 3.0, 24.9, 25.0, 37.5, 140.0, 141.0, 333.3, 512.5, 700.0, 999.0, 1000.0, 1200.0];
        let sampling = GridSampling::new(&grid, &xs).expect("increasing altitudes");
        let cases: [(usize, usize, Vec<f64>); 4] = [
            (0, 41, vec![]),
            (0, 41, vec![1.0, 30.0, 141.0, 333.3]),
            (4, 20, vec![90.0, 101.0, 141.0, 333.3, 480.0]),
            (2, 10, vec![230.0]),
        ];
        for (from, to, extra) in cases {
            let mut x: Vec<f64> = grid[from..to].iter().copied().chain(extra.iter().copied()).collect();
            x.sort_by(f64::total_cmp);
            x.dedup();
            let column: Vec<f64> = x.iter().map(|&h| (h * 0.013).sin() * 7.0 + h * 1e-3).collect();
            let table = LinearTable::new(x.clone(), vec![column]);
            let on = sampling.on_grid(&x).expect("grid points kept");
            for piece in [xs.len(), 4, 1] {
                let mut out = vec![0.0; 2 * xs.len()];
                let mut run = 0;
                for start in (0..xs.len()).step_by(piece) {
                    let range = start..(start + piece).min(xs.len());
                    sampling.sample_column(&table, &on, 0, range, &mut out[2 * start..], 2, &mut run);
                }
                for (k, &h) in xs.iter().enumerate() {
                    assert_eq!(
                        out[2 * k].to_bits(),
                        table.eval(0, h).to_bits(),
                        "h = {h}, rows {from}..{to} + {extra:?}"
                    );
                }
            }
        }
        // Long profiles (rows compared in runs): points inserted inside runs and at their
        // ends, and a grid point missing far from the start.
        let long: Vec<f64> = (0..=400).map(|i| 25.0 * i as f64).collect();
        let xs: Vec<f64> = (0..700).map(|k| 3.0 + 14.1 * k as f64).collect();
        let sampling_long = GridSampling::new(&long, &xs).expect("increasing altitudes");
        let mut x: Vec<f64> = long[5..390].to_vec();
        x.extend([1000.5, 64.0 * 25.0 + 1.0, 128.0 * 25.0 - 0.5, 9000.25]);
        x.sort_by(f64::total_cmp);
        let column: Vec<f64> = x.iter().map(|&h| (h * 0.003).cos() * 4.0).collect();
        let table = LinearTable::new(x.clone(), vec![column]);
        let on = sampling_long.on_grid(&x).expect("grid points kept");
        let mut out = vec![0.0; xs.len()];
        sampling_long.sample_column(&table, &on, 0, 0..xs.len(), &mut out, 1, &mut 0);
        for (k, &h) in xs.iter().enumerate() {
            assert_eq!(out[k].to_bits(), table.eval(0, h).to_bits(), "h = {h} on the long grid");
        }
        let mut gap = long[5..390].to_vec();
        gap.remove(300);
        assert_eq!(sampling_long.on_grid(&gap), None, "a missing grid point past the first runs");
        let mut missing = grid[0..10].to_vec();
        missing.remove(5);
        assert_eq!(sampling.on_grid(&missing), None);
        assert!(GridSampling::new(&grid, &[10.0, 5.0]).is_none(), "decreasing altitudes are refused");
    }
}
