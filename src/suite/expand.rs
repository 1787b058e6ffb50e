//! Expanding a suite: its grid into named methods ([`grid_methods`]), its methods into cells
//! (method x seed, in matrix order, each with the hash of what determines its result), the
//! context a cell's learner is built with, and shards.

use super::{Device, GridSpec, MethodSpec, Suite};
use mecbench_sdk::env::EnvKind;
use mecbench_sdk::rng::{stream_rng, SimRng};
use mecbench_sdk::{derive_seed, BuildContext, EnvConfig, Learner, Scheduler};
use serde::{Deserialize, Serialize};
use serde_yaml::Value;
use std::collections::HashMap;
use std::fmt;
use thiserror::Error;

/// A `--shard` value that is not `K/N` with `0 <= K < N`.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("{0}")]
pub struct ShardError(pub String);

/// What is wrong with a grid's methods.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum GridError {
    /// The name template cannot be read, or names a parameter a plugin does not have.
    #[error("{0}")]
    Template(String),
    /// A member's name cannot be a method name.
    #[error(transparent)]
    Name(#[from] super::names::MethodNameError),
    /// Two members get the same name.
    #[error("{0}")]
    Duplicate(String),
}

/// One method x seed.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Position in the suite's matrix (methods outer, seeds inner).
    pub index: usize,
    /// The method.
    pub method: MethodSpec,
    /// The seed.
    pub seed: u64,
    /// FNV-1a hash of everything that determines the cell's result.
    pub hash: String,
    /// The environment it runs on (the method's or the suite's), resolved.
    pub env: EnvConfig,
    /// Its training iterations.
    pub iterations: usize,
}

/// Every seed of a cell comes from its cell seed through one of these named streams, so a cell
/// runs the same whatever the thread schedule, and every method of a seed sees the same map and
/// evaluation episodes.
impl Cell {
    /// The seed of the cell's map (the GD positions): the same for every method of the seed.
    pub fn map_seed(&self) -> u64 {
        derive_seed(self.seed, "map", 0)
    }

    /// The seed of evaluation episode `episode`: the same for every method of the seed.
    pub fn eval_seed(&self, episode: usize) -> u64 {
        derive_seed(self.seed, "eval", episode as u64)
    }

    /// The seeds of the first `episodes` evaluation episodes.
    pub fn eval_seeds(&self, episodes: usize) -> Vec<u64> {
        (0..episodes).map(|e| self.eval_seed(e)).collect()
    }

    /// The seed of the training environments of `stream` (0: a single policy's; the framework's
    /// `generation << 32 | task`).
    pub fn train_seed(&self, stream: u64) -> u64 {
        derive_seed(self.seed, "train", stream)
    }

    /// The seed of the framework's fresh agent of `task`.
    pub fn agent_seed(&self, task: usize) -> u64 {
        derive_seed(self.seed, "agent", task as u64)
    }

