//! `bench trace`: a saved front policy of a finished framework run, flown again on evaluation
//! episode 0, gives its recorded objectives bit for bit and a path of slots + 1 positions inside
//! the area; bad input (an unknown method, a missing directory, a heuristic method, an episode
//! the run did not evaluate) is refused with exit 2 and a message that names it.

mod common;

use common::{bench_ran, run_in_tempdir, s, Ran};
use mecbench::results::CellRecord;
use std::path::Path;

/// A tiny framework run: one seed, one evaluation episode, a warm-up and one generation.
const TINY: &str = "name: trace-tiny
seeds: [1]
env: {preset: learnable, gds: 4, slots: 20}
framework: {eval_episodes: 1, tasks: 2, warmup_iters: 1, generations: 1, iters_per_generation: 1,
            buffer_bins: 2, buffer_size: 1, clusters: 1}
methods:
  - {name: emo-ppo, learner: {kind: ppo, steps_per_iter: 64, epochs: 1, num_minibatches: 2, hidden: [8]}, scheduler: {kind: sa}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: sa}}
";

/// The record of `method` in `dir/runs.jsonl`.
fn record(dir: &Path, method: &str) -> CellRecord {
    std::fs::read_to_string(dir.join("runs.jsonl"))
        .expect("runs.jsonl")
        .lines()
        .map(|l| serde_json::from_str::<CellRecord>(l).expect("a record"))
        .find(|r| r.method == method)
        .unwrap_or_else(|| panic!("no record of {method}"))
}

/// The two numbers of stdout's line starting `prefix` (`... f1 = X, f2 = Y...`).
fn f1_f2(ran: &Ran, prefix: &str) -> [f64; 2] {
    let line = ran
        .out
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no line {prefix:?}:\n{ran}"));
    let num = |key: &str| -> f64 {
        let rest = &line[line.find(key).unwrap_or_else(|| panic!("{key} in {line}")) + key.len()..];
        let end = rest.find([',', ';']).unwrap_or(rest.len());
        rest[..end].trim().parse().expect("a number")
    };
    [num("f1 = "), num("f2 = ")]
}

/// The rows of a CSV file after its header, each split at commas.
fn rows(file: &Path, header: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(file).expect("csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{text}");
    lines
        .map(|l| l.split(',').map(|x| x.parse().expect("number")).collect())
        .collect()
}

/// `bench trace OUT --method emo-ppo --seed 1 EXTRA...`.
fn trace_ppo(out: &Path, extra: &[&str]) -> Ran {
    let mut args = vec!["trace", s(out), "--method", "emo-ppo", "--seed", "1"];
    args.extend_from_slice(extra);
    bench_ran(&args)
}

