//! Piecewise-linear interpolation of tabulated quantities.
//!
//! Between rows, every quantity is linear in its abscissa (time or altitude); that is the
//! one exact meaning all solvers converge to. This module is numerics only: it knows
//! nothing of files, so the propagator and the models' coefficients can use it without
//! the table readers.

/// `col` at weight `f` of the way from row `i` to row `i + 1`: row `i` itself at weight 0
/// (row `i + 1` need not exist then). Every interpolation of a table goes through here, so
/// every way of sampling one gives the same bits.
#[inline]
pub(crate) fn between(col: &[f64], i: usize, f: f64) -> f64 {
    if f == 0.0 { col[i] } else { weighed(col[i], col[i + 1], f) }
}

/// [`between`] on two rows already read: `lo` itself at weight 0, whatever `hi` is.
#[inline(always)]
pub(crate) fn weighed(lo: f64, hi: f64, f: f64) -> f64 {
    if f == 0.0 { lo } else { lo + f * (hi - lo) }
}

/// Several columns sampled at one increasing abscissa, linear between rows.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearTable {
    /// Strictly increasing abscissa (time in s or altitude in m).
    pub x: Vec<f64>,
    /// `columns[j][i]` is column j at `x[i]`.
    pub columns: Vec<Vec<f64>>,
}

impl LinearTable {
    /// Build from an abscissa and columns of equal length (checked by the caller's parser).
    pub fn new(x: Vec<f64>, columns: Vec<Vec<f64>>) -> LinearTable {
        debug_assert!(columns.iter().all(|c| c.len() == x.len()));
        LinearTable { x, columns }
    }

    /// Append the table's bytes to `e` ([`crate::io::bytes`]).
    pub fn store(&self, e: &mut crate::io::bytes::Encoder) {
        e.f64s(&self.x);
        e.seq(&self.columns, |e, c| e.f64s(c));
    }

    /// A table [`Self::store`] wrote: `None` unless it has rows and every column is as
    /// long as the abscissa, which evaluation relies on.
    pub fn load(d: &mut crate::io::bytes::Decoder) -> Result<Option<LinearTable>, crate::io::bytes::Truncated> {
        let x = d.f64s()?;
        let columns = d.seq(|d| d.f64s())?;
        let sound = !x.is_empty() && columns.iter().all(|c| c.len() == x.len());
        Ok(sound.then(|| LinearTable::new(x, columns)))
    }

    /// First and last abscissa.
    pub fn range(&self) -> (f64, f64) {
        (self.x[0], self.x[self.x.len() - 1])
    }

    /// Interval index and weight of `x` (clamped to the table's range).
    fn locate(&self, x: f64) -> (usize, f64) {
        let n = self.x.len();
        if n == 1 || x <= self.x[0] {
            return (0, 0.0);
        }
        if x >= self.x[n - 1] {
            // The last row itself, not a + 1·(b − a), which may differ from b in the last bit.
            return (n - 1, 0.0);
        }
        let i = self.x.partition_point(|&xi| xi <= x) - 1;
        (i, (x - self.x[i]) / (self.x[i + 1] - self.x[i]))
    }

    /// All columns at `x`, linear between rows, written into `out`.
    pub fn eval_into(&self, x: f64, out: &mut [f64]) {
        let (i, f) = self.locate(x);
        for (o, col) in out.iter_mut().zip(&self.columns) {
            *o = between(col, i, f);
        }
    }

    /// One column at `x`, linear between rows.
    pub fn eval(&self, column: usize, x: f64) -> f64 {
        let (i, f) = self.locate(x);
        between(&self.columns[column], i, f)
    }

