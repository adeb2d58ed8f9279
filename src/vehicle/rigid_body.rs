//! The paper's rigid-body pitch-plane model (eqs. 24-26).
//!
//! State `Z = (θ', θ, y')`; coefficient tables K1, K2, K3, C1, C2, a0, a1, b0, V versus
//! time; bending moment `M(x,t) = M_δ(x,t)·δ + M_γ(x,t)·γ (+ M_ref(x,t))` per station.

use nalgebra::{DMatrix, DVector};

use super::{union_of_knots, Dynamics, LtvModel, Matrices, OutputSpec, Plane, Signal};
use crate::error::{Error, Result};
use crate::table::linear::LinearTable;
use crate::table::read::{check_increasing, Table};

/// Columns of the coefficient table, in the order kept in [`RigidBody::coefficients`].
const COEFFICIENTS: [&str; 10] =
    ["velocity_mps", "dynamic_pressure_pa", "K1", "K2", "K3", "C1", "C2", "a0", "a1", "b0"];
/// Columns the coefficient table may carry for information only.
const INFORMATIONAL: [&str; 4] = ["mach", "mass_kg", "x_cg_m", "pitch_inertia_kgm2"];
const V: usize = 0;

/// Vehicle-level outputs before the per-station bending moments.
const VEHICLE_OUTPUTS: [(&str, &str); 7] = [
    ("pitch_rate", "rad/s"),
    ("pitch_angle", "rad"),
    ("drift_rate", "m/s"),
    ("angle_of_attack", "rad"),
    ("control_angle", "rad"),
    ("q_alpha", "Pa*rad"),
    ("wind", "m/s"),
];

/// Rigid-body coefficients, interpolated linearly in time.
#[derive(Debug, Clone)]
pub struct RigidBody {
    /// Columns [`COEFFICIENTS`] versus time.
    pub coefficients: LinearTable,
    /// Per station (m from the nose): columns `M_gamma, M_delta, M_ref` (N·m/rad, N·m/rad, N·m).
    pub stations: Vec<(f64, LinearTable)>,
}

impl RigidBody {
    /// Build the model from its tables: `coefficients` (one row per time), `stations`
    /// (`t_s,station_m,M_gamma_Nm_per_rad,M_delta_Nm_per_rad`) and optional reference loads
    /// (`t_s,station_m,M_ref_Nm`, paper eq. 5).
    pub fn model(
        coefficients: &Table,
        stations: &Table,
        reference_loads: Option<&Table>,
        flight_azimuth_deg: f64,
    ) -> Result<LtvModel> {
        let mut required = vec!["t_s", "altitude_m"];
        required.extend_from_slice(&COEFFICIENTS);
        coefficients.require_columns(&required, &INFORMATIONAL)?;
        let t = coefficients.numeric_column("t_s")?;
        check_increasing(&coefficients.path, "t_s", &t, |i| coefficients.at(i))?;
        let altitude = LinearTable::new(t.clone(), vec![coefficients.numeric_column("altitude_m")?]);
        let cols = COEFFICIENTS.iter().map(|c| coefficients.numeric_column(c)).collect::<Result<Vec<_>>>()?;
        let coef = LinearTable::new(t.clone(), cols);

        stations.require_columns(&["t_s", "station_m", "M_gamma_Nm_per_rad", "M_delta_Nm_per_rad"], &[])?;
        let moment = group_by_station(stations, &["M_gamma_Nm_per_rad", "M_delta_Nm_per_rad"])?;
        let reference = match reference_loads {
            Some(r) => {
                r.require_columns(&["t_s", "station_m", "M_ref_Nm"], &[])?;
                Some(group_by_station(r, &["M_ref_Nm"])?)
            }
            None => None,
        };

        let mut station_tables = Vec::new();
        let mut knots_grids: Vec<Vec<f64>> = vec![t.clone()];
        let mut lo = t[0];
        let mut hi = t[t.len() - 1];
        for (x, m_table) in moment {
            let mut grids = vec![m_table.x.clone()];
            let m_ref = match &reference {
                None => None,
                Some(list) => {
                    let found = at_station(list, x).ok_or_else(|| {
                        Error::in_file(
                            &reference_loads.expect("reference table present").path,
                            None,
                            format!("no reference loads for station {x} m, which the station table has"),
                        )
                    })?;
                    grids.push(found.x.clone());
                    Some(found.clone())
                }
            };
            // One table per station on the union of its grids: linear between all rows.
            let grid = union_of_knots(grids.iter().map(Vec::as_slice));
            let mg: Vec<f64> = grid.iter().map(|&s| m_table.eval(0, s)).collect();
            let md: Vec<f64> = grid.iter().map(|&s| m_table.eval(1, s)).collect();
            let mr: Vec<f64> = grid.iter().map(|&s| m_ref.as_ref().map_or(0.0, |r| r.eval(0, s))).collect();
            for g in &grids {
                lo = lo.max(g[0]);
                hi = hi.min(g[g.len() - 1]);
            }
            knots_grids.push(grid.clone());
            station_tables.push((x, LinearTable::new(grid, vec![mg, md, mr])));
        }
        if let Some(list) = &reference
            && let Some((x, _)) = list.iter().find(|(xr, _)| at_station(&station_tables, *xr).is_none())
        {
            return Err(Error::in_file(
                &reference_loads.expect("reference table present").path,
                None,
                format!("station {x} m is not in the station table {}", stations.path.display()),
            ));
        }

        let mut outputs: Vec<OutputSpec> = VEHICLE_OUTPUTS
            .iter()
            .map(|(q, u)| OutputSpec { quantity: q.to_string(), unit: u.to_string(), station_m: None })
            .collect();
        outputs.extend(station_tables.iter().map(|(x, _)| OutputSpec {
            quantity: "bending_moment".into(),
            unit: "N*m".into(),
            station_m: Some(*x),
        }));
        let states = [("pitch_rate", "rad/s"), ("pitch_angle", "rad"), ("drift_rate", "m/s")]
            .iter()
            .map(|(n, u)| Signal { name: n.to_string(), unit: u.to_string() })
            .collect();
        Ok(LtvModel {
            states,
            inputs: vec![Plane::Pitch],
            outputs,
            resultants: Vec::new(),
            altitude,
            flight_azimuth_deg,
            knots: union_of_knots(knots_grids.iter().map(Vec::as_slice)),
            time_range: (lo, hi),
            dynamics: Dynamics::RigidBody(RigidBody { coefficients: coef, stations: station_tables }),
        })
    }

