//! `bench trace DIR`: re-flies one saved policy of a finished run and writes the UAV's path.
//!
//! The cell (method x seed) is rebuilt from the directory's `suite.resolved.yaml` as `bench run`
//! built it: the method's environment, its scheduler, the seed's map. The front member's agent
//! is built as the framework builds one and its saved folder loaded; the loaded policy is then
//! scored by the harness's own evaluation ([`crate::run::evaluate_policy`], compared with the
//! member's recorded objectives) and flown deterministically on evaluation episode E, whose
//! path is written as CSV (`slot,x_m,y_m`), with the map's GDs (`gd,x_m,y_m`) beside it.

use super::{check_file_path, input_or_failure, BadInput};
use crate::exit;
use crate::results::{one_per_cell, CellRecord, CellStatus, FrontMember, Objectives, ResultsDir};
use crate::results::{MapRecord, Source};
use crate::suite::{build_context, cells, Cell, Suite};
use anyhow::Context;
use mecbench_sdk::env::{EnvKind, EpisodeStats};
use mecbench_sdk::mo::UavMecMoEnv;
use mecbench_sdk::{Agent, LearnerInstance, MoEnv};
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

/// The flags of `bench trace`.
#[derive(Clone, Debug, clap::Args)]
pub struct Args {
    /// The results directory of a finished run (written by `bench run`).
    pub dir: PathBuf,
    /// The method whose policy is flown (its name in the suite).
    #[arg(long)]
    pub method: String,
    /// The cell seed.
    #[arg(long)]
    pub seed: u64,
    /// The front member by its saved policy: its `policy` path in runs.jsonl, relative to
    /// DIR (e.g. policies/EMO-PPO-SA_set/seed-1/ep-0).
    #[arg(long, value_name = "REL_PATH", conflicts_with = "member")]
    pub policy: Option<String>,
    /// The front member: its index K into the record's `front` (as stored), `delay` (the
    /// lowest f1, the default) or `energy` (the lowest f2).
    #[arg(long, value_name = "K|delay|energy")]
    pub member: Option<String>,
    /// The evaluation episode flown (0 to eval_episodes - 1).
    #[arg(long, value_name = "E", default_value_t = 0)]
    pub episode: usize,
    /// The path's CSV file (default METHOD-seed-S-member-K-ep-E.csv here); the GDs go to the
    /// same name with `.gds.csv` in place of `.csv`.
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
}

/// Which front member the flags name.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Pick {
    /// Index into `front`, as stored.
    Index(usize),
    /// The member whose saved policy is at this path, relative to the results directory.
    Policy(String),
    /// The lowest f1 (the delay end).
    Delay,
    /// The lowest f2 (the energy end).
    Energy,
}

impl Pick {
    fn of(args: &Args) -> Result<Pick, BadInput> {
        if let Some(p) = &args.policy {
            return Ok(Pick::Policy(p.clone()));
        }
        match args.member.as_deref().map(str::trim) {
            None | Some("delay") => Ok(Pick::Delay),
            Some("energy") => Ok(Pick::Energy),
            Some(k) => k.parse().map(Pick::Index).map_err(|_| {
                BadInput::msg(format!(
                    "--member {k:?}: give an index into the front (0, 1, ...), `delay` or `energy`"
                ))
            }),
        }
    }
}

