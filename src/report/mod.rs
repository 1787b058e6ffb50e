//! Room `report`: the reports of a results directory: the summary over seeds and its
//! exporters (one small unit per format behind [`Exporter`]: [`Json`], [`Markdown`], [`Csv`]),
//! the figures ([`plots`]), the self-contained page ([`html`]), writing them all
//! ([`write_reports`], [`report_dir`]), and comparing a summary with a baseline ([`compare`]).
//!
//! May import: [`crate::suite`], [`crate::results`].

pub mod compare;
pub mod escape;
pub mod html;
pub mod plots;

use crate::results::reference::remeasure;
use crate::results::stats::Estimate;
use crate::results::{
    one_per_cell, write_atomic, CellRecord, CellStatus, DirError, FormatVersion, MethodSummary,
    ResultsDir, ResultsError, Source, Summary,
};
use crate::suite::{cells, Suite};
use std::path::Path;

/// A metric of the summary table.
pub struct Metric {
    /// Key in `summary.json`.
    pub key: &'static str,
    /// Column header, with unit.
    pub header: &'static str,
    /// Decimals shown.
    pub decimals: usize,
    /// How to read it from a finished cell (`None` where it does not apply).
    pub get: fn(&CellRecord) -> Option<f64>,
    /// Which way it improves (what `bench compare` checks).
    pub goal: Goal,
}

/// Which way a metric improves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Goal {
    /// Lower is better (costs).
    Lower,
    /// Higher is better.
    Higher,
    /// Shown but never checked: machine-dependent or not a quality of the method.
    Unchecked,
}

impl Goal {
    /// The goal of the metric `key`, as [`METRICS`] states it; an unknown key is unchecked.
    pub fn of(key: &str) -> Goal {
        METRICS
            .iter()
            .find(|m| m.key == key)
            .map_or(Goal::Unchecked, |m| m.goal)
    }

    /// The goal as the comparison table shows it.
    pub fn label(self) -> &'static str {
        match self {
            Goal::Lower => "lower",
            Goal::Higher => "higher",
            Goal::Unchecked => "-",
        }
    }
}

/// The metrics every method reports, in table order. A column that no method has is left out.
pub const METRICS: &[Metric] = &[
    Metric {
        key: "f1_task_s",
        header: "f1 total delay (task-s)",
        decimals: 0,
        get: |r| r.objectives.as_ref().map(|o| o.f1_task_s),
        goal: Goal::Lower,
    },
    Metric {
        key: "f2_j",
        header: "f2 total energy (J)",
        decimals: 0,
        get: |r| r.objectives.as_ref().map(|o| o.f2_j),
        goal: Goal::Lower,
    },
    Metric {
        key: "mean_task_delay_s",
        header: "mean task delay (s)",
        decimals: 2,
        get: |r| r.objectives.as_ref().and_then(|o| o.mean_task_delay_s),
        goal: Goal::Lower,
    },
    Metric {
        key: "delay_episodes",
        header: "episodes with a completed task",
        decimals: 1,
        get: |r| r.objectives.as_ref().map(|o| o.delay_episodes as f64),
        goal: Goal::Higher,
    },
    Metric {
        key: "completed",
        header: "tasks completed",
        decimals: 1,
        get: |r| r.objectives.as_ref().map(|o| o.completed),
        goal: Goal::Higher,
    },
    Metric {
        key: "unfinished",
        header: "tasks unfinished",
        decimals: 1,
        get: |r| r.objectives.as_ref().map(|o| o.unfinished),
        goal: Goal::Lower,
    },
    Metric {
        key: "penalised_slots",
        header: "penalised slots",
        decimals: 1,
        get: |r| r.objectives.as_ref().map(|o| o.penalised_slots),
        goal: Goal::Lower,
    },
    Metric {
        key: "weighted_return",
        header: "weighted return",
        decimals: 2,
        get: |r| Some(r.weighted_return),
        goal: Goal::Higher,
    },
    Metric {
        key: "weighted_return_before",
        header: "before training",
        decimals: 2,
        get: |r| r.weighted_return_before,
        // The untrained policy: not a quality of the method.
        goal: Goal::Unchecked,
    },
    Metric {
        key: "steps_per_s",
        header: "env steps/s",
        decimals: 0,
        get: |r| r.weighted_return_before.map(|_| r.steps_per_s),
        // Machine-dependent.
        goal: Goal::Unchecked,
    },
    Metric {
        key: "hypervolume",
        header: "hypervolume",
        decimals: 4,
        get: |r| r.hypervolume,
        goal: Goal::Higher,
    },
    Metric {
        key: "hv_fraction",
        header: "HV fraction of the box",
        decimals: 4,
        get: |r| r.hv_fraction,
        goal: Goal::Higher,
    },
    Metric {
        key: "sparsity",
        header: "sparsity (misleading alone)",
        decimals: 4,
        get: |r| r.sparsity,
        goal: Goal::Lower,
    },
    Metric {
        key: "front_size",
        header: "front size (all members)",
        decimals: 1,
        get: |r| (!r.front.is_empty()).then_some(r.front.len() as f64),
        goal: Goal::Higher,
    },
    Metric {
        key: "cardinality",
        header: "cardinality (non-dominated)",
        decimals: 1,
        get: |r| r.cardinality.map(|c| c as f64),
        goal: Goal::Higher,
    },
    Metric {
        key: "expected_utility",
        header: "expected utility (50 weights)",
        decimals: 4,
        get: |r| r.expected_utility,
        goal: Goal::Higher,
    },
    Metric {
        key: "max_utility_loss",
        header: "max utility loss (vs seed's reference front)",
        decimals: 4,
        get: |r| r.max_utility_loss,
        goal: Goal::Lower,
    },
    Metric {
        key: "igd",
        header: "IGD (vs seed's reference front)",
        decimals: 4,
        get: |r| r.igd,
        goal: Goal::Lower,
    },
];

