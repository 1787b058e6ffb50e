//! A matrix product whose every bit is fixed by its definition, on any x86-64 CPU: the fused
//! path's products where the exact kernels are selected ([`Kernels::exact`](crate::Kernels::exact):
//! the reproducible mode; see [`crate::cpu::gemm`]).
//!
//! Each output is `s = sum_k a_ik b_kj`, taken from `s = 0.0` in the order k = 0, 1, ..., K - 1
//! by one fused multiply-add per term, `s = fma(a_ik, b_kj, s)` (IEEE 754's `fusedMultiplyAdd`:
//! the exact `a b + s`, rounded once), then `c = s` (`beta == 0`) or `c = beta c + s`. An IEEE
//! operation has one correct result, so the value does not depend on how it is computed: the
//! vector lanes run across output columns, which are independent, so no sum is reordered, and
//! the FMA3 + AVX build (6 x 16 sums in registers, picked at run time) gives the bits of the
//! triple loop ([`gemm_reference`], tested bit for bit), as does the portable build, where
//! `f32::mul_add` is libm's correctly rounded `fmaf` (slow: a CPU without FMA3, or the narrow
//! lanes selected, [`Kernels::narrow`](crate::Kernels::narrow)). The bits assume what every x86-64 process runs with unless it
//! asks otherwise: rounding to nearest, denormals kept.
//!
//! Why: `matrixmultiply` (the native fused path) picks its kernel and its blocking by the CPU
//! (FMA or not), and libtorch's products in the reproducible mode go through MKL's COMPATIBLE
//! branch, which a fused path would have to give up bits or speed for. A multiply and an add
//! per term (two roundings) would also be exact everywhere, but it ran at half
//! `matrixmultiply`'s rate on this CPU, which left the fused off-policy cells slower than the
//! libtorch path in the mode; this kernel runs at about its rate (docs/design.md, "The
//! reproducible mode takes the fused paths").

use std::cell::RefCell;

thread_local! {
    /// The packed panels of `B`, reused across calls on a thread.
    static PANELS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Row-major `C[m, n] = A B + beta C` (`A` `[m, k]`, stored `[k, m]` when `at`; `B` `[k, n]`,
/// stored `[n, k]` when `bt`), each output a chain of fused multiply-adds in the order of `k`
/// (module doc). `beta == 0` never reads `C`.
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    at: bool,
    b: &[f32],
    bt: bool,
    beta: f32,
    c: &mut [f32],
) {
    if m == 0 || n == 0 {
        return;
    }
    let c = &mut c[..m * n];
    if k == 0 {
        c.iter_mut()
            .for_each(|o| *o = if beta == 0.0 { 0.0 } else { beta * *o + 0.0 });
        return;
    }
    let (a, b) = (&a[..m * k], &b[..k * n]);
    PANELS.with(|p| {
        let mut p = p.borrow_mut();
        #[cfg(target_arch = "x86_64")]
        {
            // The FMA3 + AVX build where the wide lanes are selected and the CPU has both
            // (`Kernels::wide_lanes`); the elementwise loops of `cpu` take
            // their AVX build by the same test.
            if crate::wide_lanes() {
                pack::<16>(k, n, b, bt, &mut p);
                // SAFETY: the CPU has AVX and FMA3 (checked by `wide_lanes`); the function's
                // own code is safe.
                unsafe { panels_fma(m, k, n, a, at, &p, beta, c) };
                return;
            }
        }
        pack::<8>(k, n, b, bt, &mut p);
        panels::<8>(m, k, n, a, at, &p, beta, c);
    });
}

/// The definition of [`gemm`], one output at a time: what every build of the kernel equals
/// bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn gemm_reference(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    at: bool,
    b: &[f32],
    bt: bool,
    beta: f32,
    c: &mut [f32],
) {
    for i in 0..m {
        for j in 0..n {
            let mut s = 0f32;
            for kk in 0..k {
                let x = if at { a[kk * m + i] } else { a[i * k + kk] };
                let y = if bt { b[j * k + kk] } else { b[kk * n + j] };
                s = x.mul_add(y, s);
            }
            let o = &mut c[i * n + j];
            *o = if beta == 0.0 { s } else { beta * *o + s };
        }
    }
}