/// `bench trace`: exit 0 once the path is written (the comparisons with the record are
/// printed, a mismatch is not an error), 2 for bad input, 1 when the policy cannot be loaded
/// or a file cannot be written.
pub fn cmd(args: Args) -> anyhow::Result<i32> {
    let pick = Pick::of(&args)?;
    let dir = &args.dir;
    if !dir.is_dir() {
        return Err(BadInput::msg(format!(
            "{}: no such results directory (give the folder `bench run --out` wrote)",
            dir.display()
        ))
        .into());
    }
    let rd = ResultsDir::new(dir);
    let mut warnings = Vec::new();
    let contents = rd.read_all(&mut warnings).map_err(|e| {
        let bad = e.is_bad_input();
        input_or_failure(e, bad)
    })?;
    let suite = &contents.loaded.suite;
    if let Some(code) = restart_if_needed(suite)? {
        return Ok(code);
    }
    select_arithmetic(suite)?;

    let cell = find_cell(suite, &args.method, args.seed)?;
    if cell.env.kind != EnvKind::UavMec {
        return Err(BadInput::msg(format!(
            "method `{}` runs on {:?}: trace writes the UAV's path, of a UAV-MEC environment",
            cell.method.name, cell.env.kind
        ))
        .into());
    }
    let runs = rd.runs();
    // Only this cell's records: the rule then picks among them, as `bench report` does.
    let mine: Vec<CellRecord> = contents
        .records
        .iter()
        .filter(|r| r.method == cell.method.name && r.seed == cell.seed)
        .cloned()
        .collect();
    let all = cells(suite);
    let record = one_per_cell(
        &all,
        &suite.name,
        &[Source {
            runs: &runs,
            records: &mine,
        }],
        true,
        &mut warnings,
    )
    .into_iter()
    .nth(cell.index)
    .flatten()
    .map(|(r, _)| r)
    .ok_or_else(|| {
        BadInput::msg(format!(
            "{}: no record of method `{}` seed {} (the cell has not finished)",
            runs.display(),
            args.method,
            args.seed
        ))
    })?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if record.status != CellStatus::Ok {
        return Err(BadInput::msg(format!(
            "method `{}` seed {}: the cell failed ({}): it has no policy to fly",
            args.method,
            args.seed,
            record.error.as_deref().unwrap_or("no error recorded")
        ))
        .into());
    }
    check_learned(suite, &cell)?;
    let n_eval = suite.framework.eval_episodes;
    if args.episode >= n_eval {
        return Err(BadInput::msg(format!(
            "--episode {}: the run evaluated {n_eval} episode(s) per policy (0 to {})",
            args.episode,
            n_eval.saturating_sub(1)
        ))
        .into());
    }
    let k = pick_member(&record, &pick, dir)?;
    let member = &record.front[k];
    let rel = member.policy.as_deref().ok_or_else(|| {
        BadInput::msg(format!(
            "member {k} of method `{}` seed {} has no saved policy",
            args.method, args.seed
        ))
    })?;
    let policy_dir = dir.join(rel);
    if !policy_dir.is_dir() {
        return Err(BadInput::msg(format!(
            "member {k}'s policy {}: no such folder",
            policy_dir.display()
        ))
        .into());
    }
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "{}-seed-{}-member-{k}-ep-{}.csv",
            crate::run::slug(&args.method),
            args.seed,
            args.episode
        ))
    });
    let gds_out = gds_path(&out);
    check_file_path("--out", &out)?;
    check_file_path("--out", &gds_out)?;

    // The harness's own evaluation of the loaded policy (every evaluation episode).
    let mut agent = load_agent(suite, &cell, member, &policy_dir)?;
    let (costs, _) = crate::run::evaluate_policy(suite, &cell, agent.as_mut());
    // Episode E flown again, on a freshly loaded agent, for its path.
    let mut agent = load_agent(suite, &cell, member, &policy_dir)?;
    let (stats, path) = fly(&cell, agent.as_mut(), args.episode);
    let flown = Objectives::mean_of(std::slice::from_ref(&stats));

    let map = record
        .map
        .clone()
        .or_else(|| crate::run::map_of(&cell))
        .context("the cell has no GD map (not UAV-MEC)")?;
    write_path(&out, &path)?;
    write_gds(&gds_out, &map)?;

    let e = args.episode;
    println!(
        "method `{}` seed {}: front member {k} of {} (generation {}, weight {}), policy {rel}",
        args.method,
        args.seed,
        record.front.len(),
        member.generation,
        list(&member.weight)
    );
    println!(
        "recorded objectives (mean over {n_eval} evaluation episode(s)): {}",
        f1_f2(&member.objectives)
    );
    println!(
        "harness evaluation of the loaded policy: {}; matches the record: {}",
        f1_f2(&costs),
        yes_no(costs == member.objectives)
    );
    let episode = [flown.f1_task_s, flown.f2_j];
    println!("episode {e} re-flown: {}", f1_f2(&episode));
    match record.episodes.get(e) {
        Some(r) if record.balanced == Some(k) => {
            let o = Objectives::mean_of(std::slice::from_ref(r));
            let rec = [o.f1_task_s, o.f2_j];
            println!(
                "recorded episode {e} (member {k} is the balanced one): {}; matches: {}",
                f1_f2(&rec),
                yes_no(rec == episode)
            );
            if e == 0 {
                println!(
                    "recorded trajectory: {} positions; matches the path: {}",
                    record.trajectory.len(),
                    yes_no(same_path(&record.trajectory, &path))
                );
            }
        }
        _ if n_eval == 1 => println!(
            "recorded episode 0 (one evaluation episode: the member's objectives): {}; \
             matches: {}",
            f1_f2(&member.objectives),
            yes_no(member.objectives == episode)
        ),
        _ => println!(
            "the record keeps per-episode objectives only of its balanced member ({}): no \
             recorded episode {e} of member {k} to compare",
            record
                .balanced
                .map_or_else(|| "none".to_string(), |b| b.to_string())
        ),
    }
    println!("path: {} positions in {}", path.len(), out.display());
    println!("GDs: {} positions in {}", map.gds.len(), gds_out.display());
    Ok(exit::OK)
}

