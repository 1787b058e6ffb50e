//! `bench`: the mecbench command line. It parses flags, calls the library, and maps every error
//! to a message and an exit code (see [`mecbench::exit`]).

use anyhow::Context;
use clap::{Parser, Subcommand};
use mecbench::{envinfo, exit, runner, suite};
use mecbench_sdk::registry::{default_params, plugins_of, PluginKind};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "bench", version, about = "mecbench: UAV-MEC benchmark harness")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List every registered plugin by kind, with its parameters and defaults.
    List,
    /// Parse and check a suite without running it.
    Validate {
        /// The suite file.
        suite: PathBuf,
    },
    /// Print a suite's resolved environment and derived figures.
    Env {
        /// The suite file.
        suite: PathBuf,
    },
    /// Run every method x seed of a suite.
    Run {
        /// The suite file (optional with --resume: then DIR/suite.resolved.yaml is used).
        suite: Option<PathBuf>,
        /// Results directory (default results/<suite>/<UTC timestamp>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Keep the finished cells in --out DIR and run only the rest.
        #[arg(long)]
        resume: bool,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
    },
    /// Pareto metrics of a front in a CSV file (every objective a cost): the non-dominated
    /// points, hypervolume, sparsity, cardinality and expected utility.
    Front {
        /// The CSV file: comma-separated numbers, one point per line; an optional header line,
        /// blank lines and `#` comments are skipped.
        file: PathBuf,
        /// The hypervolume's reference point, comma-separated (default: per objective the max
        /// over the file's points plus 10% of their range).
        #[arg(long = "ref", value_name = "F1,F2,...", allow_hyphen_values = true)]
        reference: Option<String>,
        /// The number of evenly spread weights for the expected utility.
        #[arg(long, value_name = "K", default_value_t = 50)]
        weights: usize,
    },
}

/// An error that is the user's input, exit code 2.
#[derive(Debug)]
struct BadInput(String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

fn load(path: &std::path::Path) -> anyhow::Result<suite::LoadedSuite> {
    suite::load(path).map_err(|e| BadInput(e.to_string()).into())
}

fn list() -> String {
    let mut out = String::new();
    for kind in PluginKind::ALL {
        out.push_str(&format!("{}:\n", kind.plural()));
        for p in plugins_of(kind) {
            out.push_str(&format!("  {:<14} {}\n", p.name, p.summary));
            let defaults = default_params(p);
            for (name, value) in &defaults {
                let doc = p
                    .params
                    .iter()
                    .find(|d| d.name == name)
                    .map_or("", |d| d.doc);
                out.push_str(&format!(
                    "      {:<28} {doc}\n",
                    format!("{name} = {value}")
                ));
            }
        }
        out.push('\n');
    }
    out
}

/// A number for people: 10 significant digits, shortest form.
fn num(x: f64) -> String {
    let rounded: f64 = format!("{x:.9e}").parse().unwrap_or(x);
    format!("{rounded}")
}

fn tuple(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| num(*x)).collect();
    format!("({})", parts.join(", "))
}

/// Parse `--ref F1,F2,...` for a front of `dims` objectives.
fn parse_reference(text: &str, dims: usize) -> Result<Vec<f64>, BadInput> {
    let mut r = Vec::new();
    for (i, field) in text.split(',').map(str::trim).enumerate() {
        let v: f64 = field
            .parse()
            .map_err(|_| BadInput(format!("--ref: value {} {field:?} is not a number", i + 1)))?;
        if !v.is_finite() {
            return Err(BadInput(format!(
                "--ref: value {} {field:?} is not finite",
                i + 1
            )));
        }
        r.push(v);
    }
    if r.len() != dims {
        return Err(BadInput(format!(
            "--ref has {} values, the front has {dims} objectives",
            r.len()
        )));
    }
    Ok(r)
}

