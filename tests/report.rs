//! The report of a results directory: the SVG figures and `report.html`, written by `bench run`
//! and again, identically, by `bench report DIR`; and report.html opened in headless Chromium,
//! where every figure must render data inside each of its plot panels, with no label
//! overlapping another or sticking out of its figure; and the reports of every suite in
//! benchmarks/, on records shaped like their runs, laid out the same way.
//!
//! The browser checks need Debian's `chromium` (scripts/setup-browser.sh installs it). Without
//! one they are skipped with a message, unless `MECBENCH_BROWSER_TEST=required` (set by
//! scripts/test.sh, so CI always runs them), where a missing browser fails the test.

mod common;

use common::{bench, run_suite, s};

use mecbench::results::CellRecord;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A tiny suite with every kind of figure: a framework learner (fronts, convergence), a
/// single-weight learner (training curve), two greedy methods (points, bars, trajectories).
const TINY: &str = "name: tiny-report
seeds: [1, 2]
env: {gds: 3, area_m: [300, 300], slots: 20}
framework: {eval_episodes: 1, tasks: 3, warmup_iters: 1, generations: 2, iters_per_generation: 1,
            buffer_bins: 2, buffer_size: 1, clusters: 2, iterations: 3}
methods:
  - {name: EMO-TDL, learner: {kind: tdl, steps_per_iter: 64, epochs: 2, minibatch_size: 32, hidden: [8]}, scheduler: {kind: sa}}
  - {name: TDL-w55, weight: [0.5, 0.5], learner: {kind: tdl, steps_per_iter: 64, epochs: 2, minibatch_size: 32, hidden: [8]}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour}}}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 100}}}
";

const FIGURES: [&str; 5] = mecbench::report::plots::FIGURE_NAMES;

fn run(dir: &Path) -> mecbench::run::RunOutcome {
    run_suite(TINY, dir, 2)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The value of attribute `name` in the opening tag `tag`.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')?;
    Some(&tag[i..i + j])
}

/// The opening `<figure ...>` tag of figure `name` in `html`.
fn figure_tag<'a>(html: &'a str, name: &str) -> Option<&'a str> {
    let i = html.find(&format!("<figure id=\"fig-{name}\""))?;
    let j = html[i..].find('>')?;
    Some(&html[i..=i + j])
}

fn numbers(s: &str) -> Vec<usize> {
    s.split_whitespace()
        .map(|x| x.parse().expect("a count"))
        .collect()
}

