//! The CPU kernels of the mecbench learners in plain Rust, without libtorch: one member of a
//! stacked MLP forward and backward over a flat parameter buffer, Adam with the gradient-norm
//! clip, the 8-lane dot products and the rational tanh ([`cpu`]), and a matrix product whose
//! every bit is fixed by its definition ([`exact`]).
//!
//! A plugin author can write a learner that trains on these alone (`bench new learner NAME
//! --template reinforce` writes one); `mecbench-nn` re-exports both modules for the learners
//! that also use libtorch.
//!
//! # Which kernels run
//!
//! Two choices change how the kernels compute, and they are made once per process, explicitly,
//! by [`select`] (never by an environment variable): whether matrix products go to
//! [`exact::gemm`] or to `matrixmultiply` ([`Kernels::exact`]), and whether the elementwise loops
//! take their AVX or their SSE builds ([`Kernels::wide_lanes`], the same bits either way). A
//! process that selects nothing runs [`Kernels::for_run`]`(false)`, fixed by the first kernel
//! that asks ([`selected`]).

#![warn(missing_docs)]

pub mod actor_critic;
pub mod cpu;
pub mod exact;
pub mod off_policy;

use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Hidden activation of an MLP.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// tanh (PPO/TDL default).
    #[default]
    Tanh,
    /// ReLU (SAC/TD3 default).
    Relu,
}

/// Which builds the CPU kernels take: the one choice that changes their arithmetic
/// ([`Kernels::exact`]) and one that changes only their speed ([`Kernels::wide_lanes`]).
///
/// - With `exact`, every matrix product of [`cpu`] is [`exact::gemm`]: each output a chain of
///   fused multiply-adds in the order of its sum, so the bits are the same on every x86-64 CPU.
///   Without it they go to `matrixmultiply` (through nalgebra), which picks its kernel and
///   blocking by the CPU: faster, with bits that depend on the CPU. Everything else in [`cpu`]
///   (the dot products, tanh, the narrow layers, Adam) fixes its order of operations in code
///   and gives the same bits either way.
/// - With `wide_lanes`, the elementwise loops of [`cpu`] run their AVX builds (8 lanes an
///   instruction) and [`exact::gemm`] its FMA3 + AVX kernel; without it the baseline SSE builds
///   (4 lanes) and the portable kernel (libm's `fmaf`, slow). Both give the same bits (tested):
///   the choice is there to show so, and to time the difference. On a CPU without AVX and FMA3
///   the SSE builds run whatever this says.
///
/// A process fixes its choice once ([`select`], [`selected`]): the kernels read it on every
/// call, and a run must not mix builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kernels {
    /// Matrix products by [`exact::gemm`] (bits fixed by their order of sums; the same on every
    /// x86-64 CPU).
    pub exact: bool,
    /// The AVX builds of the elementwise loops and [`exact::gemm`]'s FMA3 kernel where the CPU
    /// has AVX and FMA3 (the same bits as the SSE builds).
    pub wide_lanes: bool,
}

impl Kernels {
    /// The kernels of a run: exact products in the reproducible mode (`reproducible`) or where
    /// the CPU (x86-64) lacks AVX2 or FMA, the CPUs on which libtorch too runs its portable,
    /// scalar kernels; wide lanes where the CPU has AVX and FMA3. Other architectures take
    /// `matrixmultiply`'s products outside the reproducible mode and the plain loops' lanes.
    pub fn for_run(reproducible: bool) -> Kernels {
        #[cfg(target_arch = "x86_64")]
        let (portable_cpu, wide) = {
            let avx2_fma = std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma");
            (!avx2_fma, avx_fma())
        };
        #[cfg(not(target_arch = "x86_64"))]
        let (portable_cpu, wide) = (false, false);
        Kernels {
            exact: reproducible || portable_cpu,
            wide_lanes: wide,
        }
    }

    /// The same with the SSE lanes (`wide_lanes` false): the same bits, for showing so.
    pub fn narrow(self) -> Kernels {
        Kernels {
            wide_lanes: false,
            ..self
        }
    }
}

impl std::fmt::Display for Kernels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let products = if self.exact {
            "exact products (exact::gemm)"
        } else {
            "native products (matrixmultiply)"
        };
        let lanes = if self.wide_lanes {
            "AVX lanes"
        } else {
            "SSE lanes"
        };
        write!(f, "{products}, {lanes}")
    }
}

/// [`select`] was asked for other kernels than those already in force in this process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "the CPU kernels of this process are already fixed ({now}), by an earlier selection or by \
     a kernel that ran before any: cannot select {asked}; select the kernels once, before any \
     kernel runs"
)]
pub struct KernelsFixed {
    /// The kernels in force.
    pub now: Kernels,
    /// The kernels asked for.
    pub asked: Kernels,
}

/// This process's kernels, once fixed.
static SELECTED: OnceLock<Kernels> = OnceLock::new();

/// Fixes this process's kernels to `k`. Ok when none were fixed yet or the same were; a
/// [`KernelsFixed`] error, with nothing changed, when another choice is already in force (a
/// kernel already ran, which fixes [`selected`]'s default, or `select` was called with another
/// value).
pub fn select(k: Kernels) -> Result<(), KernelsFixed> {
    let now = *SELECTED.get_or_init(|| k);
    if now == k {
        Ok(())
    } else {
        Err(KernelsFixed { now, asked: k })
    }
}

/// This process's kernels: those [`select`]ed, else [`Kernels::for_run`]`(false)`, fixed by
/// this first call.
pub fn selected() -> Kernels {
    *SELECTED.get_or_init(|| Kernels::for_run(false))
}

/// Whether this CPU has AVX and FMA3 (x86-64).
#[cfg(target_arch = "x86_64")]
fn avx_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma")
}

/// Whether the kernels take their AVX builds: [`Kernels::wide_lanes`] selected and the CPU has
/// AVX and FMA3 (checked here too, so that a selection made by hand can never run an
/// instruction the CPU lacks).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn wide_lanes() -> bool {
    // Fixed with the selection (the first call fixes both), so the kernels' per-call test is
    // one load.
    static WIDE: OnceLock<bool> = OnceLock::new();
    *WIDE.get_or_init(|| selected().wide_lanes && avx_fma())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reproducible_mode_takes_the_exact_products() {
        let k = Kernels::for_run(true);
        assert!(k.exact);
        // Outside the mode the products are exact only on a CPU without AVX2 or FMA (x86-64).
        #[cfg(target_arch = "x86_64")]
        assert_eq!(
            Kernels::for_run(false).exact,
            !(std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma"))
        );
        // The lanes do not depend on the mode.
        assert_eq!(k.wide_lanes, Kernels::for_run(false).wide_lanes);
    }

    #[test]
    fn narrow_clears_the_wide_lanes_only() {
        for exact in [false, true] {
            for wide_lanes in [false, true] {
                let k = Kernels { exact, wide_lanes };
                assert_eq!(
                    k.narrow(),
                    Kernels {
                        exact,
                        wide_lanes: false
                    }
                );
            }
        }
    }

    #[test]
    fn the_error_names_both_choices() {
        let e = KernelsFixed {
            now: Kernels {
                exact: false,
                wide_lanes: true,
            },
            asked: Kernels {
                exact: true,
                wide_lanes: true,
            },
        };
        assert_eq!(
            e.to_string(),
            "the CPU kernels of this process are already fixed (native products \
             (matrixmultiply), AVX lanes), by an earlier selection or by a kernel that ran \
             before any: cannot select exact products (exact::gemm), AVX lanes; select the \
             kernels once, before any kernel runs"
        );
    }
}
