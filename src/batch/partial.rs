//! Partial results on disk: what a shard or an interrupted run has done, to merge or resume.
//!
//! A partial is self-describing and checked on read:
//!
//! ```text
//! WINDLOAD-PARTIAL\n                 magic
//! u64 header length, header          JSON: format version, engine version, config SHA-256,
//!                                    seed, winds, block size, layout hash, cells,
//!                                    counters, outputs, the done blocks, timing
//! body                               little-endian: the non-zero envelope counters in
//!                                    64 ranges of the counters, SECTIONS (per section its
//!                                    number of entries and bytes, then per counter the
//!                                    LEB128 varints of its index's distance from the
//!                                    previous one, or the section's start, and its
//!                                    count), exact tails per cell
//!                                    (cut to the tail size, most extreme
//!                                    first), per cell its fixed-point moment sums
//!                                    (2 × i128), range (2 × f64) and overflow flag, then
//!                                    per done block its sources, peaks, failures, its
//!                                    window peaks as f32 (empty unless
//!                                    `[run] window_peaks`) and, for an exact run, its
//!                                    cell values
//! XXH3-64 of all the above           8 bytes: a truncated or corrupted file is refused
//! ```
//!
//! A shard counts a few thousand winds into millions of counters, so most are zero and
//! the sparse counts keep partials small and quick to merge.
//!
//! The envelope layout of a plan is stored the same way (`layout.bin`: magic, the
//! layout's arrays, XXH3-64), and its hash is part of every partial's identity.
//!
//! A partial written by another engine version, config, seed, ensemble size, block size
//! or envelope layout is refused with the path and the field that differs.

use std::hash::Hasher;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use super::peaks::BlockPeaks;
use super::run::{BlockOutcome, Engine, RunState, Timing};
use super::spec::RunSpec;
use crate::error::{Error, Result};
use crate::io::{write_atomic, write_atomic_with};
use crate::propagate::Peak;
use crate::reduce::envelope::{CellLayout, EnvelopeCounts, SUB_BINS, add_low};

const MAGIC: &[u8] = b"WINDLOAD-PARTIAL\n";
const LAYOUT_MAGIC: &[u8] = b"WINDLOAD-LAYOUT\n";
/// Version of the partial and layout formats.
pub const FORMAT_VERSION: u32 = 4;

/// What a partial must agree on with the run that reads it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Identity {
    /// Partial format version.
    pub format_version: u32,
    /// The run it belongs to; its fields sit in the header beside the others.
    #[serde(flatten)]
    pub spec: RunSpec,
    /// XXH3-64 of the envelope layout's bytes (or `exact`).
    pub layout_hash: String,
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

/// Hash of a layout (XXH3-64 of the bytes [`write_layout`] writes), or `exact` for none.
/// The bytes are hashed as they are formed, never held: on a flexible vehicle in two
/// planes they are half a gigabyte, more than the run has room for beside the layout.
pub fn layout_hash(layout: Option<&CellLayout>) -> String {
    match layout {
        Some(layout) => {
            let hashed = write_layout_to(layout, HashingSink(twox_hash::XxHash3_64::new())).expect("a hash takes every byte");
            format!("{:016x}", hashed.0.finish())
        }
        None => hash_of_layout_bytes(None),
    }
}

/// [`layout_hash`] from the layout's bytes (as [`write_layout`] writes them).
fn hash_of_layout_bytes(bytes: Option<&[u8]>) -> String {
    match bytes {
        Some(b) => format!("{:016x}", checksum(b)),
        None => "exact".into(),
    }
}

/// A writer that only hashes what it is given.
struct HashingSink(twox_hash::XxHash3_64);

impl Write for HashingSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Write a layout's bytes to `out`: magic, its arrays, XXH3-64 of the above.
fn write_layout_to<W: Write>(layout: &CellLayout, out: W) -> std::io::Result<W> {
    let mut w = Writer::new(out);
    w.bytes(LAYOUT_MAGIC);
    w.u64(FORMAT_VERSION as u64);
    w.u64(layout.winds);
    w.f64s(&layout.edges);
    w.u32s(&layout.first_edge);
    w.u32_run(layout.edges.len(), layout.edge_counters_from_first());
    w.u32_run(2 * layout.brackets.len(), layout.brackets.iter().flatten().copied());
    w.u32s(&layout.first_bracket);
    w.u32s(&layout.tail);
    w.u32s(&layout.tail_floor);
    w.f64s(&layout.shift);
    w.u32_run(layout.moment_exponent.len(), layout.moment_exponent.iter().map(|&e| e as u32));
    w.finish()
}

