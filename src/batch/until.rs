//! Running until converged: waves of fixed runs of growing N, until every design load's
//! one-sided confidence bound at the highest percentile lies within a relative precision
//! of its estimate.
//!
//! Each wave is a whole fixed run of its N (the config's ensemble with `winds = N`), not
//! the last wave's winds plus more: with weighted sources the ensemble's members take
//! contiguous ranges of indices whose ends move with N, and the envelope pilot is spread
//! over all N, so a wind index means another wind at another N. A wave that is a fixed run
//! makes the last wave's outputs those of `windload run --winds N` by construction, to the
//! bit but for the provenance entries that say how N was reached ([`Stopping::provenance`]). The price is the earlier waves: with N doubling, the winds run add up to less than
//! twice the final N.
//!
//! Growth: the first wave has the fewest winds whose sample maximum bounds the highest
//! percentile at the run's confidence (1,705 for P99.865 at 90 %), each next wave twice the
//! last, capped at the largest N allowed. Stopping: after a wave, every design load (each
//! output's maxima and minima) has a bound and `|bound − estimate| / |estimate| ≤
//! precision`; or the cap is reached.

use std::path::Path;

use super::job::{self, Job, NoCheckpoint, Progress};
use super::run::{Engine, RunResult};
use crate::accuracy::AccuracyCheck;
use crate::config::{RunSettings, Setup};
use crate::error::{Error, Result};
use crate::reduce::{DesignLoad, min_n_for_bound};
use crate::schema::Extreme;

/// How far to run: the relative precision asked of every design load, and the most winds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UntilPrecision {
    /// Largest `|bound − estimate| / |estimate|` accepted, in (0, 1).
    pub precision: f64,
    /// Most winds of a wave.
    pub max_winds: u64,
}

impl UntilPrecision {
    /// Checked: a precision in (0, 1), and at least one wind at most (default: the config's
    /// `run.winds`, which a config without it must be given with `--max-winds`).
    pub fn resolve(precision: f64, max_winds: Option<u64>, settings: &RunSettings) -> Result<UntilPrecision> {
        if !(precision > 0.0 && precision < 1.0) {
            return Err(Error::Input(format!(
                "--until-precision {precision}: give a relative precision between 0 and 1, e.g. 0.01 for 1 %"
            )));
        }
        let max_winds = match max_winds.or(settings.winds) {
            Some(0) => return Err(Error::Input("--max-winds 0: allow at least one wind".into())),
            Some(n) => n,
            None => {
                return Err(Error::Input(
                    "--until-precision: the config has no run.winds to cap the waves; give --max-winds".into(),
                ));
            }
        };
        Ok(UntilPrecision { precision, max_winds })
    }

    /// Winds of the first wave: the fewest whose maximum bounds the highest percentile at
    /// the run's confidence (fewer give no bound, so no wave could converge), at most the cap.
    pub fn first_wave(&self, settings: &RunSettings) -> u64 {
        let top = settings.percentiles[settings.percentiles.len() - 1];
        min_n_for_bound(top, settings.confidence).min(self.max_winds)
    }

    /// Winds of the wave after one of `winds`: twice as many, at most the cap; `None` at the cap.
    pub fn next_wave(&self, winds: u64) -> Option<u64> {
        (winds < self.max_winds).then(|| winds.saturating_mul(2).min(self.max_winds))
    }
}

/// One design load at the highest percentile, against the precision.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LoadGap {
    /// The output and extreme, as a reader names it: `bending_moment at 60 m, max`.
    pub load: String,
    /// The estimate at the highest percentile.
    pub estimate: f64,
    /// Its one-sided bound (`None`: too few winds for one).
    pub bound: Option<f64>,
    /// `|bound − estimate| / |estimate|`; `None` without a bound or for an estimate of 0
    /// with a bound elsewhere, where no relative precision can be met.
    pub relative_gap: Option<f64>,
    /// Whether the gap is within the precision.
    pub met: bool,
}

/// Every design load's gap at the highest percentile, in the order of `loads`.
pub fn gaps(loads: &[DesignLoad], precision: f64) -> Vec<LoadGap> {
    loads
        .iter()
        .map(|l| {
            let (estimate, bound, _) = l.percentiles[l.percentiles.len() - 1];
            let name = load_name(&l.quantity, l.station_m, l.extreme);
            gap(name, estimate, bound, precision)
        })
        .collect()
}

