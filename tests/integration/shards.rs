//! Scale-out: shards merged equal a single-process run, a killed run resumes to the same
//! outputs, bad partials are refused, and (where Slurm is available) a real job array.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{edited_default_config, read_parquet, s, windload, with_copied_tables};

const FILES: [&str; 3] = ["peaks.parquet", "design_loads.parquet", "envelopes.parquet"];
const WINDS: &str = "3000";

/// The default config with blocks of 256 winds (12 blocks for 3000 winds).
fn config(dir: &Path) -> PathBuf {
    edited_default_config(dir, "small_blocks.toml", &[("block_size = 1024", "block_size = 256")])
}

fn ok(args: &[&str]) {
    let out = windload(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}


fn assert_same_outputs(a: &Path, b: &Path) {
    for f in FILES {
        assert!(std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(), "{f} differs: {} vs {}", a.display(), b.display());
    }
}

/// Plan `shards` shards, run each, merge; the plan directory.
fn sharded(dir: &Path, config: &Path, shards: usize) -> PathBuf {
    let plan = dir.join(format!("plan{shards}"));
    ok(&["plan", s(config), "--shards", &shards.to_string(), "--out", s(&plan), "--winds", WINDS]);
    for k in 0..shards {
        ok(&["run", "--plan", s(&plan), "--shard", &k.to_string(), "--threads", "1"]);
    }
    ok(&["merge", s(&plan)]);
    plan
}

#[test]
fn one_three_and_eight_shards_merge_to_the_single_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let single = dir.path().join("single");
    ok(&["run", s(&config), "--out", s(&single), "--winds", WINDS]);
    for shards in [1, 3, 8] {
        let plan = sharded(dir.path(), &config, shards);
        assert_same_outputs(&plan.join("out"), &single);
    }
}

#[test]
fn a_killed_run_resumes_to_the_same_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let whole = dir.path().join("whole");
    ok(&["run", s(&config), "--out", s(&whole), "--winds", "6000"]);
    let out = dir.path().join("killed");
    let args = ["run", s(&config), "--out", s(&out), "--winds", "6000", "--checkpoint-s", "0"];
    let mut child = Command::new(env!("CARGO_BIN_EXE_windload")).args(args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    // Kill it once a checkpoint exists, mid-run.
    let checkpoint = out.join(".windload-run.part");
    let start = Instant::now();
    while !checkpoint.exists() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(checkpoint.exists(), "no checkpoint was written before the kill");
    assert!(!out.join(FILES[0]).exists(), "the run finished before it was killed: kill earlier");
    let resumed = windload(&args);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert!(stderr.contains("resuming from"), "the restart did not resume: {stderr}");
    assert!(!checkpoint.exists(), "the checkpoint is removed when the run completes");
    assert_same_outputs(&out, &whole);
}

/// With only the median asked for, 3,000 winds put every percentile in the brackets and no
/// cell keeps an exact tail: a run that saves a checkpoint after every block, and shards,
/// save such cells and give the outputs of a run that saves none.
#[test]
fn cells_without_exact_tails_are_checkpointed_and_merged() {
    let dir = tempfile::tempdir().unwrap();
    let config = edited_default_config(
        dir.path(),
        "median_only.toml",
        &[("block_size = 1024", "block_size = 256"), ("percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865]", "percentiles = [0.5]")],
    );
    let single = dir.path().join("single");
    ok(&["run", s(&config), "--out", s(&single), "--winds", WINDS]);
    let saved = dir.path().join("saved");
    ok(&["run", s(&config), "--out", s(&saved), "--winds", WINDS, "--checkpoint-s", "0"]);
    assert_same_outputs(&saved, &single);
    let plan = sharded(dir.path(), &config, 3);
    assert_same_outputs(&plan.join("out"), &single);
}

