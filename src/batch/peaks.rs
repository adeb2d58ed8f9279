//! Every wind's peaks, held until the run writes them: in memory, or on disk for a large run.
//!
//! Design loads are exact percentiles over all winds, so a run keeps each wind's peak of
//! every output to its end: 24 bytes a peak, 0.37 GB for the flexible two-plane vehicle at
//! 100,000 winds and 37 GB at ten million. Past [`PEAKS_HELD_MAX`] a run writes each
//! finished block's peaks to one unnamed temporary file instead ([`PeakSpill`]), output by
//! output, so that the design loads read a few outputs of every block at a time and
//! `peaks.parquet` one block at a time; what it holds no longer grows with the winds.

use std::borrow::Cow;
use std::fs::File;
use std::ops::Range;
use std::os::unix::fs::FileExt;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};
use crate::propagate::Peak;

/// Most bytes of per-wind peaks a run holds in memory (as estimated, with the columns
/// they are written from); a run with more keeps them on disk. Small, because held peaks
/// add to the envelope state: with 256 MiB, W2 at 30,000 winds peaked at 1,015-1,023 MiB
/// against 932 MiB with them on disk, and the file costs no speed (W1 at 100,000 winds).
pub const PEAKS_HELD_MAX: u64 = 64 << 20;

/// Bytes of a peak in the spill: max and min as f64 bits, then their two steps as u32.
const RECORD: usize = 24;

/// The unnamed file a run's peaks go to: made in the temporary directory (`TMPDIR`, the
/// node's scratch under a batch system) and unlinked at once, so it takes no name, is
/// never left behind, and its space is returned when the run ends however it ends.
#[derive(Debug)]
pub struct PeakSpill {
    file: File,
    /// Bytes written or reserved so far: each block's peaks go after the ones before.
    end: Mutex<u64>,
    /// Where the file was made, for messages.
    dir: PathBuf,
}

impl PeakSpill {
    /// A new, empty spill in the temporary directory.
    pub fn new() -> Result<Arc<PeakSpill>> {
        static MADE: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir();
        let name = format!(".windload-peaks-{}-{}", std::process::id(), MADE.fetch_add(1, Ordering::Relaxed));
        let path = dir.join(name);
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| Error::writing(&path, e))?;
        std::fs::remove_file(&path).map_err(|e| Error::writing(&path, e))?;
        Ok(Arc::new(PeakSpill { file, end: Mutex::new(0), dir }))
    }

    /// Refuse a run whose `winds` winds' peaks of `p` outputs would not fit in the free
    /// space of the temporary directory, before anything runs.
    pub fn check_room(winds: u64, p: usize, what: &str) -> Result<()> {
        let dir = std::env::temp_dir();
        let need = winds.saturating_mul(p as u64).saturating_mul(RECORD as u64);
        match crate::resources::free_disk_bytes(&dir) {
            Some(free) if free < need => Err(Error::Input(format!(
                "{what} keeps its per-wind peaks ({} MB) in a temporary file in {}, whose filesystem has {} MB \
                 free: nothing was run; set TMPDIR to a folder on a larger filesystem, or run fewer winds (--winds)",
                need / 1_000_000,
                dir.display(),
                free / 1_000_000
            ))),
            _ => Ok(()),
        }
    }

    /// Write a block's `peaks` (wind-major, `p` outputs) and give where they are.
    /// Workers call it side by side: each reserves its range, then writes it unlocked.
    pub fn put(self: &Arc<Self>, peaks: &[Peak], p: usize) -> Result<BlockPeaks> {
        let winds = peaks.len() / p.max(1);
        let mut bytes = Vec::with_capacity(peaks.len() * RECORD);
        for j in 0..p {
            for pk in peaks[j..].iter().step_by(p) {
                bytes.extend_from_slice(&pk.max.to_le_bytes());
                bytes.extend_from_slice(&pk.min.to_le_bytes());
                bytes.extend_from_slice(&pk.max_step.to_le_bytes());
                bytes.extend_from_slice(&pk.min_step.to_le_bytes());
            }
        }
        let at = {
            let mut end = self.end.lock().expect("spill end");
            let at = *end;
            *end += bytes.len() as u64;
            at
        };
        self.file.write_all_at(&bytes, at).map_err(|e| self.failed(e))?;
        Ok(BlockPeaks::Spilled { spill: Arc::clone(self), at, winds })
    }

    /// The peaks of `outputs` of a block `winds` long spilled at `at`, output-major.
    fn read(&self, at: u64, winds: usize, outputs: Range<usize>) -> Result<Vec<Peak>> {
        let mut bytes = vec![0u8; outputs.len() * winds * RECORD];
        let from = at + (outputs.start * winds * RECORD) as u64;
        self.file.read_exact_at(&mut bytes, from).map_err(|e| self.failed(e))?;
        let word = |b: &[u8]| u64::from_le_bytes(b.try_into().expect("8 bytes"));
        let half = |b: &[u8]| u32::from_le_bytes(b.try_into().expect("4 bytes"));
        Ok(bytes
            .chunks_exact(RECORD)
            .map(|r| Peak {
                max: f64::from_bits(word(&r[..8])),
                min: f64::from_bits(word(&r[8..16])),
                max_step: half(&r[16..20]),
                min_step: half(&r[20..24]),
            })
            .collect())
    }

    fn failed(&self, e: std::io::Error) -> Error {
        let why = format!("the run's per-wind peaks, kept in an unnamed temporary file there: {e}");
        Error::writing(&self.dir, std::io::Error::new(e.kind(), why))
    }
}