/// What the tables say under themselves about a metric they show, by metric key: how it is
/// measured, and where it misleads.
pub const METRIC_NOTES: &[(&str, &str)] = &[
    (
        "sparsity",
        "sparsity (PGMORL's) is misleading on its own: a front of a few close points scores \
         well on it (one point scores 0), so read it next to the hypervolume and the \
         cardinality, never alone (morl-baselines advises against comparing methods by it and \
         does not log it).",
    ),
    (
        "front_size",
        "front size counts every member of a front, dominated ones included (a greedy front \
         has one member per listed value); cardinality counts its non-dominated members.",
    ),
    (
        "expected_utility",
        "expected utility: the mean over 50 evenly spread weights w = (i/49, 1 - i/49) of the \
         front's best -(w . F) with each objective divided by the cell's feasible box (so in \
         [-1, 0], higher is better; without a box, scaled by the seed's reference front).",
    ),
    (
        "max_utility_loss",
        "max utility loss and IGD are measured against the seed's reference front, the \
         non-dominated union of every method's front of that seed in this run (scaled as \
         the expected utility; lower is better): unlike the HV fraction they are run-dependent, \
         adding or dropping a method can change them.",
    ),
    (
        "igd",
        "IGD: the mean over the reference front's points of the distance to the nearest point \
         of the method's front.",
    ),
];

/// The notes of [`METRIC_NOTES`] whose metric is among `cols`, in table order.
pub fn notes_for(cols: &[&Metric]) -> Vec<&'static str> {
    cols.iter()
        .filter_map(|m| {
            METRIC_NOTES
                .iter()
                .find(|(k, _)| *k == m.key)
                .map(|(_, n)| *n)
        })
        .collect()
}

