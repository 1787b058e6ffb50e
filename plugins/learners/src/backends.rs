//! Every backend trains every learner to the same weights: one test, written once over the
//! [`Learner`] and [`Agent`] interfaces, for PPO, TDL, SAC and TD3, each alone and as a
//! lockstep population, compares `backend: torch` (libtorch and its autograd) with
//! `backend: cpu` (the project's kernels, the hand-derived gradients) after several updates on
//! the two-objective Pendulum, parameter by parameter, to float tolerance. The torch backend's
//! population is the code that `device: cuda` runs (`crate::lockstep`,
//! `crate::offpolicy_lockstep`), so it runs here on every `cargo test`; where a CUDA device is
//! present the torch backend also runs there and is held to the same tolerance.
//!
//! The tolerance: both backends start from the same parameters and draw the same noise, so
//! their weights differ only by the rounding of float32 sums done in another order (an ulp,
//! 6e-8 at these weights' size, a step), carried through the training: measured, at most
//! 1.04e-7 after 24 (PPO, TDL) to 64 (SAC, TD3) updates that moved the weights by 2.1e-2 to
//! 8.5e-2. The bound is 1e-4 of the distance the training moved the weights (asserted above
//! 1e-2), 25 to 80 times the measured difference, so a wrong gradient (a sign, a missing term,
//! a factor of 2), which moves the weights as far as training does, cannot pass. On CUDA,
//! whose kernels sum in yet another order, the bound is 1e-3 of it.

use crate::{Ppo, Sac, Td3, Tdl};
use mecbench_sdk::mo::Pendulum;
use mecbench_sdk::VecEnv;
use mecbench_sdk::{Agent, Backend, BuildContext, EnvFactory, Learner, LearnerInstance, MoEnv};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use tch::Tensor;

/// Each learner's test configuration, under `backend`: small networks, a few updates.
fn learners(backend: Backend) -> Vec<(&'static str, Box<dyn Learner>, usize)> {
    vec![
        ("ppo", Box::new(small_ppo(backend)), 3),
        (
            "tdl",
            Box::new(Tdl {
                steps_per_iter: 256,
                epochs: 2,
                minibatch_size: 64,
                num_envs: 2,
                hidden: vec![16, 16],
                learning_rate: 1e-3,
                backend,
                ..Tdl::default()
            }),
            3,
        ),
        (
            "sac",
            Box::new(Sac {
                learning_starts: 64,
                steps_per_iter: 32,
                batch_size: 32,
                buffer_size: 1000,
                hidden: vec![32, 32],
                learning_rate: 1e-3,
                backend,
                ..Sac::default()
            }),
            4,
        ),
        (
            "td3",
            Box::new(Td3 {
                learning_starts: 64,
                steps_per_iter: 32,
                batch_size: 32,
                buffer_size: 1000,
                hidden: vec![32, 32],
                learning_rate: 1e-3,
                backend,
                ..Td3::default()
            }),
            4,
        ),
    ]
}

/// PPO at the test's small sizes, under `backend`.
fn small_ppo(backend: Backend) -> Ppo {
    Ppo {
        steps_per_iter: 256,
        epochs: 2,
        num_minibatches: 4,
        num_envs: 2,
        hidden: vec![16, 16],
        learning_rate: 1e-3,
        backend,
        ..Ppo::default()
    }
}

/// [`small_ppo`] with the set policy ([`crate::ppo::PolicyShape::Set`]).
fn set_ppo(backend: Backend) -> Ppo {
    Ppo {
        policy: crate::ppo::PolicyShape::Set,
        ..small_ppo(backend)
    }
}

/// The two-objective Pendulum (reward components: the angle and speed cost, the torque cost).
fn pendulum() -> EnvFactory {
    Arc::new(|| Box::new(Pendulum::new(true)) as Box<dyn MoEnv>)
}

/// The weights of the population's tasks (the first alone when not a population).
const WEIGHTS: [[f64; 2]; 3] = [[0.8, 0.2], [0.5, 0.5], [0.1, 0.9]];

