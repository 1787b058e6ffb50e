//! A matrix product whose every bit is fixed by its definition, on any x86-64 CPU: the fused
//! path's products in the reproducible mode (see [`crate::cpu::gemm`]).
//!
//! Each output is `s = sum_k a_ik b_kj`, summed from 0.0 in the order k = 0, 1, ..., K - 1,
//! one IEEE multiply and one IEEE add per term (no fused multiply-add: Rust never contracts
//! them), then `c = s` (`beta == 0`) or `c = beta c + s`. The vector lanes run across output
//! columns, which are independent, so no sum is reordered: the 4-lane (SSE2) and the 8-lane
//! (AVX, picked at run time) builds of the kernel give the same bits as the triple loop
//! ([`gemm_reference`], tested bit for bit), and so does any CPU that rounds to nearest.
//!
//! Why: `matrixmultiply` (the native fused path) picks its kernel by the CPU (FMA or not,
//! its blocking), and libtorch's products in the reproducible mode go through MKL's
//! COMPATIBLE branch, both of which a fused path would either lose bits or speed to. Measured
//! (docs/design.md, "The reproducible mode takes the fused paths"): this kernel runs the
//! 64-wide shapes within a small factor of `matrixmultiply`'s FMA kernel.

use std::cell::RefCell;

thread_local! {
    /// The packed panels of `B`, reused across calls on a thread.
    static PANELS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// Row-major `C[m, n] = A B + beta C` (`A` `[m, k]`, stored `[k, m]` when `at`; `B` `[k, n]`,
/// stored `[n, k]` when `bt`), each output summed in the order of `k` (module doc). `beta == 0`
/// never reads `C`.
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
            if std::arch::is_x86_feature_detected!("avx") {
                pack::<16>(k, n, b, bt, &mut p);
                // SAFETY: the CPU has AVX (checked above); the function's own code is safe.
                unsafe { panels_avx(m, k, n, a, at, &p, beta, c) };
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
                s += x * y;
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
            } else {
                row[..w].copy_from_slice(&b[kk * n + j0..kk * n + j0 + w]);
            }
        }
    }
}

/// [`panels`] compiled for AVX: the same code, 8 lanes a register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[allow(clippy::too_many_arguments)]
fn panels_avx(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    at: bool,
    p: &[f32],
    beta: f32,
    c: &mut [f32],
) {
    panels::<16>(m, k, n, a, at, p, beta, c)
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
                acc[r][l] += x[r] * brow[l];
            }
        }
    }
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
        // The 4-lane build, whatever this CPU has.
        let mut p = Vec::new();
        pack::<8>(k, n, &b, bt, &mut p);
        let mut narrow = c0.clone();
        panels::<8>(m, k, n, &a, at, &p, beta, &mut narrow);
        assert_eq!(bits(&narrow), bits(&want), "the 8-wide panels");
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
