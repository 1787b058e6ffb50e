//! Judging a run against a baseline: each metric's tolerance, the verdict on its move, and
//! the comparison of every (method, metric) the two share.

use super::{CompareError, Goal, DEFAULT_ALPHA, DEFAULT_TOLERANCE};
use crate::report::METRICS;
use crate::results::stats::{welch, Welch};
use crate::results::{MethodSummary, Summary};
use crate::suite::arith::Arithmetic;
use std::collections::BTreeMap;

/// How far a metric may move in its bad direction: `max(rel * |baseline|, abs)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Relative to the baseline's magnitude (0.01 = 1%).
    pub rel: f64,
    /// Absolute, in the metric's unit.
    pub abs: f64,
}

impl Tolerance {
    /// The allowed move for a baseline value `b`.
    pub fn allowed(&self, b: f64) -> f64 {
        (self.rel * b.abs()).max(self.abs)
    }
}

/// The tolerance of each metric: [`DEFAULT_TOLERANCE`] unless overridden by key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tolerances {
    /// Per-metric overrides.
    pub per_metric: BTreeMap<String, Tolerance>,
}

impl Tolerances {
    /// Parses `--tolerance METRIC=REL,ABS` flags. The metric must be a checked key of
    /// [`METRICS`]; REL and ABS finite and non-negative; each metric at most once.
    pub fn parse(specs: &[String]) -> Result<Tolerances, CompareError> {
        let mut per_metric = BTreeMap::new();
        for spec in specs {
            let err = |message: String| CompareError::Tolerance {
                spec: spec.clone(),
                message,
            };
            let syntax = || err("expected METRIC=REL,ABS, e.g. hypervolume=0.05,0".into());
            let (key, values) = spec.split_once('=').ok_or_else(syntax)?;
            let key = key.trim();
            let (rel, abs) = values.split_once(',').ok_or_else(syntax)?;
            let number = |name: &str, text: &str| -> Result<f64, CompareError> {
                match text.trim().parse::<f64>() {
                    Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
                    _ => Err(err(format!(
                        "{name} {:?} is not a finite non-negative number",
                        text.trim()
                    ))),
                }
            };
            let tol = Tolerance {
                rel: number("REL", rel)?,
                abs: number("ABS", abs)?,
            };
            if !METRICS.iter().any(|m| m.key == key) {
                let known: Vec<&str> = METRICS
                    .iter()
                    .map(|m| m.key)
                    .filter(|k| Goal::of(k) != Goal::Unchecked)
                    .collect();
                return Err(err(format!(
                    "unknown metric `{key}` (known: {})",
                    known.join(", ")
                )));
            }
            if Goal::of(key) == Goal::Unchecked {
                return Err(err(format!(
                    "`{key}` is never checked (machine-dependent or not a quality of the method)"
                )));
            }
            if per_metric.insert(key.to_string(), tol).is_some() {
                return Err(err(format!("`{key}` is given a tolerance twice")));
            }
        }
        Ok(Tolerances { per_metric })
    }

    /// The tolerance of metric `key`.
    pub fn get(&self, key: &str) -> Tolerance {
        self.per_metric
            .get(key)
            .copied()
            .unwrap_or(DEFAULT_TOLERANCE)
    }
}

/// The verdict on one metric of one method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Within the tolerance.
    Ok,
    /// Better than the baseline by more than the tolerance.
    Better,
    /// Worse than the baseline by more than the tolerance.
    Worse,
    /// Not checked ([`Goal::Unchecked`]).
    Unchecked,
}

impl Verdict {
    pub(super) fn label(self) -> &'static str {
        match self {
            Verdict::Ok => "ok",
            Verdict::Better => "better",
            Verdict::Worse => "WORSE",
            Verdict::Unchecked => "not checked",
        }
    }
}

/// The verdict on a move from `baseline` to `run` of a metric with `goal`.
pub fn judge(goal: Goal, baseline: f64, run: f64, tol: Tolerance) -> Verdict {
    let change = run - baseline;
    let bad = match goal {
        Goal::Lower => change,
        Goal::Higher => -change,
        Goal::Unchecked => return Verdict::Unchecked,
    };
    let allowed = tol.allowed(baseline);
    if bad.is_nan() || bad > allowed {
        Verdict::Worse
    } else if -bad > allowed {
        Verdict::Better
    } else {
        Verdict::Ok
    }
}

/// The verdict on a learned method's metric from its per-seed values: Welch's test of the
/// run's seeds against the baseline's, two-sided at level `alpha`. A significant move is
/// `Worse` or `Better` by its direction; an insignificant one `Ok`. Without spread on either
/// side (every seed equal on both) the test says nothing, and the move is judged by `tol` as a
/// deterministic metric's is.
pub fn judge_seeds(goal: Goal, w: &Welch, alpha: f64, baseline: f64, tol: Tolerance) -> Verdict {
    if goal == Goal::Unchecked {
        return Verdict::Unchecked;
    }
    if w.se == 0.0 {
        return judge(goal, baseline, baseline + w.diff, tol);
    }
    let bad = match goal {
        Goal::Lower => w.diff,
        _ => -w.diff,
    };
    if w.p.is_nan() || bad.is_nan() {
        Verdict::Worse
    } else if w.p >= alpha {
        Verdict::Ok
    } else if bad > 0.0 {
        Verdict::Worse
    } else {
        Verdict::Better
    }
}

