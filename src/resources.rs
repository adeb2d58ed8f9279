//! What a job will need, known before it starts: the memory of the propagator's per-step
//! matrices and of a run's per-wind peaks and envelope state, from the sizes alone (steps,
//! states, inputs, outputs, winds, envelope cells, threads). A job that would not fit in the
//! memory the machine has free, or in the limit the user set (`--max-memory`), is refused
//! up front with the estimate and what to change, instead of aborting hours in on an
//! allocation (or being killed by a batch system that enforces its own limit).
//!
//! The disk space a job will write (its outputs, its checkpoints or partials) is bounded
//! alike and checked against the free space of the filesystem it writes to
//! ([`DiskEstimate`]), so that a full disk refuses the job at its start rather than at
//! its end.

use std::path::Path;

use crate::error::{Error, Result};
use crate::propagate::{GROUPS, Peak};
use crate::reduce::design_loads::GATHER_BYTES;
use crate::reduce::staged::Staged;

/// Bytes of one envelope cell's state (counters of the bins bracketing its quantiles, the
/// exact tail, held values), rounded up: held once, all workers count into it.
const ENVELOPE_CELL_BYTES: u64 = 16 << 10;

/// Bytes per wind and output: the peak as the run holds it ([`Peak`]: value and step of
/// the maximum and the minimum), and once more its values and times as the four f64
/// columns of `peaks.parquet`.
const PEAK_BYTES: u64 = std::mem::size_of::<Peak>() as u64 + 4 * 8;

/// A job's memory, by part, bytes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// The propagator's matrices: Φ, Γ0 and Γ1 and the outputs' C and D at every step.
    pub propagator: u64,
    /// Every wind's peaks.
    pub peaks: u64,
    /// The envelope cells, and each worker's stage of them.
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
            envelopes: (cells as u64)
                .saturating_mul(ENVELOPE_CELL_BYTES)
                .saturating_add(Staged::bytes(cells, GROUPS).saturating_mul(threads as u64)),
            ..self
        }
    }

    /// The run with its per-wind peaks on disk ([`crate::batch::peaks`]): it holds those
    /// of the `in_flight` winds being run or written, the design loads' gather of as many
    /// outputs of all `winds` winds as [`GATHER_BYTES`] holds but at least one (a maximum
    /// and a minimum each), and each wind's source (4 bytes).
    pub fn peaks_on_disk(self, in_flight: u64, winds: u64, p: usize) -> Estimate {
        let output = winds.saturating_mul(16);
        let gather = output.saturating_mul(p as u64).min(GATHER_BYTES).max(output);
        let peaks = in_flight.saturating_mul(p as u64).saturating_mul(PEAK_BYTES);
        Estimate { peaks: peaks.saturating_add(gather).saturating_add(winds.saturating_mul(4)), ..self }
    }

    /// With `[run] window_peaks`: every wind's value of each of `cells` cells, held as f32
    /// until the run is written, counted with the peaks.
    pub fn with_window_peaks(self, winds: u64, cells: usize) -> Estimate {
        let bytes = winds.saturating_mul(cells as u64).saturating_mul(4);
        Estimate { peaks: self.peaks.saturating_add(bytes), ..self }
    }

    /// All parts.
    pub fn total(&self) -> u64 {
        self.propagator.saturating_add(self.peaks).saturating_add(self.envelopes)
    }

    /// Whether the job fits in what the machine has free and `limit` allows.
    pub fn fits(&self, limit: MemoryLimit) -> bool {
        self.fits_within(available_memory(), limit)
    }

    /// [`Estimate::fits`] with `free` bytes free.
    fn fits_within(&self, free: u64, limit: MemoryLimit) -> bool {
        self.total() <= limit.0.unwrap_or(u64::MAX).min(free)
    }

    /// Refuse the job when it needs more than the machine has free ([`available_memory`])
    /// or `limit` allows, naming each part and the change that shrinks the largest.
    pub fn check(&self, limit: MemoryLimit, what: &str) -> Result<()> {
        self.check_within(available_memory(), limit, what)
    }

    /// [`Estimate::check`] with `free` bytes free.
    fn check_within(&self, free: u64, limit: MemoryLimit, what: &str) -> Result<()> {
        let allowed = match limit.0 {
            Some(bytes) if bytes < free => format!("--max-memory allows {} ({} is free)", gib(bytes), gib(free)),
            _ => format!("{} is free", gib(free)),
        };
        if self.fits_within(free, limit) {
            return Ok(());
        }
        let larger = if limit.0.is_some_and(|bytes| bytes < free) { ", or a larger --max-memory" } else { "" };
        let fix = if self.peaks >= self.propagator && self.peaks >= self.envelopes {
            "fewer winds (--winds) or shards (windload plan --shards K), each holding its own winds"
        } else if self.envelopes >= self.propagator {
            "fewer run.envelope_quantities, a longer run.envelope_window_s, or fewer --threads"
        } else {
            "a longer analysis.output_step_s or a shorter analysis window"
        };
        Err(Error::Input(format!(
            "{what} needs about {} of memory (propagator {}, per-wind peaks {}, envelopes {}) and {allowed}: \
             nothing was run; use {fix}{larger}",
            gib(self.total()),
            gib(self.propagator),
            gib(self.peaks),
            gib(self.envelopes),
        )))
    }
}