#[test]
fn corrupted_truncated_and_foreign_partials_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let plan = sharded(dir.path(), &config, 3);
    let part = plan.join("partials/shard-1.part");
    let good = std::fs::read(&part).unwrap();
    let merge_refused = |fragments: &[&str]| {
        let out = windload(&["merge", s(&plan), "--force"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        for f in fragments {
            assert!(stderr.contains(f), "`{f}` missing from: {stderr}");
        }
    };
    std::fs::write(&part, &good[..good.len() / 2]).unwrap();
    merge_refused(&[s(&part), "truncated or corrupted"]);
    let mut flipped = good.clone();
    flipped[good.len() / 3] ^= 0x40;
    std::fs::write(&part, &flipped).unwrap();
    merge_refused(&[s(&part), "truncated or corrupted"]);
    // A shard of a plan with another seed.
    let other = dir.path().join("other");
    ok(&["plan", s(&config), "--shards", "3", "--out", s(&other), "--winds", WINDS, "--seed", "5"]);
    ok(&["run", "--plan", s(&other), "--shard", "1"]);
    std::fs::copy(other.join("partials/shard-1.part"), &part).unwrap();
    merge_refused(&[s(&part), "another run", "seed"]);
    std::fs::remove_file(&part).unwrap();
    merge_refused(&["shards [1]", "have not finished"]);
    std::fs::write(&part, &good).unwrap();
    ok(&["merge", s(&plan), "--force"]);
}

/// The plan's job array and merge job through a real Slurm: runs where `sbatch` works
/// (`.ci/run` starts a local cluster with scripts/local-slurm.sh).
#[test]
fn slurm_job_array_and_merge_match_the_single_run() {
    let available = Command::new("sbatch").arg("--version").output().is_ok_and(|o| o.status.success())
        && Command::new("sinfo").arg("-h").output().is_ok_and(|o| o.status.success() && !o.stdout.is_empty());
    if !available {
        // CI starts a local cluster first (.ci/run), so there the test must run.
        assert!(std::env::var_os("CI").is_none(), "CI=true but no working sbatch/sinfo: .ci/run should have started Slurm");
        eprintln!("skipping the Slurm test: no working sbatch/sinfo (start one with scripts/local-slurm.sh start)");
        return;
    }
    let start = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let single = dir.path().join("single");
    ok(&["run", s(&config), "--out", s(&single), "--winds", WINDS]);
    let plan = dir.path().join("plan");
    ok(&["plan", s(&config), "--shards", "3", "--out", s(&plan), "--winds", WINDS]);
    let submit = Command::new(plan.join("submit.sh")).output().unwrap();
    assert!(submit.status.success(), "{}", String::from_utf8_lossy(&submit.stderr));
    let ids = String::from_utf8(submit.stdout).unwrap();
    let merge_id = ids.split_whitespace().last().unwrap().to_string();
    while Command::new("squeue").args(["-h", "-j", &merge_id]).output().is_ok_and(|o| !o.stdout.is_empty()) {
        assert!(start.elapsed() < Duration::from_secs(300), "the merge job did not finish in 5 minutes");
        std::thread::sleep(Duration::from_millis(500));
    }
    let log = std::fs::read_to_string(plan.join("logs/merge.log")).unwrap_or_default();
    assert!(plan.join("out").join(FILES[0]).exists(), "the merge job wrote no outputs; its log:\n{log}");
    assert_same_outputs(&plan.join("out"), &single);
    eprintln!("Slurm job array and merge: {:.1} s", start.elapsed().as_secs_f64());
}

/// A plan.json edited so that a shard's blocks run past the ensemble (a busy loop once) is
/// refused by the shard and by the merge, naming the plan, and nothing is written.
#[test]
fn an_edited_plan_whose_shards_run_past_the_ensemble_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let plan = dir.path().join("plan");
    ok(&["plan", s(&config), "--shards", "2", "--out", s(&plan), "--winds", WINDS]);
    let path = plan.join("plan.json");
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    doc["shards"][1]["end"] = serde_json::json!(1_000_000_000u64);
    std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    let before: Vec<_> = std::fs::read_dir(&plan).unwrap().map(|e| e.unwrap().file_name()).collect();
    for args in [vec!["run", "--plan", s(&plan), "--shard", "1"], vec!["merge", s(&plan)]] {
        let out = windload(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("plan.json") && stderr.contains("cut into 2 shards: plan again"), "{stderr}");
        let after: Vec<_> = std::fs::read_dir(&plan).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(before, after, "{args:?} wrote into the plan directory");
    }
}