fn chromium() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("MECBENCH_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// The browser, or `None` with a message that `what` was skipped; a missing browser fails the
/// test where `MECBENCH_BROWSER_TEST=required` (scripts/test.sh, CI).
fn browser_or_skip(what: &str) -> Option<PathBuf> {
    let found = chromium();
    if found.is_none() {
        let required = std::env::var("MECBENCH_BROWSER_TEST").is_ok_and(|v| v == "required");
        assert!(
            !required,
            "MECBENCH_BROWSER_TEST=required but no chromium on PATH: install Debian's \
             chromium (scripts/setup-browser.sh does) or set MECBENCH_CHROMIUM"
        );
        eprintln!("skipped {what}: no chromium on PATH (scripts/setup-browser.sh installs it)");
    }
    found
}

/// The DOM of `html` after its scripts ran, from headless Chromium.
fn rendered_dom(browser: &Path, html: &Path) -> String {
    let profile = tempfile::tempdir().expect("profile dir");
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1400,1000",
            "--dump-dom",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!(
            "file://{}",
            html.canonicalize().expect("absolute").display()
        ))
        .output()
        .expect("chromium starts");
    assert!(
        out.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 DOM")
}

/// Asserts `a == b`, naming the first line where they differ (the files are large).
fn same(a: &str, b: &str, what: &str) {
    if a != b {
        let (i, (x, y)) = a
            .lines()
            .zip(b.lines())
            .enumerate()
            .find(|(_, (x, y))| x != y)
            .unwrap_or((0, ("(length)", "(length)")));
        panic!("{what} differs at line {}:\n  {x}\n  {y}", i + 1);
    }
}

fn total_front_points(records: &[CellRecord]) -> usize {
    records.iter().map(|r| r.front.len()).sum()
}

#[test]
fn run_writes_every_figure_and_a_self_contained_page_that_renders() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("run");
    let outcome = run(&dir);
    assert_eq!(outcome.failed, 0);

    // Every figure is written, with axis descriptions in units and a legend naming the
    // methods it shows.
    let svg = |name: &str| read(&dir.join("figures").join(format!("{name}.svg")));
    // plotters writes a label on its own line inside <text>.
    let has_text = |doc: &str, text: &str| doc.contains(&format!(">\n{text}\n</text>"));
    let fronts = svg("fronts");
    for m in ["EMO-TDL", "greedy-tour", "greedy-circle"] {
        assert!(has_text(&fronts, m), "fronts legend lacks {m}");
    }
    assert!(has_text(&fronts, "f1: total task delay (task·s)"));
    assert!(has_text(&fronts, "f2: total UAV energy (kJ)"));
    // Small multiples: one panel per seed, each titled with its seed and its own axes.
    for seed in [1, 2] {
        assert!(
            has_text(&fronts, &format!("seed {seed}")),
            "panel of seed {seed}"
        );
    }
    assert_eq!(
        fronts
            .matches(">\nf1: total task delay (task·s)\n</text>")
            .count(),
        2,
        "one x axis per seed's panel"
    );
    let conv = svg("convergence");
    assert!(has_text(&conv, "EMO-TDL"));
    assert!(
        !has_text(&conv, "greedy-tour"),
        "greedy methods have no generations"
    );
    assert!(has_text(&conv, "hypervolume (task·s·J)"));
    assert!(has_text(&conv, "generation (0 = warm-up)"));
    let training = svg("training");
    assert!(has_text(&training, "TDL-w55"));
    assert!(has_text(&training, "training iteration"));
    let bars = svg("bars");
    for m in ["EMO-TDL", "TDL-w55", "greedy-tour", "greedy-circle"] {
        assert!(has_text(&bars, m), "bars lack {m}");
    }
    assert!(has_text(&bars, "f2: total UAV energy (kJ)"));
    assert!(has_text(&bars, "mean delay of a completed task (s)"));
    let traj = svg("trajectories");
    assert!(has_text(&traj, "x (m)") && has_text(&traj, "y (m)"));
    // Coverage radius H tan(theta_max) = 100 m (env-model.md).
    assert!(has_text(&traj, "coverage disc, r = 100 m"));

    // The page embeds every figure and fetches nothing.
    let html = read(&dir.join("report.html"));
    for name in FIGURES {
        let tag = figure_tag(&html, name).unwrap_or_else(|| panic!("no figure {name}"));
        assert!(attr(tag, "data-panels").is_some());
    }
    assert_eq!(html.matches("<svg ").count(), FIGURES.len());
    for bad in ["src=\"http", "href=\"http", "<link", "src=\"//", "@import"] {
        assert!(!html.contains(bad), "report.html references {bad}");
    }
    assert!(html.contains("<td>EMO-TDL</td>"), "summary table");
    let fronts_tag = figure_tag(&html, "fronts").expect("fronts");
    assert_eq!(
        attr(fronts_tag, "data-panels")
            .expect("panels")
            .split(';')
            .count(),
        2,
        "one fronts panel per seed: {fronts_tag}"
    );

    // The per-seed table, in report.md and report.html: EMO-TDL's cells as their records have
    // them (HV fraction to 4 decimals, the non-dominated count).
    let md = read(&dir.join("report.md"));
    let title = "HV fraction and cardinality by method and seed";
    assert!(md.contains(&format!("\n## {title}\n")), "{md}");
    assert!(
        html.contains(&format!("<h2>{title}</h2>")),
        "per-seed table"
    );
    let emo: Vec<&CellRecord> = outcome
        .records
        .iter()
        .filter(|r| r.method == "EMO-TDL")
        .collect();
    let cell = |seed: u64| {
        let r = emo.iter().find(|r| r.seed == seed).expect("EMO-TDL record");
        (
            format!("{:.4}", r.hv_fraction.expect("HV fraction")),
            r.cardinality.expect("cardinality").to_string(),
        )
    };
    let ((h1, c1), (h2, c2)) = (cell(1), cell(2));
    assert!(
        md.contains(&format!("\n| EMO-TDL | {h1} | {c1} | {h2} | {c2} |\n")),
        "{md}"
    );
    assert!(
        html.contains(&format!(
            "<tr><td>EMO-TDL</td><td>{h1}</td><td>{c1}</td><td>{h2}</td><td>{c2}</td></tr>"
        )),
        "per-seed row of EMO-TDL"
    );
    assert!(
        md.contains("seed 1 HV fraction | seed 1 cardinality"),
        "{md}"
    );

    // `bench report DIR` writes the same report again from runs.jsonl.
    let first_html = html.clone();
    let first_svgs: Vec<String> = FIGURES.iter().map(|n| svg(n)).collect();
    std::fs::remove_dir_all(dir.join("figures")).expect("rm figures");
    std::fs::remove_file(dir.join("report.html")).expect("rm report");
    let out = bench(&["report", s(&dir)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("reported 8 of 8 cells"), "{stdout}");
    same(&read(&dir.join("report.html")), &first_html, "report.html");
    for (n, before) in FIGURES.iter().zip(&first_svgs) {
        same(&svg(n), before, n);
    }

    // A run stopped half way (here: the first 3 of 8 records kept) reports what finished.
    let partial = tmp.path().join("partial");
    std::fs::create_dir_all(&partial).expect("partial dir");
    std::fs::copy(
        dir.join("suite.resolved.yaml"),
        partial.join("suite.resolved.yaml"),
    )
    .expect("copy suite");
    let runs = read(&dir.join("runs.jsonl"));
    let first3: String = runs.lines().take(3).map(|l| format!("{l}\n")).collect();
    std::fs::write(partial.join("runs.jsonl"), first3).expect("write runs");
    let out = bench(&["report", s(&partial)]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("reported 3 of 8 cells"));
    let partial_html = read(&partial.join("report.html"));
    assert!(
        partial_html.contains("3 cells finished, 0 failed"),
        "meta line"
    );
    assert_eq!(partial_html.matches("<td>ok</td>").count(), 3);
    // The first three cells are EMO-TDL's two seeds and TDL-w55's first: no greedy points.
    assert!(!partial_html.contains(">\ngreedy-tour\n</text>"));

    // In a browser: every panel of every figure shows data; no label overlaps another or
    // leaves its figure.
    let Some(browser) = browser_or_skip("the browser check") else {
        return;
    };
    let dom = rendered_dom(&browser, &dir.join("report.html"));
    assert!(
        dom.contains("data-checked=\"yes\""),
        "the page's script did not run"
    );
    for name in FIGURES {
        let tag = figure_tag(&dom, name).unwrap_or_else(|| panic!("no figure {name}"));
        let panels = attr(tag, "data-panels").expect("panels").split(';').count();
        let marks = numbers(attr(tag, "data-marks").expect("marks"));
        assert_eq!(marks.len(), panels, "{name}: {tag}");
        assert!(
            marks.iter().all(|&m| m > 0),
            "{name} has an empty panel: {tag}"
        );
        assert_eq!(attr(tag, "data-overlaps"), Some("0"), "{name}: {tag}");
        assert_eq!(attr(tag, "data-outside"), Some("0"), "{name}: {tag}");
        assert!(numbers(attr(tag, "data-labels").expect("labels"))[0] > 10);
        match name {
            // Every EP member and every greedy point is a mark.
            // One panel per seed (seeds 1 and 2), each with every point of its seed's fronts.
            "fronts" => {
                assert_eq!(marks.len(), 2, "{tag}");
                for (seed, m) in [1u64, 2].iter().zip(&marks) {
                    let seed_points = outcome
                        .records
                        .iter()
                        .filter(|r| r.seed == *seed)
                        .map(|r| r.front.len())
                        .sum::<usize>();
                    assert!(*m >= seed_points, "seed {seed}: {tag}");
                }
                assert!(
                    marks.iter().sum::<usize>() >= total_front_points(&outcome.records),
                    "{tag}"
                );
            }
            // Two panels (hypervolume, weighted return) and one panel (UAV-MEC).
            "convergence" => assert_eq!(marks.len(), 2),
            "training" => assert_eq!(marks.len(), 1),
            // One bar per method in each of the two panels.
            "bars" => assert_eq!(marks, vec![4, 4], "{tag}"),
            // One panel per method; the GDs and discs are context, not marks: the path and
            // its start dot are.
            "trajectories" => {
                assert_eq!(marks.len(), 4);
                assert!(marks.iter().all(|&m| m >= 2), "{tag}");
            }
            _ => unreachable!(),
        }
    }
}

#[test]
fn report_of_a_directory_that_is_not_results_is_a_clear_error() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = bench(&["report", s(tmp.path())]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not a results directory: it has no suite.resolved.yaml"),
        "{err}"
    );
}

