//! `windload run --until-precision`: it stops at the first wave where every design load's
//! bound at the highest percentile is within the precision, its outputs are a fixed run's
//! of the final N, `--max-winds` caps it, and bad values are refused.

use std::path::Path;

use crate::common::{edited_default_config, expect_refused, f64_column, read_parquet, run_ok, s, str_column, windload};

/// The default config at P50 and P99, whose bound needs 230 winds (not 1,705): waves of
/// hundreds of winds, seconds each.
fn config(dir: &Path) -> std::path::PathBuf {
    edited_default_config(dir, "p99.toml", &[("percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865]", "percentiles = [0.5, 0.99]")])
}

/// Each design load's `(name, relative gap)` at P99 as written in `dir`'s design loads.
fn gaps(dir: &Path) -> Vec<(String, f64)> {
    let (_, loads) = read_parquet(&dir.join("design_loads.parquet"));
    let (quantity, station, extreme) =
        (str_column(&loads, "quantity"), f64_column(&loads, "station_m"), str_column(&loads, "extreme"));
    let (value, bound) = (f64_column(&loads, "p99"), f64_column(&loads, "p99_bound"));
    (0..quantity.len())
        .map(|i| {
            let name = match station[i] {
                Some(x) => format!("{} at {x} m, {}", quantity[i], extreme[i]),
                None => format!("{}, {}", quantity[i], extreme[i]),
            };
            let (v, b) = (value[i].unwrap(), bound[i].expect("a bound at every wave"));
            (name, (b - v).abs() / v.abs())
        })
        .collect()
}

const FILES: [&str; 3] = ["peaks.parquet", "design_loads.parquet", "envelopes.parquet"];

#[test]
fn stops_where_every_bound_is_within_the_precision_and_equals_the_fixed_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let until = dir.path().join("until");
    let doc: serde_json::Value =
        serde_json::from_str(&run_ok(&["run", s(&config), "--until-precision", "0.15", "--json", "--out", s(&until)])).unwrap();
    let stop = &doc["until_precision"];
    assert_eq!(stop["converged"], true, "{stop}");
    let waves: Vec<u64> = stop["waves"].as_array().unwrap().iter().map(|w| w["winds"].as_u64().unwrap()).collect();
    let n = stop["winds"].as_u64().unwrap();
    assert_eq!(doc["winds"].as_u64(), Some(n));
    assert_eq!(waves[0], 230, "the first wave: the fewest winds whose maximum bounds P99 at 90 %");
    assert!(waves.windows(2).all(|w| w[1] == 2 * w[0]), "doubling: {waves:?}");
    assert_eq!(*waves.last().unwrap(), n);
    assert!(waves.len() >= 2, "a precision met at the first wave tests nothing: {waves:?}");

    // Met at N, by the design loads written.
    let at_n = gaps(&until);
    assert_eq!(at_n.len(), doc["design_loads"].as_array().unwrap().len());
    for (load, gap) in &at_n {
        assert!(*gap <= 0.15, "{load}: gap {gap} at {n} winds");
    }
    // The slowest load named is the one with the largest gap.
    let slowest = at_n.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    assert_eq!(stop["slowest"]["load"].as_str(), Some(slowest.0.as_str()));

    // Not met at the wave before, by a fixed run of its N.
    let before = dir.path().join("before");
    run_ok(&["run", s(&config), "--winds", &waves[waves.len() - 2].to_string(), "--out", s(&before)]);
    let unmet: Vec<_> = gaps(&before).into_iter().filter(|(_, g)| *g > 0.15).collect();
    assert!(!unmet.is_empty(), "every load was within the precision one wave earlier");
    assert_eq!(stop["waves"][waves.len() - 2]["unmet"].as_u64(), Some(unmet.len() as u64));

    // The outputs are those of a fixed run of N: the same bytes but for the provenance
    // entries that say how N was reached.
    let fixed = dir.path().join("fixed");
    run_ok(&["run", s(&config), "--winds", &n.to_string(), "--out", s(&fixed)]);
    for f in FILES {
        let ((sa, a), (sb, b)) = (read_parquet(&until.join(f)), read_parquet(&fixed.join(f)));
        assert_eq!(sa.fields(), sb.fields(), "{f}: fields and their units");
        assert!(a.columns() == b.columns(), "{f}: the data differ");
        let mut meta = sa.metadata().clone();
        let added: Vec<String> = meta.keys().filter(|k| k.starts_with("windload.until_precision")).cloned().collect();
        assert_eq!(added.len(), 5, "{f}: {added:?}");
        assert_eq!(meta["windload.until_precision"], "0.15");
        assert_eq!(meta["windload.until_precision_converged"], "true");
        assert_eq!(meta["windload.until_precision_slowest"], slowest.0);
        assert_eq!(meta["windload.until_precision_waves"], format!("{waves:?}"));
        for k in added {
            meta.remove(&k);
        }
        assert_eq!(&meta, sb.metadata(), "{f}: the rest of the provenance");
    }

    // Planned waves, each merged before the next is planned, stop at the same N with the
    // same design loads.
    let mut after: Option<std::path::PathBuf> = None;
    let mut planned = Vec::new();
    let merged = loop {
        let wave = dir.path().join(format!("wave{}", planned.len()));
        let mut args = vec!["plan", s(&config), "--until-precision", "0.15", "--shards", "1", "--out", s(&wave)];
        if let Some(a) = &after {
            args.extend(["--after", s(a)]);
        }
        let text = run_ok(&args);
        if text.contains("nothing planned") {
            assert!(text.contains(&format!("converged at {n} winds")), "{text}");
            break after.expect("the first wave is always planned");
        }
        let line = text.lines().find(|l| l.starts_with("planned ")).unwrap_or_else(|| panic!("no wave planned: {text}"));
        planned.push(line.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap());
        run_ok(&["run", "--plan", s(&wave), "--shard", "0"]);
        let out = dir.path().join(format!("merged{}", planned.len()));
        run_ok(&["merge", s(&wave), "--out", s(&out)]);
        after = Some(out);
    };
    assert_eq!(planned, waves);
    let ((_, a), (_, b)) = (read_parquet(&merged.join("design_loads.parquet")), read_parquet(&until.join("design_loads.parquet")));
    assert!(a.columns() == b.columns(), "the last merged wave's design loads differ from the run's");
}

