//! A plain little-endian byte layout for files windload writes and reads back itself (the
//! vehicle cache of `windload prepare`): numbers as their 8 bytes, so an `f64` comes back
//! with the bits it was written with, and every sequence led by its length.
//!
//! The layout knows no types: the writer and the reader of a file call the same methods
//! in the same order. A file whose bytes run out before the reader is done is reported as
//! [`Truncated`]; the caller knows which file and says what to do.

/// The bytes ran out before the value being read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Truncated;

/// Bytes being written.
#[derive(Debug, Default)]
pub struct Encoder {
    /// What has been written so far.
    pub bytes: Vec<u8>,
}

impl Encoder {
    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// A `usize`, as a `u64`.
    pub fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }

    /// An `f64`, its bits as they are.
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    /// A flag, one byte.
    pub fn bool(&mut self, v: bool) {
        self.bytes.push(v as u8);
    }

    /// An optional `f64`: a flag, then the value if there is one.
    pub fn opt_f64(&mut self, v: Option<f64>) {
        self.bool(v.is_some());
        if let Some(v) = v {
            self.f64(v);
        }
    }

    /// A text: its length in bytes, then its UTF-8.
    pub fn str(&mut self, s: &str) {
        self.usize(s.len());
        self.bytes.extend_from_slice(s.as_bytes());
    }

    /// `f64`s: their count, then each.
    pub fn f64s(&mut self, v: &[f64]) {
        self.usize(v.len());
        self.bytes.reserve(8 * v.len());
        for x in v {
            self.f64(*x);
        }
    }

    /// `usize`s: their count, then each.
    pub fn usizes(&mut self, v: &[usize]) {
        self.usize(v.len());
        for x in v {
            self.usize(*x);
        }
    }

    /// A sequence of items written by `item` (each at least one byte, as
    /// [`Decoder::seq`] takes them).
    pub fn seq<T>(&mut self, items: &[T], mut item: impl FnMut(&mut Self, &T)) {
        self.usize(items.len());
        for x in items {
            item(self, x);
        }
    }
}

/// Bytes being read, front to back.
#[derive(Debug)]
pub struct Decoder<'a> {
    bytes: &'a [u8],
}

impl<'a> Decoder<'a> {
    /// Read `bytes` from their start.
    pub fn new(bytes: &'a [u8]) -> Decoder<'a> {
        Decoder { bytes }
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len()
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], Truncated> {
        if n > self.bytes.len() {
            return Err(Truncated);
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    /// A `u64`.
    pub fn u64(&mut self) -> Result<u64, Truncated> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }

    /// A `usize`; one beyond this machine's is as good as bytes run out, since nothing of
    /// that count could follow.
    pub fn usize(&mut self) -> Result<usize, Truncated> {
        usize::try_from(self.u64()?).map_err(|_| Truncated)
    }

    /// An `f64`.
    pub fn f64(&mut self) -> Result<f64, Truncated> {
        Ok(f64::from_bits(self.u64()?))
    }

    /// A flag.
    pub fn bool(&mut self) -> Result<bool, Truncated> {
        Ok(self.take(1)?[0] != 0)
    }

    /// An optional `f64`.
    pub fn opt_f64(&mut self) -> Result<Option<f64>, Truncated> {
        Ok(if self.bool()? { Some(self.f64()?) } else { None })
    }

    /// A text (text that is not UTF-8 is as unreadable as a cut one).
    pub fn str(&mut self) -> Result<String, Truncated> {
        let n = self.usize()?;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| Truncated)
    }

    /// A count of items of `item_bytes` each, checked against the bytes left before any
    /// memory is taken for them.
    fn count(&mut self, item_bytes: usize) -> Result<usize, Truncated> {
        let n = self.usize()?;
        if n.checked_mul(item_bytes).is_none_or(|b| b > self.bytes.len()) {
            return Err(Truncated);
        }
        Ok(n)
    }

    /// `f64`s.
    pub fn f64s(&mut self) -> Result<Vec<f64>, Truncated> {
        let n = self.count(8)?;
        let raw = self.take(8 * n)?;
        Ok(raw.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes"))).collect())
    }

    /// `usize`s.
    pub fn usizes(&mut self) -> Result<Vec<usize>, Truncated> {
        let n = self.count(8)?;
        (0..n).map(|_| self.usize()).collect()
    }

    /// A sequence of items read by `item` (each at least one byte).
    pub fn seq<T>(&mut self, mut item: impl FnMut(&mut Self) -> Result<T, Truncated>) -> Result<Vec<T>, Truncated> {
        let n = self.count(1)?;
        (0..n).map(|_| item(self)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every value comes back as written (an `f64` bit for bit, −0 and NaN included), and
    /// a cut anywhere is [`Truncated`], never a panic or a wrong value.
    #[test]
    fn values_round_trip_and_a_cut_is_truncated() {
        let mut e = Encoder::default();
        e.u64(7);
        e.f64(-0.0);
        e.opt_f64(None);
        e.opt_f64(Some(f64::NAN));
        e.str("bending_moment");
        e.f64s(&[1.5, f64::MIN_POSITIVE]);
        e.usizes(&[3, 1]);
        e.seq(&["a", "bc"], |e, s| e.str(s));
        let read = |bytes: &[u8]| -> Result<_, Truncated> {
            let mut d = Decoder::new(bytes);
            let v = (d.u64()?, d.f64()?.to_bits(), d.opt_f64()?, d.opt_f64()?.map(f64::is_nan), d.str()?);
            let rest = (d.f64s()?, d.usizes()?, d.seq(|d| d.str())?);
            Ok((v, rest, d.remaining()))
        };
        let (v, rest, left) = read(&e.bytes).unwrap();
        assert_eq!(v, (7, (-0.0f64).to_bits(), None, Some(true), "bending_moment".to_string()));
        assert_eq!(rest, (vec![1.5, f64::MIN_POSITIVE], vec![3, 1], vec!["a".to_string(), "bc".to_string()]));
        assert_eq!(left, 0);
        for cut in 0..e.bytes.len() {
            assert_eq!(read(&e.bytes[..cut]).err(), Some(Truncated), "cut at {cut}");
        }
        // A count far beyond the bytes left takes no memory for it.
        let mut huge = Encoder::default();
        huge.u64(u64::MAX / 4);
        assert_eq!(Decoder::new(&huge.bytes).f64s(), Err(Truncated));
    }
}
