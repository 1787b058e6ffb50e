//! `bench list [KIND] [TAG]`: the registered plugins.
//!
//! Without KIND, a summary: every plugin's tag and one line, schedulers and trajectories first
//! (they are short), learners last. With KIND, every plugin of that kind with its defaults;
//! with KIND and TAG, that one plugin. Defaults are printed as the YAML a suite holds, so that
//! the block under a plugin can be pasted into a suite as it stands: top-level parameters one a
//! line, each followed by its documentation as a comment, nested maps and lists in flow style
//! (`trajectory: {kind: tour, speed_mps: 10.0}`, `hidden: [64, 64]`).

use super::BadInput;
use crate::exit;
use mecbench_sdk::env::{EnvConfig, Preset};
use mecbench_sdk::registry::{plugins_of, PluginInfo, PluginKind};
use serde_yaml::Value;

/// The environment's options of docs/env-model.md section 4 (a path into the env config) and
/// the values each takes; the first is the paper's. A unit test parses every value.
pub const ENV_OPTIONS: [(&str, &[&str]); 12] = [
    ("action", &["polar", "velocity", "gd-speed", "gd-score"]),
    ("gd_rank", &["oldest", "nearest", "tour"]),
    ("gd_pick", &["on-arrival", "every-slot"]),
    ("boundary", &["hover-penalty", "clip"]),
    ("alpha", &["fraction", "single-nearest"]),
    ("min_speed", &["zero", "endurance"]),
    (
        "load",
        &[
            "null (arrival_prob at every GD)",
            "{hot: 3, hot_prob: 0.8, cold_prob: 0.2, moving: true}",
        ],
    ),
    ("observation.gd_positions", &["false", "true"]),
    ("observation.nearest_gd", &["false", "true"]),
    ("observation.bits", &["clip", "log"]),
    (
        "observation.bits_scale_bits",
        &["20.0e6", "any positive number of bits"],
    ),
    ("observation.gd_set", &["false", "true"]),
];

/// The presets `bench list env` knows, by name.
const PRESETS: [(&str, Preset); 4] = [
    ("paper", Preset::Paper),
    ("learnable", Preset::Learnable),
    ("learnable-gd", Preset::LearnableGd),
    ("uneven", Preset::Uneven),
];

/// The value of `path` (dotted) in `v`, as YAML text.
fn at_path(v: &Value, path: &str) -> String {
    let mut cur = v;
    for key in path.split('.') {
        match cur.get(key) {
            Some(next) => cur = next,
            None => return "null".into(),
        }
    }
    flow(cur)
}

/// `bench list env [PRESET]`: each preset's options as an `env:` block to paste into a suite,
/// every option with the values it takes as a comment.
pub fn env_options(preset: Option<&str>) -> Result<String, BadInput> {
    let chosen: Vec<(&str, Preset)> = match preset {
        None => PRESETS.to_vec(),
        Some(name) => vec![PRESETS
            .into_iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| {
                BadInput::msg(format!(
                    "no preset `{name}`: the presets are paper, learnable, learnable-gd, uneven"
                ))
            })?],
    };
    let mut out = String::from(
        "# environment options (docs/env-model.md section 4): each preset's values, as the \
         `env:` of a suite; any option given in the suite wins over its preset\n",
    );
    for (name, p) in chosen {
        let cfg = EnvConfig {
            preset: p,
            ..EnvConfig::default()
        }
        .resolved();
        let v = serde_yaml::to_value(&cfg).unwrap_or(Value::Null);
        out.push_str(&format!("\nenv:\n  preset: {name}\n"));
        let mut in_observation = false;
        for (path, values) in ENV_OPTIONS {
            let (indent, key) = match path.strip_prefix("observation.") {
                Some(k) => {
                    if !in_observation {
                        out.push_str("  observation:\n");
                        in_observation = true;
                    }
                    ("    ", k)
                }
                None => ("  ", path),
            };
            out.push_str(&format!(
                "{indent}{key}: {}  # {}\n",
                at_path(&v, path),
                values.join(" | ")
            ));
        }
    }
    Ok(out)
}

/// The kinds in the order `bench list` prints them: the short lists first.
pub const ORDER: [PluginKind; 3] = [
    PluginKind::Scheduler,
    PluginKind::Trajectory,
    PluginKind::Learner,
];

/// Where a pasted plugin of `kind` goes in a suite.
fn placement(kind: PluginKind) -> &'static str {
    match kind {
        PluginKind::Scheduler => "a method's `scheduler:`",
        PluginKind::Trajectory => "the `trajectory:` of a `greedy` learner",
        PluginKind::Learner => "a method's `learner:`",
    }
}

