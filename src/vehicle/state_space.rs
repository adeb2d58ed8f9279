//! A general state-space model of any order from a long table of matrix entries.
//!
//! The table has columns `t_s, matrix, row, col, value`; `matrix` is one of `A`, `B`, `C`,
//! `D`, rows and columns counted from 0. Rows are sorted by time. An entry is zero at the
//! table's times where it is not listed (entries never listed are zero throughout), so a
//! modal or finite-element pipeline writes only the entries that are not zero; each entry
//! is linear in time between all the table's times.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use super::{Dynamics, LtvModel, Matrices, OutputSpec, Plane, Signal};
use crate::error::Result;
use crate::table::linear::LinearTable;
use crate::table::read::{Table, check_increasing};

/// Columns the trajectory table may carry for information only (checked, not used).
const TRAJECTORY_INFORMATIONAL: [&str; 3] = ["velocity_mps", "dynamic_pressure_pa", "mach"];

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
    /// In (matrix, row, col) order, so the entries of A and B come first.
    entries: Vec<(Which, usize, usize)>,
    /// How many of `entries` belong to A and B.
    dynamic_entries: usize,
    values: LinearTable,
}

impl TabulatedStateSpace {
    /// Build the model from the matrix table and a trajectory table (`t_s, altitude_m`).
    /// Linear in the number of rows (bar a logarithm per row to find its entry), so a
    /// model of any size reads in about the time its file takes to parse. `outputs` are the
    /// linear outputs, the rows of C and D; derived ones are added by
    /// [`LtvModel::with_resultants`].
    pub fn model(
        matrices: &Table,
        trajectory: &Table,
        states: Vec<Signal>,
        inputs: Vec<Plane>,
        outputs: Vec<OutputSpec>,
        flight_azimuth_deg: f64,
    ) -> Result<LtvModel> {
        let (n, m, p) = (states.len(), inputs.len(), outputs.len());
        matrices.require_columns(&["t_s", "matrix", "row", "col", "value"], &[])?;
        let t = matrices.numeric_column("t_s")?;
        let names = matrices.text_column("matrix")?;
        let (rows, cols) = (matrices.index_column("row")?, matrices.index_column("col")?);
        let value = matrices.numeric_column("value")?;
        // The table's times, and the index among them of each row's time.
        let mut times: Vec<f64> = Vec::new();
        let mut time_of = Vec::with_capacity(t.len());
        for (i, &ti) in t.iter().enumerate() {
            match times.last() {
                Some(&last) if ti < last => {
                    return Err(matrices.error(i, format!("t_s decreases ({ti} after {last}): sort the rows by time")));
                }
                Some(&last) if ti == last => {}
                _ => times.push(ti),
            }
            time_of.push(times.len() - 1);
        }
        // Each entry listed anywhere, valued at every time: zero until a row sets it.
        let mut ids: BTreeMap<(Which, usize, usize), usize> = BTreeMap::new();
        let mut columns: Vec<Vec<f64>> = Vec::new();
        // Per entry, the time index and the row of its last listing: rows come in time
        // order, so a second listing at one time follows the first.
        let mut last: Vec<(usize, usize)> = Vec::new();
        for (i, &name) in names.iter().enumerate() {
            let which = match name {
                "A" => Which::A,
                "B" => Which::B,
                "C" => Which::C,
                "D" => Which::D,
                other => return Err(matrices.error(i, format!("matrix `{other}` is not one of A, B, C, D"))),
            };
            let (shape_rows, shape_cols) = match which {
                Which::A => (n, n),
                Which::B => (n, m),
                Which::C => (p, n),
                Which::D => (p, m),
            };
            let (r, c) = (rows[i], cols[i]);
            if r >= shape_rows || c >= shape_cols {
                return Err(matrices.error(
                    i,
                    format!(
                        "{which:?}[{r}][{c}] is outside the {shape_rows}×{shape_cols} matrix that the config's states, inputs and outputs give"
                    ),
                ));
            }
            let id = *ids.entry((which, r, c)).or_insert_with(|| {
                columns.push(vec![0.0; times.len()]);
                last.push((usize::MAX, 0));
                columns.len() - 1
            });
            let (k, previous) = last[id];
            if k == time_of[i] {
                return Err(matrices.error(
                    i,
                    format!(
                        "{which:?}[{r}][{c}] at t = {} s is also given on {}: each entry once per time",
                        t[i],
                        matrices.at(previous)
                    ),
                ));
            }
            columns[id][time_of[i]] = value[i];
            last[id] = (time_of[i], i);
        }
        // Entries in (matrix, row, col) order.
        let (entries, columns): (Vec<_>, Vec<_>) =
            ids.into_iter().map(|(key, id)| (key, std::mem::take(&mut columns[id]))).unzip();
        let dynamic_entries = entries.iter().take_while(|e: &&(Which, usize, usize)| e.0 <= Which::B).count();

        trajectory.require_columns(&["t_s", "altitude_m"], &TRAJECTORY_INFORMATIONAL)?;
        let tt = trajectory.numeric_column("t_s")?;
        check_increasing(&trajectory.path, "t_s", &tt, |i| trajectory.at(i))?;
        let altitude = LinearTable::new(tt.clone(), vec![trajectory.numeric_column("altitude_m")?]);
        for name in TRAJECTORY_INFORMATIONAL.into_iter().filter(|c| trajectory.has_column(c)) {
            trajectory.numeric_column(name)?;
        }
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
                dynamic_entries,
                values: LinearTable::new(times, columns),
            }),
        })
    }

    /// A and B alone at time `t` (only their entries interpolated): what propagation needs.
    pub fn eval_dynamics(&self, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut v = vec![0.0; self.dynamic_entries];
        self.values.eval_into(t, &mut v);
        let (mut a, mut b) = (DMatrix::zeros(self.n, self.n), DMatrix::zeros(self.n, self.m));
        for (&(which, r, c), &value) in self.entries.iter().zip(&v) {
            match which {
                Which::A => a[(r, c)] = value,
                _ => b[(r, c)] = value,
            }
        }
        (a, b)
    }

    /// The matrices at time `t`, every entry linear between the table's times.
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
