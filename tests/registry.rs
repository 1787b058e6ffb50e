//! The plugin registry: every plugin crate is linked, every description deserialises from its
//! tag, and the example plugin crate (plugins/random-order) is picked up.

mod common;

use common::run_suite;
use mecbench::sdk::registry::{check_registry, plugins, PluginKind};

/// Every plugin the harness links, as (kind, tag): schedulers, trajectories, learners, each by
/// tag. `bench new` adds its plugin's line here.
const EXPECTED: &[(PluginKind, &str)] = &[
    (PluginKind::Scheduler, "fcfs"),
    (PluginKind::Scheduler, "priority"),
    (PluginKind::Scheduler, "random"),
    (PluginKind::Scheduler, "sa"),
    (PluginKind::Scheduler, "sjf"),
    (PluginKind::Trajectory, "circle"),
    (PluginKind::Trajectory, "random-walk"),
    (PluginKind::Trajectory, "spiral"),
    (PluginKind::Trajectory, "tour"),
    (PluginKind::Learner, "constant"),
    (PluginKind::Learner, "greedy"),
    (PluginKind::Learner, "ppo"),
    (PluginKind::Learner, "sac"),
    (PluginKind::Learner, "td3"),
    (PluginKind::Learner, "tdl"),
];

#[test]
fn every_expected_plugin_is_registered() {
    // Linking the harness links every plugin crate (src/plugins.rs).
    mecbench::plugins::linked();
    let registered: Vec<(PluginKind, &str)> = plugins().iter().map(|p| (p.kind, p.name)).collect();
    let mut expected = EXPECTED.to_vec();
    expected.sort();
    assert_eq!(registered, expected);
}

#[test]
fn descriptions_and_tags_agree() {
    mecbench::plugins::linked();
    let problems = check_registry();
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn the_example_plugin_runs_in_a_suite() {
    let yaml = "name: ex\nseeds: [3]\nenv: {gds: 3, slots: 30}\nframework: {eval_episodes: 1}\nmethods:\n  - {name: r, learner: {kind: greedy}, scheduler: {kind: random}}\n";
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = run_suite(yaml, &tmp.path().join("o"), 1);
    assert_eq!(out.failed, 0);
    assert_eq!(out.records[0].scheduler["kind"], "random");
}
