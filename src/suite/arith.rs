//! The arithmetic a run was computed with: the CPU and its vector extensions, the libtorch
//! build, its BLAS, the thread counts and the kernel settings in force. A learned cell's bits
//! depend on all of these (the CPU kernels libtorch and MKL pick at run time differ in their
//! rounding, and training amplifies the difference); a greedy cell's do not.
//!
//! This is the data only, as `suite.resolved.yaml` and a baseline record it; the run measures it
//! (`crate::results::arith`).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The environment variables that steer libtorch's and MKL's choice of CPU kernels, in the
/// order the records show them. The project's own kernels read none: a learner's `backend`
/// and the run's mode choose them (`mecbench_kernels::select`).
pub const KERNEL_VARS: [&str; 6] = [
    "ATEN_CPU_CAPABILITY",
    "MKL_CBWR",
    "MKL_ENABLE_INSTRUCTIONS",
    "MKL_DEBUG_CPU_TYPE",
    "MKL_NUM_THREADS",
    "OMP_NUM_THREADS",
];

/// The values the reproducible mode pins before libtorch starts: libtorch's portable (non-SIMD
/// dispatched) kernels and MKL's conditional numerical reproducibility branch `COMPATIBLE`
/// (SSE2 code paths, the same on every x86-64 CPU).
pub const REPRODUCIBLE_VARS: [(&str, &str); 2] = [
    ("ATEN_CPU_CAPABILITY", "default"),
    ("MKL_CBWR", "COMPATIBLE"),
];

/// The glibc allocator settings `bench run` starts itself with when the caller set no
/// `GLIBC_TUNABLES` (Linux, glibc): blocks up to 32 MiB come from the heap rather than their own
/// `mmap`, and freed heap memory is kept up to 1 GiB rather than handed back to the kernel. The
/// default settings return libtorch's freed activations and gradients to the kernel after
/// every update and fault them in again at the next one (`clear_page`, page faults: 10% of an
/// off-policy cell's time, docs/studies/arithmetic-limit.md). They change no value, only the
/// time: the records are the same bits with and without them.
pub const ALLOCATOR_TUNABLES: &str =
    "glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=1073741824";

/// The arithmetic of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arithmetic {
    /// Whether the run was in the reproducible mode: every variable of [`REPRODUCIBLE_VARS`] had
    /// its value when the process started.
    pub reproducible: bool,
    /// The CPU's model name (`/proc/cpuinfo`'s `model name`), where known.
    pub cpu_model: Option<String>,
    /// The CPU's vector extensions that libtorch's and MKL's kernel choice looks at (the SSE,
    /// AVX, FMA, AVX-512 and AMX flags of `/proc/cpuinfo`), sorted.
    pub cpu_vector_flags: Vec<String>,
    /// The kernel set libtorch dispatches to (`default`, `avx2` or `avx512`): inferred from
    /// `ATEN_CPU_CAPABILITY` and the CPU's flags by libtorch's own rule (x86-64 only).
    pub aten_kernels: Option<String>,
    /// libtorch's version (from its `version.py` or `build-version` beside the loaded
    /// `libtorch_cpu`), where found.
    pub libtorch_version: Option<String>,
    /// libtorch's math libraries: `mkl`, `mkldnn`, `lapack`, `openmp`, `cuda`, those it was
    /// built with.
    pub libtorch_blas: Vec<String>,
    /// libtorch's intra-op threads per cell (the run pins 1 on every worker).
    pub intra_op_threads: usize,
    /// The cells run at once (rayon worker threads).
    pub jobs: usize,
    /// Each variable of [`KERNEL_VARS`]: its value when the run started (`null`: unset).
    pub kernel_env: BTreeMap<String, Option<String>>,
    /// The allocator's settings in force (`GLIBC_TUNABLES` when the run started; `bench run`
    /// sets [`ALLOCATOR_TUNABLES`] when the caller set none). They change the speed only, never
    /// a bit, so [`Arithmetic::differences`] does not compare them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allocator: Option<String>,
    /// The project's CPU kernels ran their SSE builds (`bench run --sse-lanes`), not their AVX
    /// ones: the same bits, so [`Arithmetic::differences`] does not compare it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub sse_lanes: bool,
}