/// `B` as panels of `W` columns, each `k x W` row-major, the columns past `n` zero.
fn pack<const W: usize>(k: usize, n: usize, b: &[f32], bt: bool, p: &mut Vec<f32>) {
    let np = n.div_ceil(W);
    p.clear();
    p.resize(np * k * W, 0.0);
    for (q, panel) in p.chunks_exact_mut(k * W).enumerate() {
        let j0 = q * W;
        let w = (n - j0).min(W);
        for (kk, row) in panel.chunks_exact_mut(W).enumerate() {
            if bt {
                for (l, v) in row[..w].iter_mut().enumerate() {
                    *v = b[(j0 + l) * k + kk];
                }
            } else if w == W {
                // A copy of a constant length, inlined (a slice of length w is a call to libc's
                // memmove per row: 5% of a PPO cell's time in the reproducible mode).
                let src: &[f32; W] = match b[kk * n + j0..kk * n + j0 + W].try_into() {
                    Ok(src) => src,
                    Err(_) => unreachable!("a range of W values"),
                };
                let dst: &mut [f32; W] = match row.try_into() {
                    Ok(dst) => dst,
                    Err(_) => unreachable!("a panel row of W values"),
                };
                *dst = *src;
            } else {
                for (v, x) in row[..w].iter_mut().zip(&b[kk * n + j0..kk * n + j0 + w]) {
                    *v = *x;
                }
            }
        }
    }
}

/// [`panels`] for AVX and FMA3: 16-column panels in blocks of 6 rows, each block's 6 x 16
/// sums in twelve registers, one `vfmadd231ps` (IEEE's fused multiply-add, lane by lane) per
/// 8 of them per `k`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
#[allow(clippy::too_many_arguments)]
fn panels_fma(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    at: bool,
    p: &[f32],
    beta: f32,
    c: &mut [f32],
) {
    // a(i, kk) = a[i * ras + kk * kas]
    let (ras, kas) = if at { (1, m) } else { (k, 1) };
    for (q, panel) in p.chunks_exact(k * 16).enumerate() {
        let j0 = q * 16;
        let w = (n - j0).min(16);
        let mut i = 0;
        while i < m {
            let rows = (m - i).min(6);
            let mut acc = [[0f32; 16]; 6];
            // SAFETY: rows i..i + rows and every kk < k index `a` below m * k (its length),
            // and every kk < k the panel below k * 16.
            unsafe {
                match rows {
                    6 => block_fma::<6>(a, i, ras, kas, panel, k, &mut acc),
                    5 => block_fma::<5>(a, i, ras, kas, panel, k, &mut acc),
                    4 => block_fma::<4>(a, i, ras, kas, panel, k, &mut acc),
                    3 => block_fma::<3>(a, i, ras, kas, panel, k, &mut acc),
                    2 => block_fma::<2>(a, i, ras, kas, panel, k, &mut acc),
                    _ => block_fma::<1>(a, i, ras, kas, panel, k, &mut acc),
                }
            }
            store(&acc[..rows], i, n, j0, w, beta, c);
            i += rows;
        }
    }
}

