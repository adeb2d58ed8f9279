//! The commands of the `windload` binary, one module each: its arguments (a
//! [`clap::Args`] struct), resolved and checked once into what the command runs, then the
//! library's work and the report printed.
//!
//! A command returns a [`Status`]: a result that fails a check the user asked for (a
//! change beyond the noise, a tolerance, a failure fraction) is a verdict, an ordinary
//! value with exit code 1; an [`crate::Error`] is a failure to get a result at all.

pub mod assess;
pub mod availability;
pub mod check;
pub mod merge;
pub mod plan;
pub mod prepare;
pub mod progress;
pub mod report;
pub mod run;
pub mod simulate;
pub mod validate;
pub mod winds;

use std::process::ExitCode;

use clap::Args;

use crate::accuracy::{AccuracyCheck, Verdict};
use crate::config::Setup;
use crate::error::{Error, Result};
use crate::resources::MemoryLimit;

/// `println!` that ignores a closed stdout (`windload run ... | head`) instead of panicking.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `print!` that ignores a closed stdout.
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

pub(crate) use {out, outln};

/// How a command that ran to the end came out.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Every check passed: exit code 0.
    Passed,
    /// The result fails a check the user asked for, as the message says: exit code 1.
    Failed(String),
}

/// The process's exit code for a command's outcome, with its message on stderr.
pub fn exit(outcome: Result<Status>) -> ExitCode {
    match outcome {
        Ok(Status::Passed) => ExitCode::SUCCESS,
        Ok(Status::Failed(message)) => {
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

/// `--threads`: the worker pool, whose size the outputs do not depend on (default: one
/// thread per core).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Threads(Option<usize>);

/// Most worker threads: far above any machine this runs on, far below the thousands of
/// threads whose stacks and start-up would stall the run before it began.
pub const MAX_THREADS: usize = 1024;

impl Threads {
    /// `--threads T`: at least one and at most [`MAX_THREADS`]; `None` for one per core.
    pub fn resolve(threads: Option<usize>) -> Result<Threads> {
        match threads {
            Some(0) => Err(Error::Input("--threads 0: give at least one thread, or leave it out for one per core".into())),
            Some(t) if t > MAX_THREADS => Err(Error::Input(format!(
                "--threads {t}: at most {MAX_THREADS} (this machine has {} cores); leave it out for one per core",
                std::thread::available_parallelism().map_or(1, |n| n.get())
            ))),
            t => Ok(Threads(t)),
        }
    }

    /// The pool.
    pub fn pool(self) -> Result<rayon::ThreadPool> {
        let n = self.0.unwrap_or(0);
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::Input(format!("cannot start {n} worker threads: {e}")))
    }
}

/// `--max-memory`, of the commands whose memory is estimated before they start.
#[derive(Args)]
pub struct MemoryArgs {
    /// Most memory the command may take, e.g. 4GiB (bytes, or K, M, G, T, KiB, MiB, GiB,
    /// TiB: powers of 1024); refused up front when its estimate needs more than this or
    /// the machine has free.
    #[arg(long, value_name = "SIZE")]
    max_memory: Option<String>,
}

impl MemoryArgs {
    /// Checked: a size of at least one byte, or no limit.
    pub fn resolve(&self) -> Result<MemoryLimit> {
        MemoryLimit::resolve(self.max_memory.as_deref())
    }
}

/// The ensemble and the pool of `run` and `plan`.
#[derive(Args)]
pub struct EnsembleArgs {
    /// Ensemble size (default: the config's run.winds or its sources' counts).
    #[arg(long)]
    winds: Option<u64>,
    /// Master seed (default: the config's winds.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores); the outputs do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    memory: MemoryArgs,
}

/// [`EnsembleArgs`] resolved: the choices the config's defaults fill in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnsembleChoice {
    /// Ensemble size, at least one (default: the config's).
    pub winds: Option<u64>,
    /// Master seed (default: the config's).
    pub seed: Option<u64>,
    /// The worker pool.
    pub threads: Threads,
    /// `--max-memory`.
    pub memory: MemoryLimit,
}

impl EnsembleArgs {
    /// Checked: at least one wind and one thread, and a memory limit that is a size.
    pub fn resolve(self) -> Result<EnsembleChoice> {
        if self.winds == Some(0) {
            return Err(Error::Input("--winds 0: the ensemble needs at least one wind".into()));
        }
        Ok(EnsembleChoice {
            winds: self.winds,
            seed: self.seed,
            threads: Threads::resolve(self.threads)?,
            memory: self.memory.resolve()?,
        })
    }
}

/// The accuracy check's verdict: the check to go on with (its warning, if it has one, on
/// stderr), or the refusal as the command's status.
fn accepted(setup: &Setup, verdict: Verdict) -> std::result::Result<AccuracyCheck, Status> {
    match verdict {
        Verdict::Accepted(accuracy) => {
            if let Some(warning) = accuracy.warning(setup) {
                eprintln!("{warning}");
            }
            Ok(accuracy)
        }
        Verdict::Refused(why) => Err(Status::Failed(why)),
    }
}