/// Write `layout` (or, for an exact run, an empty file) atomically to `path`.
pub fn write_layout(path: &Path, layout: Option<&CellLayout>) -> Result<()> {
    match layout {
        Some(layout) => write_atomic_with(path, |out| write_layout_to(layout, out).map(drop)),
        None => write_atomic(path, &[]),
    }
}

/// Read a layout written by [`write_layout`], with its [`layout_hash`] (taken from the
/// file's bytes, which are the layout's: no need to lay it out again to hash it).
pub fn read_layout(path: &Path) -> Result<(Option<CellLayout>, String)> {
    let bytes = crate::io::check_regular_file(path)
        .and_then(|()| std::fs::read(path))
        .map_err(|e| Error::reading(format_args!("cannot read {}", path.display()), e))?;
    if bytes.is_empty() {
        return Ok((None, hash_of_layout_bytes(None)));
    }
    let mut r = Reader { path, kind: "layout", bytes: &bytes, at: 0 };
    let content = r.checked(LAYOUT_MAGIC)?;
    r.bytes = content;
    r.take(LAYOUT_MAGIC.len())?;
    if r.u64()? != FORMAT_VERSION as u64 {
        return Err(r.bad("another format version"));
    }
    // Edge counters are stored numbered from the layout's first counter.
    let (winds, edges, first_edge, edge_counter) = (r.u64()?, r.f64s()?, r.u32s()?, r.u32s()?);
    let mut layout = CellLayout {
        winds,
        edges,
        first_edge,
        edge_counter: Vec::new(),
        first_counter: Vec::new(),
        brackets: r.u32s()?.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        first_bracket: r.u32s()?,
        tail: r.u32s()?,
        tail_floor: r.u32s()?,
        shift: r.f64s()?,
        moment_exponent: r.u32s()?.into_iter().map(|e| e as i32).collect(),
        bracket_ends: Vec::new(),
    };
    let cells = layout.tail.len();
    let consistent = layout.first_edge.len() == cells + 1
        && layout.first_edge.windows(2).all(|w| w[1] >= w[0] + 2)
        && layout.first_bracket.len() == cells + 1
        && layout.tail_floor.len() == cells
        && layout.first_bracket.last().is_some_and(|&b| b as usize == layout.brackets.len())
        && layout.first_bracket.windows(2).all(|w| w[1] >= w[0])
        && (0..cells).all(|c| {
            let size = layout.first_edge[c + 1] - layout.first_edge[c];
            let brackets = &layout.brackets[layout.first_bracket[c] as usize..layout.first_bracket[c + 1] as usize];
            brackets.iter().all(|&[s, e]| 0 < s && s <= e && e + 1 < size) && layout.tail_floor[c] < size
        })
        && edge_counter.windows(2).all(|w| w[1] >= w[0])
        && layout.shift.len() == cells
        && layout.moment_exponent.len() == cells
        && layout.moment_exponent.iter().all(|e| e.abs() <= 480)
        && edge_counter.len() == layout.edges.len()
        && layout.first_edge.last().is_some_and(|&e| e as usize == layout.edges.len())
        // Each spacing of a cell has 1 to SUB_BINS bins, so that its bins number in 16 bits.
        && layout.first_edge.windows(2).all(|w| {
            let counters = &edge_counter[w[0] as usize..w[1] as usize];
            counters.windows(2).all(|c| c[1] > c[0] && c[1] - c[0] <= SUB_BINS as u32)
                && counters[counters.len() - 1] - counters[0] <= u16::MAX as u32
        });
    if consistent {
        layout.set_edge_counters_from_first(&edge_counter);
        layout.index_bracket_ends();
    }
    if !consistent || r.at != r.bytes.len() {
        return Err(r.bad("inconsistent arrays"));
    }
    Ok((Some(layout), hash_of_layout_bytes(Some(&bytes))))
}

