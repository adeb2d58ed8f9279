//! Seeded mutation fuzzing of the readers: a valid input of each (config TOML, vehicle CSV
//! table, wind profile, University of Wyoming sounding in `TEXT:LIST` and in CSV, IGRA 2
//! station file, plan.json, envelope layout, a shard's partial) mutated many times (bytes
//! flipped, deleted and inserted, lines dropped and doubled, numbers made extreme; the
//! binary files' mutants half of them sealed again with a valid checksum), each mutant
//! read with a panic caught. Any outcome but a panic
//! passes: an error or a reading. The budget is `WINDLOAD_FUZZ_CASES` mutants per reader
//! (default 1000, about 15 s for all of them on two cores in release;
//! `WINDLOAD_FUZZ_CASES=20000` for a long run), and the generator is ChaCha8 from a fixed
//! seed, so a failure reproduces.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{copy_default_vehicle, jet_gust_csv};

/// Mutants per reader.
fn cases() -> usize {
    std::env::var("WINDLOAD_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(1000)
}

/// Numbers a mutation puts in place of a number.
const EXTREMES: [&str; 12] =
    ["0", "-0", "1e308", "-1e308", "1e-320", "nan", "inf", "-inf", "18446744073709551616", "-1", "1e80", ""];

/// One mutant of `text`.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for _ in 0..rng.random_range(1..4) {
        if bytes.is_empty() {
            bytes.push(b'0');
        }
        let at = rng.random_range(0..bytes.len());
        match rng.random_range(0..6) {
            0 => bytes[at] ^= 1 << rng.random_range(0..8),
            1 => {
                let end = (at + rng.random_range(1..40)).min(bytes.len());
                bytes.drain(at..end);
            }
            2 => {
                let insert = [b',', b'\n', b'"', b'#', b'[', b'=', b' ', 0xff][rng.random_range(0..8)];
                bytes.insert(at, insert);
            }
            3 => {
                // A line doubled or dropped.
                let text = String::from_utf8_lossy(&bytes).to_string();
                let mut lines: Vec<&str> = text.lines().collect();
                let k = rng.random_range(0..lines.len().max(1));
                if k < lines.len() {
                    if rng.random_bool(0.5) {
                        let line = lines[k];
                        lines.insert(k, line);
                    } else {
                        lines.remove(k);
                    }
                }
                bytes = lines.join("\n").into_bytes();
            }
            _ => {
                // The number around `at` made extreme.
                let is_num = |b: u8| b.is_ascii_digit() || b == b'.' || b == b'e' || b == b'-';
                let (mut start, mut end) = (at, at);
                while start > 0 && is_num(bytes[start - 1]) {
                    start -= 1;
                }
                while end < bytes.len() && is_num(bytes[end]) {
                    end += 1;
                }
                let extreme = EXTREMES[rng.random_range(0..EXTREMES.len())].as_bytes();
                bytes.splice(start..end, extreme.iter().copied());
            }
        }
    }
    String::from_utf8_lossy(&bytes).to_string()
}

/// Read `cases()` mutants of `seed` with `read`; the mutants that panicked, shown.
fn fuzz(name: &str, seed: &str, stream: u64, read: impl Fn(&str)) -> Vec<String> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_F022 ^ stream);
    let mut panics = Vec::new();
    for case in 0..cases() {
        let mutant = mutate(seed, &mut rng);
        if catch_unwind(AssertUnwindSafe(|| read(&mutant))).is_err() {
            panics.push(format!("{name} case {case}:\n{mutant}"));
        }
    }
    panics
}