/// One block's peaks: in memory, or where its [`PeakSpill`] put them.
#[derive(Debug, Clone)]
pub enum BlockPeaks {
    /// Wind-major (`wind · p + output`).
    Held(Vec<Peak>),
    /// Output-major (`output · winds + wind`) in `spill` from byte `at`.
    Spilled {
        /// The run's spill.
        spill: Arc<PeakSpill>,
        /// First byte.
        at: u64,
        /// Winds of the block.
        winds: usize,
    },
}

impl BlockPeaks {
    /// The peaks of a block just simulated, which holds them.
    pub fn held(&self) -> &[Peak] {
        match self {
            BlockPeaks::Held(peaks) => peaks,
            BlockPeaks::Spilled { .. } => unreachable!("a simulated block holds its peaks until it is put in a spill"),
        }
    }

    /// Every peak, wind-major (`wind · p + output`), with `p` outputs.
    pub fn wind_major(&self, p: usize) -> Result<Cow<'_, [Peak]>> {
        match self {
            BlockPeaks::Held(peaks) => Ok(Cow::Borrowed(peaks)),
            BlockPeaks::Spilled { spill, at, winds } => {
                let by_output = spill.read(*at, *winds, 0..p)?;
                Ok(Cow::Owned((0..winds * p).map(|i| by_output[(i % p) * winds + i / p]).collect()))
            }
        }
    }

    /// Call `each(output, peaks)` with every wind's peak, in wind order, of each of
    /// `outputs` (of `p`), in order.
    pub fn each_output(&self, p: usize, outputs: Range<usize>, mut each: impl FnMut(usize, &[Peak])) -> Result<()> {
        match self {
            BlockPeaks::Held(peaks) => {
                let mut column = Vec::with_capacity(peaks.len() / p.max(1));
                for j in outputs {
                    column.clear();
                    column.extend(peaks[j..].iter().step_by(p));
                    each(j, &column);
                }
            }
            BlockPeaks::Spilled { spill, at, winds } => {
                let first = outputs.start;
                let peaks = spill.read(*at, *winds, outputs.clone())?;
                for j in outputs {
                    each(j, &peaks[(j - first) * winds..(j - first + 1) * winds]);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn peak(w: usize, j: usize) -> Peak {
        let v = (w * 10 + j) as f64;
        Peak { max: v + 0.5, min: -v, max_step: (w + j) as u32, min_step: u32::MAX - j as u32 }
    }

    #[test]
    fn spilled_blocks_read_back_bit_for_bit_in_both_orders() {
        let (p, winds) = (3, 5);
        let spill = PeakSpill::new().unwrap();
        let blocks: Vec<Vec<Peak>> =
            (0..2).map(|b| (0..winds * p).map(|i| peak(b * 100 + i / p, i % p)).collect()).collect();
        // Put side by side from two threads: each block's place is its own.
        let put: Vec<BlockPeaks> = std::thread::scope(|s| {
            let handles: Vec<_> = blocks.iter().map(|b| s.spawn(|| spill.put(b, p).unwrap())).collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (held, spilled) in blocks.iter().zip(&put) {
            assert_eq!(spilled.wind_major(p).unwrap().as_ref(), held.as_slice());
            let held = BlockPeaks::Held(held.clone());
            for block in [&held, spilled] {
                let mut seen = Vec::new();
                block.each_output(p, 1..3, |j, peaks| seen.push((j, peaks.to_vec()))).unwrap();
                let want: Vec<(usize, Vec<Peak>)> =
                    (1..3).map(|j| (j, held.held()[j..].iter().step_by(p).copied().collect())).collect();
                assert_eq!(seen, want);
            }
        }
    }
}
