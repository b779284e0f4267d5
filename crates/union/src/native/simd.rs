//! The vector operations the kernels are written in: 8 lanes of f32, as AVX2 + FMA
//! instructions ([`Avx2Fma`]) or as plain arrays for any other CPU ([`Portable`]).
//!
//! The compiler's auto-vectorizer handles long loops but not these kernels' short ones (rows
//! of 20 tokens, 8 heads of 4 features): left to it, attention stayed scalar (measured:
//! `benches/RESULTS.md`, *Earlier measurements behind the engines*). A value
//! of a [`Simd`] type is the proof that the CPU runs its instructions; `simd_dispatch!` makes
//! one after checking the CPU and compiles the kernel for it.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Lanes per vector.
pub const LANES: usize = 8;

#[cfg(test)]
thread_local! {
    /// Set by a test to run the kernels on this thread with [`Portable`] even where the CPU has
    /// AVX2 and FMA, so the portable path is checked end to end on the machines that run CI.
    pub static FORCE_PORTABLE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether the kernels must take the portable path on this thread (only a test asks).
#[inline(always)]
pub fn portable_forced() -> bool {
    #[cfg(test)]
    return FORCE_PORTABLE.with(|f| f.get());
    #[cfg(not(test))]
    false
}

/// Vector operations on [`LANES`] f32 lanes. Each is one IEEE operation per lane except
/// [`Simd::madd`], which rounds once where the CPU fuses multiply-add ([`Simd::fused`]).
pub trait Simd: Copy {
    type V: Copy;
    /// Whether [`Simd::madd`] and [`Simd::madd1`] round once (fused) or twice.
    fn fused(self) -> bool;
    fn splat(self, x: f32) -> Self::V;
    /// x[..LANES]
    fn load(self, x: &[f32]) -> Self::V;
    /// x[..LANES] = v
    fn store(self, v: Self::V, x: &mut [f32]);
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    fn sub(self, a: Self::V, b: Self::V) -> Self::V;
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    fn div(self, a: Self::V, b: Self::V) -> Self::V;
    /// a · b + c
    fn madd(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// b where b > a, else a (so a NaN in b is ignored).
    fn max(self, a: Self::V, b: Self::V) -> Self::V;
    /// b where b < a, else a (so a NaN in b is ignored).
    fn min(self, a: Self::V, b: Self::V) -> Self::V;
    /// x where a < b, else y, lane by lane.
    fn select_less(self, a: Self::V, b: Self::V, x: Self::V, y: Self::V) -> Self::V;
    /// Whether a < b in every lane.
    fn all_less(self, a: Self::V, b: Self::V) -> bool;
    /// [`exp_nonpositive`] in every lane, bit for bit.
    fn exp_nonpositive(self, x: Self::V) -> Self::V;

    /// a · b + c on one lane, rounded as [`Simd::madd`] rounds.
    #[inline(always)]
    fn madd1(self, a: f32, b: f32, c: f32) -> f32 {
        if self.fused() {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }
}

const EXP_MIN: f32 = -87.0;
const MAGIC: f32 = 12_582_912.0; // 1.5 · 2^23: adding it rounds to an integer
const LN2_HI: f32 = 0.693_359_375; // ln 2 = LN2_HI + LN2_LO; n · LN2_HI is exact
const LN2_LO: f32 = -2.121_944_4e-4;
const P: [f32; 6] = [
    1.987_569_1e-4,
    1.398_199_9e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    1.666_666_5e-1,
    5.000_000_1e-1,
];

/// e^x for x ≤ 0 (softmax after the row maximum is subtracted), without branches: x = n ln 2 + r
/// with |r| ≤ ln 2 / 2, e^r by Cephes' degree-6 polynomial (about 1 ulp), 2^n from the exponent
/// bits. Inputs below −87 give e^−87 ≈ 1.6e-38 instead of less, which vanishes in a softmax sum
/// that holds e^0 = 1.
#[inline(always)]
pub fn exp_nonpositive(x: f32) -> f32 {
    let x = x.max(EXP_MIN);
    let t = x * std::f32::consts::LOG2_E + MAGIC;
    let n = t - MAGIC;
    let bits = (t.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32); // = n as an integer
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = ((((P[0] * r + P[1]) * r + P[2]) * r + P[3]) * r + P[4]) * r + P[5];
    let e = p * (r * r) + r + 1.0;
    e * f32::from_bits(((bits + 127) << 23) as u32)
}

/// Any CPU: arrays of [`LANES`] values, one operation per lane, no fused multiply-add.
#[derive(Debug, Clone, Copy)]
pub struct Portable;

impl Portable {
    #[inline(always)]
    fn map(a: [f32; LANES], f: impl Fn(f32) -> f32) -> [f32; LANES] {
        a.map(f)
    }

    #[inline(always)]
    fn zip(a: [f32; LANES], b: [f32; LANES], f: impl Fn(f32, f32) -> f32) -> [f32; LANES] {
        std::array::from_fn(|u| f(a[u], b[u]))
    }
}

impl Simd for Portable {
    type V = [f32; LANES];

    #[inline(always)]
    fn fused(self) -> bool {
        false
    }
    #[inline(always)]
    fn splat(self, x: f32) -> Self::V {
        [x; LANES]
    }
    #[inline(always)]
    fn load(self, x: &[f32]) -> Self::V {
        let mut v = [0.0; LANES];
        v.copy_from_slice(&x[..LANES]);
        v
    }
    #[inline(always)]
    fn store(self, v: Self::V, x: &mut [f32]) {
        x[..LANES].copy_from_slice(&v);
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        Self::zip(a, b, |a, b| a + b)
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        Self::zip(a, b, |a, b| a - b)
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        Self::zip(a, b, |a, b| a * b)
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        Self::zip(a, b, |a, b| a / b)
    }
    #[inline(always)]
    fn madd(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        std::array::from_fn(|u| a[u] * b[u] + c[u])
    }
    #[inline(always)]
    fn max(self, a: Self::V, b: Self::V) -> Self::V {
        Self::zip(a, b, |a, b| if b > a { b } else { a })
    }
    #[inline(always)]
    fn min(self, a: Self::V, b: Self::V) -> Self::V {
        Self::zip(a, b, |a, b| if b < a { b } else { a })
    }
    #[inline(always)]
    fn select_less(self, a: Self::V, b: Self::V, x: Self::V, y: Self::V) -> Self::V {
        std::array::from_fn(|u| if a[u] < b[u] { x[u] } else { y[u] })
    }
    #[inline(always)]
    fn all_less(self, a: Self::V, b: Self::V) -> bool {
        a.iter().zip(&b).all(|(a, b)| a < b)
    }
    #[inline(always)]
    fn exp_nonpositive(self, x: Self::V) -> Self::V {
        Self::map(x, exp_nonpositive)
    }
}

/// x86-64 with AVX2 and FMA: one 256-bit register per vector. Made only by
/// [`Avx2Fma::new_unchecked`], whose caller has checked the CPU.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub struct Avx2Fma(());

#[cfg(target_arch = "x86_64")]
impl Avx2Fma {
    /// # Safety
    /// The CPU must have AVX2 and FMA (`is_x86_feature_detected!`).
    #[inline(always)]
    pub unsafe fn new_unchecked() -> Self {
        Avx2Fma(())
    }
}

// SAFETY (every `unsafe` block below): an `Avx2Fma` value exists only where the CPU has AVX2
// and FMA; loads and stores go through slices whose first LANES elements are bounds-checked.
#[cfg(target_arch = "x86_64")]
impl Simd for Avx2Fma {
    type V = __m256;

    #[inline(always)]
    fn fused(self) -> bool {
        true
    }
    #[inline(always)]
    fn splat(self, x: f32) -> Self::V {
        unsafe { _mm256_set1_ps(x) }
    }
    #[inline(always)]
    fn load(self, x: &[f32]) -> Self::V {
        let x = &x[..LANES];
        unsafe { _mm256_loadu_ps(x.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, v: Self::V, x: &mut [f32]) {
        let x = &mut x[..LANES];
        unsafe { _mm256_storeu_ps(x.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        unsafe { _mm256_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        unsafe { _mm256_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        unsafe { _mm256_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        unsafe { _mm256_div_ps(a, b) }
    }
    #[inline(always)]
    fn madd(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        unsafe { _mm256_fmadd_ps(a, b, c) }
    }
    #[inline(always)]
    fn max(self, a: Self::V, b: Self::V) -> Self::V {
        // maxps returns its second operand unless the first is greater.
        unsafe { _mm256_max_ps(b, a) }
    }
    #[inline(always)]
    fn min(self, a: Self::V, b: Self::V) -> Self::V {
        // minps returns its second operand unless the first is less.
        unsafe { _mm256_min_ps(b, a) }
    }
    #[inline(always)]
    fn select_less(self, a: Self::V, b: Self::V, x: Self::V, y: Self::V) -> Self::V {
        unsafe { _mm256_blendv_ps(y, x, _mm256_cmp_ps::<_CMP_LT_OQ>(a, b)) }
    }
    #[inline(always)]
    fn all_less(self, a: Self::V, b: Self::V) -> bool {
        unsafe { _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(a, b)) == 0xff }
    }
    #[inline(always)]
    fn exp_nonpositive(self, x: Self::V) -> Self::V {
        // The steps of the scalar `exp_nonpositive`, each the same IEEE operation.
        // (No closure for splat: it would not be compiled with AVX2, and its calls not inlined.)
        let x = unsafe { _mm256_max_ps(x, self.splat(EXP_MIN)) }; // f32::max: a NaN gives EXP_MIN
        let t = self.add(
            self.mul(x, self.splat(std::f32::consts::LOG2_E)),
            self.splat(MAGIC),
        );
        let n = self.sub(t, self.splat(MAGIC));
        let bits = unsafe {
            _mm256_sub_epi32(
                _mm256_castps_si256(t),
                _mm256_set1_epi32(MAGIC.to_bits() as i32),
            )
        };
        let r = self.sub(
            self.sub(x, self.mul(n, self.splat(LN2_HI))),
            self.mul(n, self.splat(LN2_LO)),
        );
        let mut p = self.splat(P[0]);
        for &c in &P[1..] {
            p = self.add(self.mul(p, r), self.splat(c));
        }
        let e = self.add(self.add(self.mul(p, self.mul(r, r)), r), self.splat(1.0));
        let scale = unsafe {
            _mm256_castsi256_ps(_mm256_slli_epi32(
                _mm256_add_epi32(bits, _mm256_set1_epi32(127)),
                23,
            ))
        };
        self.mul(e, scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_accurate_on_its_range() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let x = -87.0 * i as f32 / 200_000.0;
            let (got, want) = (exp_nonpositive(x) as f64, (x as f64).exp());
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 3e-7, "{worst:e}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert!(exp_nonpositive(-1e4) < 2e-38 && exp_nonpositive(f32::NEG_INFINITY) > 0.0);
    }

    /// Both instruction sets give the scalar exponential bit for bit, and the same max.
    #[test]
    fn vector_exp_and_max_are_the_scalar_ones() {
        let special = [
            0.0,
            -0.0,
            f32::NEG_INFINITY,
            f32::NAN,
            -87.5,
            -1e-30,
            -1.0,
            -88.7,
        ];
        let xs: Vec<f32> = special
            .into_iter()
            .chain((0..4096).map(|i| -100.0 * (i as f32 / 4096.0).powi(2)))
            .collect();
        fn check<S: Simd>(simd: S, xs: &[f32]) {
            for block in xs.chunks_exact(LANES) {
                let mut out = [0.0f32; LANES];
                simd.store(simd.exp_nonpositive(simd.load(block)), &mut out);
                for (o, &x) in out.iter().zip(block) {
                    assert_eq!(o.to_bits(), exp_nonpositive(x).to_bits(), "e^{x}");
                }
                let ones = simd.splat(1.0);
                simd.store(simd.max(ones, simd.load(block)), &mut out);
                assert!(out.iter().all(|&o| o == 1.0), "{out:?}");
            }
        }
        check(Portable, &xs);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: checked on the line above.
            check(unsafe { Avx2Fma::new_unchecked() }, &xs);
        }
    }
}