/// `--max-memory`: the most memory a job may take, bytes, besides what the machine has
/// free (a batch system's allocation, a share of a machine others use); none by default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MemoryLimit(Option<u64>);

impl MemoryLimit {
    /// No limit but the machine's free memory.
    pub const NONE: MemoryLimit = MemoryLimit(None);

    /// `--max-memory SIZE`: bytes, or a number with a suffix `K`, `M`, `G`, `T` or `KiB`,
    /// `MiB`, `GiB`, `TiB` (powers of 1024, any case; `B` alone for bytes), e.g. `4GiB`
    /// or `1.5G`; at least one byte.
    pub fn resolve(size: Option<&str>) -> Result<MemoryLimit> {
        size.map(|s| parse_size(s).map(|bytes| MemoryLimit(Some(bytes)))).unwrap_or(Ok(MemoryLimit::NONE))
    }

    /// The limit, bytes, if one is set.
    pub fn bytes(self) -> Option<u64> {
        self.0
    }
}

/// A size such as `4GiB` ([`MemoryLimit::resolve`]), bytes.
fn parse_size(size: &str) -> Result<u64> {
    let bad = |why: &str| {
        Error::Input(format!(
            "--max-memory {size}: {why}; give bytes or a number with K, M, G or T (or KiB, MiB, GiB, TiB: powers \
             of 1024), e.g. --max-memory 4GiB"
        ))
    };
    let text = size.trim();
    let digits = text.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(text.len());
    let (number, suffix) = text.split_at(digits);
    let scale: u64 = match suffix.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kib" => 1 << 10,
        "m" | "mib" => 1 << 20,
        "g" | "gib" => 1 << 30,
        "t" | "tib" => 1 << 40,
        _ => return Err(bad(&format!("unknown unit `{}`", suffix.trim()))),
    };
    // Digits and points alone: never NaN nor negative.
    let value: f64 = number.parse().map_err(|_| bad("not a number"))?;
    let bytes = value * scale as f64;
    if bytes < 1.0 {
        return Err(bad("the limit must be at least one byte"));
    }
    if bytes >= u64::MAX as f64 {
        return Err(bad("too large"));
    }
    Ok(bytes as u64)
}

/// A job's disk space, by part, bytes: upper bounds from the row counts and column widths
/// of what it writes (see [`crate::batch::job::disk_estimate`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DiskEstimate {
    /// The output files written at the end.
    pub outputs: u64,
    /// The checkpoints (a run's) or partials (a plan's shards) at their largest.
    pub checkpoints: u64,
    /// What is on disk already and is replaced (the checkpoint a run resumes from).
    pub replaced: u64,
}

impl DiskEstimate {
    /// The most the job has on disk at once, less what it replaces: a save writes the new
    /// checkpoint beside the old one before renaming it over it, and the outputs are
    /// written while the last checkpoint is still there (it goes once they are).
    pub fn total(&self) -> u64 {
        self.checkpoints.saturating_add(self.checkpoints.max(self.outputs)).saturating_sub(self.replaced)
    }

    /// Refuse the job when it would write more into `dir` (made if need be) than the
    /// filesystem there has free; where the free space cannot be asked, no check.
    pub fn check(&self, dir: &Path, what: &str) -> Result<()> {
        match free_disk_bytes(dir) {
            Some(free) => self.check_within(free, dir, what),
            None => Ok(()),
        }
    }

