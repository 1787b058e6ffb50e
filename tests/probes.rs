//! The probes of issue 11: method names that cannot be shown are bad input, names with
//! characters special to a format are escaped in every format, a compare that checked nothing
//! fails, and the mean task delay pools completed tasks (n/a, never 0, when there are none).

mod common;

use common::{bench, run_in_tempdir, run_into, s, text, write_suite};
use mecbench::report::{summarise, Csv, Exporter, Markdown};
use mecbench::results::{CellRecord, CellStatus, Objectives};
use mecbench_sdk::env::EpisodeStats;
use serde_json::Value;
use std::path::Path;

const TINY: &str = "seeds: [1]\nenv: {gds: 3, slots: 20}\nframework: {eval_episodes: 1}\n";

/// The suite `probe` with methods of these names (YAML double-quoted scalars).
fn suite_of(names: &[&str]) -> String {
    let mut y = format!("name: probe\n{TINY}methods:\n");
    for n in names {
        y.push_str(&format!(
            "  - {{name: \"{n}\", learner: {{kind: greedy}}}}\n"
        ));
    }
    y
}

#[test]
fn a_method_name_that_cannot_be_shown_is_bad_input_with_its_position() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // YAML escapes: ESC of an ANSI colour, NUL, a line break, a right-to-left override.
    for (i, (name, code)) in [
        ("\\e[31mred", "U+001B"),
        ("nul\\0", "U+0000"),
        ("two\\nlines", "U+000A"),
        ("rtl\\u202Ex", "U+202E"),
    ]
    .into_iter()
    .enumerate()
    {
        let f = write_suite(tmp.path(), &format!("s{i}.yaml"), &suite_of(&["ok", name]));
        let out = tmp.path().join(format!("out{i}"));
        let o = run_into(&f, &out, &[]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let err = text(&o.stderr);
        // The second method is on line 7, its mapping from column 5 (`  - {name: ...`).
        let at = format!("{}:7:", f.display());
        assert!(err.contains(&at), "{err}");
        assert!(err.contains("key `methods[1].name`"), "{err}");
        assert!(err.contains(code), "{err}");
        // The message shows the name escaped, never the raw character.
        assert!(!err.contains(['\u{1b}', '\0', '\u{202E}']), "{err:?}");
        assert!(!out.join("runs.jsonl").exists());
    }
    // A grid template is checked once expanded.
    let grid = format!(
        "name: probe\n{TINY}grid:\n  name: \"{{learner}}\\t{{scheduler}}\"\n  learner: [{{kind: greedy}}]\n  scheduler: [{{kind: fcfs}}]\n"
    );
    let f = write_suite(tmp.path(), "grid.yaml", &grid);
    let o = bench(&["validate", s(&f)]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(err.contains(&format!("{}:6:", f.display())), "{err}");
    assert!(
        err.contains("key `grid.name`") && err.contains("U+0009"),
        "{err}"
    );
}

/// Splits one CSV record (RFC 4180, no line breaks inside fields).
fn csv_fields(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                fields.last_mut().expect("field").push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(String::new()),
            (c, _) => fields.last_mut().expect("field").push(c),
        }
    }
    fields
}

