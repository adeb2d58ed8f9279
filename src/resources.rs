//! What a job will need, known before it starts: the memory of the propagator's per-step
//! matrices and of a run's per-wind peaks and envelope state, from the sizes alone (steps,
//! states, inputs, outputs, winds, envelope cells, threads). A job that would not fit in the
//! memory the machine has free is refused up front with the estimate and what to change,
//! instead of aborting hours in on an allocation.

use crate::error::{Error, Result};

/// Bytes of one envelope cell's state (counters of the bins bracketing its quantiles, the
/// exact tail, held values), rounded up; each worker stages its own besides the run's.
const ENVELOPE_CELL_BYTES: u64 = 16 << 10;

/// Bytes per wind and output: the peak (value and step of the maximum and the minimum),
/// once in the run and once more as the columns of `peaks.parquet`.
const PEAK_BYTES: u64 = 2 * 32;

/// A job's memory, by part, bytes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// The propagator's matrices: Φ, Γ0 and Γ1 and the outputs' C and D at every step.
    pub propagator: u64,
    /// Every wind's peaks.
    pub peaks: u64,
    /// The envelope cells, the run's and each worker's.
    pub envelopes: u64,
}

impl Estimate {
    /// The propagator of a model with `n` states, `m` wind inputs and `p` outputs on
    /// `steps` output steps.
    pub fn propagator(steps: usize, n: usize, m: usize, p: usize) -> Estimate {
        let per_step = (n * n + 2 * n * m + p * (n + m + 1)) as u64 * 8;
        Estimate { propagator: (steps as u64 + 1).saturating_mul(per_step), ..Estimate::default() }
    }

    /// A run of `winds` winds with `p` outputs and `cells` envelope cells on `threads`.
    pub fn run(self, winds: u64, p: usize, cells: usize, threads: usize) -> Estimate {
        Estimate {
            peaks: winds.saturating_mul(p as u64).saturating_mul(PEAK_BYTES),
            envelopes: (cells as u64).saturating_mul(ENVELOPE_CELL_BYTES).saturating_mul(1 + threads as u64),
            ..self
        }
    }

    /// All parts.
    pub fn total(&self) -> u64 {
        self.propagator.saturating_add(self.peaks).saturating_add(self.envelopes)
    }

    /// Refuse the job when it needs more than `available` bytes, naming each part and the
    /// change that shrinks the largest.
    pub fn check(&self, available: u64, what: &str) -> Result<()> {
        if self.total() <= available {
            return Ok(());
        }
        let fix = if self.peaks >= self.propagator && self.peaks >= self.envelopes {
            "fewer winds (--winds) or shards (windload plan --shards K), each holding its own winds"
        } else if self.envelopes >= self.propagator {
            "fewer run.envelope_quantities, a longer run.envelope_window_s, or fewer --threads"
        } else {
            "a longer analysis.output_step_s or a shorter analysis window"
        };
        Err(Error::Input(format!(
            "{what} needs about {} of memory (propagator {}, per-wind peaks {}, envelopes {}) and {} is free: \
             nothing was run; use {fix}",
            gib(self.total()),
            gib(self.propagator),
            gib(self.peaks),
            gib(self.envelopes),
            gib(available)
        )))
    }
}

/// Bytes as GiB, for messages.
fn gib(bytes: u64) -> String {
    format!("{:.2} GiB", bytes as f64 / (1u64 << 30) as f64)
}

/// Memory the machine has free for a job, bytes: `MemAvailable` of `/proc/meminfo`; where
/// that cannot be read, no limit.
pub fn available_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
            let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kib.saturating_mul(1024))
        })
        .unwrap_or(u64::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_job_fits_and_a_trillion_winds_do_not() {
        // The default vehicle: 3 states, 1 input, 19 outputs, 14,000 steps; 10,000 winds,
        // 8,400 envelope cells, 2 threads: a few hundred MiB.
        let job = Estimate::propagator(14_000, 3, 1, 19).run(10_000, 19, 8_400, 2);
        assert!(job.total() < 1 << 30, "{job:?}");
        assert!(job.check(4 << 30, "run").is_ok());
        let huge = Estimate::propagator(14_000, 3, 1, 19).run(1_000_000_000_000, 19, 8_400, 2);
        let message = huge.check(24 << 30, "run configs/v.toml").unwrap_err().to_string();
        assert!(message.contains("per-wind peaks 1132") && message.contains("fewer winds"), "{message}");
    }

    #[test]
    fn a_microsecond_output_step_is_refused_for_its_propagator() {
        let steps = (140.0 / 1e-6) as usize;
        let message = Estimate::propagator(steps, 3, 1, 19).check(24 << 30, "simulate").unwrap_err().to_string();
        assert!(message.contains("longer analysis.output_step_s"), "{message}");
    }
}