/// Starts `bench` again in the arithmetic the run had (the reproducible mode's variables, the
/// allocator's settings), as `bench run` does, so that the policy acts with the same bits; the
/// exit code of the `bench` started again where it returns (not on Unix, where it replaces
/// this one), `None` when no restart is needed.
fn restart_if_needed(suite: &Suite) -> anyhow::Result<Option<i32>> {
    let recorded = suite
        .provenance
        .as_ref()
        .and_then(|p| p.arithmetic.as_ref())
        .is_some_and(|a| a.reproducible);
    let needs_mode =
        (suite.reproducible || recorded) && !crate::results::arith::reproducible_in_force();
    let vars = super::run::restart_vars(needs_mode, std::env::var_os("GLIBC_TUNABLES").is_some());
    if vars.is_empty() {
        return Ok(None);
    }
    super::run::restart_with(&vars).map(Some)
}

/// Fixes the project's kernels as the run did, and one libtorch thread, as each of the run's
/// workers had.
fn select_arithmetic(suite: &Suite) -> anyhow::Result<()> {
    let sse = suite
        .provenance
        .as_ref()
        .and_then(|p| p.arithmetic.as_ref())
        .is_some_and(|a| a.sse_lanes);
    let k = mecbench_kernels::Kernels::for_run(crate::results::arith::reproducible_in_force());
    mecbench_kernels::select(if sse { k.narrow() } else { k }).context("fixing the CPU kernels")?;
    tch::set_num_threads(1);
    Ok(())
}

/// The cell of `method` x `seed` in `suite`; bad input naming what is there when either is not.
fn find_cell(suite: &Suite, method: &str, seed: u64) -> Result<Cell, BadInput> {
    let names: Vec<&str> = suite.methods.iter().map(|m| m.name.as_str()).collect();
    if !names.contains(&method) {
        return Err(BadInput::msg(format!(
            "--method {method}: suite `{}` has no method `{method}` (its methods: {})",
            suite.name,
            names.join(", ")
        )));
    }
    cells(suite)
        .into_iter()
        .find(|c| c.method.name == method && c.seed == seed)
        .ok_or_else(|| {
            let seeds: Vec<String> = suite.seeds.iter().map(u64::to_string).collect();
            BadInput::msg(format!(
                "--seed {seed}: suite `{}` has no seed {seed} (its seeds: {})",
                suite.name,
                seeds.join(", ")
            ))
        })
}

