//! The vector operations of the lane kernel, written with explicit instructions.
//!
//! The kernel's inner loops are small register-blocked products (a task's outputs times
//! the states it reads, a tile of state rows times the states of their block). Left to the
//! compiler's vectoriser, loops of the same shape came out either as vector code with a
//! bounds check and an address computation per coefficient, or, once those were taken out,
//! as scalar code through the stack. Written against [`Simd`], every sum, product and
//! running extreme is one instruction on a vector held in a register, whatever the
//! vectoriser makes of the loops around them.
//!
//! Each operation is the rounded IEEE operation of its scalar twin, lane by lane: a product
//! then a sum (never fused), and `max`/`min` as the selects the scalar reference makes
//! (`if a > b { a } else { b }`), which is what `maxpd`/`minpd` compute, so every
//! implementation gives the same bits.

/// A vector unit: a zero-sized handle whose existence says the processor has it.
pub(super) trait Simd: Copy {
    /// A vector of [`Self::LANES`] values.
    type V: Copy;
    /// Values per vector.
    const LANES: usize;
    /// Every lane `a`.
    fn splat(self, a: f64) -> Self::V;
    /// The first [`Self::LANES`] values of `x`.
    fn load(self, x: &[f64]) -> Self::V;
    /// Into the first [`Self::LANES`] values of `out`.
    fn store(self, v: Self::V, out: &mut [f64]);
    /// `a + b`, lane by lane.
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    /// `a · b`, lane by lane.
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    /// `if a > b { a } else { b }`, lane by lane.
    fn max(self, a: Self::V, b: Self::V) -> Self::V;
    /// `if a < b { a } else { b }`, lane by lane.
    fn min(self, a: Self::V, b: Self::V) -> Self::V;

    /// `acc + a · x`: the product rounded, then the sum.
    #[inline(always)]
    fn add_product(self, acc: Self::V, a: Self::V, x: Self::V) -> Self::V {
        self.add(acc, self.mul(a, x))
    }
}

/// Any processor: arrays of 8 values, lane loops the compiler vectorises as it can.
#[derive(Clone, Copy)]
pub(super) struct Portable;

