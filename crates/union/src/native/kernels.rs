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
/// second compiled for AVX2 and FMA with [`super::simd::Avx2Fma`] when the CPU has both, else
/// with [`super::simd::Portable`].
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
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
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

/// Rows per register tile of [`linear`]; a tile is [`RB`] rows × 2 vectors of columns.
const RB: usize = 4;

/// A Linear layer as the kernels take it: `wt` is Wᵀ, (n_in × n_out) row-major.
#[derive(Debug, Clone)]
pub struct Linear {
    pub wt: Vec<f32>,
    pub b: Vec<f32>,
    pub n_in: usize,
    pub n_out: usize,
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
    /// into `out[m * ldo + c]` as `ep` says; `x_mj` is `x[m * rs + j * cs]`. Cost: rows × n_in ×
    /// n_out multiply-adds, in register tiles of [`RB`] rows × 16 columns (each weight vector
    /// loaded once per tile), then tiles of 8 columns, then single columns.
    pub fn linear = linear_with<S>(
        simd,
        x: &[f32],
        rs: usize,
        cs: usize,
        rows: usize,
        l: &Linear,
        out: &mut [f32],
        ldo: usize,
        ep: Epilogue,
    ) {
        let (n_in, n) = (l.n_in, l.n_out);
        let store = |y: S::V, out: &mut [f32]| {
            let y = match ep {
                Epilogue::Store => y,
                Epilogue::Relu => simd.max(simd.splat(0.0), y),
                Epilogue::Add => simd.add(simd.load(out), y),
            };
            simd.store(y, out);
        };
        let mut c0 = 0;
        while c0 + 2 * LANES <= n {
            let bias = [simd.load(&l.b[c0..]), simd.load(&l.b[c0 + LANES..])];
            let mut m = 0;
            while m + RB <= rows {
                let mut acc = [bias; RB];
                for j in 0..n_in {
                    let w = &l.wt[j * n + c0..];
                    let w = [simd.load(w), simd.load(&w[LANES..])];
                    for (t, a) in acc.iter_mut().enumerate() {
                        let xv = simd.splat(x[(m + t) * rs + j * cs]);
                        a[0] = simd.madd(xv, w[0], a[0]);
                        a[1] = simd.madd(xv, w[1], a[1]);
                    }
                }
                for (t, a) in acc.iter().enumerate() {
                    let o = &mut out[(m + t) * ldo + c0..];
                    store(a[0], o);
                    store(a[1], &mut o[LANES..]);
                }
                m += RB;
            }
            for m in m..rows {
                let mut a = bias;
                for j in 0..n_in {
                    let w = &l.wt[j * n + c0..];
                    let xv = simd.splat(x[m * rs + j * cs]);
                    a[0] = simd.madd(xv, simd.load(w), a[0]);
                    a[1] = simd.madd(xv, simd.load(&w[LANES..]), a[1]);
                }
                let o = &mut out[m * ldo + c0..];
                store(a[0], o);
                store(a[1], &mut o[LANES..]);
            }
            c0 += 2 * LANES;
        }
        while c0 + LANES <= n {
            for m in 0..rows {
                let mut a = simd.load(&l.b[c0..]);
                for j in 0..n_in {
                    a = simd.madd(
                        simd.splat(x[m * rs + j * cs]),
                        simd.load(&l.wt[j * n + c0..]),
                        a,
                    );
                }
                store(a, &mut out[m * ldo + c0..]);
            }
            c0 += LANES;
        }
        for c in c0..n {
            for m in 0..rows {
                let mut y = l.b[c];
                for j in 0..n_in {
                    y = simd.madd1(x[m * rs + j * cs], l.wt[j * n + c], y);
                }
                let o = &mut out[m * ldo + c];
                *o = match ep {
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
    Linear {
        wt: (0..l.n_in * l.n_out)
            .map(|i| l.wt[(i / l.n_out) * l.n_out + from(i % l.n_out)])
            .collect(),
        b: (0..l.n_out).map(|c| l.b[from(c)]).collect(),
        n_in: l.n_in,
        n_out: l.n_out,
    }
}

/// The (d → d) output projection `l` taking heads-minor inputs ([`heads_minor_outputs`]).
pub fn heads_minor_inputs(l: &Linear, heads: usize) -> Linear {
    let d = l.n_in;
    let dh = d / heads;
    let from = |c: usize| (c % heads) * dh + c / heads;
    Linear {
        wt: (0..d * l.n_out)
            .map(|i| l.wt[from(i / l.n_out) * l.n_out + i % l.n_out])
            .collect(),
        b: l.b.clone(),
        n_in: d,
        n_out: l.n_out,
    }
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
        ] {
            let l = Linear {
                wt: (0..n_in * n_out).map(|_| lcg(&mut seed)).collect(),
                b: (0..n_out).map(|_| lcg(&mut seed)).collect(),
                n_in,
                n_out,
            };
            let x: Vec<f32> = (0..rows * n_in).map(|_| lcg(&mut seed)).collect();
            let want = |m: usize, c: usize| {
                l.b[c] as f64
                    + (0..n_in)
                        .map(|j| x[m * n_in + j] as f64 * l.wt[j * n_out + c] as f64)
                        .sum::<f64>()
            };
            let mut out = vec![0.0; rows * n_out];
            linear(&x, n_in, 1, rows, &l, &mut out, n_out, Epilogue::Store);
            let mut portable = vec![0.0; rows * n_out];
            linear_with(
                Portable,
                &x,
                n_in,
                1,
                rows,
                &l,
                &mut portable,
                n_out,
                Epilogue::Store,
            );
            // The same input transposed (rs = 1, cs = rows) gives the same bits.
            let xt: Vec<f32> = (0..n_in * rows)
                .map(|i| x[(i % rows) * n_in + i / rows])
                .collect();
            let mut relu = vec![0.0; rows * n_out];
            linear(&xt, 1, rows, rows, &l, &mut relu, n_out, Epilogue::Relu);
            let mut add = vec![1.0; rows * n_out];
            linear(&x, n_in, 1, rows, &l, &mut add, n_out, Epilogue::Add);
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
            let rand = |seed: &mut u64, n_in: usize, n_out: usize| Linear {
                wt: (0..n_in * n_out)
                    .map(|_| lcg(seed) / (n_in as f32).sqrt())
                    .collect(),
                b: (0..n_out).map(|_| lcg(seed)).collect(),
                n_in,
                n_out,
            };
            let (qkv, out) = (rand(&mut seed, d, 3 * d), rand(&mut seed, d, d));
            let mut torch = vec![0.0; k * 3 * d];
            linear(&x, d, 1, k, &qkv, &mut torch, 3 * d, Epilogue::Store);
            let mut mine = vec![0.0; k * 3 * d];
            let permuted = heads_minor_outputs(&qkv, heads);
            linear(&x, d, 1, k, &permuted, &mut mine, 3 * d, Epilogue::Store);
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
                1,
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
            linear(&attended, d, 1, k, &out, &mut want, d, Epilogue::Store);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-5, "d {d}, {heads} heads: {g} vs {w}");
            }
        }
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