/// The identity a run's partials must have; `layout_hash` from [`layout_hash`] or
/// [`read_layout`].
pub fn identity(engine: &Engine, layout_hash: String) -> Identity {
    Identity {
        format_version: FORMAT_VERSION,
        spec: RunSpec::of(engine),
        layout_hash,
        cells: engine.cells(),
        outputs: engine.propagator.p,
    }
}

/// Checksum of a partial's content: XXH3-64, fast enough not to weigh on merging many
/// large partials, and certain to change with truncation or a flipped byte in practice.
fn checksum(bytes: &[u8]) -> u64 {
    twox_hash::XxHash3_64::oneshot(bytes)
}

/// Bytes a [`Writer`] gathers before it hashes them and sends them on.
const WRITE_CHUNK: usize = 1 << 20;

/// Little-endian output of partials and layouts. Everything written goes to `out` and into
/// the XXH3-64 that ends the file ([`checksum`]) a chunk at a time, so a partial (every done
/// wind's peaks: gigabytes in a large run) is streamed to its file, never held whole. The
/// first error (of a write, or a count the format cannot hold) is kept and returned by
/// [`Writer::finish`].
struct Writer<W: Write> {
    out: W,
    buf: Vec<u8>,
    hash: twox_hash::XxHash3_64,
    error: Option<std::io::Error>,
}

impl<W: Write> Writer<W> {
    fn new(out: W) -> Writer<W> {
        Writer { out, buf: Vec::with_capacity(WRITE_CHUNK), hash: twox_hash::XxHash3_64::new(), error: None }
    }
    fn bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
        if self.buf.len() >= WRITE_CHUNK {
            self.send();
        }
    }
    fn send(&mut self) {
        self.hash.write(&self.buf);
        if self.error.is_none()
            && let Err(e) = self.out.write_all(&self.buf)
        {
            self.error = Some(e);
        }
        self.buf.clear();
    }
    /// The checksum of everything written, appended; the output, or the first error.
    fn finish(mut self) -> std::io::Result<W> {
        self.send();
        let digest = self.hash.finish();
        self.buf.extend_from_slice(&digest.to_le_bytes());
        self.send();
        self.error.map_or(Ok(self.out), Err)
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.bytes(&x.to_le_bytes());
        }
    }
    fn u32s(&mut self, v: &[u32]) {
        self.u32_run(v.len(), v.iter().copied());
    }
    /// `len` values from `values`, written as [`Self::u32s`] writes a slice of them.
    fn u32_run(&mut self, len: usize, values: impl Iterator<Item = u32>) {
        self.u64(len as u64);
        let mut written = 0;
        for x in values {
            self.bytes(&x.to_le_bytes());
            written += 1;
        }
        debug_assert_eq!(written, len, "a run writes the length it gives");
    }
    /// The counters of `counts` that hold a count (their true counts: see
    /// [`EnvelopeCounts::cell_counts`]) in [`SECTIONS`] ranges of indices, each: its number
    /// of entries and bytes, then per counter (distance from the previous index or the
    /// section's start, count). A count beyond 32 bits, which readers refuse, is an error.
    fn sparse(&mut self, counts: &EnvelopeCounts, layout: &CellLayout) {
        for section in 0..SECTIONS {
            let range = section_range(counts.counts.len(), section);
            let mut entries = Vec::new();
            let (mut previous, mut n, mut largest) = (range.start, 0u64, 0);
            counts.each_counted(layout, range, |at, c| {
                push_varint(&mut entries, (at - previous) as u64);
                push_varint(&mut entries, c);
                (previous, n, largest) = (at, n + 1, largest.max(c));
            });
            if largest > u32::MAX as u64 && self.error.is_none() {
                self.error = Some(std::io::Error::other(format!(
                    "an envelope counter holds {largest} values, more than a partial's 32-bit counts hold"
                )));
            }
            self.u64(n);
            self.u64(entries.len() as u64);
            self.bytes(&entries);
        }
    }
}

