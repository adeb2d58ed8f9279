//! The `windload` command line: parses arguments and dispatches to the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use windload::cli;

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