fn agent(
    learner: &dyn Learner,
    weight: &[f64],
    seed: u64,
    cuda: bool,
    f: &EnvFactory,
) -> Box<dyn Agent> {
    let env = f();
    let ctx = BuildContext {
        obs_dim: env.obs_dim(),
        act_dim: env.act_dim(),
        num_objectives: env.num_objectives(),
        weight: weight.to_vec(),
        seed,
        cuda,
    };
    match learner.build(&ctx).expect("builds") {
        LearnerInstance::Agent(a) => a,
        _ => panic!("a learning learner builds an agent"),
    }
}

/// Every parameter of `agent`, by file and name, read back from what it saves.
fn parameters(agent: &dyn Agent, dir: &Path) -> BTreeMap<String, Vec<f32>> {
    agent.save(dir).expect("saves");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("reads its folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "ot"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} saved no parameters", dir.display());
    let mut out = BTreeMap::new();
    for f in files {
        let stem = f
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_string();
        for (name, t) in Tensor::load_multi(&f).expect("loads") {
            let t = t.to_device(tch::Device::Cpu).flatten(0, -1);
            out.insert(
                format!("{stem}/{name}"),
                Vec::<f32>::try_from(&t).expect("f32"),
            );
        }
    }
    out
}

/// Trains `learner`'s agents (one, or the population of [`WEIGHTS`] in lockstep) for
/// `iterations` and returns each agent's parameters before and after.
#[allow(clippy::type_complexity)]
fn trained(
    learner: &dyn Learner,
    iterations: usize,
    population: bool,
    cuda: bool,
    dir: &Path,
    f: &EnvFactory,
) -> Vec<(BTreeMap<String, Vec<f32>>, BTreeMap<String, Vec<f32>>)> {
    let n = if population { WEIGHTS.len() } else { 1 };
    let mut agents: Vec<Box<dyn Agent>> = (0..n)
        .map(|k| agent(learner, &WEIGHTS[k], 11 + k as u64, cuda, f))
        .collect();
    let before: Vec<_> = agents
        .iter()
        .enumerate()
        .map(|(k, a)| parameters(a.as_ref(), &dir.join(format!("before{k}"))))
        .collect();
    let mut envs: Vec<VecEnv> = agents
        .iter()
        .enumerate()
        .map(|(k, a)| VecEnv::new(f, a.num_envs(), 40 + k as u64))
        .collect();
    if population {
        let (first, rest) = agents.split_first_mut().expect("agents");
        let reports = first
            .train_lockstep(rest, &mut envs, iterations)
            .expect("the population trains in lockstep")
            .expect("trains");
        assert_eq!(reports.len(), n);
    } else {
        agents[0].train(&mut envs[0], iterations).expect("trains");
    }
    agents
        .iter()
        .zip(before)
        .enumerate()
        .map(|(k, (a, b))| (b, parameters(a.as_ref(), &dir.join(format!("after{k}")))))
        .collect()
}

/// The largest absolute difference between two agents' parameters (same names and shapes).
fn max_diff(a: &BTreeMap<String, Vec<f32>>, b: &BTreeMap<String, Vec<f32>>) -> f64 {
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the backends save the same parameters"
    );
    a.iter()
        .flat_map(|(k, x)| {
            let y = &b[k];
            assert_eq!(x.len(), y.len(), "{k}");
            x.iter().zip(y).map(|(p, q)| (p - q).abs() as f64)
        })
        .fold(0.0, f64::max)
}

