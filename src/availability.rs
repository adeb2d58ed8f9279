//! Launch availability: of the measured profiles a wind_db holds for a month (or a site),
//! the fraction the vehicle flies within its allowables, with its Clopper–Pearson
//! interval.
//!
//! The profiles [`DbFilter`] selects are run through the vehicle as they were measured (no
//! scale, no turbulence) as one ensemble of the batch engine, one wind per profile in index
//! order; each wind's margins are [`Allowables::margin`]'s, as in `peaks.parquet`. A
//! profile is *within* when every margin is at least zero (moment allowables and limits
//! alike); a profile the engine could not run (one that does not reach the altitudes flown
//! under the config's coverage policy) is counted apart, as failed, and judged neither way.
//! Each group's fraction within is a binomial proportion of its judged profiles, so its
//! interval is [`clopper_pearson`]'s at the run's confidence: with the 30 or so soundings a
//! month a station gives per decade, the interval is what says whether two months differ.
//!
//! The config's `[winds]` section gives the altitude grid, coverage policy and speed limit
//! the profiles are read under; its sources are not used.

use std::path::{Path, PathBuf};

use crate::accuracy::AccuracyCheck;
use crate::allowables::Allowables;
use crate::batch::run::{Engine, RunResult};
use crate::config::Setup;
use crate::error::{Error, Result};
use crate::io::{Column, Provenance, write_atomic, write_parquet};
use crate::plot::{Chart, Interval, escape};
use crate::reduce::clopper_pearson;
use crate::schema::{STATUS_FAILED, column};
use crate::wind::{DbEntry, DbFilter, Dist, Ensemble, MeasuredConfig, SourceConfig, WindDb, WindsConfig};

/// One row per group (month or site), then one over every profile selected.
pub const AVAILABILITY_FILE: &str = "availability.parquet";
/// One row per profile: its group keys, verdict and smallest margin.
pub const PROFILES_FILE: &str = "availability_profiles.parquet";
/// The fraction within per month with its interval bars.
pub const PLOT_FILE: &str = "availability.svg";

/// Short names of the months, January first.
pub const MONTH_NAMES: [&str; 12] = ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"];

/// What the profiles are grouped by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroupBy {
    /// The month of the measurement (the index's `month`, else that of its `date`).
    Month,
    /// The index's `site`.
    Site,
}

impl GroupBy {
    /// `--by NAME`: `month` or `site`.
    pub fn parse(name: &str) -> Result<GroupBy> {
        match name {
            "month" => Ok(GroupBy::Month),
            "site" => Ok(GroupBy::Site),
            other => Err(Error::Input(format!("--by {other}: group the profiles by `month` or `site`"))),
        }
    }

    /// `month` or `site`.
    pub fn name(self) -> &'static str {
        match self {
            GroupBy::Month => "month",
            GroupBy::Site => "site",
        }
    }
}

/// What `windload availability` judges: which profiles of which database, grouped how.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The wind_db directory.
    pub db: PathBuf,
    /// Which of its profiles.
    pub filter: DbFilter,
    /// What the rows are.
    pub by: GroupBy,
}

/// The key of a row of `availability.parquet`.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum GroupKey {
    /// A month, 1-12.
    Month(u8),
    /// A site (possibly empty: profiles whose index row names none).
    Site(String),
    /// Every profile selected.
    All,
}

impl GroupKey {
    /// The row's name in the summary and the plot: `Jan`, the site, or `all`.
    pub fn label(&self) -> String {
        match self {
            GroupKey::Month(m) => MONTH_NAMES[*m as usize - 1].to_string(),
            GroupKey::Site(s) if s.is_empty() => "(no site)".to_string(),
            GroupKey::Site(s) => s.clone(),
            GroupKey::All => "all".to_string(),
        }
    }
}

/// How one profile came out.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Run: its smallest margin over the outputs with an allowable, and that output.
    Judged {
        /// The smallest margin (`+∞` when every peak is zero).
        min_margin: f64,
        /// The output it is of (`None` only without any margin).
        limiting: Option<usize>,
    },
    /// The engine could not run it, for the reason given.
    Failed(String),
}