#[test]
fn names_special_to_a_format_are_escaped_in_every_format() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let names = [
        "a|b",
        "=cmd|1",
        "x,\\\"y\\\"<z>'&",
        "@sum",
        "back\\\\|slash",
    ];
    let f = write_suite(tmp.path(), "s.yaml", &suite_of(&names));
    let out = tmp.path().join("out");
    let o = run_into(&f, &out, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let plain = ["a|b", "=cmd|1", "x,\"y\"<z>'&", "@sum", "back\\|slash"];

    // JSON: the names exactly.
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("json"))
            .expect("parses");
    let got: Vec<&str> = summary["methods"]
        .as_array()
        .expect("methods")
        .iter()
        .map(|m| m["method"].as_str().expect("name"))
        .collect();
    assert_eq!(got, plain);

    // Markdown (report.md and the terminal): every row has the header's number of unescaped
    // `|`, and the names read back once `\` escapes are undone.
    for md in [
        std::fs::read_to_string(out.join("report.md")).expect("md"),
        text(&o.stdout),
    ] {
        // The summary table: the first block of lines that start with `|` (the per-seed
        // table follows it in report.md after a heading).
        let rows: Vec<&str> = md
            .lines()
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'))
            .collect();
        let seps = |l: &str| {
            let mut n = 0;
            let mut esc = false;
            for c in l.chars() {
                match (c, esc) {
                    (_, true) => esc = false,
                    ('\\', false) => esc = true,
                    ('|', false) => n += 1,
                    _ => {}
                }
            }
            n
        };
        assert_eq!(rows.len(), 2 + plain.len(), "{md}");
        assert!(rows.iter().all(|r| seps(r) == seps(rows[0])), "{md}");
        assert!(md.contains("| a\\|b | 1 |"), "{md}");
        assert!(md.contains("| back\\\\\\|slash | 1 |"), "{md}");
        assert!(md.contains("| x,\"y\"\\<z\\>'& | 1 |"), "{md}");
    }

    // CSV: one field per name, read back per RFC 4180; a formula is neutralised with `'`.
    let csv = std::fs::read_to_string(out.join("summary.csv")).expect("csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + plain.len(), "{csv}");
    let width = csv_fields(lines[0]).len();
    let first: Vec<String> = lines[1..]
        .iter()
        .map(|l| {
            let f = csv_fields(l);
            assert_eq!(f.len(), width, "{l}");
            f[0].clone()
        })
        .collect();
    assert_eq!(
        first,
        ["a|b", "'=cmd|1", "x,\"y\"<z>'&", "'@sum", "back\\|slash"]
    );
    assert!(
        !lines.iter().any(|l| l.starts_with(['=', '+', '-', '@'])),
        "{csv}"
    );

    // HTML: escaped text; SVG (inline and the files): escaped by the SVG backend.
    let html = std::fs::read_to_string(out.join("report.html")).expect("html");
    assert!(
        html.contains("<td>x,&quot;y&quot;&lt;z&gt;&#39;&amp;</td>"),
        "html"
    );
    assert!(!html.contains("<z>"));
    let svg = std::fs::read_to_string(out.join("figures/bars.svg")).expect("svg");
    assert!(svg.contains("x,&quot;y&quot;&lt;z&gt;&apos;&amp;"), "svg");
    assert!(!svg.contains("<z>"));
}

/// A run of the tiny suite, and a baseline file of its summary with `edit` applied.
fn run_and_baseline(dir: &Path, edit: impl FnOnce(&mut Value)) -> (std::path::PathBuf, String) {
    let f = write_suite(dir, "s.yaml", &suite_of(&["m1", "m2"]));
    let out = dir.join("out");
    let base = dir.join("base.json");
    let o = run_into(&f, &out, &["--save-baseline", s(&base)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(&base).expect("base")).expect("json");
    edit(&mut v);
    std::fs::write(&base, serde_json::to_string(&v).expect("json")).expect("write");
    (out, s(&base).to_string())
}

#[test]
fn a_baseline_without_methods_fails_the_gate() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (out, base) = run_and_baseline(tmp.path(), |v| {
        v["summary"]["methods"] = Value::Array(vec![]);
    });
    for extra in [&[][..], &["--lenient"][..]] {
        let mut args = vec!["compare", s(&out), &base];
        args.extend_from_slice(extra);
        let o = bench(&args);
        let so = text(&o.stdout);
        assert_eq!(o.status.code(), Some(1), "{so}");
        assert!(so.contains("result: FAIL (0 of 0 rows checked"), "{so}");
        assert!(
            so.contains("nothing checked: the baseline has no methods"),
            "{so}"
        );
    }
}

#[test]
fn a_baseline_none_of_whose_methods_is_in_the_run_fails_even_when_lenient() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (out, base) = run_and_baseline(tmp.path(), |v| {
        for m in v["summary"]["methods"].as_array_mut().expect("methods") {
            let n = format!("old-{}", m["method"].as_str().expect("name"));
            m["method"] = Value::String(n);
        }
    });
    let o = bench(&["compare", s(&out), &base, "--lenient"]);
    let so = text(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{so}");
    assert!(
        so.contains("nothing checked: no method of the baseline is in the run"),
        "{so}"
    );
    // One method left in common is checked, and then --lenient tolerates the other.
    let (out, base) = {
        let t2 = tmp.path().join("two");
        std::fs::create_dir_all(&t2).expect("dir");
        run_and_baseline(&t2, |v| {
            v["summary"]["methods"][1]["method"] = Value::String("old-m2".into());
        })
    };
    let o = bench(&["compare", s(&out), &base, "--lenient"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stdout));
}