/// Parses a KIND argument: `scheduler`, `trajectory` or `learner`, or its plural.
pub fn parse_kind(text: &str) -> Result<PluginKind, BadInput> {
    ORDER
        .into_iter()
        .find(|k| text == k.key() || text == k.plural())
        .ok_or_else(|| {
            let mut msg = format!(
                "unknown plugin kind `{text}`: expected one of scheduler, trajectory, learner \
                 (or schedulers, trajectories, learners)"
            );
            // `bench list sa`: the tag of some kind, given without its kind.
            if let Some(k) = ORDER
                .into_iter()
                .find(|&k| plugins_of(k).iter().any(|p| p.name == text))
            {
                msg.push_str(&format!("; `{text}` is a {k}: `bench list {k} {text}`"));
            }
            BadInput::msg(msg)
        })
}

/// A YAML scalar in flow style: what `serde_yaml` writes, double-quoted (JSON style, which YAML
/// reads) when it would hold a character that flow collections give a meaning to.
fn flow_scalar(v: &Value) -> String {
    let plain = serde_yaml::to_string(v)
        .map(|s| s.trim_end().to_string())
        .unwrap_or_else(|_| "null".into());
    match v {
        Value::String(s) if plain.contains([',', '[', ']', '{', '}', '#', '\n']) => {
            serde_json::to_string(s).unwrap_or(plain)
        }
        _ => plain,
    }
}

/// A YAML value on one line: maps as `{k: v, ...}`, lists as `[a, b]`.
pub fn flow(v: &Value) -> String {
    match v {
        Value::Sequence(items) => {
            let items: Vec<String> = items.iter().map(flow).collect();
            format!("[{}]", items.join(", "))
        }
        Value::Mapping(m) => {
            let items: Vec<String> = m
                .iter()
                .map(|(k, v)| format!("{}: {}", flow_scalar(k), flow(v)))
                .collect();
            format!("{{{}}}", items.join(", "))
        }
        Value::Tagged(t) => flow(&t.value),
        other => flow_scalar(other),
    }
}

/// A plugin's defaults as a YAML block under its suite key (`scheduler:`), `kind` first, each
/// parameter with its documentation as a trailing comment.
pub fn defaults_yaml(p: &PluginInfo) -> String {
    let mut out = format!("{}:\n  kind: {}\n", p.kind.key(), p.name);
    let params: Vec<(String, String)> = match (p.defaults)() {
        Value::Mapping(m) => m
            .iter()
            .filter(|(k, _)| k.as_str() != Some("kind"))
            .map(|(k, v)| (flow_scalar(k), flow(v)))
            .collect(),
        _ => Vec::new(),
    };
    let width = params
        .iter()
        .map(|(k, v)| k.len() + v.len() + 4)
        .max()
        .unwrap_or(0);
    for (k, v) in &params {
        let line = format!("  {k}: {v}");
        match p.params.iter().find(|d| d.name == k) {
            Some(d) => out.push_str(&format!("{line:<width$} # {}\n", d.doc)),
            None => out.push_str(&format!("{line}\n")),
        }
    }
    // A parameter its defaults leave out (written only when set, so that the cells without it
    // keep their hashes: a learner's `backend`, PPO's `init_action_mean`), as a comment.
    for d in p
        .params
        .iter()
        .filter(|d| !params.iter().any(|(k, _)| k == d.name))
    {
        let line = format!("  # {}:", d.name);
        out.push_str(&format!("{line:<width$} # {}\n", d.doc));
    }
    out
}

/// The summary: every plugin by kind, one line each.
pub fn summary() -> String {
    let mut out = String::new();
    for kind in ORDER {
        out.push_str(&format!("{}:\n", kind.plural()));
        for p in plugins_of(kind) {
            out.push_str(&format!("  {:<14} {}\n", p.name, p.summary));
        }
        out.push('\n');
    }
    out.push_str(
        "`bench list KIND` prints every plugin of a kind with its defaults, as YAML to paste \
         into a suite; `bench list KIND TAG` one plugin; `bench list env` the environment's \
         options under each preset.\n",
    );
    out
}

/// One plugin: its tag and summary as a comment, then its defaults.
fn plugin(p: &PluginInfo) -> String {
    format!("# {}: {}\n{}", p.name, p.summary, defaults_yaml(p))
}