    /// [`DiskEstimate::check`] with `free` bytes free.
    fn check_within(&self, free: u64, dir: &Path, what: &str) -> Result<()> {
        if self.total() <= free {
            return Ok(());
        }
        Err(Error::Input(format!(
            "{what} would write up to {} into {} (outputs {}, checkpoints {}) and its filesystem has {} free: \
             nothing was run; free some space, choose a --out on a larger filesystem, or run fewer winds \
             (--winds) or envelope quantities (run.envelope_quantities)",
            size(self.total()),
            dir.display(),
            size(self.outputs),
            size(self.checkpoints),
            size(free)
        )))
    }
}

/// Bytes that an unprivileged process may still write on the filesystem of `path`, or of
/// its nearest existing folder (for a directory not made yet); `None` where the system
/// cannot say.
pub fn free_disk_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let existing = path.ancestors().map(|p| if p.as_os_str().is_empty() { Path::new(".") } else { p }).find(|p| p.exists())?;
    let c_path = std::ffi::CString::new(existing.as_os_str().as_bytes()).ok()?;
    // SAFETY: `statvfs` writes only into the struct it is given, and `c_path` is a
    // NUL-terminated string that outlives the call.
    let mut stat: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(c_path.as_ptr(), &mut stat) } != 0 {
        return None;
    }
    Some((stat.f_bavail as u64).saturating_mul(stat.f_frsize as u64))
}

