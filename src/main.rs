//! The `windload` command line: parses arguments and dispatches to the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{ArgGroup, Args, Parser, Subcommand};

use windload::cli::{self, RunOptions, WindChoice};
use windload::wind::Coverage;

#[derive(Parser)]
#[command(name = "windload", version, about = "Monte Carlo launch-vehicle wind loads")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The ensemble and the pool of `run` and `plan`.
#[derive(Args)]
struct Ensemble {
    /// Ensemble size (default: the config's run.winds or its sources' counts).
    #[arg(long)]
    winds: Option<u64>,
    /// Master seed (default: the config's winds.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores); the outputs do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(Subcommand)]
enum Command {
    /// One wind through the vehicle: the time history of every output, to Parquet.
    #[command(group(ArgGroup::new("which_wind").required(true).args(["wind", "wind_index"])))]
    Simulate {
        /// The config (TOML).
        config: PathBuf,
        /// Wind profile file (CSV: altitude_m,u_mps,v_mps | altitude_m,speed_mps,direction_deg | altitude_m,wind_mps).
        #[arg(long)]
        wind: Option<PathBuf>,
        /// Member K of the config's [winds] ensemble, instead of a file.
        #[arg(long)]
        wind_index: Option<u64>,
        /// Altitudes flown outside the profile: error, hold or taper:LENGTH_M
        /// (default: the config's winds.coverage, else error).
        #[arg(long)]
        coverage: Option<Coverage>,
        /// Output Parquet file.
        #[arg(long)]
        out: PathBuf,
        /// Write even when the accuracy check finds the propagator beyond validate.tolerance
        /// (recorded in the output's provenance).
        #[arg(long)]
        allow_inaccurate: bool,
    },
    /// The main job: the ensemble through the vehicle, reduced to per-wind peaks,
    /// design loads and envelopes in DIR.
    #[command(group(clap::ArgGroup::new("what").required(true).args(["config", "plan"])))]
    Run {
        /// The config (TOML).
        #[arg(requires = "out")]
        config: Option<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run one shard of the plan in this directory (instead of CONFIG).
        #[arg(long, requires = "shard", conflicts_with_all = ["out", "winds", "seed", "force", "json"])]
        plan: Option<PathBuf>,
        /// The shard to run (with --plan).
        #[arg(long, requires = "plan")]
        shard: Option<usize>,
        #[command(flatten)]
        ensemble: Ensemble,
        /// Replace the files of an existing output directory.
        #[arg(long)]
        force: bool,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
        /// Least seconds between checkpoints, which let the same command resume after a crash
        /// (and at least 19 times the last save's duration, so saving stays under 5 %).
        #[arg(long, default_value_t = 60.0)]
        checkpoint_s: f64,
        /// Run even when the accuracy check finds the propagator beyond validate.tolerance
        /// (recorded in the outputs' provenance; a shard follows its plan).
        #[arg(long, conflicts_with = "plan")]
        allow_inaccurate: bool,
    },
    /// Cut the ensemble into K shards of whole blocks; write the plan, its envelope
    /// layout and a Slurm job array (plus a dependent merge job) into DIR.
    Plan {
        /// The config (TOML).
        config: PathBuf,
        /// Number of shards.
        #[arg(long)]
        shards: u64,
        /// Plan directory.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        ensemble: Ensemble,
        /// Plan even when the accuracy check finds the propagator beyond validate.tolerance
        /// (recorded in the plan and in the merged outputs' provenance).
        #[arg(long)]
        allow_inaccurate: bool,
    },
    /// Merge the shards of a plan into the outputs `windload run` writes.
    Merge {
        /// Plan directory.
        dir: PathBuf,
        /// Output directory (default: DIR/out).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace the files of an existing output directory.
        #[arg(long)]
        force: bool,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Compare the propagators with the reference integrator for one wind.
    Validate {
        /// The config (TOML).
        config: PathBuf,
        /// Wind profile file (CSV).
        #[arg(long)]
        wind: PathBuf,
        /// Largest accepted relative difference (default: the config's validate.tolerance).
        #[arg(long)]
        tolerance: Option<f64>,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Compare two runs' design loads and envelopes beyond Monte Carlo noise (exit 1 when
    /// changed, 2 when not comparable), or check one run's convergence.
    #[command(group(ArgGroup::new("mode").required(true).args(["baseline", "convergence"])))]
    Check {
        /// The reference run directory.
        #[arg(long, requires = "candidate")]
        baseline: Option<PathBuf>,
        /// The run directory judged against the baseline.
        #[arg(long, requires = "baseline")]
        candidate: Option<PathBuf>,
        /// One run directory: split its winds in two halves (by a hash of the wind index) and compare them.
        #[arg(long, conflicts_with_all = ["baseline", "candidate", "rtol", "top"])]
        convergence: Option<PathBuf>,
        /// Smallest relative difference that counts as a change.
        #[arg(long, default_value_t = 0.02)]
        rtol: f64,
        /// Relative precision for the needed-winds estimate (--convergence).
        #[arg(long, default_value_t = 0.01, requires = "convergence")]
        precision: f64,
        /// Rows of the report, the most significant first.
        #[arg(long, default_value_t = 20)]
        top: usize,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Wind profiles: import soundings into a wind_db, export an ensemble.
    Winds {
        #[command(subcommand)]
        command: WindsCommand,
    },
}

#[derive(Subcommand)]
enum WindsCommand {
    /// Add a University of Wyoming TEXT:LIST sounding to a wind_db.
    Import {
        /// The sounding (text).
        file: PathBuf,
        /// The wind_db directory (created if it has no index.csv).
        #[arg(long)]
        db: PathBuf,
        /// Id of the new profile (letters, digits, `.`, `_`, `-`).
        #[arg(long)]
        id: String,
        /// Launch site or station.
        #[arg(long, default_value = "")]
        site: String,
        /// Date and time of the sounding, e.g. 2016-05-20T00Z.
        #[arg(long, default_value = "")]
        date: String,
    },
    /// Write the ensemble's profiles (and parameters, to <stem>_parameters.parquet) to Parquet.
    Export {
        /// The config (TOML) with a [winds] section.
        config: PathBuf,
        /// Output Parquet file of profiles.
        #[arg(long)]
        out: PathBuf,
        /// Members 0 to N-1 (default: all).
        #[arg(long)]
        count: Option<u64>,
        /// Worker threads (default: one per core); the output does not depend on it.
        #[arg(long)]
        threads: Option<usize>,
    },
}

fn main() -> ExitCode {
    let args = Cli::parse();
    let result = match args.command {
        Command::Simulate { config, wind, wind_index, coverage, out, allow_inaccurate } => {
            let wind = match wind_index {
                Some(k) => WindChoice::Index(k),
                None => WindChoice::File(wind.expect("clap requires --wind or --wind-index")),
            };
            cli::simulate(&config, &wind, coverage, &out, allow_inaccurate)
        }
        Command::Run {
            config,
            out,
            plan,
            shard,
            ensemble: Ensemble { winds, seed, threads },
            force,
            json,
            checkpoint_s,
            allow_inaccurate,
        } => match (config, out, plan, shard) {
            (Some(config), Some(out), _, _) => cli::run(
                &config,
                &RunOptions { out, winds, seed, threads, force, json, checkpoint_s, allow_inaccurate },
            ),
            (_, _, Some(plan), Some(shard)) => cli::run_shard(&plan, shard, threads, checkpoint_s),
            _ => unreachable!("clap requires CONFIG with --out, or --plan with --shard"),
        },
        Command::Plan { config, shards, out, ensemble: Ensemble { winds, seed, threads }, allow_inaccurate } => {
            cli::plan(&config, shards, &out, winds, seed, threads, allow_inaccurate)
        }
        Command::Merge { dir, out, force, json } => cli::merge(&dir, out.as_deref(), force, json),
        Command::Validate { config, wind, tolerance, json } => cli::validate(&config, &wind, tolerance, json),
        Command::Check { baseline, candidate, convergence, rtol, precision, top, json } => match convergence {
            Some(dir) => cli::check_convergence(&dir, precision, json),
            None => cli::check_runs(
                &baseline.expect("clap requires --baseline or --convergence"),
                &candidate.expect("clap requires --candidate with --baseline"),
                rtol,
                top,
                json,
            ),
        },
        Command::Winds { command: WindsCommand::Import { file, db, id, site, date } } => {
            cli::winds_import(&file, &db, &id, &site, &date)
        }
        Command::Winds { command: WindsCommand::Export { config, out, count, threads } } => {
            cli::winds_export(&config, &out, count, threads)
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