    /// The random stream a heuristic policy draws from in evaluation episode `episode`.
    pub fn policy_rng(&self, episode: usize) -> SimRng {
        stream_rng(self.seed, "policy", episode as u64)
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// The methods of a grid: every learner x scheduler (learners outer), each named by the grid's
/// template (see [`GridSpec::name`]). The error says what is wrong with the template, or which
/// two members get the same name and a placeholder that would tell them apart.
pub fn grid_methods(grid: &GridSpec) -> Result<Vec<MethodSpec>, GridError> {
    let mut methods = Vec::new();
    let mut seen: HashMap<String, (usize, usize)> = HashMap::new();
    for (i, l) in grid.learner.iter().enumerate() {
        for (j, s) in grid.scheduler.iter().enumerate() {
            let name = grid_name(&grid.name, l.as_ref(), s.as_ref(), i, j)?;
            super::names::check_method_name(&name)?;
            if let Some(&(i0, j0)) = seen.get(&name) {
                return Err(duplicate_name(grid, &name, (i0, j0), (i, j)));
            }
            seen.insert(name.clone(), (i, j));
            methods.push(MethodSpec {
                name,
                learner: l.clone(),
                scheduler: s.clone(),
                weight: grid.weight.clone(),
                env: None,
                iterations: None,
                framework: None,
            });
        }
    }
    Ok(methods)
}

/// The error for two grid members `a` and `b` (learner, scheduler indices) named alike.
fn duplicate_name(grid: &GridSpec, name: &str, a: (usize, usize), b: (usize, usize)) -> GridError {
    let hint = if a.0 != b.0 {
        difference(
            &to_value(grid.learner[a.0].as_ref()),
            &to_value(grid.learner[b.0].as_ref()),
        )
        .map(|p| format!("{{learner.{p}}}"))
    } else {
        difference(
            &to_value(grid.scheduler[a.1].as_ref()),
            &to_value(grid.scheduler[b.1].as_ref()),
        )
        .map(|p| format!("{{scheduler.{p}}}"))
    };
    let hint = hint.map_or_else(
        || "they are the same plugins: list each only once".to_string(),
        |h| format!("put a placeholder in the template that tells them apart, here `{h}`"),
    );
    GridError::Duplicate(format!(
        "grid members learner[{}] x scheduler[{}] and learner[{}] x scheduler[{}] are both named \
         `{name}` (a method name must be unique): {hint}",
        a.0, a.1, b.0, b.1
    ))
}

/// The first dotted path at which two serialised plugins differ (`trajectory.speed_mps`).
fn difference(a: &Value, b: &Value) -> Option<String> {
    match (a, b) {
        (Value::Mapping(x), Value::Mapping(y)) => {
            for (k, va) in x {
                let key = k.as_str().unwrap_or("?");
                match y.get(k) {
                    Some(vb) if vb == va => {}
                    Some(vb) => {
                        return Some(match difference(va, vb) {
                            Some(rest) if !rest.is_empty() => format!("{key}.{rest}"),
                            _ => key.to_string(),
                        })
                    }
                    None => return Some(key.to_string()),
                }
            }
            y.iter()
                .find(|(k, _)| !x.contains_key(*k))
                .map(|(k, _)| k.as_str().unwrap_or("?").to_string())
        }
        _ if a == b => None,
        _ => Some(String::new()),
    }
}

fn to_value<T: Serialize + ?Sized>(plugin: &T) -> Value {
    serde_yaml::to_value(plugin).unwrap_or(Value::Null)
}

/// What the placeholder error lists as the valid forms.
const PLACEHOLDERS: &str = "{learner}, {scheduler} (their labels), or {learner.PATH}, \
                            {scheduler.PATH} (PATH a dotted path into the plugin's parameters, \
                            defaults included, e.g. {scheduler.cooling}, \
                            {learner.trajectory.speed_mps})";

/// The name `template` gives the grid member learner `l` (`grid.learner[i]`) x scheduler `s`
/// (`grid.scheduler[j]`): see [`GridSpec::name`].
pub fn grid_name(
    template: &str,
    l: &dyn Learner,
    s: &dyn Scheduler,
    i: usize,
    j: usize,
) -> Result<String, GridError> {
    let mut out = String::new();
    let mut rest = template;
    let mut column = 1;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        column += rest[..open].chars().count();
        let after = &rest[open + 1..];
        let close = after.find('}').ok_or_else(|| {
            GridError::Template(format!(
                "the `{{` at column {column} of the template has no closing `}}`"
            ))
        })?;
        let placeholder = &after[..close];
        let (root, path) = match placeholder.split_once('.') {
            Some((r, p)) => (r, Some(p)),
            None => (placeholder, None),
        };
        let value = match (root, path) {
            ("learner", None) => Ok(l.label()),
            ("scheduler", None) => Ok(s.typetag_name().to_string()),
            ("learner", Some(p)) => parameter(
                &to_value(l),
                p,
                &format!("learner `{}` (grid.learner[{i}])", l.typetag_name()),
            ),
            ("scheduler", Some(p)) => parameter(
                &to_value(s),
                p,
                &format!("scheduler `{}` (grid.scheduler[{j}])", s.typetag_name()),
            ),
            _ => {
                return Err(GridError::Template(format!(
                    "unknown placeholder `{{{placeholder}}}` at column {column} of the template: \
                     use {PLACEHOLDERS}"
                )))
            }
        }
        .map_err(|e| {
            GridError::Template(format!(
                "`{{{placeholder}}}` at column {column} of the template: {e}"
            ))
        })?;
        out.push_str(&value);
        column += placeholder.chars().count() + 2;
        rest = &after[close + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// The value at the dotted `path` of a serialised plugin (`what` names it in errors), as text:
/// a scalar as YAML writes it, a list of scalars joined by `,`, a map with a `kind` (a nested
/// plugin) as its kind. The inner error lists the parameters where the path went wrong.
fn parameter(config: &Value, path: &str, what: &str) -> Result<String, GridError> {
    let mut v = config;
    let mut walked = String::new();
    for seg in path.split('.') {
        let here = if walked.is_empty() {
            what.to_string()
        } else {
            format!("`{walked}` of {what}")
        };
        let next = match v {
            Value::Mapping(m) => m.get(seg).ok_or_else(|| {
                let keys: Vec<&str> = m.keys().filter_map(Value::as_str).collect();
                GridError::Template(format!(
                    "{here} has no parameter `{seg}`; its parameters are {}",
                    if keys.is_empty() {
                        "none".to_string()
                    } else {
                        keys.join(", ")
                    }
                ))
            }),
            Value::Sequence(items) => seg
                .parse::<usize>()
                .ok()
                .and_then(|k| items.get(k))
                .ok_or_else(|| {
                    GridError::Template(format!(
                        "{here} is a list of {} items: `{seg}` is not an index from 0",
                        items.len()
                    ))
                }),
            _ => Err(GridError::Template(format!(
                "{here} is a single value ({}): it has no parameter `{seg}`",
                scalar(v).unwrap_or_default()
            ))),
        };
        v = next?;
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(seg);
    }
    render(v).ok_or_else(|| {
        let keys: Vec<&str> = match v {
            Value::Mapping(m) => m.keys().filter_map(Value::as_str).collect(),
            _ => Vec::new(),
        };
        GridError::Template(format!(
            "`{path}` of {what} is a map, not a value: name one of its parameters ({})",
            keys.join(", ")
        ))
    })
}

/// A scalar as text: a string as it is, a number or bool as YAML writes it, `null`.
fn scalar(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        Value::Null => Some("null".into()),
        Value::Tagged(t) => scalar(&t.value),
        Value::Sequence(_) | Value::Mapping(_) => None,
    }
}

/// A value for a method name: a scalar, a list of scalars joined by `,`, or a nested plugin's
/// kind.
fn render(v: &Value) -> Option<String> {
    match v {
        Value::Sequence(items) => items
            .iter()
            .map(scalar)
            .collect::<Option<Vec<_>>>()
            .map(|s| s.join(",")),
        Value::Mapping(m) => m.get("kind").and_then(scalar),
        other => scalar(other),
    }
}

/// The cells of a suite, in matrix order.
pub fn cells(suite: &Suite) -> Vec<Cell> {
    let mut out = Vec::new();
    for m in &suite.methods {
        let env = suite.env_for(m).resolved();
        let iterations = suite.iterations_for(m);
        for &seed in &suite.seeds {
            let key = serde_json::json!({
                "env": env, "framework": suite.framework_for(m),
                "iterations": iterations, "device": suite.device, "weight": m.weight,
                "learner": m.learner, "scheduler": m.scheduler, "seed": seed,
            });
            let hash = format!("{:016x}", fnv1a(key.to_string().as_bytes()));
            out.push(Cell {
                index: out.len(),
                method: m.clone(),
                seed,
                hash,
                env: env.clone(),
                iterations,
            });
        }
    }
    out
}

/// The context a method's learner is built with for a cell seed.
pub fn build_context(
    env: &EnvConfig,
    device: Device,
    method: &MethodSpec,
    seed: u64,
) -> BuildContext {
    let m = env.num_objectives();
    let (obs_dim, act_dim) = match env.kind {
        EnvKind::UavMec => (env.obs_dim(), env.act_dim()),
        EnvKind::Pendulum => (3, 1),
    };
    BuildContext {
        obs_dim,
        act_dim,
        num_objectives: m,
        weight: method.weight_for(m),
        seed: derive_seed(seed, "agent", 0),
        cuda: device == Device::Cuda,
    }
}

/// One shard of a suite: the cells whose matrix index modulo `n` is `k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// This shard, from 0 to `n - 1`.
    pub k: usize,
    /// The number of shards.
    pub n: usize,
}

impl Shard {
    /// Parses `K/N` (as given to `--shard`): two whole numbers with `0 <= K < N`.
    pub fn parse(text: &str) -> Result<Shard, ShardError> {
        let bad = |why: &str| ShardError(format!("--shard {text}: {why}"));
        let (k, n) = text
            .trim()
            .split_once('/')
            .ok_or_else(|| bad("expected K/N, shard K of N shards (for example 0/4)"))?;
        let number = |s: &str, what: &str| {
            s.trim().parse::<usize>().map_err(|_| {
                bad(&format!(
                    "{what} `{s}` is not a whole number (expected K/N)"
                ))
            })
        };
        let (k, n) = (number(k, "K")?, number(n, "N")?);
        if n == 0 {
            return Err(bad("N must be at least 1"));
        }
        if k >= n {
            return Err(bad(&format!(
                "K must be less than N (shards are numbered from 0 to {})",
                n - 1
            )));
        }
        Ok(Shard { k, n })
    }

    /// Whether the cell at matrix index `index` belongs to this shard.
    pub fn contains(&self, index: usize) -> bool {
        index % self.n == self.k
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parse_and_membership() {
        let s = Shard::parse(" 1/3 ").unwrap();
        assert_eq!(s, Shard { k: 1, n: 3 });
        assert_eq!(s.to_string(), "1/3");
        let members: Vec<usize> = (0..10).filter(|&i| s.contains(i)).collect();
        assert_eq!(members, vec![1, 4, 7]);
        assert_eq!(
            Shard::parse("3/3").unwrap_err().0,
            "--shard 3/3: K must be less than N (shards are numbered from 0 to 2)"
        );
        assert_eq!(
            Shard::parse("0/0").unwrap_err().0,
            "--shard 0/0: N must be at least 1"
        );
        assert!(Shard::parse("a/2")
            .unwrap_err()
            .0
            .contains("K `a` is not a whole number"));
        assert!(Shard::parse("2").is_err());
    }

    #[test]
    fn fnv1a_of_known_strings() {
        // The published FNV-1a 64-bit test vectors.
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    /// The method names of a suite's grid, or the error's (line, key, message).
    fn grid(template: &str, learners: &str, schedulers: &str) -> Result<Vec<String>, String> {
        crate::plugins::linked();
        let yaml = format!(
            "name: g\nseeds: [1]\nenv: {{gds: 3, slots: 10}}\ngrid:\n  name: \"{template}\"\n  learner: {learners}\n  scheduler: {schedulers}\n"
        );
        match super::super::parse(&yaml, std::path::Path::new("g.yaml")) {
            Ok(s) => Ok(s.suite.methods.iter().map(|m| m.name.clone()).collect()),
            Err(e) => Err(e.to_string()),
        }
    }

    #[test]
    fn grid_names_from_plugin_parameters() {
        // Two SA settings; 0.95 is SA's default cooling (plugins/schedulers/src/sa.rs).
        let names = grid(
            "{learner}-sa-{scheduler.cooling}",
            "[{kind: greedy}]",
            "[{kind: sa, cooling: 0.9}, {kind: sa}]",
        );
        assert_eq!(
            names.as_deref(),
            Ok(&[
                "greedy-tour-sa-0.9".to_string(),
                "greedy-tour-sa-0.95".into()
            ][..])
        );
        // Nested paths, defaults included: the greedy tour's 10 m/s, a nested plugin as its kind.
        let names = grid(
            "{learner.trajectory}@{learner.trajectory.speed_mps}-{scheduler}-{scheduler.init}",
            "[{kind: greedy}, {kind: greedy, trajectory: {kind: circle, speed_mps: 8}}]",
            "[{kind: sa, init: fcfs}]",
        );
        assert_eq!(
            names.as_deref(),
            Ok(&["tour@10.0-sa-fcfs".to_string(), "circle@8.0-sa-fcfs".into()][..])
        );
    }

    #[test]
    fn grid_name_values_of_every_shape() {
        crate::plugins::linked();
        let l: Box<dyn Learner> =
            serde_yaml::from_str("kind: ppo\nlearning_rate: 0.001\nhidden: [32, 16]").unwrap();
        let s: Box<dyn Scheduler> = serde_yaml::from_str("kind: fcfs").unwrap();
        let name = |t: &str| grid_name(t, l.as_ref(), s.as_ref(), 0, 0);
        assert_eq!(
            name("{learner}-lr{learner.learning_rate}").as_deref(),
            Ok("ppo-lr0.001")
        );
        assert_eq!(name("h{learner.hidden}").as_deref(), Ok("h32,16"));
        assert_eq!(name("h{learner.hidden.1}").as_deref(), Ok("h16"));
        assert_eq!(name("{scheduler.kind}}").as_deref(), Ok("fcfs}"));
        let e = name("h{learner.hidden.2}").unwrap_err().to_string();
        assert!(
            e.contains("`hidden` of learner `ppo` (grid.learner[0]) is a list of 2 items"),
            "{e}"
        );
        let e = name("{learner.hidden.0.x}").unwrap_err().to_string();
        assert!(
            e.contains("is a single value (32): it has no parameter `x`"),
            "{e}"
        );
        let e = name("ab{learner").unwrap_err().to_string();
        assert_eq!(e, "the `{` at column 3 of the template has no closing `}`");
        let e = name("{scheduler.cooling}").unwrap_err().to_string();
        assert_eq!(
            e,
            "`{scheduler.cooling}` at column 1 of the template: scheduler `fcfs` \
             (grid.scheduler[0]) has no parameter `cooling`; its parameters are kind"
        );
    }

    #[test]
    fn grid_name_errors_name_the_line_key_and_the_parameters() {
        let e = grid("x-{schedular}", "[{kind: greedy}]", "[{kind: sa}]").unwrap_err();
        assert!(
            e.starts_with(
                "g.yaml:5:3: key `grid.name`: unknown placeholder `{schedular}` at column 3"
            ),
            "{e}"
        );
        let e = grid("{scheduler.colling}", "[{kind: greedy}]", "[{kind: sa}]").unwrap_err();
        assert!(e.starts_with("g.yaml:5:3: key `grid.name`: "), "{e}");
        assert!(
            e.ends_with(
                "scheduler `sa` (grid.scheduler[0]) has no parameter `colling`; its parameters \
                 are kind, init, swaps_per_temperature, cooling, max_temperatures, t_min_ratio"
            ),
            "{e}"
        );
        let e = grid(
            "{learner.trajectory.radius}",
            "[{kind: greedy}]",
            "[{kind: sa}]",
        )
        .unwrap_err();
        assert!(
            e.ends_with("`trajectory` of learner `greedy` (grid.learner[0]) has no parameter `radius`; its parameters are kind, speed_mps"),
            "{e}"
        );
    }

    #[test]
    fn two_grid_members_with_one_name_are_an_error_that_says_what_differs() {
        let e = grid(
            "{learner}-{scheduler}",
            "[{kind: greedy}]",
            "[{kind: sa, cooling: 0.9}, {kind: sa}]",
        )
        .unwrap_err();
        assert_eq!(
            e,
            "g.yaml:5:3: key `grid.name`: grid members learner[0] x scheduler[0] and learner[0] x \
             scheduler[1] are both named `greedy-tour-sa` (a method name must be unique): put a \
             placeholder in the template that tells them apart, here `{scheduler.cooling}`"
        );
        let e = grid(
            "{learner}",
            "[{kind: greedy}, {kind: greedy, trajectory: {kind: tour, speed_mps: 5}}]",
            "[{kind: fcfs}]",
        )
        .unwrap_err();
        assert!(e.ends_with("here `{learner.trajectory.speed_mps}`"), "{e}");
        let e = grid(
            "{learner}",
            "[{kind: greedy}, {kind: greedy}]",
            "[{kind: fcfs}]",
        )
        .unwrap_err();
        assert!(
            e.ends_with("they are the same plugins: list each only once"),
            "{e}"
        );
    }
}
