//! Measuring the arithmetic of the run now ([`arithmetic_now`]): `/proc/cpuinfo`, the loaded
//! libtorch, its build flags, the thread counts and the kernel variables of the environment;
//! and the reproducible mode's check ([`reproducible_in_force`]).

use crate::suite::arith::{Arithmetic, KERNEL_VARS, REPRODUCIBLE_VARS};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The `/proc/cpuinfo` flags kept in the record: those that CPU kernel dispatch looks at.
fn is_vector_flag(flag: &str) -> bool {
    ["sse", "ssse3", "avx", "fma", "amx", "f16c"]
        .iter()
        .any(|p| flag.starts_with(p))
}

/// The model name and the vector flags of the first processor of a `/proc/cpuinfo` text.
pub fn parse_cpuinfo(text: &str) -> (Option<String>, Vec<String>) {
    let field = |name: &str| {
        text.lines()
            .filter_map(|l| l.split_once(':'))
            .find(|(k, _)| k.trim() == name)
            .map(|(_, v)| v.trim().to_string())
    };
    let mut flags: Vec<String> = field("flags")
        .unwrap_or_default()
        .split_whitespace()
        .filter(|f| is_vector_flag(f))
        .map(str::to_string)
        .collect();
    flags.sort();
    flags.dedup();
    (field("model name"), flags)
}

/// The kernel set libtorch (2.x, x86-64) dispatches to, by its rule in `cpu/Utils` and
/// `DispatchStub`: `ATEN_CPU_CAPABILITY` when set to a level the CPU supports (`default`,
/// `avx2` needing AVX2 and FMA, `avx512` needing AVX-512 F, BW, VL and DQ), else the best
/// level the CPU supports.
pub fn aten_kernels(flags: &[String], env: Option<&str>) -> String {
    let has = |f: &str| flags.iter().any(|x| x == f);
    let avx2 = has("avx2") && has("fma");
    let avx512 = ["avx512f", "avx512bw", "avx512vl", "avx512dq"]
        .iter()
        .all(|f| has(f));
    let best = if avx512 {
        "avx512"
    } else if avx2 {
        "avx2"
    } else {
        "default"
    };
    match env {
        Some("default") => "default",
        Some("avx2") if avx2 => "avx2",
        Some("avx512") if avx512 => "avx512",
        _ => best,
    }
    .to_string()
}

/// The directory of the `libtorch_cpu` this process has loaded (`/proc/self/maps`).
fn libtorch_dir() -> Option<PathBuf> {
    let maps = std::fs::read_to_string("/proc/self/maps").ok()?;
    maps.lines()
        .filter_map(|l| l.split_whitespace().nth(5))
        .find(|p| {
            Path::new(p)
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("libtorch_cpu."))
        })
        .and_then(|p| Path::new(p).parent().map(Path::to_path_buf))
}

/// libtorch's version from the files beside its `lib/` folder: a PyPI wheel's `version.py`
/// (`__version__ = '2.13.0+cu130'`) or a libtorch archive's `build-version`.
pub fn libtorch_version_in(lib: &Path) -> Option<String> {
    let root = lib.parent()?;
    if let Ok(text) = std::fs::read_to_string(root.join("version.py")) {
        let v = text
            .lines()
            .find_map(|l| l.trim().strip_prefix("__version__"))
            .map(|r| {
                r.trim_start_matches([' ', '='])
                    .trim()
                    .trim_matches(['\'', '"'])
            });
        if let Some(v) = v.filter(|v| !v.is_empty()) {
            return Some(v.to_string());
        }
    }
    std::fs::read_to_string(root.join("build-version"))
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
}

/// The value of each of [`KERNEL_VARS`] in this process's environment.
pub fn kernel_env() -> BTreeMap<String, Option<String>> {
    KERNEL_VARS
        .iter()
        .map(|k| (k.to_string(), std::env::var(k).ok()))
        .collect()
}

/// Whether this process runs in the reproducible mode: each variable of [`REPRODUCIBLE_VARS`]
/// has its value. (They must be set before libtorch's first kernel: `bench run --reproducible`
/// starts itself again with them when they are not.)
pub fn reproducible_in_force() -> bool {
    REPRODUCIBLE_VARS
        .iter()
        .all(|(k, v)| std::env::var(k).ok().as_deref() == Some(*v))
}