/// Records shaped like a real run of `suite` (its methods, seeds, generations, iterations and
/// environments), with objective values in the ranges the quick suite gives: what the layout of
/// its report depends on, without running it.
fn records_shaped_like(suite: &mecbench::suite::Suite) -> Vec<CellRecord> {
    use mecbench::results::{CellStatus, FrontMember, GenerationRecord, Objectives};
    use mecbench::sdk::env::EnvKind;
    let fw = &suite.framework;
    mecbench::suite::cells(suite)
        .iter()
        .map(|c| {
            let kind = serde_json::to_value(&*c.method.learner)
                .ok()
                .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(String::from))
                .unwrap_or_default();
            let uav = c.env.kind == EnvKind::UavMec;
            let (i, s) = (c.index as f64, c.seed as f64);
            let (f1, f2) = if uav {
                (1.6e5 + 4e3 * i + 2e3 * s, 3.8e4 + 900.0 * i + 300.0 * s)
            } else {
                (150.0 + 20.0 * i + 5.0 * s, 40.0 + 3.0 * i)
            };
            let member = |k: usize| FrontMember {
                objectives: vec![f1 + 0.06 * f1 * k as f64, f2 - 0.02 * f2 * k as f64],
                returns: vec![],
                weight: vec![0.5, 0.5],
                generation: k,
                policy: None,
                label: None,
            };
            let mut r = CellRecord {
                method: c.method.name.clone(),
                seed: c.seed,
                status: CellStatus::Ok,
                config_hash: c.hash.clone(),
                ..CellRecord::default()
            };
            if uav {
                r.objectives = Some(Objectives {
                    f1_task_s: f1,
                    f2_j: f2,
                    mean_task_delay_s: Some(5.0 + 3.0 * i + s),
                    ..Objectives::default()
                });
                let [w, h] = c.env.area_m;
                r.trajectory = (0..=c.env.slots)
                    .map(|t| {
                        let a = t as f64 / c.env.slots as f64 * std::f64::consts::TAU;
                        [w * (0.5 + 0.3 * a.cos()), h * (0.5 + 0.3 * a.sin())]
                    })
                    .collect();
            }
            if kind == "greedy" {
                r.front = vec![member(0)];
            } else if c.method.weight.is_some() {
                r.train_curve = (0..c.iterations)
                    .map(|t| Some(-1000.0 + 900.0 * (1.0 - (-(t as f64) / 20.0).exp()) + s))
                    .collect();
            } else {
                r.front = (0..5).map(member).collect();
                r.interpolated_front = vec![r.front.iter().map(|m| m.objectives.clone()).collect()];
                r.clusters = vec![0; 5];
                r.balanced = Some(2);
                r.generations = (0..=fw.generations)
                    .map(|g| GenerationRecord {
                        generation: g,
                        front: (0..5.min(g + 1)).map(|k| member(k).objectives).collect(),
                        best_weighted_cost: vec![
                            0.5 * (f1 + f2) * (1.0 - 0.01 * g as f64);
                            fw.tasks
                        ],
                        hypervolume: 0.0,
                        sparsity: 0.0,
                        population: fw.tasks,
                        env_steps: 1000 * g as u64,
                        wall_s: g as f64,
                        tasks: Vec::new(),
                    })
                    .collect();
            }
            r
        })
        .collect()
}