/// `bench front`: the report on one front file.
fn front(
    file: &std::path::Path,
    reference: Option<&str>,
    weights: usize,
) -> anyhow::Result<String> {
    use mecbench::pareto;
    let bad = |e: pareto::ParetoError| BadInput(e.to_string());
    if weights == 0 {
        return Err(BadInput("--weights must be at least 1".into()).into());
    }
    let f = pareto::read_front_file(file).map_err(bad)?;
    let dims = pareto::check_points(&f.points).map_err(bad)?;
    let (r, how) = match reference {
        Some(text) => (parse_reference(text, dims)?, "given by --ref".to_string()),
        None => (
            pareto::reference_point(&[&f.points], 0.1).map_err(bad)?,
            "default: per objective the max over the file's points plus 10% of their range"
                .to_string(),
        ),
    };
    let s = pareto::summarise(&f.points, &r, weights).map_err(bad)?;
    let names: Vec<String> = match &f.header {
        Some(h) => h.clone(),
        None => (1..=dims).map(|j| format!("f{j}")).collect(),
    };
    let mut out = format!(
        "front: {}: {} points, {dims} objectives (all minimised), {} non-dominated\n\n",
        file.display(),
        f.points.len(),
        s.cardinality
    );
    out.push_str(&format!("| line | {} |\n", names.join(" | ")));
    out.push_str(&format!("|---:|{}\n", "---:|".repeat(dims)));
    for (p, &i) in s.points.iter().zip(&s.indices) {
        let cells: Vec<String> = p.iter().map(|x| format!("{x}")).collect();
        out.push_str(&format!("| {} | {} |\n", f.lines[i], cells.join(" | ")));
    }
    out.push_str(&format!("\nreference point: {} ({how})\n", tuple(&r)));
    let outside = s
        .points
        .iter()
        .filter(|p| p.iter().zip(&r).any(|(x, q)| x >= q))
        .count();
    if outside > 0 {
        out.push_str(&format!(
            "note: {outside} non-dominated point(s) do not strictly dominate the reference point and add nothing to the hypervolume\n"
        ));
    }
    out.push_str(&format!("hypervolume: {}\n", num(s.hypervolume)));
    out.push_str(&format!(
        "sparsity: {} (PGMORL, lower is denser)\n",
        num(s.sparsity)
    ));
    out.push_str(&format!("cardinality: {}\n", s.cardinality));
    out.push_str(&format!(
        "expected utility: {} (mean over {} evenly spread weights of max -(w . f), raw objectives)\n",
        num(s.expected_utility),
        s.n_weights
    ));
    Ok(out)
}

fn real_main() -> anyhow::Result<i32> {
    let cli = Cli::parse();
    match cli.command {
        Command::List => {
            print!("{}", list());
            Ok(exit::OK)
        }
        Command::Validate { suite } => {
            let s = load(&suite)?;
            let cells = runner::cells(&s.suite).len();
            println!(
                "{}: ok: suite `{}`, {} methods x {} seeds = {cells} cells",
                suite.display(),
                s.suite.name,
                s.suite.methods.len(),
                s.suite.seeds.len()
            );
            Ok(exit::OK)
        }
        Command::Env { suite } => {
            let s = load(&suite)?;
            print!("{}", envinfo::describe(&s.suite.env));
            Ok(exit::OK)
        }
        Command::Run {
            suite,
            out,
            jobs,
            resume,
            quiet,
        } => {
            let path = match (&suite, &out) {
                (Some(p), _) => p.clone(),
                (None, Some(dir)) if resume => dir.join("suite.resolved.yaml"),
                _ => {
                    return Err(BadInput(
                        "bench run needs a suite file (or --resume --out DIR)".into(),
                    )
                    .into())
                }
            };
            if jobs == Some(0) {
                return Err(BadInput("--jobs must be at least 1".into()).into());
            }
            let s = load(&path)?;
            let opts = runner::RunOptions {
                out,
                jobs,
                resume,
                progress: !quiet,
                shard: None,
            };
            let outcome = runner::run(&s, &opts).context("run failed")?;
            for w in &outcome.warnings {
                eprintln!("warning: {w}");
            }
            print!(
                "{}",
                mecbench::report::Exporter::render(&mecbench::report::Markdown, &outcome.summary)
            );
            println!(
                "\n{} cells run, {} kept from before, {} failed; results in {}",
                outcome.ran,
                outcome.kept,
                outcome.failed,
                outcome.dir.display()
            );
            for r in outcome.records.iter().filter(|r| r.error.is_some()) {
                eprintln!(
                    "cell failed: {} seed {}: {}",
                    r.method,
                    r.seed,
                    r.error.as_deref().unwrap_or("")
                );
            }
            Ok(if outcome.failed > 0 {
                exit::CELL_FAILED
            } else {
                exit::OK
            })
        }
        Command::Front {
            file,
            reference,
            weights,
        } => {
            print!("{}", front(&file, reference.as_deref(), weights)?);
            Ok(exit::OK)
        }
    }
}

fn main() {
    let code = match real_main() {
        Ok(code) => code,
        Err(e) => {
            if e.downcast_ref::<BadInput>().is_some() {
                eprintln!("error: {e}");
                exit::BAD_INPUT
            } else {
                eprintln!("error: {e:#}");
                exit::CELL_FAILED
            }
        }
    };
    std::process::exit(code);
}
