//! Hints that bring memory into cache ahead of its use, without waiting for it: loads the
//! processor would otherwise wait on, where the hardware prefetcher does not see them
//! coming (short runs, or addresses read from memory). A hint changes no value and never
//! faults (on a page not yet mapped it does nothing), and is left out off x86-64.

/// Bytes of a cache line.
pub const LINE_BYTES: usize = 64;

/// Where a hint brings the lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hint {
    /// Into the first-level cache, for reading soon.
    L1,
    /// Into the second-level cache, for reading a little later.
    L2,
    /// Into the first-level cache, owned for writing (a write then waits for no other core).
    Write,
}

/// Bring every cache line of `values` into cache as `hint` says.
#[inline(always)]
pub fn prefetch<T>(values: &[T], hint: Hint) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_ET0, _MM_HINT_T0, _MM_HINT_T1, _mm_prefetch};
        let start = values.as_ptr() as usize;
        let end = start + std::mem::size_of_val(values);
        let mut line = start & !(LINE_BYTES - 1);
        while line < end {
            let at = values.as_ptr().cast::<i8>().wrapping_add(line.wrapping_sub(start));
            // SAFETY: a prefetch never faults and writes nothing; the line holds part of `values`.
            unsafe {
                match hint {
                    Hint::L1 => _mm_prefetch::<_MM_HINT_T0>(at),
                    Hint::L2 => _mm_prefetch::<_MM_HINT_T1>(at),
                    Hint::Write => _mm_prefetch::<_MM_HINT_ET0>(at),
                }
            }
            line += LINE_BYTES;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (values, hint);
}