impl Outcome {
    /// Whether it was run and every margin is at least zero.
    pub fn within(&self) -> bool {
        matches!(self, Outcome::Judged { min_margin, .. } if *min_margin >= 0.0)
    }
}

/// One profile's verdict, with the index row it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileVerdict {
    /// Its row of the index.
    pub entry: DbEntry,
    /// How it came out.
    pub outcome: Outcome,
}

/// One group's availability.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GroupRow {
    /// Which profiles.
    #[serde(skip)]
    pub key: GroupKey,
    /// Its name: the month's, the site, or `all`.
    pub group: String,
    /// The month, for a month's row.
    pub month: Option<u8>,
    /// The site, for a site's row.
    pub site: Option<String>,
    /// Profiles run and judged (the failed ones are not).
    pub profiles_n: u64,
    /// Of them, those within every allowable.
    pub within_n: u64,
    /// Profiles the engine could not run.
    pub failed_n: u64,
    /// `within_n / profiles_n` (NaN without a judged profile).
    pub fraction_within: f64,
    /// Lower end of its two-sided Clopper–Pearson interval.
    pub fraction_within_lower: f64,
    /// Upper end.
    pub fraction_within_upper: f64,
}

/// The availability of a selection.
#[derive(Debug, Clone)]
pub struct Availability {
    /// Per profile, in index order.
    pub profiles: Vec<ProfileVerdict>,
    /// Per group in order (months 1-12, sites by name), then the row over all.
    pub groups: Vec<GroupRow>,
    /// Confidence of the intervals (the config's `run.confidence`).
    pub confidence: f64,
}

/// The setup that runs `selection`'s profiles, one wind each, with the profiles' index
/// rows in wind order. Refused: a config without allowables (there is nothing to judge
/// against), a selection that keeps no profile, and by month a profile without a month.
pub fn prepare(mut setup: Setup, selection: &Selection) -> Result<(Setup, Vec<DbEntry>)> {
    let config = setup.source.display();
    if setup.allowables.is_none() {
        return Err(Error::Input(format!(
            "{config} has no [vehicle.allowables]: availability is the fraction of profiles within them, so add \
             moment_rows, moment_table or limits to [vehicle.allowables] (see docs/configuration.md)"
        )));
    }
    let db = WindDb::open(&selection.db).map_err(|e| match e {
        Error::Input(msg) => Error::Input(format!("--db: {msg}")),
        Error::Unreadable { message, source } => Error::Unreadable { message: format!("--db: {message}"), source },
        other => other,
    })?;
    let entries: Vec<DbEntry> =
        db.select(&selection.filter).into_iter().map(|id| db.entry(id).cloned()).collect::<Result<_>>()?;
    if entries.is_empty() {
        let what = match selection.filter.describe() {
            d if d.is_empty() => "any profile".to_string(),
            d => format!("a profile with {d}"),
        };
        return Err(Error::Input(format!(
            "--db {}: the wind_db has {} profiles but not {what}; widen the selection (--site, --months, --hours, \
             --from, --to) or import more soundings",
            selection.db.display(),
            db.len()
        )));
    }
    if selection.by == GroupBy::Month {
        let undated: Vec<&str> = entries.iter().filter(|e| e.month_of().is_none()).map(|e| e.id.as_str()).collect();
        if let Some(first) = undated.first() {
            return Err(Error::Input(format!(
                "--db {}: {} selected profiles have no month (the first, id `{first}`): fill their `month` or \
                 `date` in {}, leave them out with --months, or group --by site",
                selection.db.display(),
                undated.len(),
                selection.db.join(crate::wind::INDEX_FILE).display()
            )));
        }
    }
    let winds = measured_winds(setup.raw.winds.as_ref(), &selection.db, &entries);
    let ensemble = Ensemble::validate(&winds, Path::new(""), None, setup.model.flight_azimuth_deg)
        .map_err(|e| Error::Input(format!("{config} with --db {}: {e}", selection.db.display())))?;
    setup.raw.winds = Some(winds);
    setup.ensemble = Some(ensemble);
    // The verdicts need the peaks alone: no envelope is counted.
    setup.run.envelope_outputs.clear();
    Ok((setup, entries))
}