/// The summary of `records`, methods in the order of `methods`.
pub fn summarise(suite: &str, methods: &[String], records: &[CellRecord]) -> Summary {
    let methods = methods
        .iter()
        .map(|m| {
            let mine: Vec<&CellRecord> = records.iter().filter(|r| &r.method == m).collect();
            let ok: Vec<&CellRecord> = mine
                .iter()
                .copied()
                .filter(|r| r.status == CellStatus::Ok)
                .collect();
            let mut ok = ok;
            ok.sort_by_key(|r| r.seed);
            let per_seed: std::collections::BTreeMap<String, Vec<f64>> = METRICS
                .iter()
                .filter_map(|met| {
                    let xs: Vec<f64> = ok.iter().filter_map(|r| (met.get)(r)).collect();
                    (!xs.is_empty()).then(|| (met.key.to_string(), xs))
                })
                .collect();
            let metrics = per_seed
                .iter()
                .filter_map(|(k, xs)| Estimate::of(xs).map(|e| (k.clone(), e)))
                .collect();
            MethodSummary {
                method: m.clone(),
                seeds_ok: ok.len(),
                seeds_failed: mine
                    .iter()
                    .filter(|r| r.status == CellStatus::Failed)
                    .count(),
                metrics,
                learned: (!ok.is_empty()).then(|| ok.iter().any(|r| r.train_iterations > 0)),
                seeds: ok.iter().map(|r| r.seed).collect(),
                per_seed,
            }
        })
        .collect();
    Summary {
        format: FormatVersion::default(),
        suite: suite.to_string(),
        methods,
    }
}

/// The metrics that at least one method of `s` has.
pub fn present(s: &Summary) -> Vec<&'static Metric> {
    METRICS
        .iter()
        .filter(|m| s.methods.iter().any(|x| x.metrics.contains_key(m.key)))
        .collect()
}

/// One output format of a summary.
pub trait Exporter {
    /// The file name it is written to in the results directory.
    fn file_name(&self) -> &'static str;
    /// The rendered summary.
    fn render(&self, summary: &Summary) -> String;
}

/// A metric's estimate as the tables show it: `mean ± half-width`, `-` when absent.
pub fn fmt_estimate(e: Option<&Estimate>, decimals: usize) -> String {
    match e {
        None => "-".into(),
        // Hypervolumes in task-s x J run to 1e9 and more: scientific notation there.
        Some(e) if e.mean.abs() >= 1e6 => match e.ci95 {
            Some(h) => format!("{:.3e} ± {:.2e}", e.mean, h),
            None => format!("{:.3e}", e.mean),
        },
        Some(e) => match e.ci95 {
            Some(h) => format!("{:.*} ± {:.*}", decimals, e.mean, decimals, h),
            None => format!("{:.*}", decimals, e.mean),
        },
    }
}

/// What a table shows for metric `met` of method `m`: [`fmt_estimate`], or `n/a` for a mean
/// task delay where no evaluation episode of any seed completed a task.
pub fn cell_text(m: &MethodSummary, met: &Metric) -> String {
    match m.metrics.get(met.key) {
        None if met.key == "mean_task_delay_s" && m.metrics.contains_key("delay_episodes") => {
            "n/a".into()
        }
        e => fmt_estimate(e, met.decimals),
    }
}

/// What a table's seeds column shows for method `m`: its finished seeds, and the failed ones
/// when there are any (`2 (1 failed)`).
pub fn seeds_text(m: &MethodSummary) -> String {
    if m.seeds_failed > 0 {
        format!("{} ({} failed)", m.seeds_ok, m.seeds_failed)
    } else {
        m.seeds_ok.to_string()
    }
}

/// The markdown table: mean ± 95% interval half-width over seeds.
pub struct Markdown;

impl Exporter for Markdown {
    fn file_name(&self) -> &'static str {
        ResultsDir::REPORT_MD
    }

    fn render(&self, s: &Summary) -> String {
        let mut out = format!(
            "# {}\n\nMean ± 95% interval half-width over seeds (Student t).\n\n| method | seeds |",
            escape::markdown(&s.suite)
        );
        let cols = present(s);
        for m in &cols {
            out.push_str(&format!(" {} |", m.header));
        }
        out.push_str("\n|---|---|");
        for _ in &cols {
            out.push_str("---|");
        }
        out.push('\n');
        for m in &s.methods {
            let seeds = seeds_text(m);
            out.push_str(&format!("| {} | {} |", escape::markdown(&m.method), seeds));
            for met in &cols {
                out.push_str(&format!(" {} |", cell_text(m, met)));
            }
            out.push('\n');
        }
        let notes = notes_for(&cols);
        if !notes.is_empty() {
            out.push('\n');
            for n in notes {
                out.push_str(&format!("- {n}\n"));
            }
        }
        out
    }
}