/// Give the memory the allocator holds free back to the system. Freed blocks amid the
/// heap stay resident until then: without it the pilot's gigabytes (on models with many
/// envelope cells) would still count in the run's resident memory after the layout
/// replaced them. A no-op where the C library has no `malloc_trim`.
pub fn return_free_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: `malloc_trim` only returns unused pages of the allocator's own heaps.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// Bytes for messages: MiB below a GiB, GiB above.
fn size(bytes: u64) -> String {
    if bytes < 1 << 30 { format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64) } else { gib(bytes) }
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
    fn peaks_on_disk_hold_the_blocks_in_flight_and_one_gather() {
        // W2: 154 outputs, two threads with two blocks of 1,024 winds each.
        let (p, in_flight) = (154, 4 * 1024);
        let peaks = |winds: u64| Estimate::default().peaks_on_disk(in_flight, winds, p).peaks;
        let blocks = in_flight * p as u64 * PEAK_BYTES;
        // A million winds: a gather of GATHER_BYTES and 4 MB of sources beside the blocks.
        assert_eq!(peaks(1_000_000), blocks + GATHER_BYTES + 4_000_000);
        // Ten million winds: one output's maxima and minima (160 MB, more than GATHER_BYTES).
        assert_eq!(peaks(10_000_000), blocks + 160_000_000 + 40_000_000);
        // A thousand winds gather every output at once, 2.5 MB.
        assert_eq!(peaks(1000), blocks + 1000 * p as u64 * 16 + 4000);
        // A trillion winds: one output's maxima and minima alone are 16 TB.
        assert!(peaks(1_000_000_000_000) > 16_000_000_000_000);
    }

    #[test]
    fn the_default_job_fits_and_a_trillion_winds_do_not() {
        // The default vehicle: 3 states, 1 input, 19 outputs, 14,000 steps; 10,000 winds,
        // 8,400 envelope cells, 2 threads: a few hundred MiB.
        let job = Estimate::propagator(14_000, 3, 1, 19).run(10_000, 19, 8_400, 2);
        assert!(job.total() < 1 << 30, "{job:?}");
        assert!(job.check_within(4 << 30, MemoryLimit::NONE, "run").is_ok());
        // Window peaks of 100,000 winds: 8,400 × 100,000 × 4 bytes more than the run.
        let plain = Estimate::propagator(14_000, 3, 1, 19).run(100_000, 19, 8_400, 2);
        let wide = plain.with_window_peaks(100_000, 8_400);
        assert_eq!(wide.total() - plain.total(), 3_360_000_000);
        assert!(wide.check_within(3 << 30, MemoryLimit::NONE, "run").is_err());
        let huge = Estimate::propagator(14_000, 3, 1, 19).run(1_000_000_000_000, 19, 8_400, 2);
        let message = huge.check_within(24 << 30, MemoryLimit::NONE, "run configs/v.toml").unwrap_err().to_string();
        assert!(message.contains("per-wind peaks 990927") && message.contains("fewer winds"), "{message}");
        assert!(message.contains("and 24.00 GiB is free") && !message.contains("--max-memory"), "{message}");
    }

    #[test]
    fn a_microsecond_output_step_is_refused_for_its_propagator() {
        let steps = (140.0 / 1e-6) as usize;
        let message =
            Estimate::propagator(steps, 3, 1, 19).check_within(24 << 30, MemoryLimit::NONE, "simulate").unwrap_err();
        assert!(message.to_string().contains("longer analysis.output_step_s"), "{message}");
    }

    /// The limit counts when it is below the free memory, and the message says it is the
    /// limit that refused the job; above the free memory it changes nothing.
    #[test]
    fn a_memory_limit_below_the_free_memory_refuses_what_would_fit() {
        let job = Estimate::propagator(14_000, 3, 1, 19).run(10_000, 19, 8_400, 2);
        let limit = MemoryLimit::resolve(Some("64MiB")).unwrap();
        let message = job.check_within(24 << 30, limit, "run v.toml").unwrap_err().to_string();
        assert!(message.contains("--max-memory allows 0.06 GiB (24.00 GiB is free)"), "{message}");
        assert!(message.contains("or a larger --max-memory"), "{message}");
        assert!(job.check_within(24 << 30, MemoryLimit::resolve(Some("4G")).unwrap(), "run").is_ok());
        let above_free = job.check_within(1 << 20, MemoryLimit::resolve(Some("1T")).unwrap(), "run").unwrap_err();
        assert!(above_free.to_string().contains("and 0.00 GiB is free: nothing"), "{above_free}");
    }

    /// The disk estimate counts the checkpoint twice (old and new during a save) or beside
    /// the outputs, less the checkpoint resumed from; the refusal names every part.
    #[test]
    fn a_job_that_would_fill_the_disk_is_refused_with_the_estimate_and_the_free_space() {
        let job = DiskEstimate { outputs: 300 << 20, checkpoints: 100 << 20, replaced: 0 };
        assert_eq!(job.total(), 400 << 20);
        assert_eq!(DiskEstimate { outputs: 0, checkpoints: 100 << 20, replaced: 0 }.total(), 200 << 20);
        assert_eq!(DiskEstimate { replaced: 100 << 20, ..job }.total(), 300 << 20);
        assert!(job.check_within(400 << 20, Path::new("out"), "run").is_ok());
        let message = job.check_within(399 << 20, Path::new("out"), "run v.toml").unwrap_err().to_string();
        for fragment in ["run v.toml would write up to 400.0 MiB into out", "outputs 300.0 MiB", "checkpoints 100.0 MiB"] {
            assert!(message.contains(fragment), "{fragment}: {message}");
        }
        assert!(message.contains("has 399.0 MiB free: nothing was run"), "{message}");
    }

    /// The free space of a directory not made yet is its parent's, and it is some.
    #[test]
    fn free_disk_space_is_asked_of_the_nearest_existing_folder() {
        let dir = std::env::temp_dir();
        let free = free_disk_bytes(&dir).expect("the temporary folder's filesystem answers");
        assert!(free > 0);
        let below = free_disk_bytes(&dir.join("not/made/yet")).unwrap();
        assert!(below.abs_diff(free) < 1 << 30, "{below} vs {free}");
        assert!(free_disk_bytes(Path::new("relative-not-made")).is_some());
    }

    #[test]
    fn memory_sizes_read_in_bytes_and_powers_of_1024() {
        let bytes = |s: &str| MemoryLimit::resolve(Some(s)).unwrap().bytes().unwrap();
        assert_eq!(bytes("4294967296"), 4 << 30);
        assert_eq!(bytes("4GiB"), 4 << 30);
        assert_eq!(bytes("4g"), 4 << 30);
        assert_eq!(bytes("512 MiB"), 512 << 20);
        assert_eq!(bytes("1.5K"), 1536);
        assert_eq!(bytes("100B"), 100);
        assert_eq!(bytes("2T"), 2 << 40);
        assert_eq!(MemoryLimit::resolve(None).unwrap(), MemoryLimit::NONE);
        for (bad, why) in
            [("4XB", "unknown unit `XB`"), ("GiB", "not a number"), ("0", "at least one byte"), ("-1G", "unknown unit"), ("1e30", "unknown unit")]
        {
            let message = MemoryLimit::resolve(Some(bad)).unwrap_err().to_string();
            assert!(message.starts_with(&format!("--max-memory {bad}: ")) && message.contains(why), "{message}");
            assert!(message.contains("e.g. --max-memory 4GiB"), "{message}");
        }
        let huge = MemoryLimit::resolve(Some("99999999999T")).unwrap_err().to_string();
        assert!(huge.contains("too large"), "{huge}");
    }
}