/// A load's gap from its estimate and bound.
pub fn gap(load: String, estimate: f64, bound: Option<f64>, precision: f64) -> LoadGap {
    let relative_gap = bound.map(|b| if b == estimate { 0.0 } else { (b - estimate).abs() / estimate.abs() }).filter(|g| g.is_finite());
    LoadGap { load, estimate, bound, relative_gap, met: relative_gap.is_some_and(|g| g <= precision) }
}

/// `bending_moment at 60 m, max`.
pub fn load_name(quantity: &str, station_m: Option<f64>, extreme: Extreme) -> String {
    match station_m {
        Some(x) => format!("{quantity} at {x} m, {}", extreme.name()),
        None => format!("{quantity}, {}", extreme.name()),
    }
}

/// A finished wave read back from its outputs in `dir` (the merge of a planned wave): its
/// ensemble size, master seed, and its design loads' gaps at the highest percentile of
/// `setup`. Refused when the outputs are of another config or lack that percentile.
pub fn read_wave(dir: &Path, setup: &Setup, precision: f64) -> Result<(u64, u64, Vec<LoadGap>)> {
    use crate::check::parquet::Table;
    use crate::schema::{DESIGN_LOADS_FILE, bound_name, column, percentile_name};
    let path = dir.join(DESIGN_LOADS_FILE);
    if !path.exists() {
        return Err(Error::Input(format!(
            "--after {}: no {DESIGN_LOADS_FILE}; give the output directory of the last wave's merge",
            dir.display()
        )));
    }
    let table = Table::read(&path)?;
    for (key, ours) in [("config_sha256", &setup.sha256), ("tables_sha256", &setup.tables_sha256)] {
        if table.meta(key)? != *ours {
            return Err(Error::Input(format!(
                "--after {}: its outputs are of another config than {} ({key} differs); plan the waves of one config",
                dir.display(),
                setup.source.display()
            )));
        }
    }
    let number = |key: &str| -> Result<u64> {
        let text = table.meta(key)?;
        text.parse().map_err(|_| Error::in_file(&path, None, format!("`windload.{key}` = {text:?} is not a number")))
    };
    let (winds, seed) = (number("winds")?, number("seed")?);
    let top = setup.run.percentiles[setup.run.percentiles.len() - 1];
    let (value, bound) = (table.f64(&percentile_name(top))?, table.f64(&bound_name(top))?);
    let quantity = table.required(column::QUANTITY, table.str(column::QUANTITY)?)?;
    let extreme = table.required(column::EXTREME, table.str(column::EXTREME)?)?;
    let station = table.f64(column::STATION_M)?;
    let gaps = (0..quantity.len())
        .map(|i| {
            let extreme = Extreme::parse(extreme[i])
                .ok_or_else(|| Error::in_file(&path, None, format!("row {i}: extreme {:?} is neither max nor min", extreme[i])))?;
            let estimate = value[i].unwrap_or(f64::NAN);
            Ok(gap(load_name(quantity[i], station[i], extreme), estimate, bound[i], precision))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((winds, seed, gaps))
}

/// One wave, as reported.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Wave {
    /// Its ensemble size.
    pub winds: u64,
    /// Design loads not within the precision after it.
    pub unmet: usize,
    /// The largest relative gap after it (`None`: a load without one).
    pub largest_gap: Option<f64>,
}

/// How a run until converged stopped.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Stopping {
    /// The precision and the cap asked for.
    #[serde(flatten)]
    pub asked: UntilPrecision,
    /// Whether every design load met the precision (else the cap was reached first).
    pub converged: bool,
    /// The final ensemble size: the outputs are those of a fixed run of it.
    pub winds: u64,
    /// The waves, in order.
    pub waves: Vec<Wave>,
    /// The load with the largest gap at the final N, the one that needed the most winds
    /// (with the gap falling as 1/√N, a load's N to converge grows as its gap squared).
    pub slowest: LoadGap,
    /// About the winds the slowest load needs, `N·(gap / precision)²` (`None` without a gap).
    pub winds_needed: Option<u64>,
    /// The loads not within the precision at the final N.
    pub not_converged: Vec<String>,
}

