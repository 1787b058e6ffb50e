//! `constant`: fly one constant action vector through the environment's regular action, every
//! slot (no learning).
//!
//! The intended use is `action: gd-speed` (docs/env-model.md section 4) with `gd_rank: oldest |
//! nearest | tour`: a1 = -1 picks the first-ranked GD, a2 is the speed in [-1, 1] (v_min to
//! v_max), a3 is alpha (1 serves every eligible GD). One entry of the action may list values
//! (`action: [-1, [-1, -0.6, -0.2, 0.2, 0.6, 1], 1]`): the method is then a heuristic *front*,
//! one constant-action policy per value, each labelled like a greedy front's member (`a2 =
//! -0.6`) and evaluated like one greedy method.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_yaml::Value;

/// The constant-action heuristic: every slot, the action `action` through the environment's
/// regular action interface (whatever its `action` option is). Its label is `constant`.
///
/// When one entry of `action` lists values (see [`ActionSpec`]) it is a heuristic front: one
/// policy per value, labelled `a<k> = <value>`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Constant {
    /// The action: one number per action component, one of which may be a list of values.
    pub action: ActionSpec,
}

impl Default for Constant {
    /// `action: [-1, 0, 1]`: under `gd-speed` the first-ranked GD, the middle speed, every
    /// eligible GD uploading.
    fn default() -> Self {
        Constant {
            action: ActionSpec {
                written: vec![Value::from(-1), Value::from(0), Value::from(1)],
                members: vec![vec![-1.0, 0.0, 1.0]],
                sweep: None,
            },
        }
    }
}

impl Constant {
    /// Every constant action with its label (`a2 = -0.6` for a listed entry, `constant` for a
    /// single action), each checked against the environment's action length `act_dim`: a
    /// different length is an error naming `action` and both lengths.
    pub(crate) fn actions(&self, act_dim: usize) -> Result<Vec<(String, Vec<f64>)>, String> {
        let n = self.action.len();
        if n != act_dim {
            return Err(format!(
                "`action` has {n} entries but the environment's action has {act_dim}: give one \
                 number per action component"
            ));
        }
        Ok(self.action.members())
    }
}

/// A constant action as written: a list of numbers in [-1, 1], at most one of which is itself a
/// non-empty list of numbers (`[-1, [-1, 0, 1], 1]`), which stands for one action per value.
/// Serialised, it gives back the list as written.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionSpec {
    /// The entries as written (numbers, and the one list).
    written: Vec<Value>,
    /// One action per value of the listed entry, in the order written (one without a list).
    members: Vec<Vec<f64>>,
    /// The listed entry's index (from 0) and its values as written; `None` without a list.
    sweep: Option<(usize, Vec<Value>)>,
}

/// Why a `constant` learner's `action` cannot be read.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum ActionError {
    /// Not a list.
    #[error("`action` must be a list of numbers in [-1, 1], one per action component (e.g. [-1, 0, 1]), not {0}")]
    NotAList(String),
    /// `action` is an empty list.
    #[error("`action` is an empty list: give one number per action component")]
    Empty,
    /// An entry (`a<k>`) is an empty list.
    #[error("`action` entry `{0}` is an empty list: give at least one value")]
    EmptyEntry(String),
    /// Two entries list values.
    #[error("`action` entries {0} and {1} both list values: a constant front varies one entry")]
    TwoLists(String, String),
    /// An entry (or a listed value) that is not a number, or a list inside a list.
    #[error("`action` entry {0} must be a number in [-1, 1] or one list of them, not {1}")]
    NotANumber(String, String),
    /// A value that is NaN or infinite.
    #[error("`action` entry {0} is {1}: every value must be finite, in [-1, 1]")]
    NonFinite(String, String),
    /// A value outside [-1, 1].
    #[error("`action` entry {0} is {1}: every value must lie in [-1, 1]")]
    OutOfRange(String, String),
}

/// A value as a label shows it (JSON: `-1`, `0.6`).
fn value_text(v: &Value) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| format!("{v:?}"))
}

/// The number `v` of entry `name`, checked: finite, in [-1, 1].
fn number(name: &str, v: &Value) -> Result<f64, ActionError> {
    let x = match v {
        Value::Number(n) => n.as_f64(),
        _ => None,
    }
    .ok_or_else(|| ActionError::NotANumber(name.into(), value_text(v)))?;
    if !x.is_finite() {
        return Err(ActionError::NonFinite(name.into(), format!("{x}")));
    }
    if !(-1.0..=1.0).contains(&x) {
        return Err(ActionError::OutOfRange(name.into(), value_text(v)));
    }
    Ok(x)
}