/// Rows `i0..i0 + R` of one 16-column panel into `acc`: `s = fma(a(i, kk), b(kk, j), s)` for
/// kk = 0..k, each lane its own column.
///
/// # Safety
/// The CPU has AVX and FMA3; `a` holds `a(i0 + r, kk) = a[(i0 + r) ras + kk kas]` for r < R,
/// kk < k, and `panel` holds `k` rows of 16.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn block_fma<const R: usize>(
    a: &[f32],
    i0: usize,
    ras: usize,
    kas: usize,
    panel: &[f32],
    k: usize,
    acc: &mut [[f32; 16]; 6],
) {
    use std::arch::x86_64::*;
    debug_assert!((i0 + R - 1) * ras + (k - 1) * kas < a.len() && panel.len() >= k * 16);
    let (a, b) = (a.as_ptr(), panel.as_ptr());
    let mut lo = [_mm256_setzero_ps(); R];
    let mut hi = [_mm256_setzero_ps(); R];
    for kk in 0..k {
        // SAFETY: in bounds by the function's contract.
        let (b0, b1) = unsafe {
            (
                _mm256_loadu_ps(b.add(kk * 16)),
                _mm256_loadu_ps(b.add(kk * 16 + 8)),
            )
        };
        for r in 0..R {
            // SAFETY: in bounds by the function's contract.
            let x = _mm256_set1_ps(unsafe { *a.add((i0 + r) * ras + kk * kas) });
            lo[r] = _mm256_fmadd_ps(x, b0, lo[r]);
            hi[r] = _mm256_fmadd_ps(x, b1, hi[r]);
        }
    }
    for r in 0..R {
        // SAFETY: each row of `acc` holds 16 values.
        unsafe {
            _mm256_storeu_ps(acc[r].as_mut_ptr(), lo[r]);
            _mm256_storeu_ps(acc[r].as_mut_ptr().add(8), hi[r]);
        }
    }
}

/// Writes the first `w` sums of each row of `acc` to rows `i0..` of `C` from column `j0`.
fn store<const W: usize>(
    acc: &[[f32; W]],
    i0: usize,
    n: usize,
    j0: usize,
    w: usize,
    beta: f32,
    c: &mut [f32],
) {
    for (r, acc) in acc.iter().enumerate() {
        let row = &mut c[(i0 + r) * n + j0..(i0 + r) * n + j0 + w];
        if beta == 0.0 {
            row.copy_from_slice(&acc[..w]);
        } else {
            for (o, s) in row.iter_mut().zip(acc) {
                *o = beta * *o + s;
            }
        }
    }
}

/// Every panel of `W` columns.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn panels<const W: usize>(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    at: bool,
    p: &[f32],
    beta: f32,
    c: &mut [f32],
) {
    for (q, panel) in p.chunks_exact(k * W).enumerate() {
        let j0 = q * W;
        let w = (n - j0).min(W);
        if at {
            rows::<W, true>(m, k, n, a, panel, j0, w, beta, c);
        } else {
            rows::<W, false>(m, k, n, a, panel, j0, w, beta, c);
        }
    }
}

/// One panel, in blocks of 4 rows (then the rest).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rows<const W: usize, const AT: bool>(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    panel: &[f32],
    j0: usize,
    w: usize,
    beta: f32,
    c: &mut [f32],
) {
    let mut i = 0;
    while i + 4 <= m {
        block::<4, W, AT>(i, m, k, n, a, panel, j0, w, beta, c);
        i += 4;
    }
    match m - i {
        1 => block::<1, W, AT>(i, m, k, n, a, panel, j0, w, beta, c),
        2 => block::<2, W, AT>(i, m, k, n, a, panel, j0, w, beta, c),
        3 => block::<3, W, AT>(i, m, k, n, a, panel, j0, w, beta, c),
        _ => {}
    }
}