/// How a learned row was judged: Welch's test on the per-seed values at level `alpha`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeedTest {
    /// The test of the run's seeds against the baseline's.
    pub welch: Welch,
    /// Its level (two-sided).
    pub alpha: f64,
}

/// One (method, metric) present in both the baseline and the run.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The method.
    pub method: String,
    /// The metric key.
    pub metric: String,
    /// Which way it improves.
    pub goal: Goal,
    /// The baseline's mean.
    pub baseline: f64,
    /// The run's mean.
    pub run: f64,
    /// Its tolerance (how a deterministic method's row is judged, and a learned one's without
    /// spread).
    pub tolerance: Tolerance,
    /// A learned method's test over seeds, when both sides have per-seed values (two or more).
    pub test: Option<SeedTest>,
    /// The verdict.
    pub verdict: Verdict,
}

/// The comparison of a run's summary with a baseline's.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// The baseline's suite.
    pub baseline_suite: String,
    /// The run's suite.
    pub run_suite: String,
    /// One row per (method, metric) in both, in baseline method order and table metric order.
    pub rows: Vec<Row>,
    /// Methods of the baseline that the run lacks.
    pub missing_methods: Vec<String>,
    /// Methods of the run that the baseline lacks.
    pub new_methods: Vec<String>,
    /// Checked metrics that a method has in the baseline but not in the run: (method, metric).
    pub missing_metrics: Vec<(String, String)>,
    /// Other differences, for information: seed counts, metrics new in the run.
    pub notes: Vec<String>,
    /// Whether missing methods and metrics are tolerated.
    pub lenient: bool,
    /// The number of methods of the baseline.
    pub baseline_methods: usize,
    /// The level of the test over seeds of the learned rows.
    pub alpha: f64,
    /// The methods in both whose results depend on training, in baseline order.
    pub learned_methods: Vec<String>,
    /// What is known of the two sides' arithmetic and what it means for the learned rows, one
    /// line each ([`Comparison::with_arithmetic`]); empty until set.
    pub arithmetic: Vec<String>,
}

impl Comparison {
    /// The comparison with its [`Comparison::arithmetic`] lines: whether the run's arithmetic
    /// (CPU, libtorch, threads, kernel settings) differs from the baseline's, how, and what
    /// that means for the learned rows.
    pub fn with_arithmetic(
        mut self,
        baseline: Option<&Arithmetic>,
        run: Option<&Arithmetic>,
    ) -> Comparison {
        if self.learned_methods.is_empty() {
            // Deterministic methods do not depend on the arithmetic: nothing to say.
            self.arithmetic.clear();
            return self;
        }
        let how = format!(
            "learned rows are judged by their spread over seeds (Welch's t-test, two-sided, \
             level {}), deterministic rows by the tolerance",
            self.alpha
        );
        self.arithmetic = match (baseline, run) {
            (Some(b), Some(r)) => {
                let d = b.differences(r);
                if d.is_empty() && b.reproducible && r.reproducible {
                    vec![format!(
                        "arithmetic: the same as the baseline's, both in the reproducible mode: \
                         the learned rows should be equal bit for bit ({how})"
                    )]
                } else if d.is_empty() {
                    vec![format!(
                        "arithmetic: the same CPU, libtorch and settings as the baseline's, \
                         outside the reproducible mode: the learned rows should be equal bit for \
                         bit on this machine ({how})"
                    )]
                } else {
                    let mut v = vec![format!(
                        "arithmetic: the run's differs from the baseline's, so its learned \
                         methods' results may differ by rounding that training grows into \
                         different policies (greedy rows are unaffected); {how}"
                    )];
                    v.extend(d.into_iter().map(|x| format!("arithmetic: {x}")));
                    v
                }
            }
            (None, _) => vec![format!(
                "arithmetic: not recorded in the baseline (made before format 2): learned rows \
                 may differ by rounding if it came from another CPU or libtorch; {how}"
            )],
            (Some(_), None) => vec![format!(
                "arithmetic: not recorded in the run: learned rows may differ by rounding; {how}"
            )],
        };
        self
    }
}

/// The position of `key` in the table order ([`METRICS`]), unknown keys after.
pub(super) fn metric_rank(key: &str) -> usize {
    METRICS
        .iter()
        .position(|m| m.key == key)
        .unwrap_or(METRICS.len())
}

/// Compares `run` with `baseline` (learned rows at [`DEFAULT_ALPHA`]); `lenient` tolerates
/// methods and metrics missing from the run.
pub fn compare(baseline: &Summary, run: &Summary, tol: &Tolerances, lenient: bool) -> Comparison {
    compare_at(baseline, run, tol, DEFAULT_ALPHA, lenient)
}