/// Bad input unless the cell's learner is one the framework trains (an agent, no fixed
/// weight): only those leave saved policies.
fn check_learned(suite: &Suite, cell: &Cell) -> anyhow::Result<()> {
    let ctx = build_context(&cell.env, suite.device, &cell.method, cell.seed);
    match cell.method.learner.build(&ctx) {
        Ok(LearnerInstance::Agent(_)) if cell.method.weight.is_some() => {
            Err(BadInput::msg(format!(
                "method `{}` trains one policy under a fixed weight, and a run saves no policy \
                 of it: trace re-flies the framework's saved front policies; its path is its \
                 record's trajectory",
                cell.method.name
            ))
            .into())
        }
        Ok(LearnerInstance::Agent(_)) => Ok(()),
        Ok(LearnerInstance::Heuristic(_) | LearnerInstance::HeuristicFront(_)) => {
            Err(BadInput::msg(format!(
                "method `{}`: trace re-flies learned policies; a heuristic's path is its \
                 record's trajectory",
                cell.method.name
            ))
            .into())
        }
        Err(e) => Err(anyhow::Error::new(e).context(format!(
            "building the learner of method `{}`",
            cell.method.name
        ))),
    }
}

/// The index into `record.front` of the member `pick` names.
fn pick_member(record: &CellRecord, pick: &Pick, dir: &Path) -> Result<usize, BadInput> {
    let front = &record.front;
    let whose = format!("method `{}` seed {}", record.method, record.seed);
    if front.is_empty() {
        return Err(BadInput::msg(format!("{whose}: its record has no front")));
    }
    let lowest = |j: usize| {
        (0..front.len())
            .filter(|&i| front[i].objectives.len() > j)
            .min_by(|&a, &b| front[a].objectives[j].total_cmp(&front[b].objectives[j]))
            .ok_or_else(|| BadInput::msg(format!("{whose}: its front has no objective f{}", j + 1)))
    };
    match pick {
        Pick::Delay => lowest(0),
        Pick::Energy => lowest(1),
        Pick::Index(k) if *k < front.len() => Ok(*k),
        Pick::Index(k) => Err(BadInput::msg(format!(
            "--member {k}: the front of {whose} has {} member(s) (0 to {})",
            front.len(),
            front.len() - 1
        ))),
        Pick::Policy(p) => {
            let given = Path::new(p);
            let given = given.strip_prefix(dir).unwrap_or(given);
            let want = normal(given);
            front
                .iter()
                .position(|m| {
                    m.policy
                        .as_deref()
                        .is_some_and(|q| normal(Path::new(q)) == want)
                })
                .ok_or_else(|| {
                    let known: Vec<&str> =
                        front.iter().filter_map(|m| m.policy.as_deref()).collect();
                    BadInput::msg(format!(
                        "--policy {p}: no member of the front of {whose} was saved there \
                         (its policies: {})",
                        known.join(", ")
                    ))
                })
        }
    }
}

/// A relative path's named components (`./a/b/` and `a/b` alike).
fn normal(p: &Path) -> Vec<Component<'_>> {
    p.components()
        .filter(|c| !matches!(c, Component::CurDir))
        .collect()
}

