//! Room `suite`: the suite file. Its model ([`Suite`], [`MethodSpec`], [`FrameworkConfig`]),
//! parsing with source positions of errors ([`parse`], [`load`]), validation (every method's
//! policy is built on a sample episode before anything runs), and expansion into cells and
//! shards ([`expand`]). [`envinfo`] describes a resolved environment.
//!
//! May import: nothing of the harness (only the plugin crates).

pub mod arith;
pub mod calibrate;
pub mod envinfo;
pub mod expand;
pub mod limits;
pub mod name;
pub mod names;
pub mod rates;
pub mod workload;

pub use expand::{build_context, cells, Cell, Shard, ShardError};

use mecbench_sdk::env::EnvKind;
use mecbench_sdk::{validate, EnvConfig, Learner, LearnerInstance, Scheduler, UavMecEnv};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use thiserror::Error;

/// Where in a suite file something went wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// Line, from 1.
    pub line: usize,
    /// Column, from 1.
    pub column: usize,
}

/// Why a suite could not be loaded.
#[derive(Debug, Error)]
pub enum SuiteError {
    /// The file could not be read.
    #[error("{file}: cannot read the suite file: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a valid suite.
    #[error("{}", render_invalid(.file, .location, .key, .message))]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The position of the offending value, where known.
        location: Option<Location>,
        /// The key path of the offending value (`methods[0].scheduler.cooling`), where known.
        key: String,
        /// What is wrong.
        message: String,
    },
}

fn render_invalid(file: &Path, loc: &Option<Location>, key: &str, msg: &str) -> String {
    let pos = match loc {
        Some(l) => format!("{}:{}:{}", file.display(), l.line, l.column),
        None => file.display().to_string(),
    };
    if key.is_empty() || key == "." || key == "?" {
        format!("{pos}: {msg}")
    } else {
        format!("{pos}: key `{key}`: {msg}")
    }
}

/// Where the policies run: tch's CPU or a CUDA device.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Device {
    /// libtorch on the CPU.
    #[default]
    Cpu,
    /// libtorch on the first CUDA device.
    Cuda,
}

/// Settings of the evaluation (and, for learners, the evolutionary framework).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrameworkConfig {
    /// Episodes each policy is evaluated on, with fixed evaluation seeds derived from the cell
    /// seed (the same for every method of a seed).
    #[serde(deserialize_with = "validate::at_least_one")]
    pub eval_episodes: usize,
    /// Training iterations of a learning method that sets its own `weight` (one policy, no
    /// framework: the learners' validation); one policy update each (see the learner's
    /// `steps_per_iter`). Greedy methods ignore it.
    pub iterations: usize,
    /// N_p: tasks (evenly spread weights) of the evolutionary framework.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub tasks: usize,
    /// M_w: warm-up iterations of each task.
    pub warmup_iters: usize,
    /// G: generations after the warm-up.
    pub generations: usize,
    /// Iterations of each task per generation.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub iters_per_generation: usize,
    /// Angular bins of the performance buffer (PGMORL).
    #[serde(deserialize_with = "validate::at_least_one")]
    pub buffer_bins: usize,
    /// Members each bin keeps.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub buffer_size: usize,
    /// k of the k-means Pareto analysis.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub clusters: usize,
    /// Reference point of the hypervolume, in cost units (f1 task-s, f2 J for UAV-MEC), shared
    /// by every method. By default a UAV-MEC cell is measured against its feasible box (the f1
    /// of serving nothing on its evaluation episodes, the most energy any policy can spend;
    /// docs/algorithms.md), and other cells against the worst cost over their fronts plus 10%
    /// of the range, per objective.
    #[serde(
        default,
        deserialize_with = "finite_point",
        skip_serializing_if = "Option::is_none"
    )]
    pub reference: Option<Vec<f64>>,
    /// How each generation picks its (parent, weight) tasks: `emodrl` (the paper's TaskUpdate,
    /// the default) or `prediction` (PGMORL's prediction-guided selection; docs/algorithms.md).
    /// Left out of the resolved suite and of the cell hash while it is the default.
    #[serde(default, skip_serializing_if = "Selection::is_default")]
    pub selection: Selection,
    /// PGMORL's settings of `selection: prediction` (ignored by `emodrl`). Left out of the
    /// resolved suite and of the cell hash while they are the defaults.
    #[serde(default, skip_serializing_if = "PredictionConfig::is_default")]
    pub prediction: PredictionConfig,
    /// Iterations per generation of a task whose weight is a corner of the simplex (one
    /// objective only, w = (1, 0) or (0, 1)), instead of `iters_per_generation`: a lever of
    /// the study in docs/studies/fronts-fast-end.md. Absent (the default, the paper's): every task trains
    /// `iters_per_generation`.
    #[serde(
        default,
        deserialize_with = "at_least_one_opt",
        skip_serializing_if = "Option::is_none"
    )]
    pub extreme_iters: Option<usize>,
}