/// The lowest value of objective `k` over `rec`'s front.
fn lowest(rec: &CellRecord, k: usize) -> f64 {
    rec.front
        .iter()
        .map(|m| m.objectives[k])
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_front_member_flown_again_gives_its_recorded_objectives() {
    let (tmp, out, ran) = run_in_tempdir(TINY, &[]);
    ran.says_on_stderr(0, &[]);
    let rec = record(&out, "emo-ppo");
    assert!(!rec.front.is_empty());
    let cell = mecbench::suite::cells(
        &mecbench::suite::parse(TINY, Path::new("suite.yaml"))
            .expect("suite parses")
            .suite,
    )
    .into_iter()
    .find(|c| c.method.name == "emo-ppo")
    .expect("cell");
    let [w, h] = cell.env.area_m;
    let slots = cell.env.slots;

    let csv = tmp.path().join("m0.csv");
    let ran = trace_ppo(&out, &["--member", "0", "--episode", "0", "--out", s(&csv)]);
    assert_eq!(ran.code, Some(0), "{ran}");
    // One evaluation episode: the member's objectives are its episode 0's.
    let m0 = &rec.front[0].objectives;
    let flown = f1_f2(&ran, "episode 0 re-flown:");
    assert_eq!(flown[0].to_bits(), m0[0].to_bits(), "{ran}");
    assert_eq!(flown[1].to_bits(), m0[1].to_bits(), "{ran}");
    let recorded = f1_f2(&ran, "recorded objectives");
    assert_eq!(recorded.to_vec(), *m0, "{ran}");
    assert!(ran.out.contains("matches the record: yes"), "{ran}");
    assert!(ran.out.contains("; matches: yes"), "{ran}");
    assert!(!ran.out.contains("NO"), "{ran}");

    let path = rows(&csv, "slot,x_m,y_m");
    assert_eq!(path.len(), slots + 1);
    for (t, p) in path.iter().enumerate() {
        assert_eq!(p[0], t as f64);
        assert!(
            (0.0..=w).contains(&p[1]) && (0.0..=h).contains(&p[2]),
            "{p:?}"
        );
    }
    let gds = rows(&tmp.path().join("m0.gds.csv"), "gd,x_m,y_m");
    let map = rec.map.as_ref().expect("map");
    assert_eq!(gds.len(), map.gds.len());
    for (g, p) in gds.iter().zip(&map.gds) {
        assert_eq!([g[1], g[2]], *p);
    }

    // The balanced member's path is the record's trajectory, bit for bit.
    let b = rec.balanced.expect("balanced");
    let csv = tmp.path().join("balanced.csv");
    let ran = trace_ppo(
        &out,
        &[
            "--policy",
            rec.front[b].policy.as_deref().expect("policy"),
            "--out",
            s(&csv),
        ],
    );
    assert_eq!(ran.code, Some(0), "{ran}");
    assert!(ran.out.contains("matches the path: yes"), "{ran}");
    let path: Vec<[f64; 2]> = rows(&csv, "slot,x_m,y_m")
        .iter()
        .map(|r| [r[1], r[2]])
        .collect();
    assert_eq!(path, rec.trajectory);

    // The default is the delay end (the lowest f1), `energy` the lowest f2.
    let ran = trace_ppo(&out, &["--out", s(&tmp.path().join("d.csv"))]);
    assert_eq!(ran.code, Some(0), "{ran}");
    assert_eq!(
        f1_f2(&ran, "recorded objectives")[0],
        lowest(&rec, 0),
        "{ran}"
    );
    let ran = trace_ppo(
        &out,
        &["--member", "energy", "--out", s(&tmp.path().join("e.csv"))],
    );
    assert_eq!(ran.code, Some(0), "{ran}");
    assert_eq!(
        f1_f2(&ran, "recorded objectives")[1],
        lowest(&rec, 1),
        "{ran}"
    );

    // Bad input: each refused with exit 2, naming what is wrong.
    let o = s(&out);
    bench_ran(&["trace", o, "--method", "no-such", "--seed", "1"])
        .says_on_stderr(2, &["no-such", "emo-ppo"]);
    bench_ran(&["trace", o, "--method", "emo-ppo", "--seed", "7"]).says_on_stderr(2, &["seed 7"]);
    bench_ran(&[
        "trace",
        o,
        "--method",
        "greedy-tour",
        "--seed",
        "1",
        "--member",
        "0",
    ])
    .says_on_stderr(2, &["trace re-flies learned policies", "greedy-tour"]);
    trace_ppo(&out, &["--episode", "1"]).says_on_stderr(2, &["--episode 1"]);
    let k = rec.front.len().to_string();
    trace_ppo(&out, &["--member", &k]).says_on_stderr(2, &["--member"]);
    trace_ppo(&out, &["--policy", "policies/x"]).says_on_stderr(2, &["--policy policies/x"]);
    let missing = tmp.path().join("missing");
    bench_ran(&["trace", s(&missing), "--method", "emo-ppo", "--seed", "1"])
        .says_on_stderr(2, &["missing", "no such results directory"]);
}
