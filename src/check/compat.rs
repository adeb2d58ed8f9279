//! Whether two runs can be compared: the same engine major version, percentiles,
//! quantities, units, stations, design-load columns and envelope cells. The configs and
//! seeds may differ: that is what is being checked.

use std::collections::BTreeSet;

use super::load::{Output, Run};
use crate::schema::Extreme;

/// The engine's major version: the first number, and the second too for 0.x (semver).
fn major(version: &str) -> String {
    let mut parts = version.split('.');
    match (parts.next(), parts.next()) {
        (Some("0"), Some(minor)) => format!("0.{minor}"),
        (Some(m), _) => m.to_string(),
        _ => version.to_string(),
    }
}

/// "A, B only in the baseline; C only in the candidate", leaving out an empty side.
fn only_in(baseline: &BTreeSet<String>, candidate: &BTreeSet<String>) -> String {
    let side = |items: &BTreeSet<String>, run: &str| {
        (!items.is_empty()).then(|| format!("{} only in the {run}", items.iter().cloned().collect::<Vec<_>>().join(", ")))
    };
    [side(baseline, "baseline"), side(candidate, "candidate")].into_iter().flatten().collect::<Vec<_>>().join("; ")
}

/// The first reason the runs cannot be compared, if any.
pub(super) fn incompatibility(base: &Run, cand: &Run) -> Option<String> {
    if major(&base.version) != major(&cand.version) {
        return Some(format!("engine versions {} and {} differ in the major version", base.version, cand.version));
    }
    if base.percentiles != cand.percentiles {
        return Some(format!("percentiles differ: {:?} and {:?}", base.percentiles, cand.percentiles));
    }
    let units = |r: &Run| r.design.iter().map(|(k, _)| (k.output.quantity.clone(), k.unit.clone())).collect::<BTreeSet<_>>();
    let (bu, cu) = (units(base), units(cand));
    let quantities = |s: &BTreeSet<(String, String)>| s.iter().map(|(q, _)| q.clone()).collect::<BTreeSet<_>>();
    let (bq, cq) = (quantities(&bu), quantities(&cu));
    if bq != cq {
        let only = |a: &BTreeSet<String>, b: &BTreeSet<String>| a.difference(b).cloned().collect::<BTreeSet<_>>();
        return Some(format!("quantities differ: {}", only_in(&only(&bq, &cq), &only(&cq, &bq))));
    }
    if let Some((q, u)) = bu.difference(&cu).next() {
        let other = cu.iter().find(|(c, _)| c == q).map_or("?", |(_, u)| u.as_str());
        return Some(format!("the unit of {q} differs: {u} and {other}"));
    }
    let stations = |r: &Run, q: &str| {
        r.design.iter().filter(|(k, _)| k.output.quantity == q).filter_map(|(k, _)| k.output.station_bits).collect::<BTreeSet<_>>()
    };
    for q in &bq {
        let (bs, cs) = (stations(base, q), stations(cand, q));
        if bs != cs {
            let show = |a: &BTreeSet<u64>, b: &BTreeSet<u64>| {
                a.difference(b).map(|s| format!("{} m", f64::from_bits(*s))).collect::<BTreeSet<_>>()
            };
            return Some(format!("stations of {q} differ: {}", only_in(&show(&bs, &cs), &show(&cs, &bs))));
        }
    }
    if base.design_columns != cand.design_columns {
        return Some(format!(
            "design_loads.parquet columns differ: [{}] and [{}]",
            base.design_columns.join(", "),
            cand.design_columns.join(", ")
        ));
    }
    let cells = |r: &Run| r.envelopes.iter().map(|c| c.key.id()).collect::<BTreeSet<_>>();
    let (be, ce) = (cells(base), cells(cand));
    if be != ce {
        let describe = |id: &(Output, Extreme, Option<(u64, u64)>)| {
            let (a, b) = id.2.map_or((f64::NAN, f64::NAN), |(a, b)| (f64::from_bits(a), f64::from_bits(b)));
            format!("{} {} {a}-{b} s", id.0.describe(), id.1.name())
        };
        let example = be.symmetric_difference(&ce).next().map(describe).unwrap_or_default();
        return Some(format!(
            "envelope cells differ ({} and {} cells; e.g. {example} is in one only): the envelope quantities, stations or windows changed",
            be.len(),
            ce.len()
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn major_versions() {
        assert_eq!(major("0.1.0"), "0.1");
        assert_eq!(major("0.2.3"), "0.2");
        assert_eq!(major("1.4.0"), "1");
    }
}