#[test]
fn the_reports_of_every_benchmark_suite_lay_out_without_overlapping_labels() {
    let Some(browser) = browser_or_skip("the layout check") else {
        return;
    };
    mecbench::plugins::linked();
    let bench_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("benchmarks");
    let mut suites: Vec<PathBuf> = std::fs::read_dir(&bench_dir)
        .expect("benchmarks/")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    suites.sort();
    assert!(suites.len() >= 6, "{suites:?}");
    let tmp = tempfile::tempdir().expect("tmp");
    for path in &suites {
        let loaded = mecbench::suite::load(path).expect("benchmark suite loads");
        let suite = loaded.suite;
        let mut records = records_shaped_like(&suite);
        mecbench::results::reference::share_reference(&suite, &mut records);
        let dir = tmp.path().join(&suite.name);
        std::fs::create_dir_all(&dir).expect("dir");
        mecbench::report::write_reports(&dir, &suite, &records).expect("reports");
        let dom = rendered_dom(&browser, &dir.join("report.html"));
        let mut seen = 0;
        for name in FIGURES {
            let Some(tag) = figure_tag(&dom, name) else {
                continue;
            };
            seen += 1;
            let marks = numbers(attr(tag, "data-marks").expect("marks"));
            assert!(
                !marks.is_empty() && marks.iter().all(|&m| m > 0),
                "{}: {name} has an empty panel: {tag}",
                suite.name
            );
            assert_eq!(
                attr(tag, "data-overlaps"),
                Some("0"),
                "{}: {name}",
                suite.name
            );
            assert_eq!(
                attr(tag, "data-outside"),
                Some("0"),
                "{}: {name}",
                suite.name
            );
        }
        assert!(seen >= 3, "{}: only {seen} figures", suite.name);
    }
}