/// The member's agent, built as the framework builds one (the cell's context under the
/// member's weight) and its saved folder loaded.
fn load_agent(
    suite: &Suite,
    cell: &Cell,
    member: &FrontMember,
    policy_dir: &Path,
) -> anyhow::Result<Box<dyn Agent>> {
    let mut ctx = build_context(&cell.env, suite.device, &cell.method, 0);
    ctx.weight = member.weight.clone();
    ctx.seed = cell.agent_seed(0);
    let mut agent = match cell
        .method
        .learner
        .build(&ctx)
        .with_context(|| format!("building the learner of method `{}`", cell.method.name))?
    {
        LearnerInstance::Agent(a) => a,
        LearnerInstance::Heuristic(_) | LearnerInstance::HeuristicFront(_) => {
            return Err(BadInput::msg("trace re-flies learned policies").into())
        }
    };
    agent
        .load(policy_dir)
        .with_context(|| format!("loading the policy {}", policy_dir.display()))?;
    Ok(agent)
}

/// Flies the agent's deterministic policy on the cell's evaluation episodes 0 to `episode` in
/// turn, as the harness's evaluation does (one environment on the cell's map, each episode
/// reset with its evaluation seed), recording the path of the last: its statistics and path.
fn fly(cell: &Cell, agent: &mut dyn Agent, episode: usize) -> (EpisodeStats, Vec<[f64; 2]>) {
    let mut env = UavMecMoEnv::new(&cell.env, cell.map_seed(), cell.method.scheduler.clone());
    let mut obs = vec![0f32; env.obs_dim()];
    let mut act = vec![0f32; env.act_dim()];
    let mut rew = vec![0f64; env.num_objectives()];
    for e in 0..=episode {
        env.env.set_record_path(e == episode);
        env.reset(cell.eval_seed(e), &mut obs);
        loop {
            agent.act(&obs, true, &mut act);
            if env.step(&act, &mut obs, &mut rew) {
                break;
            }
        }
    }
    let path = env.env.path().iter().map(|p| [p.x, p.y]).collect();
    (env.env.stats().clone(), path)
}

/// `FILE.csv` -> `FILE.gds.csv` (any other name: `.gds.csv` appended).
fn gds_path(out: &Path) -> PathBuf {
    let s = out.as_os_str().to_string_lossy();
    let stem = s.strip_suffix(".csv").unwrap_or(&s);
    PathBuf::from(format!("{stem}.gds.csv"))
}

fn write_path(out: &Path, path: &[[f64; 2]]) -> anyhow::Result<()> {
    let mut csv = String::from("slot,x_m,y_m\n");
    for (t, p) in path.iter().enumerate() {
        let _ = writeln!(csv, "{t},{},{}", p[0], p[1]);
    }
    std::fs::write(out, csv).with_context(|| format!("writing {}", out.display()))
}

fn write_gds(out: &Path, map: &MapRecord) -> anyhow::Result<()> {
    let mut csv = String::from("gd,x_m,y_m\n");
    for (i, p) in map.gds.iter().enumerate() {
        let _ = writeln!(csv, "{i},{},{}", p[0], p[1]);
    }
    std::fs::write(out, csv).with_context(|| format!("writing {}", out.display()))
}

/// Whether two paths hold the same positions, bit for bit.
fn same_path(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| p[0].to_bits() == q[0].to_bits() && p[1].to_bits() == q[1].to_bits())
}

/// `f1 = X, f2 = Y` with every digit (Rust's shortest round-trip form).
fn f1_f2(v: &[f64]) -> String {
    let parts: Vec<String> = v
        .iter()
        .enumerate()
        .map(|(j, x)| format!("f{} = {x}", j + 1))
        .collect();
    parts.join(", ")
}

fn list(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(f64::to_string).collect();
    format!("[{}]", parts.join(", "))
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "NO"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gds_file_sits_beside_the_path() {
        assert_eq!(gds_path(Path::new("a/p.csv")), PathBuf::from("a/p.gds.csv"));
        assert_eq!(gds_path(Path::new("p")), PathBuf::from("p.gds.csv"));
    }

    #[test]
    fn policy_paths_compare_by_component() {
        assert_eq!(normal(Path::new("./a/b/")), normal(Path::new("a/b")));
    }
}
