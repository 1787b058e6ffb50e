//! `bench plan SUITE --slurm N`: writes a Slurm job-array script that runs a suite in shards.

use super::{absolute, check_file_path, load, BadInput};
use crate::exit;
use crate::results::{utc_timestamp, write_atomic};
use crate::shard::plan::SlurmPlan;
use crate::suite;
use anyhow::Context;
use std::path::PathBuf;

/// The flags of `bench plan`.
#[derive(Clone, Debug, clap::Args)]
pub struct Args {
    /// The suite file.
    pub suite: PathBuf,
    /// The number of shards (array tasks).
    #[arg(long, value_name = "N")]
    pub slurm: usize,
    /// The results folder: shard K in DIR/shard-K, the merge in DIR/merged (default
    /// results/<suite>/<UTC timestamp>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The script to write (default <suite name>.slurm.sh in the current folder).
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
}

/// `bench plan --slurm N`: writes the job-array script; the report.
pub fn plan(args: Args) -> anyhow::Result<String> {
    let Args {
        suite: suite_path,
        slurm: shards,
        out,
        script,
    } = args;
    if shards == 0 {
        return Err(BadInput::msg("--slurm must be at least 1 (the number of shards)").into());
    }
    let s = load(&suite_path)?;
    let name = s.suite.name.clone();
    let script = script.unwrap_or_else(|| PathBuf::from(format!("{name}.slurm.sh")));
    check_file_path("--script", &script)?;
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&name).join(utc_timestamp()));
    let cells = suite::cells(&s.suite).len();
    let bench = std::env::current_exe()
        .ok()
        .and_then(|p| p.canonicalize().ok())
        .unwrap_or_else(|| PathBuf::from("bench"));
    let plan = SlurmPlan {
        suite_name: name.clone(),
        cells,
        suite_file: absolute(&suite_path),
        out: absolute(&out),
        shards,
        bench,
        script: script.clone(),
    };
    write_atomic(&script, plan.script().as_bytes()).context("writing the Slurm script")?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("making {} executable", script.display()))?;
    }
    let mut report = format!(
        "wrote {}: suite `{name}`, {cells} cells in {shards} shards (array 0-{}), results in {}\n",
        script.display(),
        shards - 1,
        plan.out.display()
    );
    if shards > cells {
        report.push_str(&format!(
            "note: {shards} shards for {cells} cells: shards {cells} to {} will be empty\n",
            shards - 1
        ));
    }
    report.push_str(&format!(
        "submit the shards and the merge after them with:\n  {}\n",
        plan.submit_command()
    ));
    Ok(report)
}

/// `bench plan`.
pub fn cmd(args: Args) -> anyhow::Result<i32> {
    print!("{}", plan(args)?);
    Ok(exit::OK)
}