impl Stopping {
    /// From the gaps after each wave (`waves[i]`: its N and the loads' gaps).
    pub fn new(asked: UntilPrecision, waves: &[(u64, Vec<LoadGap>)]) -> Stopping {
        let (winds, last) = waves.last().expect("at least one wave");
        let slowest = last
            .iter()
            .max_by(|a, b| match (a.relative_gap, b.relative_gap) {
                (Some(x), Some(y)) => x.total_cmp(&y).then(std::cmp::Ordering::Greater),
                (x, y) => y.is_some().cmp(&x.is_some()).then(std::cmp::Ordering::Greater),
            })
            .expect("a vehicle has outputs")
            .clone();
        let winds_needed = slowest.relative_gap.map(|g| (*winds as f64 * (g / asked.precision).powi(2)).ceil() as u64);
        Stopping {
            asked,
            converged: last.iter().all(|g| g.met),
            winds: *winds,
            waves: waves
                .iter()
                .map(|(winds, gaps)| Wave {
                    winds: *winds,
                    unmet: gaps.iter().filter(|g| !g.met).count(),
                    largest_gap: gaps.iter().map(|g| g.relative_gap).try_fold(0.0f64, |m, g| g.map(|g| m.max(g))),
                })
                .collect(),
            slowest,
            winds_needed,
            not_converged: last.iter().filter(|g| !g.met).map(|g| g.load.clone()).collect(),
        }
    }

    /// The entries it adds to the outputs' provenance (the rest is a fixed run's).
    pub fn provenance(&self) -> Vec<(String, String)> {
        let waves: Vec<u64> = self.waves.iter().map(|w| w.winds).collect();
        vec![
            ("until_precision".into(), self.asked.precision.to_string()),
            ("until_precision_max_winds".into(), self.asked.max_winds.to_string()),
            ("until_precision_converged".into(), self.converged.to_string()),
            ("until_precision_waves".into(), format!("{waves:?}")),
            ("until_precision_slowest".into(), self.slowest.load.clone()),
        ]
    }

    /// One line: converged at N, or not, and the load that needed the most winds.
    pub fn summary(&self) -> String {
        let waves: Vec<String> = self.waves.iter().map(|w| w.winds.to_string()).collect();
        let gap = |g: Option<f64>| g.map_or("no bound".to_string(), |g| format!("{:.3} %", 100.0 * g));
        let needed = self.winds_needed.map_or(String::new(), |n| format!(", about {n} winds to meet it"));
        if self.converged {
            format!(
                "until precision {} %: converged at {} winds (waves {}); the load that needed the most winds: {} ({})",
                100.0 * self.asked.precision,
                self.winds,
                waves.join(", "),
                self.slowest.load,
                gap(self.slowest.relative_gap)
            )
        } else {
            format!(
                "until precision {} %: NOT converged at the cap of {} winds (waves {}): {} of the design loads not \
                 within it; the farthest: {} ({}{needed})",
                100.0 * self.asked.precision,
                self.winds,
                waves.join(", "),
                self.not_converged.len(),
                self.slowest.load,
                gap(self.slowest.relative_gap)
            )
        }
    }
}

/// A converged (or capped) run: the last wave, a fixed run of its N.
pub struct Converged<'a> {
    /// What ran the last wave.
    pub engine: Engine<'a>,
    /// Its accuracy check, as a fixed run of its N makes it.
    pub accuracy: AccuracyCheck,
    /// Its result.
    pub result: RunResult,
    /// How the waves stopped.
    pub stopping: Stopping,
}

/// What a wave needs from its caller: a check that its outputs fit in `out`, the accuracy
/// check's verdict (`None`: refused, nothing more is run) and who is told its progress.
pub trait WaveHooks {
    /// Who is told the progress of a wave.
    type Progress: Progress;
    /// The accuracy check of `engine`, accepted, or `None` when refused.
    fn accuracy(&mut self, engine: &Engine) -> Result<Option<AccuracyCheck>>;
    /// The progress of a wave run by `engine`.
    fn progress(&mut self, engine: &Engine) -> Self::Progress;
    /// A wave is done; `gaps`, its loads against the precision.
    fn wave_done(&mut self, engine: &Engine, gaps: &[LoadGap]);
}

