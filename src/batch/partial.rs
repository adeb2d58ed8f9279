//! Partial results on disk: what a shard or an interrupted run has done, to merge or resume.
//!
//! A partial is self-describing and checked on read:
//!
//! ```text
//! WINDLOAD-PARTIAL\n                 magic
//! u64 header length, header          JSON: format version, engine version, config SHA-256,
//!                                    seed, winds, block size, layout SHA-256, cells,
//!                                    counters, outputs, the done blocks, timing
//! body                               little-endian: envelope counts (u32), exact tails per
//!                                    cell, then per done block its sources, peaks,
//!                                    failures, moment sums, ranges (and, for an exact
//!                                    run, its cell values)
//! XXH3-64 of all the above           8 bytes: a truncated or corrupted file is refused
//! ```
//!
//! A partial written by another engine version, config, seed, ensemble size, block size
//! or envelope layout is refused with the path and the field that differs.

use std::path::Path;

use sha2::{Digest, Sha256};

use super::envelope::{CellLayout, Tail};
use super::run::{BlockOutcome, Engine, RunState, Timing};
use crate::config::hex;
use crate::error::{Error, Result};
use crate::propagate::Peak;

const MAGIC: &[u8] = b"WINDLOAD-PARTIAL\n";
/// Version of the partial format.
pub const FORMAT_VERSION: u32 = 1;

/// What a partial must agree on with the run that reads it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Identity {
    /// Partial format version.
    pub format_version: u32,
    /// Engine version that wrote it.
    pub engine_version: String,
    /// SHA-256 of the config text.
    pub config_sha256: String,
    /// Master seed.
    pub seed: u64,
    /// Ensemble size.
    pub winds: u64,
    /// Winds per block.
    pub block_size: u64,
    /// SHA-256 of the envelope layout (or `exact`).
    pub layout_sha256: String,
    /// Envelope cells.
    pub cells: usize,
    /// Model outputs.
    pub outputs: usize,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    identity: Identity,
    counters: usize,
    blocks: Vec<u64>,
    timing: Timing,
}

/// SHA-256 of a layout (its JSON), or `exact` for none.
pub fn layout_sha256(layout: Option<&CellLayout>) -> String {
    match layout {
        Some(l) => hex(&Sha256::digest(serde_json::to_vec(l).expect("layout serialises"))),
        None => "exact".into(),
    }
}

/// The identity a run's partials must have.
pub fn identity(engine: &Engine, layout: Option<&CellLayout>) -> Identity {
    Identity {
        format_version: FORMAT_VERSION,
        engine_version: env!("CARGO_PKG_VERSION").into(),
        config_sha256: engine.setup.sha256.clone(),
        seed: engine.ensemble.seed(),
        winds: engine.blocks.winds,
        block_size: engine.blocks.block_size,
        layout_sha256: layout_sha256(layout),
        cells: engine.cells(),
        outputs: engine.propagator.p,
    }
}

/// Checksum of a partial's content: XXH3-64, fast enough not to weigh on merging many
/// large partials, and certain to change with truncation or a flipped byte in practice.
fn checksum(bytes: &[u8]) -> u64 {
    twox_hash::XxHash3_64::oneshot(bytes)
}

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// Write `state` atomically (temporary name, then rename).
pub fn write(path: &Path, identity: &Identity, state: &RunState) -> Result<()> {
    let header = Header {
        identity: identity.clone(),
        counters: state.counts.as_ref().map_or(0, |c| c.counts.len()),
        blocks: state.blocks.keys().copied().collect(),
        timing: state.timing,
    };
    let header = serde_json::to_vec(&header).expect("header serialises");
    let mut w = Writer(Vec::with_capacity(MAGIC.len() + header.len() + (1 << 20)));
    w.0.extend_from_slice(MAGIC);
    w.u64(header.len() as u64);
    w.0.extend_from_slice(&header);
    if let Some(c) = &state.counts {
        for x in &c.counts {
            w.0.extend_from_slice(&x.to_le_bytes());
        }
        for t in &c.tails {
            w.f64s(t.values());
        }
    }
    for (outcome, kept) in state.blocks.values() {
        w.u64(outcome.sources.len() as u64);
        for s in &outcome.sources {
            w.0.extend_from_slice(&s.to_le_bytes());
        }
        for p in &outcome.peaks {
            for x in [p.max.to_bits(), p.max_step as u64, p.min.to_bits(), p.min_step as u64] {
                w.u64(x);
            }
        }
        w.u64(outcome.failures.len() as u64);
        for (index, reason) in &outcome.failures {
            w.u64(*index);
            w.u64(reason.len() as u64);
            w.0.extend_from_slice(reason.as_bytes());
        }
        let flat = |pairs: &[[f64; 2]]| pairs.iter().flatten().copied().collect::<Vec<f64>>();
        w.f64s(&flat(&outcome.sums));
        w.f64s(&flat(&outcome.range));
        w.u64(kept.len() as u64);
        for values in kept {
            w.f64s(values);
        }
    }
    let digest = checksum(&w.0);
    w.0.extend_from_slice(&digest.to_le_bytes());
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, &w.0).map_err(|e| Error::writing(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::writing(path, e))
}