fn at_least_one_opt<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
    validate::at_least_one(d).map(Some)
}

/// The task selection of the evolutionary framework (`framework.selection`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Selection {
    /// The paper's TaskUpdate (Algorithm 3): every generation trains, for each of the N_p
    /// evenly spread weights, a child of the population member with the lowest weighted cost.
    #[default]
    Emodrl,
    /// PGMORL's prediction-guided selection (Xu et al., ICML 2020): N_p (parent, weight) pairs
    /// chosen greedily to maximise the predicted hypervolume minus `sparsity` times the
    /// predicted sparsity of the archive. Two objectives only.
    Prediction,
}

impl Selection {
    fn is_default(&self) -> bool {
        *self == Selection::default()
    }
}

/// PGMORL's parameters of the prediction-guided selection, under PGMORL's names
/// (`morl/arguments.py`) and with its defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictionConfig {
    /// Candidate weights per population member, evenly spread over +-pi/4 around the angle of
    /// the weight it was trained under (those outside the first quadrant, or repeating a weight
    /// already trained from that member, are dropped). PGMORL: 7. At least 2.
    #[serde(deserialize_with = "at_least_two")]
    pub num_weight_candidates: usize,
    /// alpha: the weight of the sparsity term in HV - alpha * sparsity (PGMORL's `--sparsity`,
    /// 1.0), both measured on objectives scaled so that the reference point is 1,000 from the
    /// utopia corner (docs/algorithms.md). Non-negative.
    #[serde(deserialize_with = "validate::non_negative")]
    pub sparsity: f64,
}

impl Default for PredictionConfig {
    fn default() -> Self {
        PredictionConfig {
            num_weight_candidates: 7,
            sparsity: 1.0,
        }
    }
}

impl PredictionConfig {
    fn is_default(&self) -> bool {
        *self == PredictionConfig::default()
    }
}

fn at_least_two<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let v = usize::deserialize(d)?;
    if v >= 2 {
        Ok(v)
    } else {
        Err(serde::de::Error::custom(format!(
            "must be at least 2, got {v}"
        )))
    }
}

fn finite_point<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    use serde::de::Error;
    let v = Option::<Vec<f64>>::deserialize(d)?;
    if let Some(p) = &v {
        if p.len() < 2 || p.iter().any(|x| !x.is_finite()) {
            return Err(D::Error::custom(format!(
                "must list at least two finite numbers (one per objective), got {p:?}"
            )));
        }
    }
    Ok(v)
}

impl Default for FrameworkConfig {
    fn default() -> Self {
        FrameworkConfig {
            eval_episodes: 5,
            iterations: 10,
            tasks: 6,
            warmup_iters: 10,
            generations: 10,
            iters_per_generation: 4,
            buffer_bins: 20,
            buffer_size: 2,
            clusters: 3,
            reference: None,
            selection: Selection::default(),
            prediction: PredictionConfig::default(),
            extreme_iters: None,
        }
    }
}

/// One method: a learner and a scheduler under a name.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodSpec {
    /// The name reports use (checked by [`names::check_method_name`]).
    #[serde(deserialize_with = "names::method_name")]
    pub name: String,
    /// The learner plugin (`{kind: greedy, trajectory: {kind: tour}}`).
    pub learner: Arc<dyn Learner>,
    /// The scheduler plugin (`{kind: sa}`; ignored by the Pendulum environment).
    #[serde(default = "default_scheduler")]
    pub scheduler: Arc<dyn Scheduler>,
    /// The preference weight over the objectives (non-negative, sums to 1); equal by default.
    #[serde(
        default,
        deserialize_with = "weight_opt",
        skip_serializing_if = "Option::is_none"
    )]
    pub weight: Option<Vec<f64>>,
    /// This method's environment, instead of the suite's (a whole environment: its defaults
    /// are the preset's, not the suite's `env`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<EnvConfig>,
    /// This method's training iterations, instead of `framework.iterations`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    /// This method's framework settings that differ from the suite's `framework` (the budget,
    /// the task selection, `extreme_iters`), so that one suite compares them on the same seeds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub framework: Option<FrameworkOverride>,
}