impl Arithmetic {
    /// What differs between `self` (the baseline's) and `run`, one phrase each, for the
    /// settings that can change a learned cell's bits. The job count does not (each cell runs
    /// on one thread, alone), nor, when both ran in the reproducible mode, the CPU and its
    /// vector flags: that mode pins the kernels that read them (shown by forcing each kernel
    /// path on one machine, see docs/studies/reproducible-arithmetic.md; not by running on every CPU).
    pub fn differences(&self, run: &Arithmetic) -> Vec<String> {
        let mut out = Vec::new();
        let opt = |v: &Option<String>| v.clone().unwrap_or_else(|| "unknown".into());
        let mode = |r: &bool| if *r { "reproducible" } else { "native" }.to_string();
        let pair = (&self.reproducible, &run.reproducible);
        differ(&mut out, "mode", pair, mode);
        let pair = (&self.libtorch_version, &run.libtorch_version);
        differ(&mut out, "libtorch", pair, opt);
        let pair = (&self.libtorch_blas, &run.libtorch_blas);
        differ(&mut out, "libtorch's libraries", pair, |v| v.join("+"));
        let pair = (&self.intra_op_threads, &run.intra_op_threads);
        differ(&mut out, "intra-op threads", pair, usize::to_string);
        let both_reproducible = self.reproducible && run.reproducible;
        if !both_reproducible {
            differ(&mut out, "CPU", (&self.cpu_model, &run.cpu_model), opt);
            let pair = (&self.aten_kernels, &run.aten_kernels);
            differ(&mut out, "libtorch kernels", pair, opt);
            if self.cpu_vector_flags != run.cpu_vector_flags {
                let only = |a: &[String], b: &[String]| -> String {
                    let v: Vec<&str> = a
                        .iter()
                        .filter(|f| !b.contains(f))
                        .map(String::as_str)
                        .collect();
                    if v.is_empty() {
                        "none".into()
                    } else {
                        v.join(" ")
                    }
                };
                out.push(format!(
                    "vector extensions: only the baseline's CPU has {}; only the run's has {}",
                    only(&self.cpu_vector_flags, &run.cpu_vector_flags),
                    only(&run.cpu_vector_flags, &self.cpu_vector_flags)
                ));
            }
        }
        let unset = |x: &Option<String>| x.clone().unwrap_or_else(|| "unset".into());
        for key in KERNEL_VARS {
            let b = self.kernel_env.get(key).cloned().flatten();
            let r = run.kernel_env.get(key).cloned().flatten();
            differ(&mut out, key, (&b, &r), unset);
        }
        out
    }
}

/// Adds `WHAT: B in the baseline, R in the run` to `out` when the baseline's value `B` and the
/// run's `R` differ, each as `show` writes it.
fn differ<T: PartialEq>(
    out: &mut Vec<String>,
    what: &str,
    (base, run): (&T, &T),
    show: impl Fn(&T) -> String,
) {
    if base != run {
        out.push(format!(
            "{what}: {} in the baseline, {} in the run",
            show(base),
            show(run)
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arith(reproducible: bool, cpu: &str, flags: &[&str]) -> Arithmetic {
        Arithmetic {
            reproducible,
            cpu_model: Some(cpu.into()),
            cpu_vector_flags: flags.iter().map(|s| s.to_string()).collect(),
            aten_kernels: Some(if flags.contains(&"avx512f") {
                "avx512".into()
            } else {
                "avx2".into()
            }),
            libtorch_version: Some("2.13.0".into()),
            libtorch_blas: vec!["mkl".into()],
            intra_op_threads: 1,
            jobs: 2,
            kernel_env: BTreeMap::new(),
            allocator: None,
            sse_lanes: false,
        }
    }

    #[test]
    fn differences_that_can_change_bits() {
        let amd = arith(false, "AMD EPYC", &["avx2", "fma"]);
        let mut intel = arith(false, "Intel Xeon", &["avx2", "avx512f", "fma"]);
        intel.jobs = 16;
        let d = amd.differences(&intel);
        assert_eq!(
            d,
            vec![
                "CPU: AMD EPYC in the baseline, Intel Xeon in the run",
                "libtorch kernels: avx2 in the baseline, avx512 in the run",
                "vector extensions: only the baseline's CPU has none; only the run's has avx512f",
            ]
        );
        // In the reproducible mode on both sides the CPU no longer matters; the job count never.
        let (mut a, mut b) = (amd.clone(), intel.clone());
        a.reproducible = true;
        b.reproducible = true;
        assert!(a.differences(&b).is_empty());
        b.libtorch_version = Some("2.14.0".into());
        b.intra_op_threads = 4;
        assert_eq!(
            a.differences(&b),
            vec![
                "libtorch: 2.13.0 in the baseline, 2.14.0 in the run",
                "intra-op threads: 1 in the baseline, 4 in the run",
            ]
        );
        a.kernel_env
            .insert("MKL_CBWR".into(), Some("COMPATIBLE".into()));
        assert_eq!(
            a.differences(&amd)[0],
            "mode: reproducible in the baseline, native in the run"
        );
        assert!(a
            .differences(&amd)
            .contains(&"MKL_CBWR: COMPATIBLE in the baseline, unset in the run".to_string()));
    }
}
