//! The `windload` command line: parses the arguments and dispatches to the command
//! (see [`windload::commands`]).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use windload::commands::{
    self, assess, availability, check, merge, plan, prepare, report, run, simulate, validate, winds,
};

#[derive(Parser)]
#[command(name = "windload", version, about = "Monte Carlo launch-vehicle wind loads")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// One wind through the vehicle: the time history of every output, to Parquet.
    Simulate(simulate::SimulateArgs),
    /// The main job: the ensemble through the vehicle, reduced to per-wind peaks,
    /// design loads and envelopes in DIR.
    Run(run::RunArgs),
    /// Cut the ensemble into K shards of whole blocks; write the plan, its envelope
    /// layout and a Slurm job array (plus a dependent merge job) into DIR.
    Plan(plan::PlanArgs),
    /// Merge the shards of a plan into the outputs `windload run` writes.
    Merge(merge::MergeArgs),
    /// Compare the propagators with the reference integrator for one wind.
    Validate(validate::ValidateArgs),
    /// Compare two runs' design loads and envelopes beyond Monte Carlo noise (exit 1 when
    /// changed, 2 when not comparable), or check one run's convergence.
    Check(check::CheckArgs),
    /// Wind profiles: import soundings into a wind_db, export an ensemble.
    Winds(winds::WindsArgs),
    /// A run's design loads, exceedance, envelopes and provenance as one self-contained
    /// HTML page.
    Report(report::ReportArgs),
    /// Launch availability: every measured profile selected from a wind_db through the
    /// vehicle; per month (or site) the fraction within the allowables and its interval.
    Availability(availability::AvailabilityArgs),
    /// Launch day: build the vehicle once (propagator, flight path, allowables) into a
    /// checksummed cache file for `assess`.
    Prepare(prepare::PrepareArgs),
    /// Launch day: one measured sounding through a prepared vehicle: per-output peaks,
    /// margins and GO (exit 0) or NO-GO (exit 1).
    Assess(assess::AssessArgs),
}

fn main() -> ExitCode {
    commands::exit(match Cli::parse().command {
        Command::Simulate(args) => simulate::run(args),
        Command::Run(args) => run::run(args),
        Command::Plan(args) => plan::run(args),
        Command::Merge(args) => merge::run(args),
        Command::Validate(args) => validate::run(args),
        Command::Check(args) => check::run(args),
        Command::Winds(args) => winds::run(args),
        Command::Report(args) => report::run(args),
        Command::Availability(args) => availability::run(args),
        Command::Prepare(args) => prepare::run(args),
        Command::Assess(args) => assess::run(args),
    })
}