/// LEB128: seven bits per byte, low first, the high bit set on all but the last.
fn push_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// Sections of the sparse counts: merging adds one section of every partial at a time,
/// into a slice of the counters that stays in cache.
pub const SECTIONS: usize = 64;

/// The counter indices of `section` out of `len` counters.
pub fn section_range(len: usize, section: usize) -> std::ops::Range<usize> {
    (section * len / SECTIONS)..((section + 1) * len / SECTIONS)
}

/// A partial's sparse counts, read and checked but not yet added: each section's entries
/// and bytes.
pub struct SparseCounts {
    path: std::path::PathBuf,
    /// The layout's counters, which the sections cut.
    counters: usize,
    bytes: Vec<u8>,
    sections: Vec<(usize, std::ops::Range<usize>)>,
}

impl SparseCounts {
    /// Add section `section` into `counts`, the low bits of that section's counters,
    /// pushing the number (from the layout's first) of each counter for every time its
    /// low bits wrap to `carried` (for [`EnvelopeCounts::add_wraps`]).
    pub fn add_section(&self, section: usize, counts: &mut [u16], carried: &mut Vec<usize>) -> Result<()> {
        let (entries, range) = &self.sections[section];
        let mut r = Reader { path: &self.path, kind: "partial", bytes: &self.bytes[range.clone()], at: 0 };
        r.add_sparse(*entries, counts, section_range(self.counters, section).start, carried)?;
        if r.at != r.bytes.len() {
            return Err(r.bad("trailing bytes in a counter section"));
        }
        Ok(())
    }
}

/// Counters of one envelope cell that hold counts, at most (the layout is known only after
/// the pilot): about the memory estimate's share of a cell
/// ([`crate::resources::Estimate::run`]).
const COUNTERS_PER_CELL: u64 = 4096;
/// Bytes of a cell's moment sums in a partial: two i128 sums, two f64 range ends, a flag.
const MOMENT_BYTES: u64 = 16 * 2 + 8 * 2 + 1;

/// An upper bound of the bytes of a partial of the engine's `blocks`, as [`write`] writes it: per cell at most one sparse entry (3 bytes) per counter and per
/// wind and its tail, and its moment sums; per wind its source and peaks.
/// An exact run (no more winds than the pilot) keeps every cell's values instead of counts.
/// A failed wind's reason is not known before the run and counted empty. Measured: the
/// default vehicle's 10,000 winds write 59 MB, bounded by 147 MB.
pub fn bytes_bound(engine: &Engine, blocks: impl IntoIterator<Item = u64>) -> u64 {
    let (blocks, winds) = blocks.into_iter().fold((0, 0), |(n, w), b| {
        let range = engine.blocks.range(b);
        (n + 1, w + range.end - range.start)
    });
    let cells = engine.cells() as u64;
    let envelope = if engine.blocks.winds <= engine.pilot_winds {
        winds.saturating_mul(8) + 8
    } else {
        (3 * winds.min(COUNTERS_PER_CELL) + 8 * winds.min(crate::reduce::envelope::tail_max(engine.cells()))) + 8 + MOMENT_BYTES
    };
    let header = 4096 + 24 * blocks;
    let per_block = 48u64;
    let window_peaks = if engine.settings.window_peaks { 4 * cells } else { 0 };
    let per_wind = 4 + 32 * engine.propagator.p as u64 + 8 + window_peaks;
    (SECTIONS as u64 * 16 + header)
        .saturating_add(envelope.saturating_mul(cells))
        .saturating_add(per_block.saturating_mul(blocks))
        .saturating_add(per_wind.saturating_mul(winds))
        .saturating_add(MAGIC.len() as u64 + 16)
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
    write_atomic_with(path, |file| {
        let mut w = Writer::new(file);
        w.bytes(MAGIC);
        w.u64(header.len() as u64);
        w.bytes(&header);
        if let Some(c) = &state.counts {
            let layout = state.layout.as_deref().expect("counts come with a layout");
            w.sparse(c, layout);
            for (cell, t) in c.tails.iter().enumerate() {
                w.f64s(&t.most_extreme(layout.tail[cell] as usize));
            }
            let m = &c.moments;
            for ((sums, range), &overflowed) in m.sums.iter().zip(&m.range).zip(&m.overflowed) {
                for s in sums {
                    w.bytes(&s.to_le_bytes());
                }
                w.bytes(&range[0].to_le_bytes());
                w.bytes(&range[1].to_le_bytes());
                w.bytes(&[overflowed as u8]);
            }
        }
        for (outcome, kept) in state.blocks.values() {
            w.u64(outcome.sources.len() as u64);
            for s in &outcome.sources {
                w.bytes(&s.to_le_bytes());
            }
            let peaks = outcome.peaks.wind_major(identity.outputs).map_err(std::io::Error::other)?;
            for p in peaks.iter() {
                for x in [p.max.to_bits(), p.max_step as u64, p.min.to_bits(), p.min_step as u64] {
                    w.u64(x);
                }
            }
            w.u64(outcome.failures.len() as u64);
            for (index, reason) in &outcome.failures {
                w.u64(*index);
                w.u64(reason.len() as u64);
                w.bytes(reason.as_bytes());
            }
            w.u64(outcome.window_peaks.len() as u64);
            for x in &outcome.window_peaks {
                w.bytes(&x.to_le_bytes());
            }
            w.u64(kept.len() as u64);
            for values in kept {
                w.f64s(values);
            }
        }
        w.finish().map(drop)
    })
}