/// The framework settings a method may set for itself (`methods[i].framework`); each one given
/// replaces the suite's `framework` value for that method's cells (and their hash). The
/// evaluation (`eval_episodes`, `reference`) stays the suite's, so that every method of a seed
/// is measured alike.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameworkOverride {
    /// N_p, instead of `framework.tasks`.
    #[serde(
        default,
        deserialize_with = "at_least_one_opt",
        skip_serializing_if = "Option::is_none"
    )]
    pub tasks: Option<usize>,
    /// M_w, instead of `framework.warmup_iters`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warmup_iters: Option<usize>,
    /// G, instead of `framework.generations`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generations: Option<usize>,
    /// Iterations of each task per generation, instead of `framework.iters_per_generation`.
    #[serde(
        default,
        deserialize_with = "at_least_one_opt",
        skip_serializing_if = "Option::is_none"
    )]
    pub iters_per_generation: Option<usize>,
    /// The task selection, instead of `framework.selection`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<Selection>,
    /// PGMORL's settings, instead of `framework.prediction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction: Option<PredictionConfig>,
    /// The corner tasks' iterations per generation, instead of `framework.extreme_iters`.
    #[serde(
        default,
        deserialize_with = "at_least_one_opt",
        skip_serializing_if = "Option::is_none"
    )]
    pub extreme_iters: Option<usize>,
}

impl FrameworkOverride {
    /// `base` with every setting given here replacing its own.
    pub fn apply(&self, base: &FrameworkConfig) -> FrameworkConfig {
        let mut f = base.clone();
        if let Some(v) = self.tasks {
            f.tasks = v;
        }
        if let Some(v) = self.warmup_iters {
            f.warmup_iters = v;
        }
        if let Some(v) = self.generations {
            f.generations = v;
        }
        if let Some(v) = self.iters_per_generation {
            f.iters_per_generation = v;
        }
        if let Some(v) = self.selection {
            f.selection = v;
        }
        if let Some(v) = &self.prediction {
            f.prediction = v.clone();
        }
        if let Some(v) = self.extreme_iters {
            f.extreme_iters = Some(v);
        }
        f
    }
}

impl MethodSpec {
    /// The method's weight for `m` objectives: as given, or equal.
    pub fn weight_for(&self, m: usize) -> Vec<f64> {
        self.weight
            .clone()
            .unwrap_or_else(|| vec![1.0 / m as f64; m])
    }
}

fn default_scheduler() -> Arc<dyn Scheduler> {
    // FCFS is always registered (plugins/schedulers); a suite that names none gets it.
    serde_yaml::from_str::<Box<dyn Scheduler>>("kind: fcfs")
        .map(Arc::from)
        .unwrap_or_else(|_| unreachable!("the fcfs scheduler is linked into the harness"))
}

fn weight_opt<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    let w = Vec::<f64>::deserialize(d)?;
    if w.is_empty() || w.iter().any(|x| !x.is_finite() || *x < 0.0) {
        return Err(serde::de::Error::custom(
            "a weight needs non-negative finite numbers",
        ));
    }
    let sum: f64 = w.iter().sum();
    if (sum - 1.0).abs() > 1e-6 {
        return Err(serde::de::Error::custom(format!(
            "a weight must sum to 1, got {sum}"
        )));
    }
    Ok(Some(w))
}

