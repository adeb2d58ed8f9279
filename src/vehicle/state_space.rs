//! A general state-space model of any order from a long table of matrix entries.
//!
//! The table has columns `t_s, matrix, row, col, value`; `matrix` is one of `A`, `B`, `C`,
//! `D`, rows and columns counted from 0. Rows are sorted by time. An entry listed at one
//! time must be listed at every time (so a forgotten row is an error, not a silent zero);
//! entries never listed are zero. Each entry is linear in time between its rows.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use super::{Dynamics, LtvModel, Matrices, OutputSpec, Signal};
use crate::error::{Error, Result};
use crate::table::{check_increasing, parse_finite, CsvTable, LinearTable};
use crate::wind::Plane;

/// Which matrix an entry belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Which {
    A,
    B,
    C,
    D,
}

/// Tabulated matrices: every listed entry versus time.
#[derive(Debug, Clone)]
pub struct TabulatedStateSpace {
    n: usize,
    m: usize,
    p: usize,
    entries: Vec<(Which, usize, usize)>,
    values: LinearTable,
}

impl TabulatedStateSpace {
    /// Build the model from the matrix table and a trajectory table (`t_s, altitude_m`).
    /// `outputs` are the linear outputs, the rows of C and D; derived ones are added by
    /// [`LtvModel::with_resultants`].
    pub fn model(
        matrices: &CsvTable,
        trajectory: &CsvTable,
        states: Vec<Signal>,
        inputs: Vec<Plane>,
        outputs: Vec<OutputSpec>,
        flight_azimuth_deg: f64,
    ) -> Result<LtvModel> {
        let (n, m, p) = (states.len(), inputs.len(), outputs.len());
        matrices.require_columns(&["t_s", "matrix", "row", "col", "value"], &[])?;
        let path = &matrices.path;
        let [ti, mi, ri, ci, vi] = ["t_s", "matrix", "row", "col", "value"].map(|c| matrices.column_index(c).expect("checked"));
        let mut times: Vec<f64> = Vec::new();
        let mut by_entry: BTreeMap<(Which, usize, usize), Vec<(f64, f64, u64)>> = BTreeMap::new();
        for (line, f) in &matrices.rows {
            let line = *line;
            let t = parse_finite(path, line, "t_s", &f[ti])?;
            match times.last() {
                Some(&last) if t < last => {
                    return Err(Error::in_file(
                        path,
                        Some(line),
                        format!("t_s decreases ({t} after {last}): sort the rows by time"),
                    ));
                }
                Some(&last) if t == last => {}
                _ => times.push(t),
            }
            let which = match f[mi].as_str() {
                "A" => Which::A,
                "B" => Which::B,
                "C" => Which::C,
                "D" => Which::D,
                other => {
                    return Err(Error::in_file(path, Some(line), format!("matrix `{other}` is not one of A, B, C, D")));
                }
            };
            let (rows, cols) = match which {
                Which::A => (n, n),
                Which::B => (n, m),
                Which::C => (p, n),
                Which::D => (p, m),
            };
            let index = |name: &str, field: &str, limit: usize| -> Result<usize> {
                let v: usize = field.parse().map_err(|_| {
                    Error::in_file(path, Some(line), format!("column `{name}`: `{field}` is not a whole number counted from 0"))
                })?;
                if v >= limit {
                    return Err(Error::in_file(
                        path,
                        Some(line),
                        format!("{which:?}[{}][{}] is outside the {rows}×{cols} matrix that the config's states, inputs and outputs give", f[ri], f[ci]),
                    ));
                }
                Ok(v)
            };
            let r = index("row", &f[ri], rows)?;
            let c = index("col", &f[ci], cols)?;
            let value = parse_finite(path, line, "value", &f[vi])?;
            let list = by_entry.entry((which, r, c)).or_default();
            if let Some(&(tp, _, lp)) = list.last() {
                if tp == t {
                    return Err(Error::in_file(
                        path,
                        Some(line),
                        format!("{which:?}[{r}][{c}] at t = {t} s is also given on line {lp}: each entry once per time"),
                    ));
                }
            }
            list.push((t, value, line));
        }
        let mut columns = Vec::with_capacity(by_entry.len());
        let mut entries = Vec::with_capacity(by_entry.len());
        for (key, list) in by_entry {
            if list.len() != times.len() {
                let missing = times.iter().find(|t| !list.iter().any(|(te, _, _)| te == *t)).expect("some time is missing");
                return Err(Error::in_file(
                    path,
                    None,
                    format!(
                        "{:?}[{}][{}] is listed at {} of the {} times but not at t = {missing} s: list every entry at every time",
                        key.0,
                        key.1,
                        key.2,
                        list.len(),
                        times.len()
                    ),
                ));
            }
            entries.push(key);
            columns.push(list.iter().map(|e| e.1).collect());
        }

        trajectory.require_columns(&["t_s", "altitude_m"], &[])?;
        let tt = trajectory.numeric_column("t_s")?;
        check_increasing(&trajectory.path, "t_s", &tt, &trajectory.lines())?;
        let altitude = LinearTable::new(tt.clone(), vec![trajectory.numeric_column("altitude_m")?]);
        let time_range = (times[0].max(tt[0]), times[times.len() - 1].min(tt[tt.len() - 1]));
        let knots = super::union_of_knots([times.as_slice(), tt.as_slice()]);
        Ok(LtvModel {
            states,
            inputs,
            outputs,
            resultants: Vec::new(),
            altitude,
            flight_azimuth_deg,
            knots,
            time_range,
            dynamics: Dynamics::Tabulated(TabulatedStateSpace {
                n,
                m,
                p,
                entries,
                values: LinearTable::new(times, columns),
            }),
        })
    }

    /// The matrices at time `t`, every entry linear between its rows.
    pub fn eval(&self, t: f64) -> Matrices {
        let mut v = vec![0.0; self.entries.len()];
        self.values.eval_into(t, &mut v);
        let mut mats = Matrices {
            a: DMatrix::zeros(self.n, self.n),
            b: DMatrix::zeros(self.n, self.m),
            c: DMatrix::zeros(self.p, self.n),
            d: DMatrix::zeros(self.p, self.m),
            offset: DVector::zeros(self.p),
        };
        for (&(which, r, c), &value) in self.entries.iter().zip(&v) {
            let target = match which {
                Which::A => &mut mats.a,
                Which::B => &mut mats.b,
                Which::C => &mut mats.c,
                Which::D => &mut mats.d,
            };
            target[(r, c)] = value;
        }
        mats
    }
}