    /// Smallest velocity over `[a, b]` and when it occurs: the linear model needs V > 0.
    pub fn min_velocity(&self, a: f64, b: f64) -> (f64, f64) {
        self.coefficients.extremes(V, a, b).0
    }

    /// Paper eqs. 25-26 at time `t`.
    pub fn eval(&self, t: f64) -> Matrices {
        let mut k = [0.0; COEFFICIENTS.len()];
        self.coefficients.eval_into(t, &mut k);
        let [v, q, k1, k2, k3, c1, c2, a0, a1, b0] = k;
        let a = DMatrix::from_row_slice(
            3,
            3,
            &[
                -c2 * a1,
                -(c1 + (a0 + b0) * c2),
                (c1 + c2 * b0) / v,
                1.0,
                0.0,
                0.0,
                -k3 * a1,
                -(k1 + k2 + (a0 + b0) * k3),
                (k2 + k3 * b0) / v,
            ],
        );
        let b = DMatrix::from_column_slice(3, 1, &[-(c1 + c2 * b0) / v, 0.0, -(k2 + k3 * b0) / v]);
        // Rows (C | D) of γ = θ − y'/V + w/V and δ = a1 θ' + (a0+b0) θ − (b0/V) y' + (b0/V) w.
        let gamma = [0.0, 1.0, -1.0 / v, 1.0 / v];
        let delta = [a1, a0 + b0, -b0 / v, b0 / v];
        let mut rows: Vec<[f64; 4]> = vec![
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            gamma,
            delta,
            gamma.map(|g| q * g),
            [0.0, 0.0, 0.0, 1.0],
        ];
        let mut offset = vec![0.0; rows.len()];
        for (_, table) in &self.stations {
            let mut m = [0.0; 3];
            table.eval_into(t, &mut m);
            let [m_gamma, m_delta, m_ref] = m;
            rows.push(std::array::from_fn(|j| m_delta * delta[j] + m_gamma * gamma[j]));
            offset.push(m_ref);
        }
        let p = rows.len();
        let c = DMatrix::from_fn(p, 3, |i, j| rows[i][j]);
        let d = DMatrix::from_fn(p, 1, |i, _| rows[i][3]);
        Matrices { a, b, c, d, offset: DVector::from_vec(offset) }
    }
}

/// Split a long station table (`t_s, station_m, values...`) into one time table per
/// station, sorted by station; each station's times must increase. Each row finds its
/// station by bisection, so a long table costs n·log n, not n per station.
fn group_by_station(table: &Table, value_columns: &[&str]) -> Result<Vec<(f64, LinearTable)>> {
    let t = table.numeric_column("t_s")?;
    let x = table.numeric_column("station_m")?;
    let values = value_columns.iter().map(|c| table.numeric_column(c)).collect::<Result<Vec<_>>>()?;
    let mut stations: Vec<f64> = x.clone();
    stations.sort_by(f64::total_cmp);
    stations.dedup();
    // The rows of each station, in file order (−0 and 0 are one station, as `==` says).
    let mut rows_of: Vec<Vec<usize>> = vec![Vec::new(); stations.len()];
    for (i, &xi) in x.iter().enumerate() {
        rows_of[stations.partition_point(|&s| s < xi)].push(i);
    }
    let mut out = Vec::with_capacity(stations.len());
    for (&s, rows) in stations.iter().zip(&rows_of) {
        let ts: Vec<f64> = rows.iter().map(|&i| t[i]).collect();
        check_increasing(&table.path, &format!("t_s (station {s} m)"), &ts, |k| table.at(rows[k]))?;
        let cols = values.iter().map(|c| rows.iter().map(|&i| c[i]).collect()).collect();
        out.push((s, LinearTable::new(ts, cols)));
    }
    Ok(out)
}

/// The table of station `x` in a list sorted by station, by bisection.
fn at_station(list: &[(f64, LinearTable)], x: f64) -> Option<&LinearTable> {
    let k = list.partition_point(|(s, _)| *s < x);
    list.get(k).filter(|(s, _)| *s == x).map(|(_, table)| table)
}