/// Whether a method's results depend on training, as either side records it.
fn learned(b: &MethodSummary, r: &MethodSummary) -> bool {
    b.learned == Some(true) || r.learned == Some(true)
}

/// Compares `run` with `baseline`: a deterministic method's metric by its tolerance in `tol`, a
/// learned method's by Welch's test of the per-seed values at level `alpha` (two-sided), or by
/// its tolerance, with a note, where a side lacks per-seed values; `lenient` tolerates methods
/// and metrics missing from the run.
pub fn compare_at(
    baseline: &Summary,
    run: &Summary,
    tol: &Tolerances,
    alpha: f64,
    lenient: bool,
) -> Comparison {
    let mut c = Comparison {
        baseline_suite: baseline.suite.clone(),
        run_suite: run.suite.clone(),
        rows: Vec::new(),
        missing_methods: Vec::new(),
        new_methods: run
            .methods
            .iter()
            .filter(|r| !baseline.methods.iter().any(|b| b.method == r.method))
            .map(|r| r.method.clone())
            .collect(),
        missing_metrics: Vec::new(),
        notes: Vec::new(),
        lenient,
        baseline_methods: baseline.methods.len(),
        alpha,
        learned_methods: Vec::new(),
        arithmetic: Vec::new(),
    };
    for b in &baseline.methods {
        match run.methods.iter().find(|r| r.method == b.method) {
            Some(r) => c.add_method(b, r, tol),
            None => c.missing_methods.push(b.method.clone()),
        }
    }
    c
}

impl Comparison {
    /// Adds the rows and notes of one method that both sides have, in table metric order.
    fn add_method(&mut self, b: &MethodSummary, r: &MethodSummary, tol: &Tolerances) {
        if (b.seeds_ok, b.seeds_failed) != (r.seeds_ok, r.seeds_failed) {
            self.notes.push(format!(
                "{}: seeds ok/failed {}/{} in the baseline, {}/{} in the run",
                b.method, b.seeds_ok, b.seeds_failed, r.seeds_ok, r.seeds_failed
            ));
        }
        let is_learned = learned(b, r);
        if is_learned {
            self.learned_methods.push(b.method.clone());
        }
        let mut banded = false;
        let mut keys: Vec<&String> = b.metrics.keys().collect();
        keys.sort_by_key(|k| (metric_rank(k), k.as_str()));
        for key in keys {
            let goal = Goal::of(key);
            let Some(cur) = r.metrics.get(key) else {
                if goal == Goal::Unchecked {
                    self.notes
                        .push(format!("{}: `{key}` is not in the run", b.method));
                } else {
                    self.missing_metrics.push((b.method.clone(), key.clone()));
                }
                continue;
            };
            let base = b.metrics[key].mean;
            let tolerance = tol.get(key);
            let test = if is_learned && goal != Goal::Unchecked {
                let w = match (b.per_seed.get(key), r.per_seed.get(key)) {
                    (Some(xs), Some(ys)) => welch(xs, ys),
                    _ => None,
                };
                banded |= w.is_none();
                w.map(|welch| SeedTest {
                    welch,
                    alpha: self.alpha,
                })
            } else {
                None
            };
            let verdict = match &test {
                Some(t) => judge_seeds(goal, &t.welch, self.alpha, base, tolerance),
                None => judge(goal, base, cur.mean, tolerance),
            };
            self.rows.push(Row {
                method: b.method.clone(),
                metric: key.clone(),
                goal,
                baseline: base,
                run: cur.mean,
                tolerance,
                test,
                verdict,
            });
        }
        if banded {
            self.notes.push(banded_note(b, r));
        }
        if let Some(note) = fresh_metrics_note(b, r) {
            self.notes.push(note);
        }
    }
}

/// The note on a learned method judged by the tolerance band: why its spread over seeds could
/// not be used.
fn banded_note(b: &MethodSummary, r: &MethodSummary) -> String {
    format!(
        "{}: a learned method judged by the tolerance band, not by its spread over \
         seeds: {}",
        b.method,
        if b.per_seed.is_empty() {
            "the baseline has no per-seed values (format 1: remake it)"
        } else if r.per_seed.is_empty() {
            "the run's summary has no per-seed values (write it again: bench report DIR)"
        } else {
            "fewer than two seeds on a side"
        }
    )
}

/// Metrics the baseline predates (a baseline written before the field's metrics): shown in one
/// note, never checked and never a failure.
fn fresh_metrics_note(b: &MethodSummary, r: &MethodSummary) -> Option<String> {
    let mut fresh: Vec<&String> = r
        .metrics
        .keys()
        .filter(|k| !b.metrics.contains_key(*k))
        .collect();
    if fresh.is_empty() {
        return None;
    }
    fresh.sort_by_key(|k| (metric_rank(k), k.as_str()));
    let names: Vec<String> = fresh.iter().map(|k| format!("`{k}`")).collect();
    Some(format!(
        "{}: {} {} new in the run (not in the baseline, so not checked)",
        b.method,
        names.join(", "),
        if names.len() == 1 { "is" } else { "are" }
    ))
}
