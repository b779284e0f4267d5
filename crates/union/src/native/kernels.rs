//! The small dense kernels of the native forward pass: y = x Wᵀ + b, LayerNorm, multi-head
//! attention with its softmax. f32, caller-owned buffers, no allocation.
//!
//! Each public kernel is compiled twice (`simd_dispatch!`): for AVX2 + FMA, used when the CPU
//! has both, and for any CPU; both are written in the vector operations of [`super::simd`].
//! An output element is computed by the same operations in the same order wherever it sits in
//! a tile or a batch, so a pair's result does not depend on the batch it is in. The two
//! instruction sets differ in the last bits (fused multiply-add rounds once), within the 1e-5
//! that the tests ask against tract.

use super::simd::{Simd, LANES};

/// `pub fn $name(args)` and `fn $with<S: Simd>(simd: S, args)`, the body: the first runs the
/// second compiled for AVX2 and FMA with [`super::simd::Avx2Fma`] when the CPU has both (and a
/// test has not asked for the portable set: [`super::simd::portable_forced`]), else with
/// [`super::simd::Portable`].
macro_rules! simd_dispatch {
    (
        $(#[$meta:meta])*
        pub fn $name:ident = $with:ident<$s:ident>($simd:ident, $($arg:ident: $ty:ty),* $(,)?)
        $body:block
    ) => {
        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        pub fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            if !super::simd::portable_forced()
                && std::is_x86_feature_detected!("avx2")
                && std::is_x86_feature_detected!("fma")
            {
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx2($($arg: $ty),*) {
                    // SAFETY: reached only from the check below.
                    $with(unsafe { super::simd::Avx2Fma::new_unchecked() }, $($arg),*)
                }
                // SAFETY: the CPU has AVX2 and FMA, checked on the line above.
                return unsafe { avx2($($arg),*) };
            }
            $with(super::simd::Portable, $($arg),*)
        }

        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn $with<$s: Simd>($simd: $s, $($arg: $ty),*) $body
    };
}

/// Rows per register tile of [`linear`]; a tile is [`RB`] rows × the 1 or 2 vectors of a panel.
const RB: usize = 6;

/// A Linear layer as the kernels take it: W (n_out × n_in) in column panels, each panel one
/// contiguous (n_in × width) block, so a register tile streams its weights in order and a panel
/// stays in cache across the row tiles that reuse it. Panels are [`PANEL`] columns wide, then
/// one of [`LANES`] if that many columns remain, then one holding the rest: W_cj sits at
/// `c0 · n_in + j · width + (c − c0)` in the panel that starts at column c0.
#[derive(Debug, Clone)]
pub struct Linear {
    w: Vec<f32>,
    pub b: Vec<f32>,
    pub n_in: usize,
    pub n_out: usize,
}

/// Columns per full panel of a [`Linear`]: the two vectors of a register tile.
const PANEL: usize = 2 * LANES;

impl Linear {
    /// The layer y = x Wᵀ + b from Wᵀ (`wt`, n_in × n_out row-major) and b.
    pub fn from_transposed(wt: &[f32], b: Vec<f32>, n_in: usize, n_out: usize) -> Self {
        assert_eq!(wt.len(), n_in * n_out, "Wᵀ of {n_in} × {n_out}");
        assert_eq!(b.len(), n_out, "bias of {n_out}");
        let mut w = Vec::with_capacity(n_in * n_out);
        let mut c0 = 0;
        while c0 < n_out {
            let width = panel_width(n_out, c0);
            for row in wt.chunks_exact(n_out) {
                w.extend_from_slice(&row[c0..c0 + width]);
            }
            c0 += width;
        }
        Linear { w, b, n_in, n_out }
    }

    /// W_cj: input j's weight in output c.
    pub fn weight(&self, j: usize, c: usize) -> f32 {
        let mut c0 = 0;
        loop {
            let width = panel_width(self.n_out, c0);
            if c < c0 + width {
                return self.w[c0 * self.n_in + j * width + (c - c0)];
            }
            c0 += width;
        }
    }

    /// Wᵀ (n_in × n_out row-major), as [`Linear::from_transposed`] takes it.
    pub fn transposed(&self) -> Vec<f32> {
        (0..self.n_in * self.n_out)
            .map(|i| self.weight(i / self.n_out, i % self.n_out))
            .collect()
    }

    /// The panel that starts at column c0: its width and its (n_in × width) block.
    #[inline(always)]
    fn panel(&self, c0: usize) -> (usize, &[f32]) {
        let width = panel_width(self.n_out, c0);
        (width, &self.w[c0 * self.n_in..][..self.n_in * width])
    }
}

/// The width of the panel of an `n_out`-column layer that starts at column c0.
#[inline(always)]
fn panel_width(n_out: usize, c0: usize) -> usize {
    match n_out - c0 {
        r if r >= PANEL => PANEL,
        r if r >= LANES => LANES,
        r => r,
    }
}

