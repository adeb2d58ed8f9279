//! One wind through the vehicle: `windload simulate`.

use std::path::Path;

use crate::config::Setup;
use crate::error::Result;
use crate::io::{write_parquet, Column, Provenance};

/// Write a response in long form: `time_s, quantity, station_m, value, unit`, grouped by
/// output (quantity and station) and ordered by time inside each.
pub fn write_history(path: &Path, setup: &Setup, values: &[f64], provenance: &Provenance) -> Result<()> {
    let outputs = &setup.model.outputs;
    let p = outputs.len();
    let times = setup.grid.steps + 1;
    let rows = times * p;
    let mut time_s = Vec::with_capacity(rows);
    let mut quantity = Vec::with_capacity(rows);
    let mut station = Vec::with_capacity(rows);
    let mut value = Vec::with_capacity(rows);
    let mut unit = Vec::with_capacity(rows);
    for (j, o) in outputs.iter().enumerate() {
        for k in 0..times {
            time_s.push(setup.grid.time(k));
            quantity.push(o.quantity.clone());
            station.push(o.station_m);
            value.push(values[k * p + j]);
            unit.push(o.unit.clone());
        }
    }
    let mut prov = provenance.clone();
    let units: serde_json::Map<String, serde_json::Value> =
        outputs.iter().map(|o| (o.quantity.clone(), serde_json::Value::String(o.unit.clone()))).collect();
    prov.push("units", serde_json::Value::Object(units));
    let columns = vec![
        Column::f64("time_s", "s", time_s),
        Column::utf8("quantity", quantity),
        Column::f64_opt("station_m", "m", station),
        Column::f64("value", "see column `unit`", value),
        Column::utf8("unit", unit),
    ];
    write_parquet(path, columns, &prov)
}