/// Rows `i0..i0 + R` of one panel: `R x W` sums in registers, one term of each per `k`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn block<const R: usize, const W: usize, const AT: bool>(
    i0: usize,
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    panel: &[f32],
    j0: usize,
    w: usize,
    beta: f32,
    c: &mut [f32],
) {
    let mut acc = [[0f32; W]; R];
    for (kk, brow) in panel.chunks_exact(W).enumerate() {
        let brow: &[f32; W] = brow.try_into().expect("a panel row is W wide");
        let x: [f32; R] = if AT {
            a[kk * m + i0..kk * m + i0 + R]
                .try_into()
                .expect("R values of a column")
        } else {
            std::array::from_fn(|r| a[(i0 + r) * k + kk])
        };
        for r in 0..R {
            for l in 0..W {
                acc[r][l] = x[r].mul_add(brow[l], acc[r][l]);
            }
        }
    }
    store(&acc, i0, n, j0, w, beta, c);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn case(m: usize, k: usize, n: usize, at: bool, bt: bool, beta: f32, seed: u64) {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut v =
            |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-2.0f32..2.0)).collect() };
        let (a, b, c0) = (v(m * k), v(k * n), v(m * n));
        let (mut got, mut want) = (c0.clone(), c0.clone());
        gemm(m, k, n, &a, at, &b, bt, beta, &mut got);
        gemm_reference(m, k, n, &a, at, &b, bt, beta, &mut want);
        let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&got),
            bits(&want),
            "{m}x{k}x{n} at {at} bt {bt} beta {beta}"
        );
        // The portable build (libm's fmaf), whatever this CPU has.
        let mut p = Vec::new();
        pack::<8>(k, n, &b, bt, &mut p);
        let mut narrow = c0.clone();
        panels::<8>(m, k, n, &a, at, &p, beta, &mut narrow);
        assert_eq!(bits(&narrow), bits(&want), "the portable build");
    }

    #[test]
    fn every_build_gives_the_bits_of_the_triple_loop() {
        // The fused paths' shapes (64-wide layers over minibatches of 64 and 256 rows, the
        // transposed products of the backward pass) and ragged ones (tails of rows and of
        // panels, k of 1).
        let shapes = [
            (64, 64, 64),
            (256, 64, 64),
            (64, 256, 64),
            (7, 13, 5),
            (1, 1, 1),
            (5, 1, 17),
            (33, 9, 31),
            (3, 70, 16),
        ];
        let mut seed = 0;
        for &(m, k, n) in &shapes {
            for at in [false, true] {
                for bt in [false, true] {
                    for beta in [0.0, 1.0, 0.5] {
                        seed += 1;
                        case(m, k, n, at, bt, beta, seed);
                    }
                }
            }
        }
    }

    #[test]
    fn each_term_is_one_fused_multiply_add() {
        // (1 + 2^-12)^2 = 1 + 2^-11 + 2^-24: the product rounded to f32 (a tie, to even) loses
        // the 2^-24, so after the first term, -(1 + 2^-11), a multiply then an add gives 0;
        // the fused multiply-add keeps it.
        let x = 1.0 + 2f32.powi(-12);
        let a = [-1.0, x];
        let b = [1.0 + 2f32.powi(-11), x];
        let mut c = [f32::NAN; 1];
        gemm(1, 2, 1, &a, false, &b, false, 0.0, &mut c);
        assert_eq!(c[0], 2f32.powi(-24));
        let mut r = [f32::NAN; 1];
        gemm_reference(1, 2, 1, &a, false, &b, false, 0.0, &mut r);
        assert_eq!(r[0], c[0]);
    }

    #[test]
    fn the_sum_runs_in_the_order_of_k() {
        // 1e8 + 1 - 1e8 in f32 is 0 in this order (1e8 + 1 rounds to 1e8), and 1 in another
        // (1e8 - 1e8 + 1): the kernel must give 0.
        let a = [1e8f32, 1.0, -1e8];
        let b = [1.0f32; 3];
        let mut c = [f32::NAN; 1];
        gemm(1, 3, 1, &a, false, &b, false, 0.0, &mut c);
        assert_eq!(c[0], 0.0);
        let a = [1e8f32, -1e8, 1.0];
        gemm(1, 3, 1, &a, false, &b, false, 0.0, &mut c);
        assert_eq!(c[0], 1.0);
    }
}