struct Reader<'a> {
    path: &'a Path,
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn bad(&self, what: &str) -> Error {
        Error::Input(format!("{}: not a readable windload partial ({what}); delete it to recompute its blocks", self.path.display()))
    }
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| self.bad("truncated"))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    fn len(&mut self) -> Result<usize> {
        let n = self.u64()? as usize;
        if n > self.bytes.len() {
            return Err(self.bad("a length beyond the file"));
        }
        Ok(n)
    }
    fn f64s(&mut self) -> Result<Vec<f64>> {
        let n = self.len()?;
        Ok(self.take(8 * n)?.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
    }
    fn pairs(&mut self) -> Result<Vec<[f64; 2]>> {
        Ok(self.f64s()?.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
    }
}

/// Read a partial and check that it belongs to the run with `expected` identity.
pub fn read(path: &Path, expected: &Identity, layout: Option<CellLayout>) -> Result<RunState> {
    let bytes = std::fs::read(path).map_err(|e| Error::Input(format!("cannot read partial {}: {e}", path.display())))?;
    let mut r = Reader { path, bytes: &bytes, at: 0 };
    if bytes.len() < MAGIC.len() + 8 + 8 || !bytes.starts_with(MAGIC) {
        return Err(r.bad("no windload partial header"));
    }
    let (content, digest) = bytes.split_at(bytes.len() - 8);
    if checksum(content).to_le_bytes() != digest {
        return Err(r.bad("checksum mismatch: the file is truncated or corrupted"));
    }
    r.bytes = content;
    r.take(MAGIC.len())?;
    let n = r.len()?;
    let header: Header = serde_json::from_slice(r.take(n)?).map_err(|e| r.bad(&format!("header: {e}")))?;
    let id = &header.identity;
    let differs = |field: &str, theirs: String, ours: String| {
        Error::Input(format!(
            "{}: partial written for another run: {field} is {theirs} there but {ours} here; \
             delete it (or use the command, config and seed it was written with)",
            path.display()
        ))
    };
    macro_rules! same {
        ($field:ident) => {
            if id.$field != expected.$field {
                return Err(differs(stringify!($field), format!("{:?}", id.$field), format!("{:?}", expected.$field)));
            }
        };
    }
    same!(format_version);
    same!(engine_version);
    same!(config_sha256);
    same!(seed);
    same!(winds);
    same!(block_size);
    same!(layout_sha256);
    same!(cells);
    same!(outputs);
    let mut state = RunState::new(layout);
    if let Some(c) = state.counts.as_mut() {
        if header.counters != c.counts.len() {
            return Err(r.bad("counter count"));
        }
        let raw = r.take(4 * header.counters)?;
        for (x, b) in c.counts.iter_mut().zip(raw.chunks_exact(4)) {
            *x = u32::from_le_bytes(b.try_into().expect("4 bytes"));
        }
        let layout = state.layout.as_ref().expect("counts come with a layout");
        let mut tails = Vec::with_capacity(id.cells);
        for cell in 0..id.cells {
            tails.push(Tail::from_values(cell % 2 == 1, r.f64s()?, layout.tail[cell] as usize));
        }
        c.tails = tails;
    }
    for &block in &header.blocks {
        let len = r.len()?;
        let sources = r.take(4 * len)?.chunks_exact(4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes"))).collect();
        let mut peaks = Vec::with_capacity(len * id.outputs);
        for _ in 0..len * id.outputs {
            let (max, max_step, min, min_step) = (r.u64()?, r.u64()?, r.u64()?, r.u64()?);
            peaks.push(Peak { max: f64::from_bits(max), max_step: max_step as usize, min: f64::from_bits(min), min_step: min_step as usize });
        }
        let nfail = r.len()?;
        let mut failures = Vec::with_capacity(nfail);
        for _ in 0..nfail {
            let index = r.u64()?;
            let n = r.len()?;
            let reason = String::from_utf8(r.take(n)?.to_vec()).map_err(|_| r.bad("a failure reason is not UTF-8"))?;
            failures.push((index, reason));
        }
        let (sums, range) = (r.pairs()?, r.pairs()?);
        let kept = (0..r.len()?).map(|_| r.f64s()).collect::<Result<Vec<_>>>()?;
        if sums.len() != id.cells || range.len() != id.cells {
            return Err(r.bad("block sums"));
        }
        state.blocks.insert(block, (BlockOutcome { block, sources, peaks, failures, sums, range }, kept));
    }
    if r.at != r.bytes.len() {
        return Err(r.bad("trailing bytes"));
    }
    state.timing = header.timing;
    Ok(state)
}