/// The title of the per-seed table of [`seed_table`], in `report.md` and `report.html`.
pub const SEED_TABLE_TITLE: &str = "HV fraction and cardinality by method and seed";

/// What the per-seed table says under its title.
pub const SEED_TABLE_NOTE: &str = "Each seed's finished cell: its HV fraction of the feasible \
    box and its cardinality (the non-dominated members of its front); `-` where the cell did \
    not finish or has no such value.";

/// One seed's HV fraction and cardinality of a method, each `None` where missing.
pub type SeedScores = (Option<f64>, Option<usize>);

/// The per-seed reading of the front metrics: one row per method (suite order), one pair
/// (HV fraction, cardinality) per seed of the suite.
#[derive(Clone, Debug, PartialEq)]
pub struct SeedTable {
    /// The suite's seeds, in its order.
    pub seeds: Vec<u64>,
    /// Each method's name and its scores on each seed of [`SeedTable::seeds`].
    pub rows: Vec<(String, Vec<SeedScores>)>,
}

/// The per-seed table of `records`, or none when no finished cell has an HV fraction or a
/// cardinality (a suite of single-weight learners on Pendulum).
pub fn seed_table(suite: &Suite, records: &[CellRecord]) -> Option<SeedTable> {
    let rows: Vec<(String, Vec<SeedScores>)> = suite
        .methods
        .iter()
        .map(|m| {
            let scores = suite
                .seeds
                .iter()
                .map(|&seed| {
                    records
                        .iter()
                        .find(|r| {
                            r.method == m.name && r.seed == seed && r.status == CellStatus::Ok
                        })
                        .map_or((None, None), |r| (r.hv_fraction, r.cardinality))
                })
                .collect();
            (m.name.clone(), scores)
        })
        .collect();
    let any = rows
        .iter()
        .flat_map(|(_, s)| s)
        .any(|(h, c)| h.is_some() || c.is_some());
    any.then(|| SeedTable {
        seeds: suite.seeds.clone(),
        rows,
    })
}

/// An HV fraction as the per-seed table shows it: 4 decimals, `-` when missing.
pub fn seed_hv_text(h: Option<f64>) -> String {
    h.map_or("-".into(), |h| format!("{h:.4}"))
}

/// A cardinality as the per-seed table shows it, `-` when missing.
pub fn seed_cardinality_text(c: Option<usize>) -> String {
    c.map_or("-".into(), |c| c.to_string())
}

/// The per-seed table as markdown, to follow the summary table in `report.md`: one row per
/// method, an HV fraction and a cardinality column per seed.
pub fn seed_table_markdown(t: &SeedTable) -> String {
    let mut out = format!("\n## {SEED_TABLE_TITLE}\n\n{SEED_TABLE_NOTE}\n\n| method |");
    for s in &t.seeds {
        out.push_str(&format!(" seed {s} HV fraction | seed {s} cardinality |"));
    }
    out.push_str("\n|---|");
    for _ in &t.seeds {
        out.push_str("---:|---:|");
    }
    out.push('\n');
    for (name, scores) in &t.rows {
        out.push_str(&format!("| {} |", escape::markdown(name)));
        for (h, c) in scores {
            out.push_str(&format!(
                " {} | {} |",
                seed_hv_text(*h),
                seed_cardinality_text(*c)
            ));
        }
        out.push('\n');
    }
    out
}

/// The summary as CSV: one row per method, mean and half-width columns per metric (empty where
/// a method lacks the metric). The method's name is one field as [`escape::csv_field`] writes
/// it (RFC 4180 quoting; a leading `'` on a name a spreadsheet would run as a formula).
pub struct Csv;