/// A merge whose writing fails (here a directory stands where `design_loads.parquet` must
/// go) keeps every shard's partial and its lock file; once the cause is gone, the plain
/// merge command finishes it without `--force`, and a dead writer's temporary file goes.
#[test]
fn a_merge_whose_writing_failed_is_finished_by_the_same_command() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let single = dir.path().join("single");
    ok(&["run", s(&config), "--out", s(&single), "--winds", WINDS]);
    let plan = dir.path().join("plan");
    ok(&["plan", s(&config), "--shards", "2", "--out", s(&plan), "--winds", WINDS]);
    for k in ["0", "1"] {
        ok(&["run", "--plan", s(&plan), "--shard", k]);
    }
    let out = plan.join("out");
    let blocker = out.join("design_loads.parquet");
    std::fs::create_dir_all(blocker.join("in-the-way")).unwrap();
    let failed = windload(&["merge", s(&plan), "--force"]);
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert_eq!(failed.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot write") && stderr.contains("design_loads.parquet"), "{stderr}");
    for k in [0, 1] {
        assert!(plan.join(format!("partials/shard-{k}.part")).exists(), "shard {k}'s partial was removed");
    }
    assert!(out.join(".windload-run.lock").exists(), "the failed merge's lock file marks it unfinished");
    std::fs::remove_dir_all(&blocker).unwrap();
    let stale = out.join(".envelopes.parquet.tmp-4194305");
    std::fs::write(&stale, "a dead merge's").unwrap();
    ok(&["merge", s(&plan)]);
    assert_same_outputs(&out, &single);
    assert!(!stale.exists() && !out.join(".windload-run.lock").exists());
    // Finished, the directory is a result again: only --force replaces it.
    let again = windload(&["merge", s(&plan)]);
    assert_eq!(again.status.code(), Some(2), "{}", String::from_utf8_lossy(&again.stderr));
}

/// A run whose writing fails keeps its checkpoint and lock file; once the cause is gone,
/// the run command (without `--force`) goes on from the checkpoint to the same outputs.
#[test]
fn a_run_whose_writing_failed_resumes_from_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let whole = dir.path().join("whole");
    ok(&["run", s(&config), "--out", s(&whole), "--winds", WINDS]);
    let out = dir.path().join("failed");
    let blocker = out.join("peaks.parquet");
    std::fs::create_dir_all(blocker.join("in-the-way")).unwrap();
    let args = ["run", s(&config), "--out", s(&out), "--winds", WINDS, "--checkpoint-s", "0"];
    let failed = windload(&[&args[..], &["--force"]].concat());
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert_eq!(failed.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot write") && stderr.contains("peaks.parquet"), "{stderr}");
    assert!(out.join(".windload-run.part").exists(), "the checkpoint was removed");
    std::fs::remove_dir_all(&blocker).unwrap();
    let resumed = windload(&args);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert!(stderr.contains("resuming from"), "{stderr}");
    assert!(!out.join(".windload-run.part").exists() && !out.join(".windload-run.lock").exists());
    assert_same_outputs(&out, &whole);
}

/// A config's hash covers its text, not the tables it names: a plan whose vehicle table
/// changed since (same config text) is refused by its shards and its merge, naming the
/// table, and the outputs record the tables' hash.
#[test]
fn a_plan_whose_vehicle_table_changed_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let stations = with_copied_tables(dir.path(), &config);
    let plan = dir.path().join("plan");
    ok(&["plan", s(&config), "--shards", "2", "--out", s(&plan), "--winds", WINDS]);
    ok(&["run", "--plan", s(&plan), "--shard", "0", "--threads", "1"]);
    let original = std::fs::read_to_string(&stations).unwrap();
    std::fs::write(&stations, format!("{original}\n")).unwrap();
    for args in [vec!["run", "--plan", s(&plan), "--shard", "1"], vec!["merge", s(&plan)]] {
        let out = windload(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("a vehicle table of") && stderr.contains("stations.csv") && stderr.contains("plan again"), "{stderr}");
    }
    std::fs::write(&stations, original).unwrap();
    ok(&["run", "--plan", s(&plan), "--shard", "1", "--threads", "1"]);
    ok(&["merge", s(&plan)]);
    let (schema, _) = read_parquet(&plan.join("out/peaks.parquet"));
    let tables_sha256 = &schema.metadata()["windload.tables_sha256"];
    assert!(tables_sha256.len() == 64 && tables_sha256.bytes().all(|b| b.is_ascii_hexdigit()), "{tables_sha256}");
}