impl Simd for Portable {
    type V = [f64; 8];
    const LANES: usize = 8;
    #[inline(always)]
    fn splat(self, a: f64) -> [f64; 8] {
        [a; 8]
    }
    #[inline(always)]
    fn load(self, x: &[f64]) -> [f64; 8] {
        x[..8].try_into().expect("8 values")
    }
    #[inline(always)]
    fn store(self, v: [f64; 8], out: &mut [f64]) {
        out[..8].copy_from_slice(&v);
    }
    #[inline(always)]
    fn add(self, a: [f64; 8], b: [f64; 8]) -> [f64; 8] {
        std::array::from_fn(|l| a[l] + b[l])
    }
    #[inline(always)]
    fn mul(self, a: [f64; 8], b: [f64; 8]) -> [f64; 8] {
        std::array::from_fn(|l| a[l] * b[l])
    }
    #[inline(always)]
    fn max(self, a: [f64; 8], b: [f64; 8]) -> [f64; 8] {
        std::array::from_fn(|l| if a[l] > b[l] { a[l] } else { b[l] })
    }
    #[inline(always)]
    fn min(self, a: [f64; 8], b: [f64; 8]) -> [f64; 8] {
        std::array::from_fn(|l| if a[l] < b[l] { a[l] } else { b[l] })
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use x86::{Avx2, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::Simd;

    /// AVX-512F: 8 values a vector, 32 registers.
    #[derive(Clone, Copy)]
    pub(in crate::propagate) struct Avx512(());

    impl Avx512 {
        /// The handle, where the processor has AVX-512F.
        pub(in crate::propagate) fn detect() -> Option<Avx512> {
            std::arch::is_x86_feature_detected!("avx512f").then_some(Avx512(()))
        }
    }

    /// AVX2 (with AVX): 4 values a vector, 16 registers.
    #[derive(Clone, Copy)]
    pub(in crate::propagate) struct Avx2(());

    impl Avx2 {
        /// The handle, where the processor has AVX2 and AVX.
        pub(in crate::propagate) fn detect() -> Option<Avx2> {
            (std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("avx"))
                .then_some(Avx2(()))
        }
    }

    /// The [`Simd`] of a unit from its instructions, the same for each width.
    macro_rules! unit {
        ($unit:ident, $v:ty, $lanes:literal, $set1:ident, $loadu:ident, $storeu:ident, $add:ident, $mul:ident, $max:ident, $min:ident) => {
            // SAFETY (every `unsafe` block of this impl): the unit's handle exists only
            // where the processor has its instructions (its `detect`), and the loads and
            // stores stay within their slices (bounds-checked to `LANES` values).
            impl Simd for $unit {
                type V = $v;
                const LANES: usize = $lanes;
                #[inline(always)]
                fn splat(self, a: f64) -> $v {
                    unsafe { $set1(a) }
                }
                #[inline(always)]
                fn load(self, x: &[f64]) -> $v {
                    let x = &x[..$lanes];
                    unsafe { $loadu(x.as_ptr()) }
                }
                #[inline(always)]
                fn store(self, v: $v, out: &mut [f64]) {
                    let out = &mut out[..$lanes];
                    unsafe { $storeu(out.as_mut_ptr(), v) }
                }
                #[inline(always)]
                fn add(self, a: $v, b: $v) -> $v {
                    unsafe { $add(a, b) }
                }
                #[inline(always)]
                fn mul(self, a: $v, b: $v) -> $v {
                    unsafe { $mul(a, b) }
                }
                #[inline(always)]
                fn max(self, a: $v, b: $v) -> $v {
                    unsafe { $max(a, b) }
                }
                #[inline(always)]
                fn min(self, a: $v, b: $v) -> $v {
                    unsafe { $min(a, b) }
                }
            }
        };
    }

    unit!(Avx512, __m512d, 8, _mm512_set1_pd, _mm512_loadu_pd, _mm512_storeu_pd, _mm512_add_pd, _mm512_mul_pd, _mm512_max_pd, _mm512_min_pd);
    unit!(Avx2, __m256d, 4, _mm256_set1_pd, _mm256_loadu_pd, _mm256_storeu_pd, _mm256_add_pd, _mm256_mul_pd, _mm256_max_pd, _mm256_min_pd);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values with ties, signed zeros, infinities and a NaN, to compare the units on.
    const VALUES: [f64; 8] = [1.5, -0.0, 0.0, f64::INFINITY, -3.25e-300, f64::NAN, 7.0, 1e300];

    /// Every operation of `s` on every pair of `VALUES` (rotated) over 16 lanes, as bits.
    fn table<S: Simd>(s: S) -> Vec<u64> {
        let mut bits = Vec::new();
        for shift in 0..8 {
            let a: Vec<f64> = (0..16).map(|l| VALUES[l % 8]).collect();
            let b: Vec<f64> = (0..16).map(|l| VALUES[(l + shift) % 8]).collect();
            for op in 0..6 {
                let mut out = [0.0; 16];
                for l0 in (0..16).step_by(S::LANES) {
                    let (x, y) = (s.load(&a[l0..]), s.load(&b[l0..]));
                    let v = match op {
                        0 => s.add(x, y),
                        1 => s.mul(x, y),
                        2 => s.max(x, y),
                        3 => s.min(x, y),
                        4 => s.add_product(x, y, y),
                        _ => s.splat(b[0]),
                    };
                    s.store(v, &mut out[l0..]);
                }
                bits.extend(out.iter().map(|v| v.to_bits()));
            }
        }
        bits
    }

    /// The explicit units give the portable code's bits, ties and NaNs included.
    #[test]
    fn every_unit_gives_the_portable_bits() {
        let portable = table(Portable);
        #[cfg(target_arch = "x86_64")]
        {
            let units = [Avx512::detect().map(table), Avx2::detect().map(table)];
            for unit in units.into_iter().flatten() {
                assert_eq!(unit, portable);
            }
        }
    }
}