struct Reader<'a> {
    path: &'a Path,
    /// What the file is, for messages: `partial` or `layout`.
    kind: &'static str,
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn bad(&self, what: &str) -> Error {
        let fix = if self.kind == "partial" { "delete it to recompute its blocks" } else { "plan again" };
        Error::Input(format!("{}: not a readable windload {} ({what}); {fix}", self.path.display(), self.kind))
    }
    /// The content before the checksum, once magic and checksum are right.
    fn checked(&self, magic: &[u8]) -> Result<&'a [u8]> {
        let bytes = self.bytes;
        if bytes.len() < magic.len() + 8 + 8 || !bytes.starts_with(magic) {
            return Err(self.bad(&format!("no windload {} header", self.kind)));
        }
        let (content, digest) = bytes.split_at(bytes.len() - 8);
        if checksum(content).to_le_bytes() != digest {
            return Err(self.bad("checksum mismatch: the file is truncated or corrupted"));
        }
        Ok(content)
    }
    /// Add `entries` sparse counters (see [`Writer::sparse`]) into `counts`, the low bits
    /// of the counters from number `first` on, pushing a counter's number to `carried`
    /// each time they wrap (see [`SparseCounts::add_section`]). The common entry, a short
    /// distance and a count below 128, takes one byte each and is read without the
    /// general varint loop.
    fn add_sparse(&mut self, entries: usize, counts: &mut [u16], first: usize, carried: &mut Vec<usize>) -> Result<()> {
        // The cursor is a local (kept in a register), written back for the varint reader.
        let (mut i, mut at) = (self.at, 0usize);
        for _ in 0..entries {
            let (distance, count) = match self.bytes.get(i..i + 2) {
                Some(&[d, c]) if (d | c) < 0x80 => {
                    i += 2;
                    (d as u64, c as u64)
                }
                _ => {
                    self.at = i;
                    let entry = (self.varint()?, self.varint()?);
                    i = self.at;
                    entry
                }
            };
            at = usize::try_from(distance)
                .ok()
                .and_then(|d| at.checked_add(d))
                .filter(|&a| a < counts.len())
                .ok_or_else(|| self.bad("a counter index beyond the layout"))?;
            let count = u32::try_from(count).map_err(|_| self.bad("a count above u32"))?;
            let wrapped = add_low(&mut counts[at], count);
            if wrapped != 0 {
                carried.extend(std::iter::repeat_n(first + at, wrapped as usize));
            }
        }
        self.at = i;
        Ok(())
    }
    fn varint(&mut self) -> Result<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self.bytes.get(self.at).ok_or_else(|| self.bad("truncated"))?;
            self.at += 1;
            v |= ((b & 0x7f) as u64) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        Err(self.bad("a varint longer than 64 bits"))
    }
    fn u32s(&mut self) -> Result<Vec<u32>> {
        let n = self.len()?;
        Ok(self.take_items(n, 4)?.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes"))).collect())
    }
    /// The bytes of `n` items of `size` bytes each.
    fn take_items(&mut self, n: usize, size: usize) -> Result<&'a [u8]> {
        let len = n.checked_mul(size).ok_or_else(|| self.bad("truncated"))?;
        self.take(len)
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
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
        Ok(self.f64_iter()?.collect())
    }
    /// A length-prefixed run of f64, read as it is used.
    fn f64_iter(&mut self) -> Result<impl Iterator<Item = f64> + 'a> {
        let n = self.len()?;
        Ok(self.take_items(n, 8)?.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))))
    }
}