/// A cartesian product of learners and schedulers, named from a template: every learner x
/// every scheduler, learners outer, expanded by [`expand::grid_methods`].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Name template. Placeholders:
    ///
    /// - `{learner}`: the learner's label, its tag by default (`greedy` adds its trajectory:
    ///   `greedy-circle`); `{scheduler}`: the scheduler's tag;
    /// - `{learner.PATH}`, `{scheduler.PATH}`: a parameter of the plugin, PATH a dotted path
    ///   into its configuration as serialised, defaults included: `{scheduler.cooling}`,
    ///   `{learner.learning_rate}`, `{learner.trajectory.speed_mps}`, `{learner.hidden.0}`
    ///   (a list item, from 0). A number or bool reads as YAML writes it (`0.95`, `10.0`), a
    ///   list of scalars joined by `,`, a nested plugin (`{learner.trajectory}`) as its kind.
    ///
    /// An unknown placeholder or path is an error at `grid.name` that lists the plugin's
    /// parameters there. Every member's name must be unique: two members that differ only in
    /// something the template leaves out (two `sa` settings under `{learner}-{scheduler}`)
    /// are an error, which names the two and the placeholder that would tell them apart (here
    /// `{scheduler.cooling}`, when the cooling is what differs). Put that parameter in the
    /// template, or write such methods under `methods:` with their own names.
    pub name: String,
    /// The learners.
    pub learner: Vec<Arc<dyn Learner>>,
    /// The schedulers.
    pub scheduler: Vec<Arc<dyn Scheduler>>,
    /// The weight of every method of the grid (equal by default).
    #[serde(
        default,
        deserialize_with = "weight_opt",
        skip_serializing_if = "Option::is_none"
    )]
    pub weight: Option<Vec<f64>>,
}

/// Where a run came from, written into `suite.resolved.yaml`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The git commit of the harness, if known.
    pub git_commit: Option<String>,
    /// Whether the harness's source tree had changes not committed (`git status --porcelain`
    /// printed something) when the run started: the results may then come from no commit.
    /// `None` when unknown: no git, or a file written before this field existed.
    #[serde(default)]
    pub git_dirty: Option<bool>,
    /// The host that ran it.
    pub host: Option<String>,
    /// The mecbench version.
    pub mecbench_version: String,
    /// When the run started (UTC).
    pub started_utc: String,
    /// The arithmetic it ran with (CPU, libtorch, threads, kernel settings); `None` in files
    /// written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arithmetic: Option<arith::Arithmetic>,
}

/// A suite, as written in YAML.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    /// The suite's name (used for the default results folder).
    pub name: String,
    /// The seeds every method runs with.
    #[serde(deserialize_with = "non_empty_seeds")]
    pub seeds: Vec<u64>,
    /// The environment: preset `paper` with any field overridden.
    #[serde(default)]
    pub env: EnvConfig,
    /// Evaluation and framework settings.
    #[serde(default)]
    pub framework: FrameworkConfig,
    /// The tch device.
    #[serde(default)]
    pub device: Device,
    /// Run in the reproducible mode (as `bench run --reproducible`): libtorch's portable
    /// kernels and MKL's `COMPATIBLE` branch, pinned before libtorch starts, so that a learned
    /// cell gives the same bits on any x86-64 CPU at the same libtorch and thread count.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reproducible: bool,
    /// Methods listed one by one.
    #[serde(default)]
    pub methods: Vec<MethodSpec>,
    /// Methods as a cartesian product.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid: Option<GridSpec>,
    /// Set in `suite.resolved.yaml` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
}

fn non_empty_seeds<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<u64>, D::Error> {
    let v = Vec::<u64>::deserialize(d)?;
    if v.is_empty() {
        return Err(serde::de::Error::custom("needs at least one seed"));
    }
    let mut sorted = v.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(serde::de::Error::custom(format!(
            "seed {} is listed twice",
            w[0]
        )));
    }
    Ok(v)
}

/// A loaded suite: the file it came from and the suite with its grid expanded into methods.
#[derive(Clone, Debug)]
pub struct LoadedSuite {
    /// The suite file.
    pub file: PathBuf,
    /// The suite, defaults filled, `grid` expanded into `methods` (and removed).
    pub suite: Suite,
}

impl Suite {
    /// The environment `method` runs on: its own, or the suite's.
    pub fn env_for<'a>(&'a self, method: &'a MethodSpec) -> &'a EnvConfig {
        method.env.as_ref().unwrap_or(&self.env)
    }

    /// The framework settings `method` runs with: the suite's, with the method's own
    /// (`methods[i].framework`) in place.
    pub fn framework_for(&self, method: &MethodSpec) -> FrameworkConfig {
        match &method.framework {
            Some(o) => o.apply(&self.framework),
            None => self.framework.clone(),
        }
    }