/// The `[winds]` of an availability run: the config's grid, coverage and speed limit (or
/// their defaults), and one `measured` source of `entries`' ids as measured.
fn measured_winds(config: Option<&WindsConfig>, db: &Path, entries: &[DbEntry]) -> WindsConfig {
    let source = SourceConfig::Measured(MeasuredConfig {
        count: None,
        weight: None,
        wind_db: db.to_path_buf(),
        ids: Some(entries.iter().map(|e| e.id.clone()).collect()),
        site: None,
        months: None,
        hours: None,
        from: None,
        to: None,
        scale: Dist::fixed(1.0),
        turbulence: None,
    });
    match config {
        Some(w) => WindsConfig { sources: vec![source], ..w.clone() },
        // No random draw: the seed is never used.
        None => WindsConfig::with_defaults(0, vec![source]),
    }
}

/// The engine of a [`prepare`]d setup: counting no envelope, it keeps its (no) values
/// exactly, so it runs no pilot.
pub fn engine(setup: &Setup) -> Result<Engine<'_>> {
    let mut engine = Engine::new(setup, None, None)?;
    engine.pilot_winds = u64::MAX;
    Ok(engine)
}

/// The verdict of every profile of a finished run, `entries` in wind order.
pub fn judge(engine: &Engine, result: &RunResult, entries: &[DbEntry], by: GroupBy) -> Result<Availability> {
    let allowables: &Allowables = engine.setup.allowables.as_ref().expect("prepare refuses a config without allowables");
    let (p, grid) = (engine.setup.model.p(), &engine.setup.grid);
    let mut profiles = Vec::with_capacity(entries.len());
    for outcome in &result.outcomes {
        let first = engine.blocks.range(outcome.block).start;
        let mut failures = outcome.failures.iter().peekable();
        for (w, peaks) in outcome.peaks.wind_major(p)?.chunks_exact(p).enumerate() {
            let index = first + w as u64;
            let outcome = match failures.next_if(|f| f.0 == index) {
                Some((_, reason)) => Outcome::Failed(reason.clone()),
                None => {
                    let (mut min_margin, mut limiting) = (f64::INFINITY, None);
                    for (j, peak) in peaks.iter().enumerate() {
                        if let Some(m) = allowables.margin(j, peak, grid)
                            && (limiting.is_none() || m < min_margin)
                        {
                            (min_margin, limiting) = (m, Some(j));
                        }
                    }
                    Outcome::Judged { min_margin, limiting }
                }
            };
            profiles.push(ProfileVerdict { entry: entries[index as usize].clone(), outcome });
        }
    }
    let confidence = engine.settings.confidence;
    Ok(Availability { groups: groups(&profiles, by, confidence), profiles, confidence })
}

/// The rows of `profiles` grouped `by`, in key order, then the row over all.
pub fn groups(profiles: &[ProfileVerdict], by: GroupBy, confidence: f64) -> Vec<GroupRow> {
    let key = |v: &ProfileVerdict| match by {
        GroupBy::Month => GroupKey::Month(v.entry.month_of().expect("prepare refuses a profile without a month")),
        GroupBy::Site => GroupKey::Site(v.entry.site.clone()),
    };
    let mut keys: Vec<GroupKey> = profiles.iter().map(key).collect();
    keys.sort();
    keys.dedup();
    keys.push(GroupKey::All);
    keys.into_iter()
        .map(|k| {
            let members: Vec<&ProfileVerdict> =
                profiles.iter().filter(|v| k == GroupKey::All || key(v) == k).collect();
            row(k, &members, confidence)
        })
        .collect()
}

