//! Numeric CSV tables and piecewise-linear interpolation.
//!
//! Every table windload reads (coefficients, station loads, state-space matrices, wind
//! profiles) is a CSV file with a header row; `#` starts a comment line. Values are
//! checked once, on read: a non-number, NaN or infinity is an error naming the file,
//! the line and the column. Between rows, every quantity is linear in its abscissa
//! (time or altitude); that is the one exact meaning all solvers converge to.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A CSV file read into memory: header names and string fields with their line numbers.
#[derive(Debug, Clone)]
pub struct CsvTable {
    /// Where the table came from (for messages).
    pub path: PathBuf,
    /// Column names, trimmed.
    pub headers: Vec<String>,
    /// Data rows: (line number in the file, fields).
    pub rows: Vec<(u64, Vec<String>)>,
}

impl CsvTable {
    /// Parse CSV text. `path` is only used in messages.
    pub fn parse(path: &Path, text: &str) -> Result<CsvTable> {
        let mut reader = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let headers: Vec<String> = reader
            .headers()
            .map_err(|e| Error::in_file(path, None, format!("cannot read the header row: {e}")))?
            .iter()
            .map(str::to_string)
            .collect();
        if headers.is_empty() || headers.iter().all(|h| h.is_empty()) {
            return Err(Error::in_file(path, None, "the file is empty: expected a header row and data rows"));
        }
        // The csv crate does not count comment lines; count newlines up to the record's
        // byte offset so messages name the line an editor shows.
        // The position may also point at comment lines before the record: skip them.
        let line_of = |byte: u64| {
            let bytes = text.as_bytes();
            let mut start = (byte as usize).min(bytes.len());
            loop {
                let end = bytes[start..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| start + i);
                let content = text[start..end].trim();
                if end >= bytes.len() || !(content.is_empty() || content.starts_with('#')) {
                    break;
                }
                start = end + 1;
            }
            1 + bytes[..start].iter().filter(|&&b| b == b'\n').count() as u64
        };
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| {
                let line = e.position().map(|p| line_of(p.byte()));
                Error::in_file(path, line, format!("malformed CSV row: {e}"))
            })?;
            let line = record.position().map_or(0, |p| line_of(p.byte()));
            if record.iter().all(str::is_empty) {
                continue;
            }
            if record.len() != headers.len() {
                return Err(Error::in_file(
                    path,
                    Some(line),
                    format!(
                        "{} fields where the header has {} ({}): every row needs one value per column",
                        record.len(),
                        headers.len(),
                        headers.join(",")
                    ),
                ));
            }
            rows.push((line, record.iter().map(str::to_string).collect()));
        }
        if rows.is_empty() {
            return Err(Error::in_file(path, None, "the table has a header but no data rows"));
        }
        Ok(CsvTable { path: path.to_path_buf(), headers, rows })
    }

    /// Index of a required column.
    pub fn column_index(&self, name: &str) -> Result<usize> {
        self.headers.iter().position(|h| h == name).ok_or_else(|| {
            Error::in_file(
                &self.path,
                None,
                format!("missing column `{name}` (the header has: {})", self.headers.join(", ")),
            )
        })
    }

    /// Refuse columns outside `allowed` (a typo in a header must not be ignored).
    pub fn require_columns(&self, required: &[&str], optional: &[&str]) -> Result<()> {
        for name in required {
            self.column_index(name)?;
        }
        for h in &self.headers {
            if !required.contains(&h.as_str()) && !optional.contains(&h.as_str()) {
                let mut known: Vec<&str> = required.to_vec();
                known.extend_from_slice(optional);
                return Err(Error::in_file(
                    &self.path,
                    None,
                    format!("unknown column `{h}`: the columns this table takes are {}", known.join(", ")),
                ));
            }
        }
        Ok(())
    }

    /// A numeric column, every value finite.
    pub fn numeric_column(&self, name: &str) -> Result<Vec<f64>> {
        let idx = self.column_index(name)?;
        self.rows.iter().map(|(line, fields)| parse_finite(&self.path, *line, name, &fields[idx])).collect()
    }

    /// Line numbers of the data rows, in order.
    pub fn lines(&self) -> Vec<u64> {
        self.rows.iter().map(|(l, _)| *l).collect()
    }
}

/// Parse one field as a finite `f64`.
pub fn parse_finite(path: &Path, line: u64, column: &str, field: &str) -> Result<f64> {
    let v: f64 = field
        .parse()
        .map_err(|_| Error::in_file(path, Some(line), format!("column `{column}`: `{field}` is not a number")))?;
    if !v.is_finite() {
        return Err(Error::in_file(
            path,
            Some(line),
            format!("column `{column}`: {field} is not a finite number (NaN and infinities are refused)"),
        ));
    }
    Ok(v)
}

/// Check that an abscissa column is strictly increasing; name the first offending line.
pub fn check_increasing(path: &Path, column: &str, values: &[f64], lines: &[u64]) -> Result<()> {
    for i in 1..values.len() {
        if values[i] <= values[i - 1] {
            let what = if values[i] == values[i - 1] { "repeats" } else { "decreases" };
            return Err(Error::in_file(
                path,
                Some(lines[i]),
                format!(
                    "column `{column}` {what}: {} after {} on line {}; it must be strictly increasing",
                    values[i],
                    values[i - 1],
                    lines[i - 1]
                ),
            ));
        }
    }
    Ok(())
}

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

    fn p() -> PathBuf {
        PathBuf::from("t.csv")
    }

    #[test]
    fn parses_comments_and_reports_lines() {
        let t = CsvTable::parse(&p(), "# c\nx,y\n1,2\n# mid\n3,oops\n").unwrap();
        assert_eq!(t.numeric_column("x").unwrap(), vec![1.0, 3.0]);
        let e = t.numeric_column("y").unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("oops"), "{e}");
    }

    #[test]
    fn refuses_nan_and_unknown_columns() {
        let t = CsvTable::parse(&p(), "x,y\n1,NaN\n").unwrap();
        assert!(t.numeric_column("y").unwrap_err().to_string().contains("NaN"));
        let e = t.require_columns(&["x"], &[]).unwrap_err().to_string();
        assert!(e.contains("unknown column `y`"), "{e}");
    }

    #[test]
    fn refuses_empty_and_ragged() {
        assert!(CsvTable::parse(&p(), "").is_err());
        assert!(CsvTable::parse(&p(), "x,y\n").unwrap_err().to_string().contains("no data rows"));
        let e = CsvTable::parse(&p(), "x,y\n1,2\n3\n").unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
    }

    #[test]
    fn increasing_check_names_the_line() {
        let e = check_increasing(&p(), "t_s", &[0.0, 1.0, 1.0], &[2, 3, 4]).unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("repeats"), "{e}");
    }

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