/// Run waves of the config's ensemble (master `seed`, default the config's) until every
/// design load meets `until`, or the cap. The accuracy check runs on the first wave (to
/// stop before running more) and on the last (whose check a fixed run of its N makes);
/// `None` when it refused.
pub fn run_until<'a, H: WaveHooks>(
    setup: &'a Setup,
    until: UntilPrecision,
    seed: Option<u64>,
    threads: &rayon::ThreadPool,
    out: &Path,
    hooks: &mut H,
) -> Result<Option<Converged<'a>>> {
    let mut winds = until.first_wave(&setup.run);
    let mut waves = Vec::new();
    let mut first = true;
    loop {
        let engine = Engine::new(setup, Some(winds), seed).map_err(|e| match e {
            Error::Input(m) => Error::Input(format!("--until-precision: a wave of {winds} winds: {m}")),
            e => e,
        })?;
        job::disk_estimate(&engine, &[], None, true)
            .check(out, &format!("{}: a run of {winds} winds", setup.source.display()))?;
        if first && hooks.accuracy(&engine)?.is_none() {
            return Ok(None);
        }
        first = false;
        let progress = hooks.progress(&engine);
        let result = Job::whole(&engine).run(threads, &NoCheckpoint, &progress)?.finish();
        let loads = result.design_loads(&engine)?;
        let gaps = gaps(&loads, until.precision);
        hooks.wave_done(&engine, &gaps);
        let met = gaps.iter().all(|g| g.met);
        waves.push((winds, gaps));
        match until.next_wave(winds).filter(|_| !met) {
            Some(next) => winds = next,
            None => {
                let Some(accuracy) = hooks.accuracy(&engine)? else { return Ok(None) };
                let stopping = Stopping::new(until, &waves);
                return Ok(Some(Converged { engine, accuracy, result, stopping }));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> RunSettings {
        RunSettings {
            winds: Some(10_000),
            block_size: 1024,
            percentiles: vec![0.5, 0.99865],
            confidence: 0.9,
            envelope_steps: 50,
            envelope_outputs: Vec::new(),
            max_failure_fraction: 0.0,
            window_peaks: false,
        }
    }

    #[test]
    fn waves_double_from_the_order_statistic_minimum_to_the_cap() {
        let until = UntilPrecision::resolve(0.01, None, &settings()).unwrap();
        let mut n = until.first_wave(&settings());
        let mut waves = vec![n];
        while let Some(next) = until.next_wave(n) {
            n = next;
            waves.push(n);
        }
        assert_eq!(waves, [1705, 3410, 6820, 10_000]);
        let small = UntilPrecision::resolve(0.5, Some(1000), &settings()).unwrap();
        assert_eq!(small.first_wave(&settings()), 1000);
        assert_eq!(small.next_wave(1000), None);
    }

    #[test]
    fn bad_precision_and_cap_are_refused() {
        for p in [0.0, -0.1, 1.0, 2.0, f64::NAN] {
            assert!(matches!(UntilPrecision::resolve(p, None, &settings()), Err(Error::Input(_))), "{p}");
        }
        assert!(matches!(UntilPrecision::resolve(0.1, Some(0), &settings()), Err(Error::Input(_))));
        let no_winds = RunSettings { winds: None, ..settings() };
        assert!(matches!(UntilPrecision::resolve(0.1, None, &no_winds), Err(Error::Input(_))));
    }

    #[test]
    fn gaps_are_relative_and_need_a_bound() {
        assert_eq!(gap("a".into(), 100.0, Some(101.0), 0.01).relative_gap, Some(0.01));
        assert!(gap("a".into(), 100.0, Some(101.0), 0.01).met);
        assert!(!gap("a".into(), -100.0, Some(-101.5), 0.01).met);
        assert_eq!(gap("a".into(), -100.0, Some(-101.5), 0.01).relative_gap, Some(0.015));
        assert!(!gap("a".into(), 100.0, None, 0.5).met);
        assert!(gap("a".into(), 0.0, Some(0.0), 0.01).met);
        assert!(!gap("a".into(), 0.0, Some(1.0), 0.01).met);
    }

    #[test]
    fn the_slowest_load_has_the_largest_gap_and_one_without_a_bound_is_slowest() {
        let asked = UntilPrecision { precision: 0.05, max_winds: 4000 };
        let wave = |gaps: &[(&str, Option<f64>)]| -> Vec<LoadGap> {
            gaps.iter().map(|(n, b)| gap(n.to_string(), 1.0, b.map(|b| 1.0 + b), 0.05)).collect()
        };
        let s = Stopping::new(asked, &[(2000, wave(&[("a", Some(0.1)), ("b", Some(0.2))])), (4000, wave(&[("a", Some(0.04)), ("b", Some(0.03))]))]);
        assert!(s.converged);
        assert_eq!(s.slowest.load, "a");
        assert_eq!(s.waves[0].unmet, 2);
        assert_eq!(s.waves[1].unmet, 0);
        let s = Stopping::new(asked, &[(4000, wave(&[("a", Some(0.1)), ("b", None)]))]);
        assert!(!s.converged);
        assert_eq!(s.slowest.load, "b");
        assert_eq!(s.not_converged, ["a", "b"]);
        assert_eq!(s.waves[0].largest_gap, None);
    }
}
