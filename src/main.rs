//! The `windload` command line: parses arguments and dispatches to the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use windload::cli::{self, RunOptions};

#[derive(Parser)]
#[command(name = "windload", version, about = "Monte Carlo launch-vehicle wind loads")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// One wind through the vehicle: the time history of every output, to Parquet.
    Simulate {
        /// The config (TOML).
        config: PathBuf,
        /// Wind profile file (CSV).
        #[arg(long)]
        wind: PathBuf,
        /// Output Parquet file.
        #[arg(long)]
        out: PathBuf,
    },
    /// The main job: the ensemble through the vehicle, reduced to per-wind peaks,
    /// design loads and envelopes in DIR.
    Run {
        /// The config (TOML).
        config: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Ensemble size (default: the config's run.winds or its sources' counts).
        #[arg(long)]
        winds: Option<u64>,
        /// Master seed (default: the config's winds.seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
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
}

fn main() -> ExitCode {
    let args = Cli::parse();
    let result = match args.command {
        Command::Simulate { config, wind, out } => cli::simulate(&config, &wind, &out),
        Command::Run { config, out, winds, seed, threads, force, json } => {
            cli::run(&config, &RunOptions { out, winds, seed, threads, force, json })
        }
        Command::Validate { config, wind, tolerance, json } => cli::validate(&config, &wind, tolerance, json),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