/// What [`linear`] does with y = x Wᵀ + b.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Epilogue {
    /// out = y
    Store,
    /// out = max(y, 0)
    Relu,
    /// out = out + y (the residual connection)
    Add,
}

simd_dispatch! {
    /// One layer of the stack: y_mc = b_c + Σ_j x_mj W_cj (j ascending) for m < rows, stored
    /// into `out[m * ldo + c]` as `ep` says; row m of x is `x[m * ldx..][..n_in]`. Cost: rows ×
    /// n_in × n_out multiply-adds, panel by panel ([`Linear`]): register tiles of [`RB`] rows
    /// (fewer for the last ones) × the panel's 16 or 8 columns, each weight vector loaded once per
    /// tile and the panel reused from cache by every row tile; single columns for a last narrow
    /// panel.
    pub fn linear = linear_with<S>(
        simd,
        x: &[f32],
        ldx: usize,
        rows: usize,
        l: &Linear,
        out: &mut [f32],
        ldo: usize,
        ep: Epilogue,
    ) {
        let mut c0 = 0;
        while c0 < l.n_out {
            let (width, w) = l.panel(c0);
            let b = &l.b[c0..c0 + width];
            let tile = Tile { simd, x, ldx, n_in: l.n_in, w, b, out: &mut *out, ldo, c0, ep };
            match width {
                PANEL => tile.rows::<2>(rows),
                LANES => tile.rows::<1>(rows),
                _ => tile.columns(rows, width),
            }
            c0 += width;
        }
    }
}

/// One panel of [`linear`]: the inputs, the panel's weights `w` (n_in × width) and bias, and
/// where its outputs go (columns c0.. of `out`).
struct Tile<'a, S: Simd> {
    simd: S,
    x: &'a [f32],
    ldx: usize,
    n_in: usize,
    w: &'a [f32],
    b: &'a [f32],
    out: &'a mut [f32],
    ldo: usize,
    c0: usize,
    ep: Epilogue,
}

impl<S: Simd> Tile<'_, S> {
    /// All `rows` rows of a panel of V vectors (V · LANES columns): [`RB`] rows at a time, then
    /// the 1 to RB − 1 left.
    #[inline(always)]
    fn rows<const V: usize>(mut self, rows: usize) {
        let mut m = 0;
        while m + RB <= rows {
            self.block::<V, RB>(m);
            m += RB;
        }
        match rows - m {
            0 => {}
            1 => self.block::<V, 1>(m),
            2 => self.block::<V, 2>(m),
            3 => self.block::<V, 3>(m),
            4 => self.block::<V, 4>(m),
            _ => self.block::<V, 5>(m), // RB = 6: at most 5 are left
        }
    }

    /// Row m + t of x, t < R.
    #[inline(always)]
    fn row(&self, m: usize, t: usize) -> &[f32] {
        &self.x[(m + t) * self.ldx..][..self.n_in]
    }

    /// Rows m..m + R of a panel of V vectors, in R × V accumulators.
    #[inline(always)]
    fn block<const V: usize, const R: usize>(&mut self, m: usize) {
        let simd = self.simd;
        let mut acc = [[simd.splat(0.0); V]; R];
        let mut xs = [&self.x[..0]; R];
        for (t, (a, x)) in acc.iter_mut().zip(&mut xs).enumerate() {
            *x = self.row(m, t);
            for (v, a) in a.iter_mut().enumerate() {
                *a = simd.load(&self.b[v * LANES..]);
            }
        }
        for (j, w) in self.w.chunks_exact(V * LANES).enumerate() {
            let mut wv = [simd.splat(0.0); V];
            for (v, wv) in wv.iter_mut().enumerate() {
                *wv = simd.load(&w[v * LANES..]);
            }
            for (a, x) in acc.iter_mut().zip(&xs) {
                let xv = simd.splat(x[j]);
                for (a, &wv) in a.iter_mut().zip(&wv) {
                    *a = simd.madd(xv, wv, *a);
                }
            }
        }
        for (t, a) in acc.iter().enumerate() {
            let o = &mut self.out[(m + t) * self.ldo + self.c0..];
            for (v, &y) in a.iter().enumerate() {
                let o = &mut o[v * LANES..];
                let y = match self.ep {
                    Epilogue::Store => y,
                    Epilogue::Relu => simd.max(simd.splat(0.0), y),
                    Epilogue::Add => simd.add(simd.load(o), y),
                };
                simd.store(y, o);
            }
        }
    }

    /// A panel narrower than a vector: one column at a time.
    #[inline(always)]
    fn columns(self, rows: usize, width: usize) {
        for c in 0..width {
            for m in 0..rows {
                let mut y = self.b[c];
                for (j, &x) in self.row(m, 0).iter().enumerate() {
                    y = self.simd.madd1(x, self.w[j * width + c], y);
                }
                let o = &mut self.out[m * self.ldo + self.c0 + c];
                *o = match self.ep {
                    Epilogue::Store => y,
                    Epilogue::Relu => {
                        if y > 0.0 {
                            y
                        } else {
                            0.0
                        }
                    }
                    Epilogue::Add => *o + y,
                };
            }
        }
    }
}