/// One group's row from its profiles.
fn row(key: GroupKey, members: &[&ProfileVerdict], confidence: f64) -> GroupRow {
    let failed_n = members.iter().filter(|v| matches!(v.outcome, Outcome::Failed(_))).count() as u64;
    let profiles_n = members.len() as u64 - failed_n;
    let within_n = members.iter().filter(|v| v.outcome.within()).count() as u64;
    let (lower, upper) = clopper_pearson(within_n, profiles_n, confidence);
    GroupRow {
        group: key.label(),
        month: if let GroupKey::Month(m) = key { Some(m) } else { None },
        site: if let GroupKey::Site(s) = &key { Some(s.clone()) } else { None },
        key,
        profiles_n,
        within_n,
        failed_n,
        fraction_within: if profiles_n == 0 { f64::NAN } else { within_n as f64 / profiles_n as f64 },
        fraction_within_lower: lower,
        fraction_within_upper: upper,
    }
}

/// Unit of the fractions of `availability.parquet`.
pub const FRACTION_OF_PROFILES: &str = "fraction of profiles_n";

/// `availability.parquet`: the group's key (`month` or `site`; null on the row over all,
/// whose `group` is `all`), its counts, the fraction within and its interval.
pub fn write_groups(path: &Path, availability: &Availability, by: GroupBy, prov: &Provenance) -> Result<()> {
    let rows = &availability.groups;
    let f = |g: &dyn Fn(&GroupRow) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let u = |g: &dyn Fn(&GroupRow) -> u64| rows.iter().map(g).collect::<Vec<u64>>();
    let mut columns = vec![Column::utf8_from("group", rows.iter().map(|r| r.group.as_str()))];
    columns.push(match by {
        GroupBy::Month => Column::u64_opt("month", "", rows.iter().map(|r| r.month.map(u64::from)).collect()),
        GroupBy::Site => Column::utf8_opt_from("site", rows.iter().map(|r| r.site.as_deref())),
    });
    columns.extend([
        Column::u64("profiles_n", "", u(&|r| r.profiles_n)),
        Column::u64("within_n", "", u(&|r| r.within_n)),
        Column::u64("failed_n", "", u(&|r| r.failed_n)),
        Column::f64("fraction_within", FRACTION_OF_PROFILES, f(&|r| r.fraction_within)),
        Column::f64("fraction_within_lower", FRACTION_OF_PROFILES, f(&|r| r.fraction_within_lower)),
        Column::f64("fraction_within_upper", FRACTION_OF_PROFILES, f(&|r| r.fraction_within_upper)),
        Column::f64("confidence", "1", vec![availability.confidence; rows.len()]),
    ]);
    write_parquet(path, columns, prov)
}

/// Verdict of a profile within every allowable (`availability_profiles.parquet`).
pub const WITHIN: &str = "within";
/// Verdict of a profile with a negative margin.
pub const EXCEEDS: &str = "exceeds";

/// `availability_profiles.parquet`: per profile its index row's keys, its verdict
/// ([`WITHIN`], [`EXCEEDS`] or [`STATUS_FAILED`]) and why it failed, and its smallest
/// margin with the output it is of.
pub fn write_profiles(path: &Path, engine: &Engine, availability: &Availability, prov: &Provenance) -> Result<()> {
    let outputs = &engine.setup.model.outputs;
    let v = &availability.profiles;
    let judged = |r: &ProfileVerdict| match r.outcome {
        Outcome::Judged { min_margin, limiting } => Some((min_margin, limiting)),
        Outcome::Failed(_) => None,
    };
    let limiting = |r: &ProfileVerdict| judged(r).and_then(|(_, j)| j).map(|j| &outputs[j]);
    let columns = vec![
        Column::utf8_from("profile", v.iter().map(|r| r.entry.id.as_str())),
        Column::utf8_from("site", v.iter().map(|r| r.entry.site.as_str())),
        Column::utf8_from("date", v.iter().map(|r| r.entry.date.as_str())),
        Column::u64_opt("month", "", v.iter().map(|r| r.entry.month_of().map(u64::from)).collect()),
        Column::u64_opt("hour", "h UTC", v.iter().map(|r| r.entry.hour.map(u64::from)).collect()),
        Column::utf8_from(
            "verdict",
            v.iter().map(|r| match r.outcome {
                Outcome::Failed(_) => STATUS_FAILED,
                _ if r.outcome.within() => WITHIN,
                _ => EXCEEDS,
            }),
        ),
        Column::utf8_opt_from(
            column::FAILURE,
            v.iter().map(|r| if let Outcome::Failed(why) = &r.outcome { Some(why.as_str()) } else { None }),
        ),
        Column::f64_opt(column::MIN_MARGIN, crate::schema::MARGIN_UNIT, v.iter().map(|r| judged(r).map(|j| j.0)).collect()),
        Column::utf8_opt_from("limiting_quantity", v.iter().map(|r| limiting(r).map(|o| o.quantity.as_str()))),
        Column::f64_opt("limiting_station_m", "m", v.iter().map(|r| limiting(r).and_then(|o| o.station_m)).collect()),
    ];
    write_parquet(path, columns, prov)
}