#[test]
fn max_winds_caps_the_waves_and_says_what_did_not_converge() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let out = dir.path().join("out");
    let args = ["run", s(&config), "--until-precision", "0.001", "--max-winds", "500", "--out", s(&out)];
    let text = run_ok(&args);
    assert!(text.contains("NOT converged at the cap of 500 winds (waves 230, 460, 500)"), "{text}");
    let (schema, _) = read_parquet(&out.join("design_loads.parquet"));
    assert_eq!(schema.metadata()["windload.winds"], "500");
    assert_eq!(schema.metadata()["windload.until_precision_converged"], "false");
    // Replacing needs --force, and the JSON lists every load still outside the precision.
    let result = windload(&args);
    assert_eq!(result.status.code(), Some(2));
    let mut forced = args.to_vec();
    forced.extend(["--json", "--force"]);
    let doc: serde_json::Value = serde_json::from_str(&run_ok(&forced)).unwrap();
    let stop = &doc["until_precision"];
    assert_eq!(stop["converged"], false);
    assert_eq!(stop["max_winds"], 500);
    let not_converged = stop["not_converged"].as_array().unwrap();
    let outside = gaps(&out).into_iter().filter(|(_, g)| *g > 0.001).count();
    assert_eq!(not_converged.len(), outside);
    assert!(outside > 0);
    assert!(stop["winds_needed"].as_u64().unwrap() > 500);
}

#[test]
fn bad_precision_cap_and_combinations_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let out = dir.path().join("out");
    let args = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["run", s(&config), "--out", s(&out)].iter().map(|x| x.to_string()).collect();
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    let refused = |extra: &[&str], fragments: &[&str]| {
        let a = args(extra);
        expect_refused(&a.iter().map(String::as_str).collect::<Vec<_>>(), &[&out], fragments)
    };
    for p in ["0", "1", "-0.01", "1.5", "NaN"] {
        refused(&[&format!("--until-precision={p}")], &[&format!("--until-precision {p}"), "between 0 and 1"]);
    }
    refused(&["--until-precision", "0.01", "--max-winds", "0"], &["--max-winds 0"]);
    refused(&["--until-precision", "0.01", "--winds", "1000"], &["--until-precision", "--winds"]);
    // The waves save no checkpoint.
    refused(&["--until-precision", "0.01", "--checkpoint-s", "1"], &["--until-precision", "--checkpoint-s"]);
    // A usage error of its own: exit 2, naming the argument it needs.
    let alone = windload(&args(&["--max-winds", "1000"]).iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(alone.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&alone.stderr).contains("--until-precision"));
    assert!(!out.exists());
    let plan = dir.path().join("plan");
    expect_refused(&["run", "--plan", s(&plan), "--shard", "0", "--until-precision", "0.01"], &[], &["--until-precision"]);
    // Planning after a wave needs that wave's merged outputs, of the same config.
    let args = ["plan", s(&config), "--until-precision", "0.1", "--shards", "1", "--out", s(&plan), "--after"];
    let missing = dir.path().join("missing");
    expect_refused(&[&args[..], &[s(&missing)]].concat(), &[&plan], &["--after", "no design_loads.parquet"]);
    let other = dir.path().join("other");
    let default = crate::common::default_config();
    run_ok(&["run", s(&default), "--winds", "300", "--out", s(&other)]);
    expect_refused(&[&args[..], &[s(&other)]].concat(), &[&plan], &["another config", "config_sha256"]);
}
