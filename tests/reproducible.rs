//! The reproducible mode: a tiny suite of the four learners (PPO, TDL, SAC, TD3 on a small
//! UAV-MEC instance) run by `bench run --reproducible` under each kernel path a CPU could make
//! libtorch and MKL take (forced here by their variables), and with the fused paths' products
//! by their portable build (a CPU without FMA3: `--sse-lanes`), gives the same records, bit for
//! bit; the mode trains by the CPU kernels (`backend: torch`, asked for, gives other bits);
//! the mode is recorded in the run's provenance; a suite's `reproducible: true` is the same
//! mode; the library refuses the mode when the process did not start in it.
//!
//! Outside the mode the records differ between some of these paths on every machine measured
//! (docs/studies/reproducible-arithmetic.md); that is not asserted here, since which paths
//! differ depends on the CPU.

mod common;

use common::{runs_without_wall_time, s, text};
use std::path::Path;
use std::process::Command;

const TINY: &str = "name: tiny-arith
seeds: [1]
env: {gds: 5, area_m: [300, 300], slots: 40}
framework: {eval_episodes: 1, iterations: 2}
methods:
  - {name: ppo, learner: {kind: ppo, steps_per_iter: 128, epochs: 2, num_minibatches: 4, num_envs: 2, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.5, 0.5]}
  - {name: tdl, learner: {kind: tdl, steps_per_iter: 128, epochs: 2, minibatch_size: 32, num_envs: 2, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.5, 0.5]}
  - {name: sac, learner: {kind: sac, learning_starts: 20, steps_per_iter: 40, batch_size: 32, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.5, 0.5]}
  - {name: td3, learner: {kind: td3, learning_starts: 20, steps_per_iter: 40, batch_size: 32, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.5, 0.5]}
";

/// The kernel and allocator variables a test run may inherit, cleared before each run's own
/// (and the two the project's kernels read before their choice became configuration, which
/// must change nothing now).
const CLEARED: [&str; 7] = [
    "ATEN_CPU_CAPABILITY",
    "MKL_CBWR",
    "MKL_ENABLE_INSTRUCTIONS",
    "MKL_DEBUG_CPU_TYPE",
    "GLIBC_TUNABLES",
    "MECBENCH_CPU_UPDATE",
    "MECBENCH_EXACT_LANES",
];

/// `bench run SUITE --out OUT --quiet --jobs 1 EXTRA...` with only the variables `vars` of
/// [`CLEARED`] set; its records sorted by method without wall times.
fn run(suite: &Path, out: &Path, vars: &[(&str, &str)], extra: &[&str]) -> Vec<serde_json::Value> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_bench"));
    cmd.args(["run", s(suite), "--out", s(out), "--quiet", "--jobs", "1"])
        .args(extra);
    for v in CLEARED {
        cmd.env_remove(v);
    }
    cmd.envs(vars.iter().copied());
    let o = cmd.output().expect("run bench");
    assert!(
        o.status.success(),
        "{vars:?}: {}{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    let mut recs = runs_without_wall_time(out);
    recs.sort_by_key(|r| r["method"].as_str().unwrap_or("").to_string());
    recs
}

/// The `arithmetic` block of `out`'s provenance.
fn arithmetic(out: &Path) -> mecbench::suite::arith::Arithmetic {
    mecbench::results::ResultsDir::new(out)
        .provenance()
        .and_then(|p| p.arithmetic)
        .expect("the run records its arithmetic")
}

