//! The framework's task selection on an environment whose Pareto front is known
//! (`mecbench_sdk::analytic::Zdt1`, ZDT1 as a one-step episode): the framework with the real
//! PPO learner, `selection: emodrl` (the paper's) against `selection: prediction` (PGMORL's),
//! at the same budget, over 5 seeds; the IGD of each found front against 101 points of the
//! true front. And a prediction-guided run is reproducible.

use mecbench::framework::emo::{self, EmoHooks, EmoOutcome, EmoSettings, PolicyEval};
use mecbench::framework::selection::Selection;
use mecbench::suite::PredictionConfig;
use mecbench_sdk::analytic::Zdt1;
use mecbench_sdk::{
    derive_seed, Agent, BuildContext, EnvFactory, Learner, LearnerInstance, MoEnv, PluginError,
    VecEnv,
};
use std::sync::Arc;

/// A small PPO: 256 one-step episodes per iteration, 4 epochs of 4 minibatches, 16-16 tanh.
const PPO: &str = "kind: ppo
steps_per_iter: 256
epochs: 4
num_minibatches: 4
hidden: [16, 16]
learning_rate: 0.003
";

struct Hooks {
    learner: Box<dyn Learner>,
    factory: EnvFactory,
    seed: u64,
}

impl Hooks {
    fn new(seed: u64) -> Hooks {
        mecbench::plugins::linked();
        Hooks {
            learner: serde_yaml::from_str(PPO).expect("a PPO learner"),
            factory: Arc::new(|| Box::new(Zdt1) as Box<dyn MoEnv>),
            seed,
        }
    }
}

impl EmoHooks for Hooks {
    fn new_agent(&self, weight: &[f64], task: usize) -> Result<Box<dyn Agent>, PluginError> {
        let ctx = BuildContext {
            obs_dim: 1,
            act_dim: 2,
            num_objectives: 2,
            weight: weight.to_vec(),
            seed: derive_seed(self.seed, "agent", task as u64),
            cuda: false,
        };
        match self.learner.build(&ctx)? {
            LearnerInstance::Agent(a) => Ok(a),
            _ => Err(PluginError::Unsupported("PPO builds an agent".into())),
        }
    }
    fn train_envs(&self, agent: &dyn Agent, generation: usize, task: usize) -> VecEnv {
        let stream = (generation as u64) << 32 | task as u64;
        VecEnv::new(
            &self.factory,
            agent.num_envs(),
            derive_seed(self.seed, "train", stream),
        )
    }
    fn evaluate(&self, agent: &mut dyn Agent) -> PolicyEval {
        // One step of the deterministic policy: the environment has no randomness.
        let mut a = [0f32; 2];
        agent.act(&[1.0], true, &mut a);
        let f = Zdt1::costs(&a);
        PolicyEval {
            objectives: f.to_vec(),
            returns: vec![-f[0], -f[1]],
            steps: 1,
        }
    }
    fn progress(&self, _: String) {}
}

/// The budget: N_p = 5, M_w = 10, G = 10 generations of 4 iterations (50 iterations, 12,800
/// steps per task); reference (1.1, 1.1) for the run and the selection (the front lies in
/// [0, 1]^2).
fn settings(selection: Selection) -> EmoSettings {
    EmoSettings {
        tasks: 5,
        warmup_iters: 10,
        generations: 10,
        iters_per_generation: 4,
        buffer_bins: 10,
        buffer_size: 2,
        clusters: 3,
        reference: Some(vec![1.1, 1.1]),
        selection,
        prediction: PredictionConfig::default(),
        extreme_iters: None,
    }
}

fn run(selection: Selection, seed: u64) -> EmoOutcome {
    emo::run(&settings(selection), 2, seed, &Hooks::new(seed)).expect("the framework runs")
}

fn front(out: &EmoOutcome) -> Vec<Vec<f64>> {
    out.front.iter().map(|m| m.objectives.clone()).collect()
}

