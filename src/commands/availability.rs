//! `windload availability CONFIG --db DIR --out DIR`: every measured profile selected from
//! the wind_db through the vehicle, and per month (or site) the fraction within the
//! allowables with its Clopper–Pearson interval (see [`crate::availability`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;

use super::progress::Progress;
use super::{MemoryArgs, Status, Threads, accepted, outln};
use crate::availability::{self, Availability, GroupBy, Outcome, Selection};
use crate::batch::job::{Job, NoCheckpoint};
use crate::config::{ConfigSource, Setup};
use crate::error::{Error, Result};
use crate::io::outdir::{Lock, Writers, holds_results, refuse_a_file, remove_temporaries};
use crate::wind::{Date, DbFilter};

/// The arguments of `windload availability`.
#[derive(Args)]
pub struct AvailabilityArgs {
    /// The config (TOML) with [vehicle.allowables].
    config: PathBuf,
    /// The wind_db directory whose profiles are judged.
    #[arg(long)]
    db: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// What a row is: `month` (of the index's month or date) or `site`.
    #[arg(long, default_value = "month")]
    by: String,
    /// Only the profiles of this site (the index's `site`, exactly).
    #[arg(long)]
    site: Option<String>,
    /// Only the profiles of these months, 1-12, e.g. 12,1,2.
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u8).range(1..=12))]
    months: Option<Vec<u8>>,
    /// Only the profiles of these nominal hours (UTC), e.g. 00,12.
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u8).range(0..=23))]
    hours: Option<Vec<u8>>,
    /// Only the profiles from this day on (YYYY-MM-DD).
    #[arg(long, value_parser = |t: &str| Date::parse("--from", t))]
    from: Option<Date>,
    /// Only the profiles up to this day (YYYY-MM-DD).
    #[arg(long, value_parser = |t: &str| Date::parse("--to", t))]
    to: Option<Date>,
    /// Worker threads (default: all cores); the outputs do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    memory: MemoryArgs,
    /// Replace the files of an existing output directory.
    #[arg(long)]
    force: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Run even when the accuracy check finds the propagator beyond validate.tolerance
    /// (recorded in the outputs' provenance).
    #[arg(long)]
    allow_inaccurate: bool,
}

/// What `windload availability` runs, checked.
struct AvailabilityRun {
    config: PathBuf,
    selection: Selection,
    out: PathBuf,
    threads: Threads,
    memory: crate::resources::MemoryLimit,
    force: bool,
    json: bool,
    allow_inaccurate: bool,
}

impl AvailabilityArgs {
    /// Checked once: the grouping, the date range, the pool and the memory limit.
    fn resolve(self) -> Result<AvailabilityRun> {
        if let (Some(f), Some(t)) = (self.from, self.to)
            && f > t
        {
            return Err(Error::Input(format!("--from {f} is after --to {t}; give --from ≤ --to")));
        }
        let filter = DbFilter { site: self.site, months: self.months, from: self.from, to: self.to, hours: self.hours };
        Ok(AvailabilityRun {
            config: self.config,
            selection: Selection { db: self.db, filter, by: GroupBy::parse(&self.by)? },
            out: self.out,
            threads: Threads::resolve(self.threads)?,
            memory: self.memory.resolve()?,
            force: self.force,
            json: self.json,
            allow_inaccurate: self.allow_inaccurate,
        })
    }
}