/// Write `availability.parquet`, `availability_profiles.parquet` and `availability.svg`
/// into `out`, with the provenance of a run of the profiles (the config, the engine, the
/// accuracy check) and the database and selection they came from.
pub fn write_outputs(
    out: &Path,
    engine: &Engine,
    accuracy: &AccuracyCheck,
    availability: &Availability,
    selection: &Selection,
) -> Result<()> {
    let mut prov = crate::batch::outputs::provenance(engine, "availability", accuracy);
    prov.push("wind_db", selection.db.display());
    prov.push("selection", selection.filter.describe());
    prov.push("by", selection.by.name());
    write_groups(&out.join(AVAILABILITY_FILE), availability, selection.by, &prov)?;
    write_profiles(&out.join(PROFILES_FILE), engine, availability, &prov)?;
    write_atomic(&out.join(PLOT_FILE), with_provenance(chart(availability, selection.by).to_svg(), &prov).as_bytes())
}

/// The plot: per group (every month on the axis, by name, or the sites) the fraction
/// within as a point and its interval as a bar, the sample size written under it; a group
/// whose profiles all failed has no point, only its note.
pub fn chart(availability: &Availability, by: GroupBy) -> Chart {
    let rows = &availability.groups[..availability.groups.len() - 1];
    let (categories, x): (Vec<String>, Vec<f64>) = match by {
        GroupBy::Month => (
            MONTH_NAMES.iter().map(|m| m.to_string()).collect(),
            rows.iter().map(|r| f64::from(r.month.expect("a month's row")) - 1.0).collect(),
        ),
        GroupBy::Site => (rows.iter().map(|r| r.group.clone()).collect(), (0..rows.len()).map(|i| i as f64).collect()),
    };
    let conf = (availability.confidence * 1e6).round() / 1e4;
    let points = rows
        .iter()
        .zip(&x)
        .map(|(r, &x)| Interval { x, y: r.fraction_within, lo: r.fraction_within_lower, hi: r.fraction_within_upper })
        .collect();
    let mut chart = Chart::new("Launch availability: profiles within the allowables", by.name(), "fraction within")
        .size(880.0, 400.0)
        .categories(&categories)
        .intervals(&format!("fraction, {conf} % interval"), points)
        .y_include(0.0, 1.0);
    for (r, &x) in rows.iter().zip(&x) {
        chart = chart.note(x, &format!("n = {}", r.profiles_n));
    }
    chart
}