impl Exporter for Csv {
    fn file_name(&self) -> &'static str {
        ResultsDir::SUMMARY_CSV
    }

    fn render(&self, s: &Summary) -> String {
        let cols = present(s);
        let mut out = String::from("method,seeds_ok,seeds_failed");
        for m in &cols {
            out.push_str(&format!(",{k}_mean,{k}_ci95", k = m.key));
        }
        out.push('\n');
        for m in &s.methods {
            let name = escape::csv_field(&m.method);
            out.push_str(&format!("{name},{},{}", m.seeds_ok, m.seeds_failed));
            for met in &cols {
                match m.metrics.get(met.key) {
                    Some(e) => out.push_str(&format!(
                        ",{},{}",
                        e.mean,
                        e.ci95.map_or(String::new(), |h| h.to_string())
                    )),
                    None => out.push_str(",,"),
                }
            }
            out.push('\n');
        }
        out
    }
}

/// `summary.json`: the summary as pretty JSON, with its format version.
pub struct Json;

impl Exporter for Json {
    fn file_name(&self) -> &'static str {
        ResultsDir::SUMMARY_JSON
    }

    fn render(&self, s: &Summary) -> String {
        serde_json::to_string_pretty(s).unwrap_or_default() + "\n"
    }
}

/// Every exporter, in the order [`write_reports`] writes their files.
pub const EXPORTERS: [&(dyn Exporter + Sync); 3] = [&Json, &Markdown, &Csv];

/// Writes the reports of `records`: `summary.json`, `summary.csv`, `report.md` (the summary
/// table, then the per-seed table of [`seed_table`]), the SVG
/// figures under `figures/` and the self-contained `report.html`; returns the summary.
///
/// The tables are written first: a figure that cannot be drawn is an error after them, and the
/// records themselves are already on disk.
pub fn write_reports(
    dir: &Path,
    suite: &Suite,
    records: &[CellRecord],
) -> Result<Summary, ResultsError> {
    let names: Vec<String> = suite.methods.iter().map(|m| m.name.clone()).collect();
    let summary = summarise(&suite.name, &names, records);
    let rd = ResultsDir::new(dir);
    let seeds = seed_table(suite, records);
    for ex in EXPORTERS {
        let mut text = ex.render(&summary);
        if ex.file_name() == ResultsDir::REPORT_MD {
            if let Some(t) = &seeds {
                text.push_str(&seed_table_markdown(t));
            }
        }
        write_atomic(&rd.file(ex.file_name()), text.as_bytes())?;
    }
    let figures = plots::figures(suite, records).map_err(|e| ResultsError {
        path: rd.figures(),
        source: std::io::Error::other(e.to_string()),
    })?;
    let fig_dir = rd.figures();
    std::fs::create_dir_all(&fig_dir).map_err(|source| ResultsError {
        path: fig_dir.clone(),
        source,
    })?;
    // Figures of an earlier report that this one no longer has would be stale: remove them
    // (only files named as this report's figures; anything else in the folder stays).
    if let Ok(rd) = std::fs::read_dir(&fig_dir) {
        for e in rd.flatten() {
            let p = e.path();
            let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            let ours = p.extension().is_some_and(|x| x == "svg")
                && plots::FIGURE_NAMES.contains(&stem)
                && !figures.iter().any(|f| f.name == stem);
            if ours {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
    for f in &figures {
        write_atomic(&rd.figure(f.name), f.svg.as_bytes())?;
    }
    // Provenance as the directory records it (the suite in memory may lack it, or on
    // --resume be a later one).
    let provenance = rd.provenance().or_else(|| suite.provenance.clone());
    let html = html::render(suite, provenance.as_ref(), &summary, records, &figures);
    write_atomic(&rd.report_html(), html.as_bytes())?;
    Ok(summary)
}

/// What `bench report DIR` did.
#[derive(Debug)]
pub struct ReportOutcome {
    /// The suite's name.
    pub suite: String,
    /// Cells of the suite.
    pub cells: usize,
    /// The records reported (one per cell that has one).
    pub records: usize,
    /// The figures written.
    pub figures: Vec<String>,
    /// Warnings (unreadable records, records of no cell of the suite).
    pub warnings: Vec<String>,
}

/// Writes the reports of the results directory `dir` again from its `suite.resolved.yaml` and
/// `runs.jsonl`: the tables, the figures and `report.html`. A directory of a run stopped half
/// way reports its finished cells. `runs.jsonl` is read, never rewritten.
pub fn report_dir(dir: &Path) -> Result<ReportOutcome, DirError> {
    let mut warnings = Vec::new();
    let rd = ResultsDir::new(dir);
    let input = rd.read_all(&mut warnings)?;
    let suite = input.loaded.suite.clone();
    let all = cells(&suite);
    let runs = rd.runs();
    let sources = [Source {
        runs: &runs,
        records: &input.records,
    }];
    let mut records: Vec<CellRecord> =
        one_per_cell(&all, &suite.name, &sources, true, &mut warnings)
            .into_iter()
            .flatten()
            .map(|(r, _)| r)
            .collect();
    remeasure(&suite, &mut records);
    write_reports(dir, &suite, &records)?;
    let mut figures: Vec<String> = std::fs::read_dir(rd.figures())
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| {
                    e.file_name()
                        .to_str()
                        .map(|n| format!("{}/{n}", ResultsDir::FIGURES))
                })
                .filter(|n| n.ends_with(".svg"))
                .collect()
        })
        .unwrap_or_default();
    figures.sort();
    Ok(ReportOutcome {
        suite: suite.name.clone(),
        cells: all.len(),
        records: records.len(),
        figures,
        warnings,
    })
}