    /// `column` at every `xs[k]`, into `out[k * stride]`: the same values as [`Self::eval`],
    /// but cursors walk from the previous abscissa, so increasing (or nearly increasing)
    /// `xs` — altitude along an ascent — cost O(1) each instead of a binary search. Each
    /// step of a cursor waits for the comparison before it, so `xs` is cut into
    /// [`CURSORS`] runs walked side by side (each started by bisection; the first at row
    /// `from`, any row: it only saves walking). Returns the cursor at the end, so a long
    /// `xs` can be sampled piece by piece.
    pub fn sample_column(&self, column: usize, xs: &[f64], out: &mut [f64], stride: usize, from: usize) -> usize {
        const CURSORS: usize = 4;
        let (x, col) = (&self.x, &self.columns[column]);
        let last = x.len() - 1;
        let run = xs.len().div_ceil(CURSORS);
        let mut cursors = [from.min(last.saturating_sub(1)); CURSORS];
        for (c, cursor) in cursors.iter_mut().enumerate().skip(1) {
            if let Some(&xk) = xs.get(c * run) {
                *cursor = x.partition_point(|&v| v <= xk).clamp(1, last.max(1)) - 1;
            }
        }
        let sample = |i: &mut usize, xk: f64| -> f64 {
            if last == 0 || xk <= x[0] {
                col[0]
            } else if xk >= x[last] {
                col[last]
            } else {
                // Along an ascent the cursor moves by a row or two per sample, by a number
                // of rows that changes from sample to sample: two steps without branches,
                // then loops that are rarely entered (so their branches predict well).
                *i += (x[*i + 1] <= xk) as usize;
                *i += (x[*i + 1] <= xk) as usize;
                while x[*i + 1] <= xk {
                    *i += 1;
                }
                while x[*i] > xk {
                    *i -= 1;
                }
                let f = (xk - x[*i]) / (x[*i + 1] - x[*i]);
                between(col, *i, f)
            }
        };
        for k in 0..run {
            for (c, cursor) in cursors.iter_mut().enumerate() {
                let at = c * run + k;
                if at < xs.len() {
                    out[at * stride] = sample(cursor, xs[at]);
                }
            }
        }
        // The cursor of the run holding the last abscissa.
        cursors[(xs.len().max(1) - 1) / run.max(1)]
    }

    /// Smallest and largest value of a column over `[a, b]`: the extremes of a
    /// piecewise-linear function lie at the ends or at rows inside.
    pub fn extremes(&self, column: usize, a: f64, b: f64) -> ((f64, f64), (f64, f64)) {
        let mut lo = (self.eval(column, a), a);
        let mut hi = lo;
        let mut consider = |x: f64, v: f64| {
            if v < lo.0 {
                lo = (v, x);
            }
            if v > hi.0 {
                hi = (v, x);
            }
        };
        consider(b, self.eval(column, b));
        for (i, &x) in self.x.iter().enumerate() {
            if x > a && x < b {
                consider(x, self.columns[column][i]);
            }
        }
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walking_sample_equals_eval() {
        let t = LinearTable::new(vec![0.0, 1.0, 3.0, 3.5, 7.0], vec![vec![0.3, 2.0, -2.0, 5.0, 1.0]]);
        let xs = [-1.0, 0.0, 0.2, 1.0, 2.9, 3.2, 3.1, 0.5, 6.9, 7.0, 8.0, 3.5];
        // Whole, and in pieces with the cursor carried over or started anywhere.
        for (piece, restart) in [(xs.len(), None), (5, None), (1, Some(3)), (4, Some(99))] {
            let mut out = vec![0.0; xs.len() * 2];
            let mut cursor = 0;
            for (i, part) in xs.chunks(piece).enumerate() {
                let from = restart.unwrap_or(cursor);
                cursor = t.sample_column(0, part, &mut out[i * piece * 2..], 2, from);
            }
            for (k, &x) in xs.iter().enumerate() {
                assert_eq!(out[2 * k].to_bits(), t.eval(0, x).to_bits(), "x = {x}, pieces of {piece}");
            }
        }
    }

    #[test]
    fn linear_interpolation_and_extremes() {
        let t = LinearTable::new(vec![0.0, 1.0, 3.0], vec![vec![0.0, 2.0, -2.0]]);
        assert_eq!(t.eval(0, 0.5), 1.0);
        assert_eq!(t.eval(0, 2.0), 0.0);
        assert_eq!(t.eval(0, 3.0), -2.0);
        let ((lo, _), (hi, at)) = t.extremes(0, 0.25, 2.5);
        assert_eq!((lo, hi, at), (-1.0, 2.0, 1.0));
    }
}