fn episode(completed: u64, delay_sum_s: f64) -> EpisodeStats {
    EpisodeStats {
        generated: 10,
        completed,
        completed_delay_sum_s: delay_sum_s,
        ..EpisodeStats::default()
    }
}

#[test]
fn the_mean_delay_pools_completed_tasks_and_is_null_without_any() {
    // Episodes of 0, 4 (40 s) and 1 (10 s) completed tasks: 50 s over 5 tasks, from 2 episodes
    // (a mean over episodes, with 0 for the first, would say (0 + 10 + 10) / 3).
    let o = Objectives::mean_of(&[episode(0, 0.0), episode(4, 40.0), episode(1, 10.0)]);
    assert_eq!(o.mean_task_delay_s, Some(10.0));
    assert_eq!(o.delay_episodes, 2);
    let none = Objectives::mean_of(&[episode(0, 0.0), episode(0, 0.0)]);
    assert_eq!(none.mean_task_delay_s, None);
    assert_eq!(none.delay_episodes, 0);
    let json = serde_json::to_value(&none).expect("json");
    assert_eq!(json["mean_task_delay_s"], Value::Null);
    assert_eq!(json["delay_episodes"], 0);

    // The summary: a seed without a value is left out; a method with none shows n/a.
    let rec = |method: &str, seed: u64, o: &Objectives| CellRecord {
        method: method.into(),
        seed,
        status: CellStatus::Ok,
        objectives: Some(o.clone()),
        ..CellRecord::default()
    };
    let recs = [
        rec("some", 1, &o),
        rec("some", 2, &none),
        rec("idle", 1, &none),
    ];
    let summary = summarise("t", &["some".into(), "idle".into()], &recs);
    let some = &summary.methods[0].metrics;
    assert_eq!(some["mean_task_delay_s"].mean, 10.0);
    assert_eq!(some["mean_task_delay_s"].n, 1);
    assert_eq!(some["delay_episodes"].mean, 1.0);
    let idle = &summary.methods[1].metrics;
    assert!(!idle.contains_key("mean_task_delay_s"));
    assert_eq!(idle["delay_episodes"].mean, 0.0);
    let md = Markdown.render(&summary);
    assert!(
        md.contains("| mean task delay (s) | episodes with a completed task |"),
        "{md}"
    );
    assert!(md.contains("| idle | 1 | 0 | 0 | n/a | 0.0 |"), "{md}");
    let csv = Csv.render(&summary);
    assert!(csv.contains("mean_task_delay_s_mean,mean_task_delay_s_ci95,delay_episodes_mean"));
}

#[test]
fn a_run_records_the_pooled_delay_of_its_episodes() {
    let yaml = "name: probe\nseeds: [1, 2]\nenv: {gds: 3, slots: 30}\nframework: {eval_episodes: 4}\nmethods:\n  - {name: rw, learner: {kind: greedy, trajectory: {kind: random-walk}}}\n";
    let (_tmp, out, ran) = run_in_tempdir(yaml, &[]);
    ran.says(0, &[]);
    let runs = std::fs::read_to_string(out.join("runs.jsonl")).expect("runs");
    let mut per_seed = Vec::new();
    for line in runs.lines() {
        let r: CellRecord = serde_json::from_str(line).expect("record");
        let o = r.objectives.expect("objectives");
        let tasks: u64 = r.episodes.iter().map(|e| e.completed).sum();
        let delay: f64 = r.episodes.iter().map(|e| e.completed_delay_sum_s).sum();
        let expect = (tasks > 0).then(|| delay / tasks as f64);
        assert_eq!(o.mean_task_delay_s, expect);
        let busy = r.episodes.iter().filter(|e| e.completed > 0).count();
        assert_eq!(o.delay_episodes, busy);
        per_seed.extend(o.mean_task_delay_s);
    }
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("json"))
            .expect("parses");
    let m = &summary["methods"][0]["metrics"];
    if per_seed.is_empty() {
        assert!(m.get("mean_task_delay_s").is_none());
    } else {
        let mean = per_seed.iter().sum::<f64>() / per_seed.len() as f64;
        assert_eq!(m["mean_task_delay_s"]["mean"].as_f64(), Some(mean));
        assert_eq!(
            m["mean_task_delay_s"]["n"].as_u64(),
            Some(per_seed.len() as u64)
        );
    }
}