/// The suite of a test's YAML text, the plugins linked.
#[cfg(test)]
pub(crate) fn test_suite(yaml: &str) -> Suite {
    crate::plugins::linked();
    crate::suite::parse(yaml, Path::new("t.yaml"))
        .expect("a test suite parses")
        .suite
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::Objectives;

    fn rec(method: &str, seed: u64, f1: f64, ok: bool) -> CellRecord {
        CellRecord {
            method: method.into(),
            seed,
            status: if ok {
                CellStatus::Ok
            } else {
                CellStatus::Failed
            },
            error: (!ok).then(|| "boom".into()),
            config_hash: String::new(),
            learner: serde_json::Value::Null,
            scheduler: serde_json::Value::Null,
            weight: vec![0.5, 0.5],
            returns: vec![],
            weighted_return: 0.0,
            returns_before: None,
            weighted_return_before: None,
            train_iterations: 0,
            train_curve: vec![],
            objectives: ok.then(|| Objectives {
                f1_task_s: f1,
                ..Objectives::default()
            }),
            episodes: vec![],
            trajectory: vec![],
            ..CellRecord::default()
        }
    }

    #[test]
    fn the_per_seed_table_reads_each_seeds_cell_and_marks_what_is_missing() {
        let suite = test_suite(
            "name: t\nseeds: [1, 2]\nenv: {gds: 3, slots: 10}\nmethods:\n  - {name: \"-a\", learner: {kind: greedy}}\n  - {name: b, learner: {kind: greedy}}\n",
        );
        let mut a1 = rec("-a", 1, 10.0, true);
        a1.hv_fraction = Some(0.123_456);
        a1.cardinality = Some(3);
        // Seed 2 of `-a` failed; `b` has no record at all.
        let recs = [a1, rec("-a", 2, 0.0, false)];
        let t = seed_table(&suite, &recs).expect("a table");
        assert_eq!(t.seeds, [1, 2]);
        assert_eq!(
            t.rows,
            [
                (
                    "-a".to_string(),
                    vec![(Some(0.123_456), Some(3)), (None, None)]
                ),
                ("b".to_string(), vec![(None, None), (None, None)]),
            ]
        );
        let md = seed_table_markdown(&t);
        assert!(
            md.contains(
                "| method | seed 1 HV fraction | seed 1 cardinality | seed 2 HV fraction | seed 2 \
                 cardinality |\n|---|---:|---:|---:|---:|\n| -a | 0.1235 | 3 | - | - |\n| b | - | - \
                 | - | - |\n"
            ),
            "{md}"
        );
        // Nothing to show: no table.
        assert_eq!(seed_table(&suite, &[rec("b", 1, 1.0, true)]), None);
    }

    #[test]
    fn summary_counts_and_means() {
        let recs = [
            rec("a", 1, 10.0, true),
            rec("a", 2, 20.0, true),
            rec("a", 3, 0.0, false),
        ];
        let s = summarise("t", &["a".into()], &recs);
        let m = &s.methods[0];
        assert_eq!((m.seeds_ok, m.seeds_failed), (2, 1));
        let e = m.metrics["f1_task_s"];
        assert_eq!(e.mean, 15.0);
        // s = sqrt(50), half-width t_{.975,1} * sqrt(50 / 2) = 12.706 * 5.
        assert!((e.ci95.expect("two") - 12.706 * 5.0).abs() < 1e-9);
        let md = Markdown.render(&s);
        assert!(md.contains("| a | 2 (1 failed) | 15 ± 64 |"), "{md}");
        // Every row has as many cells as the header (a column no method has is dropped from
        // both).
        let cells = |l: &str| l.matches('|').count();
        let lines: Vec<&str> = md.lines().filter(|l| l.starts_with('|')).collect();
        assert!(lines.len() >= 3);
        assert!(lines.iter().all(|l| cells(l) == cells(lines[0])), "{md}");
        let csv = Csv.render(&s);
        assert!(
            csv.lines()
                .nth(1)
                .expect("row")
                .starts_with("a,2,1,15,63.53"),
            "{csv}"
        );
        // No front metric, no note under the table.
        assert!(!md.contains("misleading"), "{md}");
    }

    #[test]
    fn the_field_metrics_reach_every_table_with_their_notes() {
        let mut a = rec("a", 1, 10.0, true);
        a.sparsity = Some(0.5);
        a.cardinality = Some(2);
        a.expected_utility = Some(-0.25);
        a.max_utility_loss = Some(0.125);
        a.igd = Some(0.0625);
        let mut b = a.clone();
        b.seed = 2;
        b.cardinality = Some(4);
        let s = summarise("t", &["a".into()], &[a, b]);
        let m = &s.methods[0];
        // Cardinality 2 and 4: mean 3.
        assert_eq!(m.metrics["cardinality"].mean, 3.0);
        assert_eq!(m.metrics["expected_utility"].mean, -0.25);
        assert_eq!(m.metrics["max_utility_loss"].mean, 0.125);
        assert_eq!(m.metrics["igd"].mean, 0.0625);
        let md = Markdown.render(&s);
        for h in [
            "sparsity (misleading alone)",
            "cardinality (non-dominated)",
            "expected utility (50 weights)",
            "max utility loss (vs seed's reference front)",
            "IGD (vs seed's reference front)",
        ] {
            assert!(md.contains(h), "{h}: {md}");
        }
        // s of (2, 4) = sqrt(2): half-width 12.706 sqrt(2) / sqrt(2) = 12.706 -> "12.7".
        assert!(md.contains(" 3.0 ± 12.7 |"), "{md}");
        assert!(
            md.contains(" -0.2500 ± 0.0000 | 0.1250 ± 0.0000 | 0.0625 ± 0.0000 |"),
            "{md}"
        );
        assert!(
            md.contains("- sparsity (PGMORL's) is misleading on its own"),
            "{md}"
        );
        assert!(md.contains("run-dependent"), "{md}");
        let csv = Csv.render(&s);
        let header = csv.lines().next().expect("header");
        assert!(
            header.ends_with(
                "sparsity_mean,sparsity_ci95,cardinality_mean,cardinality_ci95,\
                 expected_utility_mean,expected_utility_ci95,max_utility_loss_mean,\
                 max_utility_loss_ci95,igd_mean,igd_ci95"
            ),
            "{header}"
        );
        let json = Json.render(&s);
        let back: Summary = serde_json::from_str(&json).expect("summary reads");
        assert_eq!(back, s);
    }
}
