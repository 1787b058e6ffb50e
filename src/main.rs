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