#[test]
fn no_reader_panics_on_mutated_input() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tables = root.join("configs/saturn_v_rigid");
    // The config beside copies of its tables, so the mutants read them as the real one does.
    let config = std::fs::read_to_string(copy_default_vehicle(dir.path(), Some(&root.join("wind_db")))).unwrap();
    let config_path = dir.path().join("fuzzed.toml");
    let mut panics = fuzz("config", &config, 1, |text| {
        std::fs::write(&config_path, text).unwrap();
        let _ = windload::config::Setup::load(windload::config::ConfigSource::File(config_path.clone()));
    });

    let coefficients = std::fs::read_to_string(tables.join("coefficients.csv")).unwrap();
    panics.extend(fuzz("table", &coefficients, 2, |text| {
        let _ = windload::table::read::Table::parse_csv(Path::new("coefficients.csv"), text);
    }));
    let profile = jet_gust_csv(75.0);
    panics.extend(fuzz("profile", &profile, 3, |text| {
        let _ = windload::wind::Profile::parse_csv(Path::new("wind.csv"), text, windload::wind::SpeedLimit::default());
    }));
    panics.extend(fuzz("sounding", crate::hostile::SOUNDING, 4, |text| {
        let _ = windload::wind::parse_text_list(Path::new("sounding.txt"), text, windload::wind::SpeedLimit::default());
    }));
    panics.extend(fuzz("IGRA 2 station file", crate::archives::IGRA, 8, |text| {
        let selection = windload::wind::Selection::default();
        let _ = windload::wind::parse_igra(Path::new("station.txt"), text, &selection, windload::wind::SpeedLimit::default());
    }));
    panics.extend(fuzz("Wyoming CSV", &crate::archives::csv_sounding("wind speed_m/s"), 9, |text| {
        let _ = windload::wind::parse_uwyo_csv(Path::new("sounding.csv"), text, windload::wind::SpeedLimit::default());
    }));

    // A plan and its layout, as `windload plan` writes them.
    let plan = dir.path().join("plan");
    let made = crate::common::windload(&[
        "plan",
        config_path_for_plan(dir.path(), &config).to_str().unwrap(),
        "--shards",
        "2",
        "--winds",
        "3000",
        "--out",
        plan.to_str().unwrap(),
    ]);
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    let plan_json = std::fs::read_to_string(plan.join("plan.json")).unwrap();
    panics.extend(fuzz("plan.json", &plan_json, 5, |text| {
        std::fs::write(plan.join("plan.json"), text).unwrap();
        let _ = windload::batch::shard::read_plan(&plan);
    }));
    std::fs::write(plan.join("plan.json"), &plan_json).unwrap();
    let path = dir.path().join("layout.bin");
    panics.extend(fuzz_binary("layout.bin", &std::fs::read(plan.join("layout.bin")).unwrap(), 6, |bytes| {
        std::fs::write(&path, bytes).unwrap();
        let _ = windload::batch::partial::read_layout(&path);
    }));

    // A shard's partial, read back as a merge or a resumed run reads it.
    let shard = crate::common::windload(&["run", "--plan", plan.to_str().unwrap(), "--shard", "0"]);
    assert!(shard.status.success(), "{}", String::from_utf8_lossy(&shard.stderr));
    let (read, setup) = windload::batch::shard::read_plan(&plan).unwrap();
    let planned = windload::batch::shard::Planned::new(&plan, read, &setup).unwrap();
    let identity = windload::batch::partial::identity(&planned.engine, planned.layout_hash.clone());
    let partial = std::fs::read(windload::batch::shard::shard_partial(&plan, 0)).unwrap();
    let path = dir.path().join("shard.part");
    std::fs::write(&path, &partial).unwrap();
    let unmutated = windload::batch::partial::read(&path, &identity, planned.layout.clone());
    assert!(unmutated.is_ok(), "the partial mutated is a good one: {:?}", unmutated.err());
    panics.extend(fuzz_binary("partial", &partial, 7, |bytes| {
        std::fs::write(&path, bytes).unwrap();
        let _ = windload::batch::partial::read(&path, &identity, planned.layout.clone());
    }));
    assert!(panics.is_empty(), "{} mutants panicked:\n{}", panics.len(), panics.join("\n\n"));
}

/// Read `cases()` mutants of the binary file `seed` (magic, content, XXH3-64 of both)
/// with `read`; the mutants that panicked, named. Bytes are flipped, set to 0xff, cut off,
/// or eight of them made an extreme length; half the mutants are sealed again with the
/// checksum of their mutated content, so that the reader's checks beyond the checksum see
/// them too.
fn fuzz_binary(name: &str, seed: &[u8], stream: u64, read: impl Fn(&[u8])) -> Vec<String> {
    let mut rng = ChaCha8Rng::seed_from_u64(stream);
    let mut panics = Vec::new();
    for case in 0..cases() {
        let mut mutant = seed.to_vec();
        for _ in 0..rng.random_range(1..4) {
            let at = rng.random_range(0..mutant.len().max(1));
            match rng.random_range(0..4) {
                0 => mutant[at] ^= 1 << rng.random_range(0..8),
                1 => mutant.truncate(at),
                2 => mutant[at] = 0xff,
                _ => {
                    let extreme = [u64::MAX, 1 << 62, seed.len() as u64, 0][rng.random_range(0..4)];
                    let end = (at + 8).min(mutant.len());
                    mutant[at..end].copy_from_slice(&extreme.to_le_bytes()[..end - at]);
                }
            }
            if mutant.is_empty() {
                mutant.push(0);
            }
        }
        if rng.random_bool(0.5) && mutant.len() > 8 {
            let content = mutant.len() - 8;
            let digest = twox_hash::XxHash3_64::oneshot(&mutant[..content]);
            mutant[content..].copy_from_slice(&digest.to_le_bytes());
        }
        if catch_unwind(AssertUnwindSafe(|| read(&mutant))).is_err() {
            panics.push(format!("{name} case {case}"));
        }
    }
    panics
}

/// The unmutated config, written for `windload plan` (which keeps its path in plan.json),
/// with envelope windows of 10 s instead of 0.5 s: 20 times fewer cells make a layout and
/// partials of a few MB, so that writing each mutant stays cheap.
fn config_path_for_plan(dir: &Path, config: &str) -> std::path::PathBuf {
    let path = dir.join("planned.toml");
    assert!(config.contains("envelope_window_s = 0.5"), "the default config's envelope window changed");
    std::fs::write(&path, config.replace("envelope_window_s = 0.5", "envelope_window_s = 10.0")).unwrap();
    path
}