    /// The training iterations of `method`.
    pub fn iterations_for(&self, method: &MethodSpec) -> usize {
        method.iterations.unwrap_or(self.framework.iterations)
    }

    /// The suite as YAML with every default filled in (`suite.resolved.yaml`).
    pub fn to_resolved_yaml(&self) -> String {
        let mut s = self.clone();
        s.env = s.env.resolved();
        serde_yaml::to_string(&s).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }
}

/// Reads and validates the suite at `path`.
pub fn load(path: &Path) -> Result<LoadedSuite, SuiteError> {
    let text = std::fs::read_to_string(path).map_err(|source| SuiteError::Read {
        file: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

/// Parses and validates suite text; `file` names it in errors, every one with a position.
pub fn parse(text: &str, file: &Path) -> Result<LoadedSuite, SuiteError> {
    parse_checked(text, file)
        .map_err(|e| crate::suite::limits::with_position(e, |k| locate(text, k)))
}

/// A YAML error of the suite `text` (read from `file`) as bad input at its key and position.
fn yaml_error(
    text: &str,
    file: &Path,
    e: serde_path_to_error::Error<serde_yaml::Error>,
) -> SuiteError {
    let key = e.path().to_string();
    let inner = e.into_inner();
    let parsed = inner.location().map(|l| Location {
        line: l.line(),
        column: l.column(),
    });
    // serde_yaml places a range error raised by a field's `deserialize_with` at the start
    // of the enclosing mapping; the key's own position is the later of the two.
    let location = match (parsed.clone(), locate(text, &key)) {
        (Some(a), Some(b)) => Some(if (b.line, b.column) > (a.line, a.column) {
            b
        } else {
            a
        }),
        (a, b) => a.or(b),
    };
    let location =
        crate::suite::limits::duplicate_key_position(text, &inner.to_string(), parsed).or(location);
    SuiteError::Invalid {
        file: file.to_path_buf(),
        location,
        key,
        message: strip_position(&inner.to_string()),
    }
}

fn parse_checked(text: &str, file: &Path) -> Result<LoadedSuite, SuiteError> {
    crate::suite::limits::check_text(text).map_err(|(loc, message)| SuiteError::Invalid {
        file: file.to_path_buf(),
        location: Some(loc),
        key: String::new(),
        message,
    })?;
    let de = serde_yaml::Deserializer::from_str(text);
    let mut suite: Suite =
        serde_path_to_error::deserialize(de).map_err(|e| yaml_error(text, file, e))?;
    let invalid = |key: &str, message: String| SuiteError::Invalid {
        file: file.to_path_buf(),
        location: locate(text, key),
        key: key.to_string(),
        message,
    };
    if let Err(msg) = name::check_path_name(&suite.name) {
        return Err(invalid("name", msg.to_string()));
    }
    if let Err((k, msg)) = suite.env.check() {
        return Err(invalid(&format!("env.{k}"), msg));
    }
    for (i, m) in suite.methods.iter().enumerate() {
        if let Some(Err((k, msg))) = m.env.as_ref().map(EnvConfig::check) {
            return Err(invalid(&format!("methods[{i}].env.{k}"), msg));
        }
    }
    if let Some(grid) = suite.grid.take() {
        if grid.learner.is_empty() || grid.scheduler.is_empty() {
            return Err(invalid(
                "grid",
                "needs at least one learner and one scheduler".into(),
            ));
        }
        let methods =
            expand::grid_methods(&grid).map_err(|e| invalid("grid.name", e.to_string()))?;
        suite.methods.extend(methods);
    }
    if suite.methods.is_empty() {
        return Err(invalid(
            "methods",
            "the suite names no method (give `methods:` or `grid:`)".into(),
        ));
    }
    crate::suite::workload::check_suite(&suite).map_err(|(key, msg)| invalid(&key, msg))?;
    for (i, m) in suite.methods.iter().enumerate() {
        if suite.framework_for(m).selection == Selection::Prediction {
            let objectives = suite.env_for(m).num_objectives();
            if objectives != 2 && m.weight.is_none() {
                let key = match m.framework.as_ref().and_then(|o| o.selection) {
                    Some(_) => format!("methods[{i}].framework.selection"),
                    None => "framework.selection".to_string(),
                };
                return Err(invalid(
                    &key,
                    format!(
                        "`prediction` (PGMORL's selection) needs two objectives; method `{}` has {objectives}",
                        m.name
                    ),
                ));
            }
        }
    }
    dry_check(&suite).map_err(|(i, msg)| SuiteError::Invalid {
        file: file.to_path_buf(),
        location: locate_nth_value(text, &suite.methods[i].name, 1),
        key: format!("methods[{i}].learner"),
        message: msg,
    })?;
    let mut seen = std::collections::HashSet::new();
    for (i, m) in suite.methods.iter().enumerate() {
        if m.name.trim().is_empty() {
            return Err(invalid(
                &format!("methods[{i}].name"),
                "a method needs a name".into(),
            ));
        }
        if !seen.insert(m.name.clone()) {
            return Err(SuiteError::Invalid {
                file: file.to_path_buf(),
                location: locate_nth_value(text, &m.name, 2),
                key: format!("methods[{i}].name"),
                message: format!("method name `{}` is used twice (a grid's template may need a placeholder such as `{{learner}}`, `{{scheduler}}` or `{{scheduler.cooling}}`)", m.name),
            });
        }
    }
    Ok(LoadedSuite {
        file: file.to_path_buf(),
        suite,
    })
}

/// Builds every method's policy on a sample episode of the suite's environment, so that a
/// parameter that cannot work there (a circle that leaves the area, a speed above v_max) is
/// reported before anything runs. Returns the index of the method and the message.
fn dry_check(suite: &Suite) -> Result<(), (usize, String)> {
    for (i, m) in suite.methods.iter().enumerate() {
        let env = suite.env_for(m);
        let m_obj = env.num_objectives();
        if let Some(w) = &m.weight {
            if w.len() != m_obj {
                return Err((
                    i,
                    format!(
                        "weight has {} entries; the environment has {m_obj} objectives",
                        w.len()
                    ),
                ));
            }
        }
        let ctx = build_context(env, suite.device, m, 0);
        match m.learner.build(&ctx).map_err(|e| (i, e.to_string()))? {
            LearnerInstance::Heuristic(mut p) => {
                if env.kind != EnvKind::UavMec {
                    return Err((
                        i,
                        format!(
                            "learner `{}` flies the UAV: it needs `env: {{kind: uav-mec}}`",
                            m.learner.typetag_name()
                        ),
                    ));
                }
                let mut sim = UavMecEnv::new(env, 0, m.scheduler.clone());
                sim.reset(0);
                p.begin_episode(&sim).map_err(|e| (i, e.to_string()))?
            }
            LearnerInstance::HeuristicFront(policies) => {
                if env.kind != EnvKind::UavMec {
                    return Err((
                        i,
                        format!(
                            "learner `{}` flies the UAV: it needs `env: {{kind: uav-mec}}`",
                            m.learner.typetag_name()
                        ),
                    ));
                }
                if m.weight.is_some() {
                    return Err((
                        i,
                        "a heuristic front (a greedy method whose trajectory lists values, or a \
                         `constant` method whose action does) takes no `weight`"
                            .into(),
                    ));
                }
                let mut sim = UavMecEnv::new(env, 0, m.scheduler.clone());
                sim.reset(0);
                for (label, mut p) in policies {
                    p.begin_episode(&sim)
                        .map_err(|e| (i, format!("{label}: {e}")))?;
                }
            }
            LearnerInstance::Agent(_) => {}
        }
    }
    Ok(())
}

/// serde_yaml prefixes its messages with its own key path (`env: `) and appends " at line L
/// column C" (twice over when a plugin's error passes through typetag); both are reported apart.
fn strip_position(msg: &str) -> String {
    let mut out = msg.to_string();
    let mut from = 0;
    while let Some(i) = out[from..].find(" at line ").map(|i| i + from) {
        let rest = &out[i + " at line ".len()..];
        let digits = |t: &str| t.find(|c: char| !c.is_ascii_digit()).unwrap_or(t.len());
        let n1 = digits(rest);
        let after = &rest[n1..];
        if n1 > 0 && after.starts_with(" column ") && digits(&after[8..]) > 0 {
            let len = " at line ".len() + n1 + 8 + digits(&after[8..]);
            out.replace_range(i..i + len, "");
        } else {
            from = i + 1;
        }
    }
    let mut msg = out.as_str();
    while let Some((prefix, rest)) = msg.split_once(": ") {
        if prefix.is_empty() || prefix.contains(' ') {
            break;
        }
        msg = rest;
    }
    msg.trim().to_string()
}

/// Finds the line of a dotted key path (`env.slots`) in YAML text: each segment's `name:` is
/// searched for after the previous one. Good for the block and flow styles suites use.
fn locate(text: &str, key: &str) -> Option<Location> {
    let mut from = 0;
    let mut found = None;
    for seg in key.split('.') {
        let seg = seg.split('[').next().unwrap_or(seg);
        let rel = find_key(&text[from..], seg)?;
        from += rel;
        found = Some(from);
        from += seg.len();
    }
    found.map(|off| offset_to_location(text, off))
}

fn find_key(text: &str, key: &str) -> Option<usize> {
    // An empty segment (the top level, `.`) matches everywhere and would never advance.
    if key.is_empty() {
        return None;
    }
    let mut start = 0;
    while let Some(i) = text[start..].find(key) {
        let at = start + i;
        let before_ok =
            at == 0 || text[..at].ends_with(|c: char| c.is_whitespace() || c == '{' || c == ',');
        let after = text[at + key.len()..].trim_start_matches([' ', '"', '\'']);
        if before_ok && after.starts_with(':') {
            return Some(at);
        }
        start = at + key.len();
    }
    None
}

/// The location of the `n`-th occurrence of `value` as a scalar (for duplicate names).
fn locate_nth_value(text: &str, value: &str, n: usize) -> Option<Location> {
    let mut count = 0;
    let mut start = 0;
    while let Some(i) = text[start..].find(value) {
        let at = start + i;
        let before = text[..at].trim_end_matches([' ', '"', '\'']);
        if before.ends_with(':') {
            count += 1;
            if count == n {
                return Some(offset_to_location(text, at));
            }
        }
        start = at + value.len();
    }
    None
}

fn offset_to_location(text: &str, off: usize) -> Location {
    let before = &text[..off];
    let line = before.matches('\n').count() + 1;
    let column = off - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    Location { line, column }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(yaml: &str) -> Result<LoadedSuite, SuiteError> {
        crate::plugins::linked();
        parse(yaml, Path::new("s.yaml"))
    }

    /// The location, key and message of an invalid suite.
    fn invalid(yaml: &str) -> (Option<(usize, usize)>, String, String) {
        match parse_str(yaml) {
            Err(SuiteError::Invalid {
                location,
                key,
                message,
                ..
            }) => (location.map(|l| (l.line, l.column)), key, message),
            other => panic!("expected an invalid suite, got {other:?}"),
        }
    }

    const METHOD: &str = "methods:\n  - {name: a, learner: {kind: greedy}}\n";

    #[test]
    fn a_grid_expands_into_named_methods() {
        let yaml = "name: g\nseeds: [3, 4]\ngrid:\n  name: \"{learner}-{scheduler}\"\n  learner: [{kind: greedy}]\n  scheduler: [{kind: fcfs}, {kind: sjf}]\n";
        let s = parse_str(yaml).expect("parses").suite;
        let names: Vec<&str> = s.methods.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names.len(), 2);
        assert!(
            names[0].ends_with("-fcfs") && names[1].ends_with("-sjf"),
            "{names:?}"
        );
        assert_eq!(s.seeds, vec![3, 4]);
        // Two methods x two seeds, methods outer.
        let c = cells(&s);
        let order: Vec<(usize, u64)> = c
            .iter()
            .map(|c| {
                (
                    s.methods
                        .iter()
                        .position(|m| m.name == c.method.name)
                        .unwrap_or(9),
                    c.seed,
                )
            })
            .collect();
        assert_eq!(order, vec![(0, 3), (0, 4), (1, 3), (1, 4)]);
        assert_eq!(
            c.iter().map(|c| c.index).collect::<Vec<_>>(),
            vec![0, 1, 2, 3]
        );
        // A cell's hash depends on its seed and its scheduler.
        assert_ne!(c[0].hash, c[1].hash);
        assert_ne!(c[0].hash, c[2].hash);
        assert_eq!(c[0].hash.len(), 16);
    }

    #[test]
    fn errors_name_the_line_column_and_key() {
        // A range error: env.gds on line 5.
        let (loc, key, msg) = invalid(&format!(
            "name: t\nseeds: [1]\nenv:\n  slots: 10\n  gds: 0\n{METHOD}"
        ));
        assert_eq!((loc.map(|l| l.0), key.as_str()), (Some(5), "env.gds"));
        assert!(msg.contains("at least 1"), "{msg}");
        // An unknown key, inline on line 3.
        let (loc, key, msg) = invalid(&format!(
            "name: t\nseeds: [1]\nenv: {{gds: 4, slotz: 10}}\n{METHOD}"
        ));
        assert_eq!(loc.map(|l| l.0), Some(3));
        assert!(key.starts_with("env"), "{key}");
        assert!(msg.contains("slotz"), "{msg}");
        // The second use of a method name, on line 5 column 12 (the value `a`, after `  - {name: `).
        let (loc, key, msg) = invalid("name: t\nseeds: [1]\nmethods:\n  - {name: a, learner: {kind: greedy}}\n  - {name: a, learner: {kind: greedy}}\n");
        assert_eq!((loc, key.as_str()), (Some((5, 12)), "methods[1].name"));
        assert!(msg.starts_with("method name `a` is used twice"), "{msg}");
        // A bad name, and no methods at all.
        let (_, key, msg) = invalid(&format!("name: 'a b'\nseeds: [1]\n{METHOD}"));
        assert_eq!(key, "name");
        assert!(msg.starts_with("`a b` must be non-empty"), "{msg}");
        let (loc, key, _) = invalid("name: t\nseeds: [1]\nmethods: []\n");
        assert_eq!((loc.map(|l| l.0), key.as_str()), (Some(3), "methods"));
    }

    #[test]
    fn the_rendered_error_leads_with_file_line_and_column() {
        let e = parse_str(&format!(
            "name: t\nseeds: [1]\nenv:\n  arrival_prob: 1.5\n{METHOD}"
        ))
        .expect_err("invalid");
        let text = e.to_string();
        assert!(text.starts_with("s.yaml:4:"), "{text}");
        assert!(text.contains(": key `env.arrival_prob`: "), "{text}");
        let l = Location { line: 4, column: 3 };
        assert_eq!(
            render_invalid(Path::new("f.yaml"), &Some(l), "k", "bad"),
            "f.yaml:4:3: key `k`: bad"
        );
        assert_eq!(
            render_invalid(Path::new("f.yaml"), &None, "", "bad"),
            "f.yaml: bad"
        );
    }

    #[test]
    fn the_resolved_yaml_parses_back_to_the_same_suite() {
        let s = parse_str(&format!(
            "name: t\nseeds: [1, 5]\nenv: {{gds: 4}}\n{METHOD}"
        ))
        .expect("parses")
        .suite;
        let again = parse_str(&s.to_resolved_yaml())
            .expect("resolved parses")
            .suite;
        assert_eq!(again.to_resolved_yaml(), s.to_resolved_yaml());
        assert_eq!(again.env.gds, 4);
    }

    #[test]
    fn a_method_framework_replaces_only_its_own_settings_and_hash() {
        let base = "name: o\nseeds: [1]\nframework: {warmup_iters: 4, generations: 3}\nmethods:\n  - {name: a, learner: {kind: ppo}}\n";
        let with = format!(
            "{base}  - {{name: b, learner: {{kind: ppo}}, framework: {{warmup_iters: 8, selection: prediction, extreme_iters: 5}}}}\n"
        );
        let alone = parse_str(base).expect("parses").suite;
        let both = parse_str(&with).expect("parses").suite;
        let (a, b) = (&both.methods[0], &both.methods[1]);
        assert_eq!(both.framework_for(a), both.framework);
        let fb = both.framework_for(b);
        assert_eq!(
            (
                fb.warmup_iters,
                fb.generations,
                fb.selection,
                fb.extreme_iters
            ),
            (8, 3, Selection::Prediction, Some(5))
        );
        let cells = expand::cells(&both);
        // The method without an override keeps the hash it has in a suite without `b`.
        assert_eq!(cells[0].hash, expand::cells(&alone)[0].hash);
        assert_ne!(cells[0].hash, cells[1].hash);
        let (_, key, message) = invalid(&format!(
            "{base}  - {{name: b, learner: {{kind: ppo}}, framework: {{eval_episodes: 2}}}}\n"
        ));
        assert!(key.starts_with("methods"), "{key}: {message}");
        assert!(message.contains("eval_episodes"), "{message}");
    }
}