/// Run `windload availability`: failed (exit 1) when more profiles failed to run than
/// `run.max_failure_fraction` allows, as `windload run` is.
pub fn run(args: AvailabilityArgs) -> Result<Status> {
    let run = args.resolve()?;
    let start = Instant::now();
    refuse_a_file(&run.out)?;
    if run.out.exists() && !run.force && holds_results(&run.out)? {
        return Err(Error::Input(format!(
            "output directory {} exists: choose another --out or pass --force to replace its files",
            run.out.display()
        )));
    }
    let setup = Setup::load(ConfigSource::File(run.config))?.with_memory_limit(run.memory);
    let (setup, entries) = availability::prepare(setup, &run.selection)?;
    let pool = run.threads.pool()?;
    let engine = availability::engine(&setup)?;
    // One line, not one per profile: soundings of an archive stop at about the same height,
    // so a coverage policy extends most of them alike.
    let extensions = engine.extensions();
    if let Some((first, _)) = extensions.first() {
        let more = match extensions.len() - 1 {
            0 => String::new(),
            n => format!("; and {n} more of the {} profiles", engine.blocks.winds),
        };
        eprintln!("warning: {first}{more}");
    }
    let accuracy = match accepted(&setup, engine.check_accuracy(&pool, run.allow_inaccurate)?) {
        Ok(accuracy) => accuracy,
        Err(refused) => return Ok(refused),
    };
    let lock = Lock::take(&run.out)?;
    remove_temporaries(&run.out, Writers::Any);
    let progress = Progress::new(engine.blocks.winds, Path::new(""));
    let result = Job::whole(&engine).run(&pool, &NoCheckpoint, &progress)?.finish();
    let found = availability::judge(&engine, &result, &entries, run.selection.by)?;
    availability::write_outputs(&run.out, &engine, &accuracy, &found, &run.selection)?;
    lock.release(&run.out);
    let wall_s = start.elapsed().as_secs_f64();
    if run.json {
        let doc = serde_json::json!({
            "config": setup.source.display(),
            "wind_db": run.selection.db.display().to_string(),
            "selection": run.selection.filter.describe(),
            "by": run.selection.by.name(),
            "confidence": found.confidence,
            "profiles": found.profiles.len(),
            "wall_s": wall_s,
            "accuracy_check": accuracy,
            "groups": found.groups,
        });
        outln!("{}", serde_json::to_string_pretty(&doc).expect("summary serialises"));
    } else {
        print_summary(&setup, &run.selection, &found, wall_s, &run.out);
        outln!("{}", accuracy.summary());
    }
    let all = found.groups.last().expect("the row over all");
    let fraction = all.failed_n as f64 / found.profiles.len() as f64;
    if fraction > engine.settings.max_failure_fraction {
        let (id, why) = found
            .profiles
            .iter()
            .find_map(|v| match &v.outcome {
                Outcome::Failed(why) => Some((v.entry.id.as_str(), why.as_str())),
                _ => None,
            })
            .expect("a failed profile");
        return Ok(Status::Failed(format!(
            "{} of {} profiles failed, above run.max_failure_fraction = {}; the first, id `{id}`: {why}",
            all.failed_n,
            found.profiles.len(),
            engine.settings.max_failure_fraction
        )));
    }
    Ok(Status::Passed)
}

/// The per-group table.
fn print_summary(setup: &Setup, selection: &Selection, found: &Availability, wall_s: f64, out: &Path) {
    let conf = (found.confidence * 1e6).round() / 1e4;
    let selected = match selection.filter.describe() {
        d if d.is_empty() => String::new(),
        d => format!(" with {d}"),
    };
    outln!(
        "windload availability: {} profiles of wind_db {}{selected} through {}, {:.2} s; outputs in {}",
        found.profiles.len(),
        selection.db.display(),
        setup.source.display(),
        wall_s,
        out.display()
    );
    outln!(
        "{:<12} {:>9} {:>7} {:>7} {:>9} {:>25}",
        selection.by.name(),
        "profiles",
        "within",
        "failed",
        "fraction",
        format!("{conf}% interval")
    );
    for r in &found.groups {
        outln!(
            "{:<12} {:>9} {:>7} {:>7} {:>9.4} {:>25}",
            r.group,
            r.profiles_n,
            r.within_n,
            r.failed_n,
            r.fraction_within,
            format!("[{:.4}, {:.4}]", r.fraction_within_lower, r.fraction_within_upper)
        );
    }
}