#[test]
fn prediction_guided_selection_finds_a_front_nearer_the_true_one() {
    let truth = Zdt1::front(101);
    let mut igd = [Vec::new(), Vec::new()];
    let mut steps = [Vec::new(), Vec::new()];
    for seed in 1..=5u64 {
        for (k, sel) in [Selection::Emodrl, Selection::Prediction]
            .into_iter()
            .enumerate()
        {
            let out = run(sel, seed);
            igd[k].push(mecbench_pareto::igd(&front(&out), &truth).expect("an IGD"));
            steps[k].push(out.env_steps);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!(
        "IGD over seeds 1-5: emodrl {:?} (mean {:.4}), prediction {:?} (mean {:.4}); env steps {:?} / {:?}",
        igd[0],
        mean(&igd[0]),
        igd[1],
        mean(&igd[1]),
        steps[0],
        steps[1]
    );
    // The same budget: the same training steps, the prediction's 5 extra evaluations of the
    // fresh policies (one step each) aside.
    for (a, b) in steps[0].iter().zip(&steps[1]) {
        assert!(b.abs_diff(*a) <= 5, "{a} vs {b}");
    }
    // Lower on every seed, hence in the mean (measured: 0.0068 / 0.0046 / 0.0050 / 0.0036 /
    // 0.0053 against 0.0272 / 0.0275 / 0.0273 / 0.0358 / 0.0267).
    for (p, e) in igd[1].iter().zip(&igd[0]) {
        assert!(p < e, "prediction {:?} vs emodrl {:?}", igd[1], igd[0]);
    }
    assert!(mean(&igd[1]) < mean(&igd[0]));
}

const SUITE: &str = "name: sel
seeds: [1]
env: {gds: 3, area_m: [300, 300], slots: 20}
framework: {eval_episodes: 1, tasks: 3, warmup_iters: 2, generations: 1}
methods:
  - {name: tdl, learner: {kind: tdl, steps_per_iter: 64, epochs: 2, minibatch_size: 32, hidden: [8]}}
";

fn parse(text: &str) -> Result<mecbench::suite::LoadedSuite, String> {
    mecbench::plugins::linked();
    mecbench::suite::parse(text, std::path::Path::new("sel.yaml")).map_err(|e| e.to_string())
}

#[test]
fn the_option_parses_and_the_default_changes_no_cell() {
    let plain = parse(SUITE).expect("parses");
    assert_eq!(plain.suite.framework.selection, Selection::Emodrl);
    // The default is left out of the resolved suite and of the cell hash: a suite that spells
    // it out is the same cell as one that does not (existing results keep their hashes).
    let with =
        |block: &str| SUITE.replace("generations: 1}", &format!("generations: 1, {block}}}"));
    let spelled = parse(&with("selection: emodrl")).expect("parses");
    let hash = |l: &mecbench::suite::LoadedSuite| mecbench::suite::cells(&l.suite)[0].hash.clone();
    assert_eq!(hash(&plain), hash(&spelled));
    assert!(!plain.suite.to_resolved_yaml().contains("selection"));
    assert!(!plain
        .suite
        .to_resolved_yaml()
        .contains("num_weight_candidates"));
    // `prediction` is another cell, and its parameters are resolved with PGMORL's defaults.
    let pred = parse(&with("selection: prediction")).expect("parses");
    assert_eq!(pred.suite.framework.selection, Selection::Prediction);
    assert_eq!(pred.suite.framework.prediction, PredictionConfig::default());
    assert_eq!(pred.suite.framework.prediction.num_weight_candidates, 7);
    assert_eq!(pred.suite.framework.prediction.sparsity, 1.0);
    assert_ne!(hash(&plain), hash(&pred));
    let resolved = pred.suite.to_resolved_yaml();
    assert!(resolved.contains("selection: prediction"), "{resolved}");
    let again = parse(&resolved).expect("the resolved suite parses");
    assert_eq!(again.suite.framework, pred.suite.framework);
    let tuned = parse(&with(
        "selection: prediction, prediction: {num_weight_candidates: 11, sparsity: 0.5}",
    ))
    .expect("parses");
    assert_eq!(tuned.suite.framework.prediction.num_weight_candidates, 11);
    assert_eq!(tuned.suite.framework.prediction.sparsity, 0.5);
}

#[test]
fn bad_selection_settings_are_errors_with_their_place() {
    let with =
        |block: &str| SUITE.replace("generations: 1}", &format!("generations: 1, {block}}}"));
    let e = parse(&with("selection: pgmorl")).expect_err("an unknown selection");
    assert!(e.starts_with("sel.yaml:4:"), "{e}");
    assert!(e.contains("framework.selection"), "{e}");
    assert!(e.contains("emodrl") && e.contains("prediction"), "{e}");
    let e = parse(&with("prediction: {num_weight_candidates: 1}")).expect_err("one candidate");
    assert!(
        e.contains("framework.prediction.num_weight_candidates"),
        "{e}"
    );
    assert!(e.contains("at least 2"), "{e}");
    let e = parse(&with("prediction: {sparsity: -1}")).expect_err("a negative alpha");
    assert!(e.contains("framework.prediction.sparsity"), "{e}");
    let e = parse(&with("prediction: {alpha: 1}")).expect_err("an unknown key");
    assert!(e.contains("alpha"), "{e}");
    // PGMORL's selection is two-objective: a framework method on one-objective Pendulum is
    // refused before anything runs.
    let one = SUITE
        .replace("generations: 1}", "generations: 1, selection: prediction}")
        .replace(
            "env: {gds: 3, area_m: [300, 300], slots: 20}",
            "env: {kind: pendulum}",
        );
    let e = parse(&one).expect_err("one objective");
    assert!(
        e.contains("framework.selection") && e.contains("two objectives"),
        "{e}"
    );
}

#[test]
fn a_prediction_guided_run_is_reproducible() {
    let a = run(Selection::Prediction, 7);
    let b = run(Selection::Prediction, 7);
    assert_eq!(front(&a), front(&b));
    let weights = |o: &EmoOutcome| -> Vec<Vec<Vec<f64>>> {
        o.generations
            .iter()
            .map(|g| g.tasks.iter().map(|t| t.weight.clone()).collect())
            .collect()
    };
    assert_eq!(weights(&a), weights(&b));
    // The selection did leave the lattice: some generation trained a weight that is none of
    // the five evenly spread ones, and every generation trained 5 tasks.
    let lattice = mecbench_pareto::even_weights(5, 2);
    assert!(a.generations[1..].iter().all(|g| g.tasks.len() == 5));
    assert!(a.generations[1..]
        .iter()
        .flat_map(|g| &g.tasks)
        .any(|t| !lattice.contains(&t.weight)));
    // Every trained task after the warm-up carries its prediction and its parent's costs.
    assert!(a.generations[1..]
        .iter()
        .flat_map(|g| &g.tasks)
        .all(|t| t.predicted.is_some() && t.parent.is_some()));
}

/// The tasks' iterations go to whichever thread is free (`framework::chains`), so the schedule
/// changes with the thread count; the run must not: one thread and three give the same bits.
#[test]
fn a_run_gives_the_same_bits_on_one_thread_and_on_three() {
    let on = |threads: usize| -> EmoOutcome {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a pool")
            .install(|| run(Selection::Prediction, 11))
    };
    let (a, b) = (on(1), on(3));
    assert_eq!(front(&a), front(&b));
    let record = |o: &EmoOutcome| -> Vec<(f64, Vec<Vec<f64>>, u64)> {
        o.generations
            .iter()
            .map(|g| {
                let costs = g.tasks.iter().map(|t| t.objectives.clone()).collect();
                (g.hypervolume, costs, g.env_steps)
            })
            .collect()
    };
    assert_eq!(record(&a), record(&b));
    assert_eq!(a.generations.len(), 11);
}