impl ActionSpec {
    /// The action's length (one entry per action component).
    pub fn len(&self) -> usize {
        self.written.len()
    }

    /// Whether it has no entry (never, once read).
    pub fn is_empty(&self) -> bool {
        self.written.is_empty()
    }

    /// Whether an entry lists values (the method is a front).
    pub fn is_front(&self) -> bool {
        self.sweep.is_some()
    }

    /// Every action with its label: `a<k> = <value>` (k from 1, the value as written, e.g.
    /// `a2 = -0.6`) for a listed entry, `constant` for a single action.
    pub fn members(&self) -> Vec<(String, Vec<f64>)> {
        match &self.sweep {
            None => vec![("constant".into(), self.members[0].clone())],
            Some((k, values)) => values
                .iter()
                .zip(&self.members)
                .map(|(v, a)| (format!("a{} = {}", k + 1, value_text(v)), a.clone()))
                .collect(),
        }
    }

    /// Reads an action as written; the message names `action` and the entry that failed.
    pub fn from_value(v: Value) -> Result<Self, ActionError> {
        let Value::Sequence(entries) = v else {
            return Err(ActionError::NotAList(value_text(&v)));
        };
        if entries.is_empty() {
            return Err(ActionError::Empty);
        }
        let mut sweep: Option<(usize, Vec<f64>, Vec<Value>)> = None;
        let mut base = Vec::with_capacity(entries.len());
        for (k, e) in entries.iter().enumerate() {
            let name = format!("a{}", k + 1);
            match e {
                Value::Sequence(values) => {
                    if let Some((j, _, _)) = &sweep {
                        return Err(ActionError::TwoLists(format!("a{}", j + 1), name));
                    }
                    if values.is_empty() {
                        return Err(ActionError::EmptyEntry(name));
                    }
                    let xs = values
                        .iter()
                        .map(|x| number(&name, x))
                        .collect::<Result<Vec<f64>, _>>()?;
                    base.push(xs[0]);
                    sweep = Some((k, xs, values.clone()));
                }
                _ => base.push(number(&name, e)?),
            }
        }
        let (members, sweep) = match sweep {
            None => (vec![base], None),
            Some((k, xs, written)) => {
                let members = xs
                    .iter()
                    .map(|&x| {
                        let mut a = base.clone();
                        a[k] = x;
                        a
                    })
                    .collect();
                (members, Some((k, written)))
            }
        };
        Ok(ActionSpec {
            written: entries,
            members,
            sweep,
        })
    }
}

impl Serialize for ActionSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.written.serialize(s)
    }
}

impl<'de> Deserialize<'de> for ActionSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Value::deserialize(d)?;
        ActionSpec::from_value(v).map_err(D::Error::custom)
    }
}

// The learner and its policy: they need `HeuristicPolicy::action` (the harness flying a
// heuristic's action through `UavMecEnv::step`).

use mecbench_sdk::{
    DirectControl, HeuristicPolicy, Learner, LearnerInstance, PluginError, SimRng, UavMecEnv,
};

mecbench_sdk::register_plugin! {
    kind: Learner,
    name: "constant",
    config: Constant,
    summary: "fly one constant action through the environment's regular action every slot (no learning)",
    params: [
        "action" => "the action, one number in [-1, 1] per component ([-1, 0, 1]: under `action: gd-speed` the first-ranked GD, the middle speed, alpha 1); one entry may list values ([-1, [-1, 0, 1], 1]): a front, one policy per value",
    ],
}

#[typetag::serde(name = "constant")]
impl Learner for Constant {
    fn build(&self, ctx: &mecbench_sdk::BuildContext) -> Result<LearnerInstance, PluginError> {
        let actions = self
            .actions(ctx.act_dim)
            .map_err(|reason| PluginError::InvalidParam {
                plugin: "constant".into(),
                param: "action".into(),
                reason,
            })?;
        let mut policies = Vec::with_capacity(actions.len());
        for (label, a) in actions {
            let policy = ConstantPolicy::new(&a).ok_or_else(|| PluginError::InvalidParam {
                plugin: "constant".into(),
                param: "action".into(),
                reason: format!(
                    "`action` has {} entries: the UAV-MEC simulator's action has 3",
                    a.len()
                ),
            })?;
            policies.push((label, Box::new(policy) as Box<dyn HeuristicPolicy>));
        }
        if !self.action.is_front() {
            if let Some((_, p)) = policies.pop() {
                return Ok(LearnerInstance::Heuristic(p));
            }
        }
        Ok(LearnerInstance::HeuristicFront(policies))
    }