#[test]
fn the_reproducible_mode_gives_the_same_bits_on_every_kernel_path() {
    let (tmp, suite) = common::suite_in_tempdir(TINY);
    type Path<'a> = (&'a [(&'a str, &'a str)], &'a [&'a str]);
    let paths: &[Path] = &[
        (&[], &[]),
        (&[("ATEN_CPU_CAPABILITY", "avx512")], &[]),
        (&[("ATEN_CPU_CAPABILITY", "avx2")], &[]),
        (&[("ATEN_CPU_CAPABILITY", "default")], &[]),
        (&[("MKL_ENABLE_INSTRUCTIONS", "SSE4_2")], &[]),
        (&[("MKL_CBWR", "AUTO")], &[]),
        (&[], &["--sse-lanes"]),
        // The variables that once switched the project's kernels change nothing now.
        (&[("MECBENCH_EXACT_LANES", "1")], &[]),
        (&[("MECBENCH_CPU_UPDATE", "libtorch")], &[]),
    ];
    let first = run(
        &suite,
        &tmp.path().join("r0"),
        paths[0].0,
        &["--reproducible"],
    );
    let methods: Vec<&str> = first.iter().filter_map(|r| r["method"].as_str()).collect();
    assert_eq!(methods, ["ppo", "sac", "td3", "tdl"]);
    for r in &first {
        assert_eq!(r["status"], "ok", "{r}");
        assert_eq!(r["train_iterations"], 2, "{r}");
    }
    let a = arithmetic(&tmp.path().join("r0"));
    assert!(a.reproducible);
    assert_eq!(
        a.kernel_env.get("MKL_CBWR").cloned().flatten().as_deref(),
        Some("COMPATIBLE")
    );
    if std::env::consts::ARCH == "x86_64" {
        assert_eq!(a.aten_kernels.as_deref(), Some("default"));
    }
    for (i, (vars, flags)) in paths.iter().enumerate().skip(1) {
        let out = tmp.path().join(format!("r{i}"));
        let mut extra = vec!["--reproducible"];
        extra.extend_from_slice(flags);
        let recs = run(&suite, &out, vars, &extra);
        for (x, y) in first.iter().zip(&recs) {
            assert_eq!(x, y, "{vars:?} {flags:?}: {} differs", x["method"]);
        }
        let a = arithmetic(&out);
        assert!(a.reproducible, "{vars:?}");
        assert_eq!(a.sse_lanes, flags.contains(&"--sse-lanes"));
    }
    // A suite's `reproducible: true` is the same mode, whatever the caller's kernel variables.
    let pinned = common::write_suite(
        tmp.path(),
        "pinned.yaml",
        &TINY.replacen("seeds:", "reproducible: true\nseeds:", 1),
    );
    let out = tmp.path().join("pinned");
    let recs = run(&pinned, &out, &[("ATEN_CPU_CAPABILITY", "avx2")], &[]);
    assert_eq!(recs, first);
    assert!(arithmetic(&out).reproducible);
    // The mode trains by the CPU kernels (`backend: auto`): libtorch's update, asked for by
    // `backend: torch`, is another arithmetic (the same losses, other roundings), so every
    // learner's records differ from the mode's, and record the backend in their `learner`.
    let torch = common::write_suite(
        tmp.path(),
        "torch.yaml",
        &TINY.replace("hidden: [64, 64]}", "hidden: [64, 64], backend: torch}"),
    );
    let out = tmp.path().join("libtorch");
    let recs = run(&torch, &out, &[], &["--reproducible"]);
    for (x, y) in first.iter().zip(&recs) {
        assert_eq!(y["learner"]["backend"], "torch", "{y}");
        assert!(x["learner"].get("backend").is_none(), "{x}");
        assert_eq!(x["status"], y["status"]);
        assert_ne!(
            x, y,
            "{}: the libtorch update gave the mode's bits",
            x["method"]
        );
    }
}

#[test]
fn outside_the_mode_the_run_records_the_kernels_and_allocator_it_had() {
    let (tmp, suite) = common::suite_in_tempdir(TINY);
    let out = tmp.path().join("native");
    let tuned = run(&suite, &out, &[("ATEN_CPU_CAPABILITY", "avx2")], &[]);
    let a = arithmetic(&out);
    assert!(!a.reproducible);
    assert_eq!(
        a.kernel_env
            .get("ATEN_CPU_CAPABILITY")
            .cloned()
            .flatten()
            .as_deref(),
        Some("avx2")
    );
    assert_eq!(a.kernel_env.get("MKL_CBWR"), Some(&None));
    assert!(a.libtorch_version.is_some_and(|v| v.starts_with("2.")));
    assert_eq!(a.intra_op_threads, 1);
    assert_eq!(a.jobs, 1);
    // bench started itself again with the allocator's settings (glibc), which change no bit:
    // the records equal those of a run with the caller's own, here glibc's defaults.
    let glibc = cfg!(all(target_os = "linux", target_env = "gnu"));
    let want = glibc.then(|| mecbench::suite::arith::ALLOCATOR_TUNABLES.to_string());
    assert_eq!(a.allocator, want);
    let own = tmp.path().join("own");
    let vars = [("ATEN_CPU_CAPABILITY", "avx2"), ("GLIBC_TUNABLES", "")];
    let recs = run(&suite, &own, &vars, &[]);
    assert_eq!(arithmetic(&own).allocator.as_deref(), Some(""));
    assert_eq!(tuned, recs, "the allocator's settings changed a record");
    // The fused paths' elementwise loops by their SSE build (natively the products stay
    // `matrixmultiply`'s): the same bits as the AVX build's.
    let sse = tmp.path().join("sse");
    let vars = [("ATEN_CPU_CAPABILITY", "avx2")];
    let recs = run(&suite, &sse, &vars, &["--sse-lanes"]);
    assert_eq!(
        tuned, recs,
        "the SSE build of the elementwise loops changed a record"
    );
}

#[test]
fn the_library_refuses_the_mode_unless_the_process_started_in_it() {
    if mecbench::results::arith::reproducible_in_force() {
        // This test process itself runs in the mode: nothing to refuse.
        return;
    }
    mecbench::plugins::linked();
    let yaml = TINY.replacen("seeds:", "reproducible: true\nseeds:", 1);
    let loaded = mecbench::suite::parse(&yaml, Path::new("suite.yaml")).expect("suite parses");
    let tmp = tempfile::tempdir().expect("tempdir");
    let opts = mecbench::run::RunOptions {
        out: Some(tmp.path().join("r")),
        jobs: Some(1),
        ..Default::default()
    };
    let e = mecbench::run::run_with(&loaded, &opts, &mecbench::run::Silent)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("ATEN_CPU_CAPABILITY=default MKL_CBWR=COMPATIBLE"),
        "{e}"
    );
    assert!(!tmp.path().join("r").exists(), "nothing written");
}