/// `svg` with the provenance of the files beside it as its `<metadata>` (one
/// `windload.key: value` line each), so that the figure, once copied elsewhere, still says
/// which run it is of.
fn with_provenance(svg: String, prov: &Provenance) -> String {
    let lines: Vec<String> = prov.entries.iter().map(|(k, v)| format!("windload.{k}: {v}")).collect();
    let metadata = format!("<metadata>{}</metadata>", escape(&lines.join("\n")));
    match svg.find("</title>") {
        Some(i) => format!("{}{metadata}{}", &svg[..i + "</title>".len()], &svg[i + "</title>".len()..]),
        None => svg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn verdict(id: &str, site: &str, month: u8, outcome: Outcome) -> ProfileVerdict {
        let entry = DbEntry { id: id.into(), site: site.into(), month: Some(month), ..DbEntry::default() };
        ProfileVerdict { entry, outcome }
    }

    fn judged(m: f64) -> Outcome {
        Outcome::Judged { min_margin: m, limiting: Some(0) }
    }

    #[test]
    fn groups_count_within_apart_from_failed() {
        let profiles = vec![
            verdict("a", "KSC", 7, judged(0.5)),
            verdict("b", "VAFB", 1, judged(-0.1)),
            verdict("c", "KSC", 1, judged(0.0)),
            verdict("d", "KSC", 1, Outcome::Failed("invalid profile".into())),
            verdict("e", "", 7, judged(f64::INFINITY)),
        ];
        let rows = groups(&profiles, GroupBy::Month, 0.9);
        let keys: Vec<&str> = rows.iter().map(|r| r.group.as_str()).collect();
        assert_eq!(keys, ["Jan", "Jul", "all"]);
        // January: c within (a margin of zero is within), b exceeds, d failed.
        assert_eq!((rows[0].profiles_n, rows[0].within_n, rows[0].failed_n), (2, 1, 1));
        assert_eq!(rows[0].fraction_within, 0.5);
        assert_eq!((rows[0].fraction_within_lower, rows[0].fraction_within_upper), clopper_pearson(1, 2, 0.9));
        assert_eq!((rows[1].profiles_n, rows[1].within_n, rows[1].month), (2, 2, Some(7)));
        assert_eq!((rows[2].profiles_n, rows[2].within_n, rows[2].failed_n, rows[2].month), (4, 3, 1, None));
        let sites = groups(&profiles, GroupBy::Site, 0.9);
        let keys: Vec<&str> = sites.iter().map(|r| r.group.as_str()).collect();
        assert_eq!(keys, ["(no site)", "KSC", "VAFB", "all"]);
        assert_eq!((sites[1].profiles_n, sites[1].within_n, sites[1].site.as_deref()), (2, 2, Some("KSC")));
        // A group of failed profiles alone: no fraction, the whole interval.
        let failed = groups(&profiles[3..4], GroupBy::Month, 0.9);
        assert!(failed[0].fraction_within.is_nan());
        assert_eq!((failed[0].fraction_within_lower, failed[0].fraction_within_upper), (0.0, 1.0));
    }

    #[test]
    fn the_plot_has_a_bar_per_month_with_profiles() {
        let profiles = vec![
            verdict("a", "KSC", 7, judged(0.5)),
            verdict("b", "KSC", 1, judged(-0.1)),
            verdict("c", "KSC", 1, judged(0.2)),
            verdict("d", "KSC", 12, Outcome::Failed("invalid profile".into())),
        ];
        let availability = Availability { groups: groups(&profiles, GroupBy::Month, 0.9), profiles, confidence: 0.9 };
        let mut prov = Provenance::new("availability", "abc", "[vehicle]\nmodel = \"rigid_body\" # <&>");
        prov.push("seed", 7);
        let svg = with_provenance(chart(&availability, GroupBy::Month).to_svg(), &prov);
        crate::plot::tests::well_formed(&svg).unwrap();
        // Every month named on the axis; bars for January and July, December's profile failed.
        for m in MONTH_NAMES {
            assert!(svg.contains(&format!(">{m}<")), "{m}");
        }
        assert_eq!(svg.matches("<g stroke=").count(), 2);
        assert!(svg.contains(">n = 2<") && svg.contains(">n = 1<") && svg.contains(">n = 0<"));
        assert!(svg.contains(">fraction, 90 % interval<"));
        assert!(svg.contains("windload.config_sha256: abc") && svg.contains("# &lt;&amp;&gt;"));
        let sites = Availability { groups: groups(&availability.profiles, GroupBy::Site, 0.9), ..availability };
        let by_site = chart(&sites, GroupBy::Site).to_svg();
        assert!(by_site.contains(">KSC<") && !by_site.contains(">Feb<"));
        assert_eq!(by_site.matches("<g stroke=").count(), 1);
    }

    #[test]
    fn group_by_names() {
        assert_eq!(GroupBy::parse("month").unwrap(), GroupBy::Month);
        assert_eq!(GroupBy::parse("site").unwrap().name(), "site");
        let e = GroupBy::parse("week").unwrap_err().to_string();
        assert!(e.contains("--by week") && e.contains("`month` or `site`"), "{e}");
    }
}