/// `torch` (on `cuda` or the CPU) against `cpu`, for every learner, alone and as a population,
/// on the Pendulum; and PPO's set policy on [`crate::testutil::SetPick`].
fn torch_matches_cpu(cuda: bool) {
    tch::set_num_threads(1);
    let tmp = tempfile_dir();
    let mut cpu = learners(Backend::Cpu);
    let mut torch = learners(Backend::Torch);
    cpu.push(("ppo set", Box::new(set_ppo(Backend::Cpu)), 3));
    torch.push(("ppo set", Box::new(set_ppo(Backend::Torch)), 3));
    for ((name, c, iters), (_, t, _)) in cpu.iter().zip(&torch) {
        let f = if name.ends_with("set") {
            crate::testutil::set_pick(4)
        } else {
            pendulum()
        };
        for population in [false, true] {
            let what = format!(
                "{name} {}{}",
                if population { "population" } else { "alone" },
                if cuda { " on CUDA" } else { "" }
            );
            let dir = tmp.join(format!("{name}-{population}"));
            let a = trained(c.as_ref(), *iters, population, false, &dir.join("cpu"), &f);
            let b = trained(t.as_ref(), *iters, population, cuda, &dir.join("torch"), &f);
            for (k, ((a0, a1), (b0, b1))) in a.iter().zip(&b).enumerate() {
                assert_eq!(max_diff(a0, b0), 0.0, "{what}, agent {k}: the same start");
                let moved = max_diff(a0, a1);
                let diff = max_diff(a1, b1);
                eprintln!("{what}, agent {k}: training moved the weights by {moved:.3e}, the backends differ by {diff:.3e}");
                assert!(
                    moved > 1e-2,
                    "{what}, agent {k}: training moved the weights by {moved}"
                );
                let bound = if cuda { 1e-3 } else { 1e-4 } * moved;
                assert!(
                    diff <= bound,
                    "{what}, agent {k}: the backends differ by {diff} (training moved the weights by {moved})"
                );
                if !cuda {
                    assert!(
                        diff > 0.0,
                        "{what}, agent {k}: torch gave cpu's bits: did it run?"
                    );
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A fresh temporary folder (removed by the OS's cleaning of its temp dir; named by process).
fn tempfile_dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mecbench-backends-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn the_torch_backend_trains_every_learner_to_the_cpu_backends_weights() {
    torch_matches_cpu(false);
}

#[test]
fn on_cuda_the_torch_backend_trains_every_learner_to_the_cpu_backends_weights() {
    if !tch::Cuda::is_available() {
        eprintln!("no CUDA device: the CUDA half of the backend test is not run here");
        return;
    }
    torch_matches_cpu(true);
}

#[test]
fn the_cpu_backend_refuses_cuda() {
    let cuda = BuildContext {
        obs_dim: 3,
        act_dim: 1,
        num_objectives: 2,
        weight: vec![0.5, 0.5],
        seed: 1,
        cuda: true,
    };
    for (name, l, _) in learners(Backend::Cpu) {
        let Err(e) = l.build(&cuda) else {
            panic!("{name}: backend cpu built on CUDA");
        };
        let e = e.to_string();
        assert!(
            e.contains("backend") && e.contains("device: cuda"),
            "{name}: {e}"
        );
    }
}

/// The deterministic action of `agent` for `obs`.
fn act(agent: &mut dyn Agent, obs: &[f32], ad: usize) -> Vec<f32> {
    let mut a = vec![0f32; ad];
    agent.act(obs, true, &mut a);
    a
}

#[test]
fn renaming_the_gds_renames_the_set_policys_scores() {
    // A trained set policy (both backends) on 5 GDs: an observation and the same one with
    // the GDs' rows in another order. The scores come back in that order and the speed and
    // the share are the same, bit for bit (the pooling sums in sorted order, each GD's row
    // runs through the same network on its own).
    let gds = 5;
    let f = crate::testutil::set_pick(gds);
    let mut env = f();
    let (od, ad) = (env.obs_dim(), env.act_dim());
    let mut obs = vec![0f32; od];
    env.reset(3, &mut obs);
    let perm = [2usize, 4, 0, 1, 3];
    let mut renamed = obs.clone();
    for (j, &i) in perm.iter().enumerate() {
        let row = crate::testutil::ROW;
        renamed[5 + row * j..5 + row * (j + 1)]
            .copy_from_slice(&obs[5 + row * i..5 + row * (i + 1)]);
    }
    for backend in [Backend::Cpu, Backend::Torch] {
        let mut a = agent(&set_ppo(backend), &[0.5, 0.5], 7, false, &f);
        let mut envs = VecEnv::new(&f, a.num_envs(), 1);
        a.train(&mut envs, 2).expect("trains");
        let x = act(a.as_mut(), &obs, ad);
        let y = act(a.as_mut(), &renamed, ad);
        for (j, &i) in perm.iter().enumerate() {
            assert_eq!(y[j], x[i], "{backend:?}: GD {i}, renamed {j}");
        }
        assert_eq!(y[gds..], x[gds..], "{backend:?}: speed and share");
        // Not a constant policy: the scores differ between GDs.
        assert!(x[..gds].iter().any(|&s| s != x[0]), "{backend:?}: {x:?}");
    }
}

#[test]
fn the_set_policy_learns_to_pick_the_gd_the_reward_asks_for() {
    // SetPick rewards the GD with the largest first feature: chance picks it 1 time in 4;
    // the optimum every time. PPO's set policy, trained on the first objective alone.
    let f = crate::testutil::set_pick(4);
    let mut a = agent(&pick_ppo(), &[1.0, 0.0], 5, false, &f);
    let mut envs = VecEnv::new(&f, a.num_envs(), 2);
    a.train(&mut envs, 30).expect("trains");
    let rate = pick_rate(a.as_mut(), &f, 1, 25);
    eprintln!("the set policy picks the right GD in {rate:.3} of the steps");
    assert!(
        rate >= 0.8,
        "picked the right GD in {rate} of the steps (chance: 0.25)"
    );
}

/// The set policy that learns SetPick: PPO's, hidden [32, 32], 512 steps an iteration on 4
/// copies, learning rate 3e-3.
fn pick_ppo() -> Ppo {
    Ppo {
        steps_per_iter: 512,
        num_envs: 4,
        hidden: vec![32, 32],
        learning_rate: 3e-3,
        policy: crate::ppo::PolicyShape::Set,
        ..Ppo::default()
    }
}

/// The hit rate of `a`'s deterministic policy on `episodes` episodes of `f` (SetPick, its pick
/// counting every `every` steps): the first objective summed over the steps where the pick
/// counts, over those steps' number.
fn pick_rate(a: &mut dyn Agent, f: &EnvFactory, every: usize, episodes: u64) -> f64 {
    let mut env = f();
    let (od, ad) = (env.obs_dim(), env.act_dim());
    let (mut obs, mut r) = (vec![0f32; od], vec![0f64; 2]);
    let (mut hits, mut picks) = (0.0, 0);
    for ep in 0..episodes {
        env.reset(1000 + ep, &mut obs);
        for t in 0.. {
            let x = act(a, &obs, ad);
            let done = env.step(&x, &mut obs, &mut r);
            hits += r[0];
            picks += usize::from(t % every == 0);
            if done {
                break;
            }
        }
    }
    hits / picks as f64
}

#[test]
fn the_decided_log_density_learns_picks_that_count_one_step_in_four() {
    // SetPick's pick counts in steps 0 and 4 of its 8 (the reward asks for the GD with the
    // largest first feature there; chance: 1 in 4), and the env says that the scores decided
    // nothing in the other six. Under `log_density: decided`, PPO's ratio leaves those scores
    // out; the set policy learns the pick on both backends.
    let (gds, every) = (4, 4);
    let f = crate::testutil::sparse_set_pick(gds, every);
    for backend in [Backend::Cpu, Backend::Torch] {
        let ppo = Ppo {
            backend,
            log_density: crate::ppo::LogDensity::Decided,
            ..pick_ppo()
        };
        let mut a = agent(&ppo, &[1.0, 0.0], 5, false, &f);
        let mut envs = VecEnv::new(&f, a.num_envs(), 2);
        a.train(&mut envs, 40).expect("trains");
        let rate = pick_rate(a.as_mut(), &f, every, 50);
        eprintln!("{backend:?}: the right GD in {rate:.3} of the picks that count");
        assert!(rate >= 0.8, "{backend:?}: {rate} (chance: 0.25)");
    }
}

#[test]
fn the_decided_log_density_is_all_where_the_env_does_not_say() {
    // An env without masks (every component counts): `decided` sums the same terms in the
    // same order as `all`, so training is bit for bit the same.
    let f = crate::testutil::set_pick(3);
    let base = Ppo {
        steps_per_iter: 128,
        num_envs: 2,
        hidden: vec![8],
        policy: crate::ppo::PolicyShape::Set,
        ..Ppo::default()
    };
    let decided = Ppo {
        log_density: crate::ppo::LogDensity::Decided,
        ..base.clone()
    };
    let mut out = Vec::new();
    for cfg in [&base, &decided] {
        let mut a = agent(cfg, &[0.5, 0.5], 3, false, &f);
        let mut envs = VecEnv::new(&f, a.num_envs(), 2);
        a.train(&mut envs, 3).expect("trains");
        let mut env = f();
        let mut obs = vec![0f32; env.obs_dim()];
        env.reset(9, &mut obs);
        out.push(act(a.as_mut(), &obs, env.act_dim()));
    }
    assert_eq!(out[0], out[1]);
}