/// The arithmetic of a run starting now in this process on `jobs` workers, each with one
/// libtorch thread.
pub fn arithmetic_now(jobs: usize) -> Arithmetic {
    let (cpu_model, cpu_vector_flags) = std::fs::read_to_string("/proc/cpuinfo")
        .map(|t| parse_cpuinfo(&t))
        .unwrap_or_default();
    let env = kernel_env();
    let aten_kernels = (std::env::consts::ARCH == "x86_64").then(|| {
        aten_kernels(
            &cpu_vector_flags,
            env.get("ATEN_CPU_CAPABILITY")
                .and_then(|v| v.as_deref())
                .map(str::trim),
        )
    });
    let libtorch_blas = [
        ("mkl", tch::utils::has_mkl()),
        ("mkldnn", tch::utils::has_mkldnn()),
        ("lapack", tch::utils::has_lapack()),
        ("openmp", tch::utils::has_openmp()),
        ("cuda", tch::utils::has_cuda()),
    ]
    .iter()
    .filter(|(_, has)| *has)
    .map(|(n, _)| n.to_string())
    .collect();
    Arithmetic {
        reproducible: reproducible_in_force(),
        cpu_model,
        cpu_vector_flags,
        aten_kernels,
        libtorch_version: libtorch_dir().and_then(|d| libtorch_version_in(&d)),
        libtorch_blas,
        intra_op_threads: 1,
        jobs,
        kernel_env: env,
        allocator: std::env::var("GLIBC_TUNABLES").ok(),
        sse_lanes: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpuinfo_model_and_vector_flags() {
        let text = "processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 9B14\n\
                    flags\t\t: fpu sse sse2 ssse3 fma sse4_1 sse4_2 avx f16c avx2 avx512f \
                    avx512bw avx512vl avx512dq sha_ni\n\nprocessor\t: 1\nmodel name\t: other\n";
        let (model, flags) = parse_cpuinfo(text);
        assert_eq!(model.as_deref(), Some("AMD EPYC 9B14"));
        assert_eq!(
            flags,
            [
                "avx", "avx2", "avx512bw", "avx512dq", "avx512f", "avx512vl", "f16c", "fma", "sse",
                "sse2", "sse4_1", "sse4_2", "ssse3"
            ]
        );
        // libtorch's rule: the best level, or the one asked for when the CPU has it.
        assert_eq!(aten_kernels(&flags, None), "avx512");
        assert_eq!(aten_kernels(&flags, Some("avx2")), "avx2");
        assert_eq!(aten_kernels(&flags, Some("default")), "default");
        let no512: Vec<String> = flags
            .iter()
            .filter(|f| !f.starts_with("avx512"))
            .cloned()
            .collect();
        assert_eq!(aten_kernels(&no512, None), "avx2");
        assert_eq!(aten_kernels(&no512, Some("avx512")), "avx2");
        assert_eq!(parse_cpuinfo(""), (None, vec![]));
    }

    #[test]
    fn the_kernels_by_default_are_exact_where_libtorchs_are_portable() {
        // With no kernel variable set (and no run selecting them), the project's kernels take
        // the exact products exactly where libtorch dispatches to its portable kernels: a CPU
        // without AVX2 or FMA (its rule from /proc/cpuinfo, the kernels' from cpuid).
        if std::env::consts::ARCH != "x86_64" || std::env::var_os("ATEN_CPU_CAPABILITY").is_some() {
            return;
        }
        let portable = arithmetic_now(1).aten_kernels.as_deref() == Some("default");
        assert_eq!(mecbench_kernels::selected().exact, portable);
        assert_eq!(mecbench_nn::nn::portable_kernels(), portable);
    }

    #[test]
    fn libtorch_version_from_a_wheel_or_an_archive() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let lib = tmp.path().join("lib");
        std::fs::create_dir(&lib).expect("mkdir");
        assert_eq!(libtorch_version_in(&lib), None);
        std::fs::write(tmp.path().join("build-version"), "2.5.1+cpu\n").expect("write");
        assert_eq!(libtorch_version_in(&lib).as_deref(), Some("2.5.1+cpu"));
        std::fs::write(
            tmp.path().join("version.py"),
            "from typing import Optional\n__version__ = '2.13.0+cu130'\ndebug = False\n",
        )
        .expect("write");
        assert_eq!(libtorch_version_in(&lib).as_deref(), Some("2.13.0+cu130"));
        // This process's own libtorch is found and named.
        let here = libtorch_dir().and_then(|d| libtorch_version_in(&d));
        assert!(here.is_some_and(|v| v.starts_with("2.")));
    }
}