/// The listing for `bench list [KIND] [TAG]`.
pub fn list(kind: Option<&str>, tag: Option<&str>) -> Result<String, BadInput> {
    let Some(kind) = kind else {
        return Ok(summary());
    };
    if kind == "env" {
        return env_options(tag);
    }
    let kind = parse_kind(kind)?;
    let all = plugins_of(kind);
    if let Some(tag) = tag {
        return all
            .iter()
            .find(|p| p.name == tag)
            .map(|p| plugin(p))
            .ok_or_else(|| {
                let names: Vec<&str> = all.iter().map(|p| p.name).collect();
                BadInput::msg(format!(
                    "no {kind} `{tag}`: the {} are {}",
                    kind.plural(),
                    names.join(", ")
                ))
            });
    }
    let mut out = format!(
        "# {} ({}): paste one under {}\n",
        kind.plural(),
        all.len(),
        placement(kind)
    );
    for p in all {
        out.push('\n');
        out.push_str(&plugin(p));
    }
    Ok(out)
}

/// `bench list [KIND] [TAG]`.
pub fn cmd(kind: Option<&str>, tag: Option<&str>) -> anyhow::Result<i32> {
    print!("{}", list(kind, tag)?);
    Ok(exit::OK)
}

#[cfg(test)]
mod tests {
    #[test]
    fn env_options_parse_back_and_every_value_is_an_option() {
        use super::{env_options, ENV_OPTIONS};
        use mecbench_sdk::env::{ActionMode, EnvConfig, MinSpeed, Preset};
        // Each printed block is an env that reads back as its preset, resolved.
        let text = env_options(None).expect("lists");
        let blocks: Vec<&str> = text.split("\nenv:\n").skip(1).collect();
        assert_eq!(blocks.len(), 4);
        let presets = [
            Preset::Paper,
            Preset::Learnable,
            Preset::LearnableGd,
            Preset::Uneven,
        ];
        for (b, preset) in blocks.iter().zip(presets) {
            let env: EnvConfig = serde_yaml::from_str(&b.replace("\n  ", "\n")[2..])
                .unwrap_or_else(|e| panic!("{e}: {b}"));
            let want = EnvConfig {
                preset,
                ..EnvConfig::default()
            };
            assert_eq!(env.resolved(), want.resolved());
        }
        let learnable: EnvConfig =
            serde_yaml::from_str(&blocks[1].replace("\n  ", "\n")[2..]).expect("parses");
        assert_eq!(learnable.action_mode(), ActionMode::Velocity);
        assert_eq!(learnable.min_speed_mode(), MinSpeed::Endurance);
        assert!(text.contains("  min_speed: zero  # zero | endurance\n"));
        let gd: EnvConfig =
            serde_yaml::from_str(&blocks[2].replace("\n  ", "\n")[2..]).expect("parses");
        assert_eq!(gd.action_mode(), ActionMode::GdSpeed);
        assert!(blocks[2].contains("  gd_rank: oldest  # oldest | nearest | tour\n"));
        assert!(blocks[3]
            .contains("  load: {hot: 3, hot_prob: 0.8, cold_prob: 0.2, moving: true}  # null"));
        // Every listed value (bar the free number) is accepted at its path.
        for (path, values) in ENV_OPTIONS {
            for v in values.iter().filter(|v| !v.contains(' ')) {
                let yaml = match path.split_once('.') {
                    Some((a, b)) => format!("{a}: {{{b}: {v}}}"),
                    None => format!("{path}: {v}"),
                };
                serde_yaml::from_str::<EnvConfig>(&yaml).unwrap_or_else(|e| panic!("{yaml}: {e}"));
            }
        }
        assert!(env_options(Some("learnabel")).is_err());
    }

    use super::*;

    fn yaml(text: &str) -> Value {
        serde_yaml::from_str(text).expect("yaml")
    }

    #[test]
    fn flow_style_reads_back_as_the_same_value() {
        let v = yaml("a: 1\nb: [64, 64]\nc: {kind: tour, speed_mps: 10.0}\nd: 'x, y'\ne: null\n");
        assert_eq!(
            flow(&v),
            "{a: 1, b: [64, 64], c: {kind: tour, speed_mps: 10.0}, d: \"x, y\", e: null}"
        );
        assert_eq!(yaml(&flow(&v)), v);
    }

    #[test]
    fn kinds_singular_plural_and_a_tag_in_their_place() {
        assert_eq!(parse_kind("schedulers").ok(), Some(PluginKind::Scheduler));
        assert_eq!(parse_kind("learner").ok(), Some(PluginKind::Learner));
        crate::plugins::linked();
        let e = parse_kind("sa").expect_err("not a kind").to_string();
        assert!(e.starts_with("unknown plugin kind `sa`"), "{e}");
        assert!(
            e.ends_with("`sa` is a scheduler: `bench list scheduler sa`"),
            "{e}"
        );
    }
}