/// Read a partial and check that it belongs to the run with `expected` identity.
pub fn read(path: &Path, expected: &Identity, layout: Option<Arc<CellLayout>>) -> Result<RunState> {
    let mut state = RunState::new(layout);
    read_into(path, expected, &mut state)?;
    Ok(state)
}

/// Read a partial, check that it belongs to the run with `expected` identity, and add
/// it to `state` (counts in place, so merging many partials allocates nothing per
/// partial). On an error `state` is incomplete and must be dropped.
pub fn read_into(path: &Path, expected: &Identity, state: &mut RunState) -> Result<()> {
    let sparse = read_deferred(path, expected, state, &mut Vec::new())?;
    if let (Some(sparse), Some(c), Some(layout)) = (sparse, state.counts.as_mut(), state.layout.as_deref()) {
        let (len, mut carried) = (c.counts.len(), Vec::new());
        for section in 0..SECTIONS {
            sparse.add_section(section, &mut c.counts[section_range(len, section)], &mut carried)?;
        }
        c.add_wraps(layout, carried);
    }
    Ok(())
}

/// Like [`read_into`], but the envelope counts are returned to be added later (see
/// [`SparseCounts`]) instead of added to `state`, which may then hold tails alone.
/// The file is read into `buffer`, whose allocation a caller reading partials one after
/// another reuses (fresh pages for every file cost a fault each).
pub fn read_deferred(
    path: &Path,
    expected: &Identity,
    state: &mut RunState,
    buffer: &mut Vec<u8>,
) -> Result<Option<SparseCounts>> {
    use std::io::Read;
    let cannot = |e: std::io::Error| Error::reading(format_args!("cannot read partial {}", path.display()), e);
    buffer.clear();
    crate::io::open_input(path).and_then(|mut f| f.read_to_end(buffer)).map_err(cannot)?;
    let bytes = &buffer[..];
    let mut r = Reader { path, kind: "partial", bytes, at: 0 };
    r.bytes = r.checked(MAGIC)?;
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
    // The field named as in the header, where the spec's fields sit beside the others.
    macro_rules! same {
        ($($path:ident).+) => {
            if id.$($path).+ != expected.$($path).+ {
                let field = [$(stringify!($path)),+].last().copied().expect("a field");
                return Err(differs(field, format!("{:?}", id.$($path).+), format!("{:?}", expected.$($path).+)));
            }
        };
    }
    same!(format_version);
    same!(spec.engine_version);
    same!(spec.config_sha256);
    same!(spec.tables_sha256);
    same!(spec.seed);
    same!(spec.winds);
    same!(spec.block_size);
    same!(layout_hash);
    same!(cells);
    same!(outputs);
    let mut sparse = None;
    if let (Some(c), Some(layout)) = (state.counts.as_mut(), state.layout.as_deref()) {
        if header.counters != layout.counters() {
            return Err(r.bad("counter count"));
        }
        let mut sections = Vec::with_capacity(SECTIONS);
        let first = r.at;
        for _ in 0..SECTIONS {
            let entries = r.len()?;
            let n = r.len()?;
            let start = r.at - first;
            r.take(n)?;
            sections.push((entries, start..start + n));
        }
        let bytes = r.bytes[first..r.at].to_vec();
        sparse = Some(SparseCounts { path: path.to_path_buf(), counters: header.counters, bytes, sections });
        for (cell, tail) in c.tails.iter_mut().enumerate() {
            tail.merge_most_extreme_first(r.f64_iter()?, layout.tail[cell] as usize);
        }
        let mut moments = crate::reduce::moments::MomentSums::new(c.moments.sums.len());
        for cell in 0..moments.sums.len() {
            let bytes = r.take(MOMENT_BYTES as usize)?;
            let word = |i: usize| bytes[8 * i..8 * i + 8].try_into().expect("8 bytes");
            let half = |i: usize| i128::from_le_bytes(bytes[16 * i..16 * i + 16].try_into().expect("16 bytes"));
            moments.sums[cell] = [half(0), half(1)];
            moments.range[cell] = [f64::from_le_bytes(word(4)), f64::from_le_bytes(word(5))];
            moments.overflowed[cell] = match bytes[48] {
                0 => false,
                1 => true,
                _ => return Err(r.bad("a moment overflow flag")),
            };
        }
        c.moments.merge(&moments);
    }
    for &block in &header.blocks {
        let len = r.len()?;
        let sources =
            r.take_items(len, 4)?.chunks_exact(4).map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes"))).collect();
        let count = len.checked_mul(id.outputs).ok_or_else(|| r.bad("a block's peak count"))?;
        let peaks = r
            .take_items(count, 32)?
            .chunks_exact(32)
            .map(|p| {
                let word = |i: usize| u64::from_le_bytes(p[8 * i..8 * i + 8].try_into().expect("8 bytes"));
                Peak {
                    max: f64::from_bits(word(0)),
                    max_step: word(1) as u32,
                    min: f64::from_bits(word(2)),
                    min_step: word(3) as u32,
                }
            })
            .collect();
        let nfail = r.len()?;
        let mut failures = Vec::with_capacity(nfail);
        for _ in 0..nfail {
            let index = r.u64()?;
            let n = r.len()?;
            let reason = String::from_utf8(r.take(n)?.to_vec()).map_err(|_| r.bad("a failure reason is not UTF-8"))?;
            failures.push((index, reason));
        }
        let n = r.len()?;
        let window_peaks: Vec<f32> =
            r.take_items(n, 4)?.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))).collect();
        let kept = (0..r.len()?).map(|_| r.f64s()).collect::<Result<Vec<_>>>()?;
        if !(n == 0 || Some(n) == len.checked_mul(id.cells)) {
            return Err(r.bad("a block's window peaks"));
        }
        let outcome = BlockOutcome { block, sources, peaks: BlockPeaks::Held(peaks), failures, window_peaks };
        state.blocks.insert(block, (outcome, kept));
    }
    if r.at != r.bytes.len() {
        return Err(r.bad("trailing bytes"));
    }
    state.timing.add(&header.timing);
    Ok(sparse)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file written in many chunks ends with the checksum of all of it, as a reader
    /// computes it in one go.
    #[test]
    fn a_streamed_file_ends_with_the_checksum_of_its_bytes() {
        let mut w = Writer::new(Vec::new());
        let values: Vec<f64> = (0..3 * WRITE_CHUNK / 8 + 5).map(|i| i as f64 * 0.5).collect();
        w.f64s(&values);
        w.u64(7);
        let bytes = w.finish().unwrap();
        assert_eq!(bytes.len(), 8 + values.len() * 8 + 8 + 8);
        let (content, digest) = bytes.split_at(bytes.len() - 8);
        assert_eq!(u64::from_le_bytes(digest.try_into().unwrap()), checksum(content));
        assert_eq!(&content[16..24], &0.5f64.to_le_bytes());
    }

    /// A layout read back equals the one written, and the hash taken from the file's bytes
    /// is the layout's own; an empty file is the exact run's.
    #[test]
    fn layout_round_trip_keeps_layout_and_hash() {
        let pilot: Vec<f64> = (0..2048).map(|i| ((i * 37) % 2048) as f64 * 0.5).collect();
        let layout = CellLayout::from_pilot(vec![pilot.clone(), pilot], &[0.5, 0.99865], 100_000);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("layout.bin");
        write_layout(&path, Some(&layout)).unwrap();
        let (read, hash) = read_layout(&path).unwrap();
        assert_eq!(read.as_ref(), Some(&layout));
        assert_eq!(hash, layout_hash(Some(&layout)));
        write_layout(&path, None).unwrap();
        assert_eq!(read_layout(&path).unwrap(), (None, layout_hash(None)));
    }
}