/// Σ x_i in a fixed order: [`LANES`] partial sums, then a pairwise tree, then the tail.
#[inline(always)]
fn sum(x: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let mut chunks = x.chunks_exact(LANES);
    for c in &mut chunks {
        for u in 0..LANES {
            acc[u] += c[u];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for &v in chunks.remainder() {
        s += v;
    }
    s
}

/// Σ x_i y_i in the order of [`sum`].
#[inline(always)]
pub fn dot(x: &[f32], y: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let mut xc = x.chunks_exact(LANES);
    let mut yc = y.chunks_exact(LANES);
    for (a, b) in (&mut xc).zip(&mut yc) {
        for u in 0..LANES {
            acc[u] += a[u] * b[u];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (&a, &b) in xc.remainder().iter().zip(yc.remainder()) {
        s += a * b;
    }
    s
}

simd_dispatch! {
    /// LayerNorm over each row of width `w.len()`, in place: x ← (x − μ) / √(σ² + 1e-5) · w + b,
    /// μ and σ² (biased) of the row, as torch.nn.LayerNorm's default eps.
    pub fn layer_norm = layer_norm_with<S>(_simd, x: &mut [f32], w: &[f32], b: &[f32]) {
        let d = w.len();
        let inv_d = 1.0 / d as f32;
        for row in x.chunks_exact_mut(d) {
            let mean = sum(row) * inv_d;
            for v in row.iter_mut() {
                *v -= mean;
            }
            let var = dot(row, row) * inv_d;
            let inv = 1.0 / (var + 1e-5).sqrt();
            for ((v, &wi), &bi) in row.iter_mut().zip(w).zip(b) {
                *v = *v * inv * wi + bi;
            }
        }
    }
}

// The erf below is FreeBSD's s_erff.c (as musl and the libm crate have it) evaluated on every
// lane, its branches blended. Its coefficients carry this notice:
//
// Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
// Developed at SunPro, a Sun Microsystems, Inc. business.
// Permission to use, copy, modify, and distribute this software is freely granted, provided
// that this notice is preserved.

/// erf(1) to 24 bits (FreeBSD's `erx`).
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_ERX: f32 = 8.4506291151e-01;
/// erf on [0, 0.84375): x + x · PP(x²) / (1 + x² · QQ(x²)); highest degree first, here and below.
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_PP: [f32; 5] = [
    -2.3763017452e-05,
    -5.7702702470e-03,
    -2.8481749818e-02,
    -3.2504209876e-01,
    1.2837916613e-01,
];

/// Its denominator's coefficients after the 1.
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_QQ: [f32; 5] = [
    -3.9602282413e-06,
    1.3249473704e-04,
    5.0813062117e-03,
    6.5022252500e-02,
    3.9791721106e-01,
];

/// erf on [0.84375, 1.25): ERX + PA(s) / (1 + s · QA(s)), s = |x| − 1.
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_PA: [f32; 7] = [
    -2.1663755178e-03,
    3.5478305072e-02,
    -1.1089469492e-01,
    3.1834661961e-01,
    -3.7220788002e-01,
    4.1485610604e-01,
    -2.3621185683e-03,
];

/// Its denominator's coefficients after the 1.
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_QA: [f32; 6] = [
    1.1984500103e-02,
    1.3637083583e-02,
    1.2617121637e-01,
    7.1828655899e-02,
    5.4039794207e-01,
    1.0642088205e-01,
];

/// erfc on [1.25, 1/0.35): e^(−x² − 0.5625 + RA(s) / (1 + s · SA(s))) / x, s = 1/x².
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_RA: [f32; 8] = [
    -9.8143291473e+00,
    -8.1287437439e+01,
    -1.8460508728e+02,
    -1.6239666748e+02,
    -6.2375331879e+01,
    -1.0558626175e+01,
    -6.9385856390e-01,
    -9.8649440333e-03,
];

/// Its denominator's coefficients after the 1.
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_SA: [f32; 8] = [
    -6.0424413532e-02,
    6.5702495575e+00,
    1.0863500214e+02,
    4.2900814819e+02,
    6.4538726807e+02,
    4.3456588745e+02,
    1.3765776062e+02,
    1.9651271820e+01,
];

/// erfc on [1/0.35, 6): the same with RB and SB.
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_RB: [f32; 7] = [
    -4.8351919556e+02,
    -1.0250950928e+03,
    -6.3756646729e+02,
    -1.6063638306e+02,
    -1.7757955551e+01,
    -7.9928326607e-01,
    -9.8649431020e-03,
];

/// Its denominator's coefficients after the 1.
#[allow(clippy::excessive_precision)] // as written in s_erff.c
const ERF_SB: [f32; 7] = [
    -2.2440952301e+01,
    4.7452853394e+02,
    2.5530502930e+03,
    3.1998581543e+03,
    1.5367296143e+03,
    3.2579251099e+02,
    3.0338060379e+01,
];

/// p(s) by Horner's rule, `c` highest degree first.
#[inline(always)]
fn horner<S: Simd>(simd: S, s: S::V, c: &[f32]) -> S::V {
    let mut p = simd.splat(c[0]);
    for &c in &c[1..] {
        p = simd.madd(s, p, simd.splat(c));
    }
    p
}

/// p(s) / (1 + s · q(s)).
#[inline(always)]
fn rational<S: Simd>(simd: S, s: S::V, p: &[f32], q: &[f32]) -> S::V {
    let one = simd.splat(1.0);
    simd.div(horner(simd, s, p), simd.madd(s, horner(simd, s, q), one))
}

/// erf(a) for 0 ≤ a < 0.84375: a + a · PP(a²) / (1 + a² · QQ(a²)).
#[inline(always)]
fn erf_small<S: Simd>(simd: S, a: S::V) -> S::V {
    simd.madd(a, rational(simd, simd.mul(a, a), &ERF_PP, &ERF_QQ), a)
}

/// erf(a) for 0.84375 ≤ a < 1.25: ERX + PA(a − 1) / (1 + (a − 1) · QA(a − 1)).
#[inline(always)]
fn erf_near_one<S: Simd>(simd: S, a: S::V) -> S::V {
    let s = simd.sub(a, simd.splat(1.0));
    simd.add(simd.splat(ERF_ERX), rational(simd, s, &ERF_PA, &ERF_QA))
}

/// erf(x) in every lane, within 1e-7 of erf (about 1 ulp; tested): FreeBSD's erff with all
/// four of its ranges computed and the right one selected per lane, |x| < 0.84375 and < 1.25
/// by rationals in x² and |x| − 1, |x| < 6 as 1 − erfc(|x|) with erfc = e^(−z² − 0.5625) ·
/// e^((z − |x|)(z + |x|) + R/S) / |x|, where z is |x| to 12 bits (Veltkamp's split, so z² is
/// exact) and both exponents are negative; beyond 6 erf rounds to ±1. The sign is restored last.
#[inline(always)]
fn erf_vector<S: Simd>(simd: S, x: S::V) -> S::V {
    let (zero, one) = (simd.splat(0.0), simd.splat(1.0));
    let a = simd.max(x, simd.sub(zero, x));
    // The ranges a vector's lanes do not reach are skipped (the lanes' values are the same).
    let y = if simd.all_less(a, simd.splat(1.25)) {
        simd.select_less(
            a,
            simd.splat(0.84375),
            erf_small(simd, a),
            erf_near_one(simd, a),
        )
    } else {
        let t = simd.max(simd.splat(1.25), simd.min(simd.splat(6.0), a));
        let s = simd.div(one, simd.mul(t, t));
        let lower = simd.splat(1.0 / 0.35);
        let tail = if simd.all_less(t, lower) {
            rational(simd, s, &ERF_RA, &ERF_SA)
        } else {
            let rb = rational(simd, s, &ERF_RB, &ERF_SB);
            simd.select_less(t, lower, rational(simd, s, &ERF_RA, &ERF_SA), rb)
        };
        let split = simd.mul(t, simd.splat(4097.0));
        let z = simd.sub(split, simd.sub(split, t));
        let e1 = simd.exp_nonpositive(simd.sub(simd.sub(zero, simd.mul(z, z)), simd.splat(0.5625)));
        let e2 = simd.exp_nonpositive(simd.madd(simd.sub(z, t), simd.add(z, t), tail));
        let large = simd.sub(one, simd.div(simd.mul(e1, e2), t));
        if simd.all_less(simd.splat(1.25), a) {
            large
        } else {
            simd.select_less(
                a,
                simd.splat(0.84375),
                erf_small(simd, a),
                simd.select_less(a, simd.splat(1.25), erf_near_one(simd, a), large),
            )
        }
    };
    simd.select_less(x, zero, simd.sub(zero, y), y)
}

/// GELU(v) = v/2 · (1 + erf(v / √2)) in every lane.
#[inline(always)]
fn gelu_vector<S: Simd>(simd: S, v: S::V) -> S::V {
    let e = erf_vector(
        simd,
        simd.mul(v, simd.splat(std::f32::consts::FRAC_1_SQRT_2)),
    );
    simd.mul(simd.mul(v, simd.splat(0.5)), simd.add(simd.splat(1.0), e))
}

simd_dispatch! {
    /// x ← GELU(x) = x/2 · (1 + erf(x / √2)) in place, torch.nn.GELU()'s exact form, erf by
    /// [`erf_vector`]; a tail shorter than a vector runs through the same vector operations, so
    /// a value's result does not depend on where it sits.
    pub fn gelu = gelu_with<S>(simd, x: &mut [f32]) {
        let mut chunks = x.chunks_exact_mut(LANES);
        for c in &mut chunks {
            simd.store(gelu_vector(simd, simd.load(c)), c);
        }
        let tail = chunks.into_remainder();
        if !tail.is_empty() {
            let mut padded = [0.0f32; LANES];
            padded[..tail.len()].copy_from_slice(tail);
            simd.store(gelu_vector(simd, simd.load(&padded)), &mut padded);
            let n = tail.len();
            tail.copy_from_slice(&padded[..n]);
        }
    }
}

/// softplus(x) = ln(1 + eˣ), without overflow.
#[inline(always)]
pub fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// Buffers of one attention call, for `k` tokens of width `d` in `heads` heads.
pub struct AttentionScratch {
    /// Scores, then unnormalized probabilities: query-major, then key, then head (k × k × heads).
    sc: Vec<f32>,
    /// One query row, scaled by 1/√dh.
    qs: Vec<f32>,
    /// The output, (k × d), features in the heads-minor order of the input.
    pub o: Vec<f32>,
}

impl AttentionScratch {
    pub fn new(k: usize, d: usize, heads: usize) -> Self {
        AttentionScratch {
            sc: vec![0.0; k * k * heads],
            qs: vec![0.0; d],
            o: vec![0.0; k * d],
        }
    }
}

simd_dispatch! {
    /// softmax(Q Kᵀ / √dh) V per head (dh = d / heads, no mask), for `k` queries and `k` keys,
    /// into `s.o`. Q, K, V are (k × d) at `q[i * ld]`, `kk[j * ld]`, `v[j * ld]` (slices of one
    /// projection's output) with their features heads-minor: feature e of head h at
    /// e · heads + h ([`heads_minor_outputs`] permutes the projection to produce this order,
    /// [`heads_minor_inputs`] the output projection to take it). Every step then runs on
    /// vectors across heads (8 heads: one AVX2 vector). Cost: 2 k² d multiply-adds and
    /// heads · k² exponentials.
    pub fn attention = attention_with<S>(
        simd,
        q: &[f32],
        kk: &[f32],
        v: &[f32],
        ld: usize,
        k: usize,
        d: usize,
        heads: usize,
        s: &mut AttentionScratch,
    ) {
        let dh = d / heads;
        if heads == LANES {
            match dh {
                2 => return attention_one_vector::<S, 2>(simd, q, kk, v, ld, k, s),
                4 => return attention_one_vector::<S, 4>(simd, q, kk, v, ld, k, s),
                8 => return attention_one_vector::<S, 8>(simd, q, kk, v, ld, k, s),
                _ => {}
            }
        }
        let scale = 1.0 / (dh as f32).sqrt();
        let kh = k * heads;
        // Heads in whole vectors, then the rest (none for 8 heads) one at a time; accumulators stay
        // in registers.
        let full = heads / LANES * LANES;
        for i in 0..k {
            for (qs, &x) in s.qs.iter_mut().zip(&q[i * ld..][..d]) {
                *qs = x * scale;
            }
            // sc[i][j][h] = Σ_e Q[i, e, h] K[j, e, h], e ascending.
            let sc = &mut s.sc[i * kh..][..kh];
            let qs = &s.qs;
            for (j, row) in sc.chunks_exact_mut(heads).enumerate() {
                let key = &kk[j * ld..][..d];
                for h in (0..full).step_by(LANES) {
                    let mut acc = simd.splat(0.0);
                    for e in 0..dh {
                        let at = e * heads + h;
                        acc = simd.madd(simd.load(&qs[at..]), simd.load(&key[at..]), acc);
                    }
                    simd.store(acc, &mut row[h..]);
                }
                for h in full..heads {
                    row[h] = (0..dh).fold(0.0, |acc, e| {
                        simd.madd1(qs[e * heads + h], key[e * heads + h], acc)
                    });
                }
            }
            // Minus the maximum over keys, per head.
            for h in (0..full).step_by(LANES) {
                let mut m = simd.load(&sc[h..]);
                for j in 1..k {
                    m = simd.max(m, simd.load(&sc[j * heads + h..]));
                }
                for j in 0..k {
                    let x = &mut sc[j * heads + h..];
                    simd.store(simd.sub(simd.load(x), m), x);
                }
            }
            for h in full..heads {
                let m = (1..k).fold(sc[h], |m, j| {
                    let x = sc[j * heads + h];
                    if x > m {
                        x
                    } else {
                        m
                    }
                });
                for j in 0..k {
                    sc[j * heads + h] -= m;
                }
            }
        }
        // One flat loop of k · k · heads exponentials.
        let all = &mut s.sc[..k * kh];
        let whole = all.len() / LANES * LANES;
        for u in (0..whole).step_by(LANES) {
            let e = simd.exp_nonpositive(simd.load(&all[u..]));
            simd.store(e, &mut all[u..]);
        }
        for x in &mut all[whole..] {
            *x = super::simd::exp_nonpositive(*x);
        }
        // O[i, e, h] = Σ_j p[i][j][h] V[j, e, h] / Σ_j p[i][j][h], j ascending.
        for i in 0..k {
            let p = &s.sc[i * kh..][..kh];
            let o = &mut s.o[i * d..][..d];
            for h in (0..full).step_by(LANES) {
                let mut z = simd.load(&p[h..]);
                for j in 1..k {
                    z = simd.add(z, simd.load(&p[j * heads + h..]));
                }
                let inv = simd.div(simd.splat(1.0), z);
                for e in 0..dh {
                    let at = e * heads + h;
                    let mut acc = simd.splat(0.0);
                    for j in 0..k {
                        acc = simd.madd(
                            simd.load(&p[j * heads + h..]),
                            simd.load(&v[j * ld + at..]),
                            acc,
                        );
                    }
                    simd.store(simd.mul(acc, inv), &mut o[at..]);
                }
            }
            for h in full..heads {
                let z = (1..k).fold(p[h], |z, j| z + p[j * heads + h]);
                let inv = 1.0 / z;
                for e in 0..dh {
                    let at = e * heads + h;
                    let acc = (0..k).fold(0.0, |acc, j| {
                        simd.madd1(p[j * heads + h], v[j * ld + at], acc)
                    });
                    o[at] = acc * inv;
                }
            }
        }
    }
}

/// [`attention`] for `LANES` heads of `DH` features: the heads fill one vector, so a token's
/// query, key or value is `DH` vectors, held in registers.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn attention_one_vector<S: Simd, const DH: usize>(
    simd: S,
    q: &[f32],
    kk: &[f32],
    v: &[f32],
    ld: usize,
    k: usize,
    s: &mut AttentionScratch,
) {
    let d = DH * LANES;
    let scale = simd.splat(1.0 / (DH as f32).sqrt());
    let token = |x: &[f32], t: usize| -> [S::V; DH] {
        let x = &x[t * ld..][..d];
        std::array::from_fn(|e| simd.load(&x[e * LANES..]))
    };
    let sc = &mut s.sc[..k * k * LANES];
    for (i, row) in sc.chunks_exact_mut(k * LANES).enumerate() {
        let qi = token(q, i).map(|x| simd.mul(x, scale));
        let mut m = simd.splat(f32::NEG_INFINITY);
        for (j, x) in row.chunks_exact_mut(LANES).enumerate() {
            let kj = token(kk, j);
            let mut acc = simd.splat(0.0);
            for e in 0..DH {
                acc = simd.madd(qi[e], kj[e], acc);
            }
            m = simd.max(m, acc);
            simd.store(acc, x);
        }
        for x in row.chunks_exact_mut(LANES) {
            simd.store(simd.exp_nonpositive(simd.sub(simd.load(x), m)), x);
        }
    }
    for (i, row) in sc.chunks_exact(k * LANES).enumerate() {
        let mut z = simd.splat(0.0);
        let mut acc = [simd.splat(0.0); DH];
        for (j, p) in row.chunks_exact(LANES).enumerate() {
            let p = simd.load(p);
            z = simd.add(z, p);
            let vj = token(v, j);
            for e in 0..DH {
                acc[e] = simd.madd(p, vj[e], acc[e]);
            }
        }
        let inv = simd.div(simd.splat(1.0), z);
        let o = &mut s.o[i * d..][..d];
        for e in 0..DH {
            simd.store(simd.mul(acc[e], inv), &mut o[e * LANES..]);
        }
    }
}

/// The (d → blocks · d) layer `l` with each block's output features reordered from head-major
/// (h · dh + e, torch's order) to heads-minor (e · heads + h, [`attention`]'s).
pub fn heads_minor_outputs(l: &Linear, heads: usize) -> Linear {
    let d = l.n_in;
    let dh = d / heads;
    let from = |c: usize| {
        let (block, c) = (c / d, c % d);
        block * d + (c % heads) * dh + c / heads
    };
    let wt: Vec<f32> = (0..l.n_in * l.n_out)
        .map(|i| l.weight(i / l.n_out, from(i % l.n_out)))
        .collect();
    Linear::from_transposed(
        &wt,
        (0..l.n_out).map(|c| l.b[from(c)]).collect(),
        l.n_in,
        l.n_out,
    )
}

/// The (d → d) output projection `l` taking heads-minor inputs ([`heads_minor_outputs`]).
pub fn heads_minor_inputs(l: &Linear, heads: usize) -> Linear {
    let d = l.n_in;
    let dh = d / heads;
    let from = |c: usize| (c % heads) * dh + c / heads;
    let wt: Vec<f32> = (0..d * l.n_out)
        .map(|i| l.weight(from(i / l.n_out), i % l.n_out))
        .collect();
    Linear::from_transposed(&wt, l.b.clone(), d, l.n_out)
}

#[cfg(test)]
mod tests {
    use super::super::simd::Portable;
    use super::*;

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    #[test]
    fn linear_matches_the_definition_for_every_tile_shape() {
        let mut seed = 1;
        for (rows, n_in, n_out) in [
            (20, 32, 96),
            (7, 5, 33),
            (5, 3, 24),
            (1, 64, 16),
            (3, 1, 15),
            (10, 17, 40), // a remainder of 4 rows, panels of 16, 16 and 8 columns
        ] {
            let wt: Vec<f32> = (0..n_in * n_out).map(|_| lcg(&mut seed)).collect();
            let bias = (0..n_out).map(|_| lcg(&mut seed)).collect();
            let l = Linear::from_transposed(&wt, bias, n_in, n_out);
            assert_eq!(l.transposed(), wt);
            let x: Vec<f32> = (0..rows * n_in).map(|_| lcg(&mut seed)).collect();
            let want = |m: usize, c: usize| {
                l.b[c] as f64
                    + (0..n_in)
                        .map(|j| x[m * n_in + j] as f64 * wt[j * n_out + c] as f64)
                        .sum::<f64>()
            };
            let mut out = vec![0.0; rows * n_out];
            linear(&x, n_in, rows, &l, &mut out, n_out, Epilogue::Store);
            let mut portable = vec![0.0; rows * n_out];
            linear_with(
                Portable,
                &x,
                n_in,
                rows,
                &l,
                &mut portable,
                n_out,
                Epilogue::Store,
            );
            let mut relu = vec![0.0; rows * n_out];
            linear(&x, n_in, rows, &l, &mut relu, n_out, Epilogue::Relu);
            let mut add = vec![1.0; rows * n_out];
            linear(&x, n_in, rows, &l, &mut add, n_out, Epilogue::Add);
            for m in 0..rows {
                for c in 0..n_out {
                    let y = out[m * n_out + c];
                    assert!(
                        (y as f64 - want(m, c)).abs() < 1e-5,
                        "{rows} {n_in} {n_out}"
                    );
                    assert!((portable[m * n_out + c] as f64 - want(m, c)).abs() < 1e-5);
                    assert_eq!(relu[m * n_out + c], y.max(0.0));
                    assert_eq!(add[m * n_out + c], 1.0 + y);
                }
            }
            // A row alone gives the bits it gets inside a tile.
            let mut one = vec![0.0; n_out];
            linear(
                &x[n_in * (rows - 1)..],
                n_in,
                1,
                &l,
                &mut one,
                n_out,
                Epilogue::Store,
            );
            assert_eq!(one, out[(rows - 1) * n_out..]);
        }
    }

    #[test]
    fn attention_matches_the_definition_in_torch_layout() {
        let k = 20;
        // 8 heads fill one vector (dh = 4, 8, 2); the others take the general path.
        for (d, heads) in [(32, 8), (64, 8), (16, 8), (32, 4), (32, 16), (32, 2)] {
            let dh = d / heads;
            let mut seed = 7;
            // Torch's layout: Q, K, V of (k × d) each, head h's feature e at h · dh + e; the
            // projections (here the identity) are permuted to the kernel's heads-minor order.
            let x: Vec<f32> = (0..k * d).map(|_| 3.0 * lcg(&mut seed)).collect();
            // Weights of scale 1/√n_in, as trained layers have, keep the scores O(1).
            let rand = |seed: &mut u64, n_in: usize, n_out: usize| {
                let wt: Vec<f32> = (0..n_in * n_out)
                    .map(|_| lcg(seed) / (n_in as f32).sqrt())
                    .collect();
                Linear::from_transposed(&wt, (0..n_out).map(|_| lcg(seed)).collect(), n_in, n_out)
            };
            let (qkv, out) = (rand(&mut seed, d, 3 * d), rand(&mut seed, d, d));
            let mut torch = vec![0.0; k * 3 * d];
            linear(&x, d, k, &qkv, &mut torch, 3 * d, Epilogue::Store);
            let mut mine = vec![0.0; k * 3 * d];
            let permuted = heads_minor_outputs(&qkv, heads);
            linear(&x, d, k, &permuted, &mut mine, 3 * d, Epilogue::Store);
            let mut s = AttentionScratch::new(k, d, heads);
            attention(
                &mine,
                &mine[d..],
                &mine[2 * d..],
                3 * d,
                k,
                d,
                heads,
                &mut s,
            );
            // The portable instruction set gives the same to rounding.
            let mut portable = AttentionScratch::new(k, d, heads);
            let (q, kk, v) = (&mine[..], &mine[d..], &mine[2 * d..]);
            attention_with(Portable, q, kk, v, 3 * d, k, d, heads, &mut portable);
            for (a, b) in portable.o.iter().zip(&s.o) {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
            let mut got = vec![0.0; k * d];
            let o = s.o.clone();
            linear(
                &o,
                d,
                k,
                &heads_minor_inputs(&out, heads),
                &mut got,
                d,
                Epilogue::Store,
            );
            let at = |i: usize, c: usize| torch[i * 3 * d + c] as f64;
            let mut attended = vec![0.0f32; k * d];
            for h in 0..heads {
                for i in 0..k {
                    let scores: Vec<f64> = (0..k)
                        .map(|j| {
                            (0..dh)
                                .map(|e| at(i, h * dh + e) * at(j, d + h * dh + e))
                                .sum::<f64>()
                                / (dh as f64).sqrt()
                        })
                        .collect();
                    let mx = scores.iter().cloned().fold(f64::MIN, f64::max);
                    let z: f64 = scores.iter().map(|x| (x - mx).exp()).sum();
                    for e in 0..dh {
                        let c = h * dh + e;
                        attended[i * d + c] = (0..k)
                            .map(|j| (scores[j] - mx).exp() / z * at(j, 2 * d + c))
                            .sum::<f64>() as f32;
                    }
                }
            }
            let mut want = vec![0.0; k * d];
            linear(&attended, d, k, &out, &mut want, d, Epilogue::Store);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-5, "d {d}, {heads} heads: {g} vs {w}");
            }
        }
    }

    #[test]
    fn gelu_is_the_exact_one_to_float_rounding() {
        // Against x/2 · (1 + erf(x/√2)) in f64 (libm's erf): absolute error at most
        // 1.5e-7 · max(1, |x|) on both instruction sets, and the tail gives the bits of a full
        // vector.
        let xs: Vec<f32> = (0..=240_001).map(|i| -12.0 + 1e-4 * i as f32).collect();
        let want = |x: f32| {
            let x = x as f64;
            0.5 * x * (1.0 + libm::erf(x * std::f64::consts::FRAC_1_SQRT_2))
        };
        let mut got = xs.clone();
        gelu(&mut got);
        let mut portable = xs.clone();
        gelu_with(Portable, &mut portable);
        for ((&x, &g), &p) in xs.iter().zip(&got).zip(&portable) {
            let bound = 1.5e-7 * (x.abs() as f64).max(1.0);
            assert!(
                (g as f64 - want(x)).abs() <= bound,
                "GELU({x}) = {g}, want {}",
                want(x)
            );
            assert!(
                (p as f64 - want(x)).abs() <= bound,
                "GELU({x}) = {p} (portable)"
            );
        }
        assert_eq!(got.len() % LANES, 2, "the grid ends in a tail");
        let mut alone = xs[xs.len() - 2..].to_vec();
        gelu(&mut alone);
        assert_eq!(alone, got[got.len() - 2..]);
        let mut ends = [0.0f32, -20.0, 20.0, -1e30, 1e30];
        gelu(&mut ends);
        assert_eq!(ends[..3], [0.0, -0.0, 20.0]);
        assert!(ends[3] == 0.0 && ends[4] == 1e30);
    }

    #[test]
    fn layer_norm_matches_the_definition() {
        let mut seed = 3;
        let w: Vec<f32> = (0..32).map(|_| lcg(&mut seed)).collect();
        let b: Vec<f32> = (0..32).map(|_| lcg(&mut seed)).collect();
        let x: Vec<f32> = (0..64).map(|_| 10.0 * lcg(&mut seed) + 5.0).collect();
        let mut y = x.clone();
        layer_norm(&mut y, &w, &b);
        for (row, out) in x.chunks(32).zip(y.chunks(32)) {
            let mean = row.iter().map(|&v| v as f64).sum::<f64>() / 32.0;
            let var = row.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / 32.0;
            for c in 0..32 {
                let want = (row[c] as f64 - mean) / (var + 1e-5).sqrt() * w[c] as f64 + b[c] as f64;
                assert!((out[c] as f64 - want).abs() < 1e-5);
            }
        }
        assert!((softplus(0.0) - std::f32::consts::LN_2).abs() < 1e-7);
        assert_eq!(softplus(100.0), 100.0);
        assert!(softplus(-100.0) > 0.0);
    }
}