    fn evaluated_policies(&self) -> usize {
        self.action.members.len()
    }
}

/// The policy [`Constant`] builds: the same action every slot, flown through the
/// environment's regular action ([`HeuristicPolicy::action`]).
pub struct ConstantPolicy {
    action: [f64; 3],
}

impl ConstantPolicy {
    /// The policy flying `action`; `None` unless it has the simulator's 3 components.
    pub fn new(action: &[f64]) -> Option<Self> {
        Some(ConstantPolicy {
            action: action.try_into().ok()?,
        })
    }
}

impl HeuristicPolicy for ConstantPolicy {
    fn begin_episode(&mut self, _env: &UavMecEnv) -> Result<(), PluginError> {
        Ok(())
    }

    /// Never flown: [`HeuristicPolicy::action`] always answers. A hover, serving nobody.
    fn control(&mut self, _env: &UavMecEnv, _rng: &mut SimRng) -> DirectControl {
        DirectControl {
            heading_rad: 0.0,
            distance_m: 0.0,
            serve: None,
        }
    }

    fn action(&mut self, _env: &UavMecEnv) -> Option<[f64; 3]> {
        Some(self.action)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(yaml: &str) -> Result<ActionSpec, String> {
        serde_yaml::from_str::<Value>(yaml)
            .map_err(|e| e.to_string())
            .and_then(|v| ActionSpec::from_value(v).map_err(|e| e.to_string()))
    }

    #[test]
    fn a_listed_entry_makes_one_action_per_value() {
        let s = spec("[-1, [-1, -0.6, 1], 1]").expect("spec");
        assert!(s.is_front());
        assert_eq!(s.len(), 3);
        let m = s.members();
        let labels: Vec<&str> = m.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(labels, ["a2 = -1", "a2 = -0.6", "a2 = 1"]);
        assert_eq!(m[1].1, [-1.0, -0.6, 1.0]);
        // Written back as written.
        assert_eq!(
            serde_json::to_string(&s).expect("json"),
            "[-1,[-1,-0.6,1],1]"
        );
        let one = spec("[-1, 0.5, 1]").expect("spec");
        assert!(!one.is_front());
        assert_eq!(
            one.members(),
            [("constant".to_string(), vec![-1.0, 0.5, 1.0])]
        );
    }

    #[test]
    fn bad_actions_name_the_key() {
        let err = |y: &str| spec(y).expect_err(y);
        assert!(err("[]").contains("`action` is an empty list"));
        assert!(err("[-1, [], 1]").contains("`action` entry `a2` is an empty list"));
        assert!(err("[[0], [1], 1]").contains("`action` entries a1 and a2 both list values"));
        assert!(err("[-1, .nan, 1]").contains("`action` entry a2 is NaN"));
        assert!(err("[-1, [0, .inf], 1]").contains("`action` entry a2 is inf"));
        assert!(err("[-1, 1.5, 1]")
            .contains("`action` entry a2 is 1.5: every value must lie in [-1, 1]"));
        assert!(err("[-1, [0, -2], 1]").contains("`action` entry a2 is -2"));
        assert!(err("[-1, fast, 1]").contains("`action` entry a2 must be a number"));
        assert!(err("[-1, [[0]], 1]").contains("`action` entry a2 must be a number"));
        assert!(err("0.5").contains("`action` must be a list of numbers"));
    }

    #[test]
    fn the_length_must_be_the_environments() {
        let c = Constant {
            action: spec("[-1, [0, 1]]").expect("spec"),
        };
        let e = c.actions(3).expect_err("two of three");
        assert!(
            e.contains("`action` has 2 entries but the environment's action has 3"),
            "{e}"
        );
        assert_eq!(c.actions(2).expect("fits").len(), 2);
        assert_eq!(Constant::default().actions(3).expect("fits").len(), 1);
    }
}
