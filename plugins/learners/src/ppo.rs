//! `ppo`: multi-objective PPO, the policy optimiser of PGMORL's MOPG (Xu et al. 2020) and of the
//! paper's rival EMO-PPO-SA: a clipped surrogate (Schulman et al. 2017, eq. 7) on the weighted
//! advantage A_w = w . A of a vector critic (paper eq. 24), GAE (Schulman et al. 2016), a
//! state-independent log-std diagonal Gaussian, observation and per-objective return
//! normalisation (see `normalise`).

use crate::onpolicy::{Core, OnPolicy, OnPolicyAgent};
use crate::policy::ActorCritic;
use crate::rollout::Rollout;
use crate::validate::{check_losses, hidden_layers, invalid};
use crate::{advantage, fused, lockstep, rollout};
use mecbench_backend::heads::{clipped_surrogate, squared_error, Gaussian};
use mecbench_backend::set::{SetActorCritics, SetLayout};
use mecbench_backend::{AcDims, AcGrads, ActorCritics, AdamStep};
use mecbench_nn::nn::{self as snn, Activation};
use mecbench_nn::optim::{AdamConfig, FlatAdam};
use mecbench_sdk::{
    validate, Backend, BuildContext, Learner, LearnerInstance, LearnerWorkload, PluginError, VecEnv,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tch::Tensor;

/// Multi-objective PPO. Defaults are PGMORL's (docs/algorithms.md, "MOPG").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ppo {
    /// Adam learning rate (formerly `lr`).
    #[serde(alias = "lr", deserialize_with = "validate::positive")]
    pub learning_rate: f64,
    /// Adam's epsilon (PGMORL: 1e-5; formerly `eps`).
    #[serde(alias = "eps", deserialize_with = "validate::positive")]
    pub adam_eps: f64,
    /// Discount factor gamma.
    #[serde(deserialize_with = "validate::unit_open")]
    pub gamma: f64,
    /// Advantages by GAE (true) or by plain discounted returns minus the critic (false).
    pub use_gae: bool,
    /// GAE's lambda.
    #[serde(deserialize_with = "validate::probability")]
    pub gae_lambda: f64,
    /// Clip range epsilon of the surrogate: ratios outside [1 - eps, 1 + eps] get no gradient.
    #[serde(deserialize_with = "validate::positive")]
    pub clip_param: f64,
    /// Weight of the value loss 0.5 (V - R)^2 in the total loss.
    #[serde(deserialize_with = "validate::non_negative")]
    pub value_loss_coef: f64,
    /// Weight of the entropy bonus (PGMORL: 0).
    #[serde(deserialize_with = "validate::non_negative")]
    pub entropy_coef: f64,
    /// Global gradient-norm clip.
    #[serde(deserialize_with = "validate::positive")]
    pub max_grad_norm: f64,
    /// Environment steps per iteration, over all env copies.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub steps_per_iter: usize,
    /// Passes over each batch.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub epochs: usize,
    /// Minibatches per pass over the batch (formerly `minibatches`); each holds
    /// steps_per_iter / num_minibatches rows. TDL sets the size instead (`minibatch_size`).
    #[serde(alias = "minibatches", deserialize_with = "validate::at_least_one")]
    pub num_minibatches: usize,
    /// Environment copies stepped together.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub num_envs: usize,
    /// Hidden layer sizes of the actor and of the critic.
    #[serde(deserialize_with = "hidden_layers")]
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Initial log standard deviation of the Gaussian (PGMORL: 0, sigma = 1; formerly
    /// `log_std_init`).
    #[serde(alias = "log_std_init", deserialize_with = "validate::finite")]
    pub init_log_std: f64,
    /// The Gaussian's initial mean action, one value per action dimension (absent: the
    /// near-zero mean of the default initialisation). A warm start from a constant-action
    /// heuristic: the actor's output bias is set to it, so the first policy's mean action is
    /// that heuristic's (plus 0.01 of the last layer's product). Written out only when given,
    /// so the cells without it keep their hashes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init_action_mean: Option<Vec<f64>>,
    /// Which arithmetic trains it: `auto` (the project's CPU kernels on the CPU, libtorch on
    /// CUDA), `cpu` or `torch` ([`mecbench_sdk::Backend`]). Written out only when not `auto`,
    /// so the cells without it keep their hashes.
    #[serde(skip_serializing_if = "Backend::is_auto")]
    pub backend: Backend,
    /// The policy's shape: `flat` (one network over the whole observation) or `set` (one
    /// network shared by the GDs scores each from its own row, the readout of
    /// [`mecbench_backend::set`]; for `action: gd-score` with `observation.gd_set: true`).
    /// Written out only when `set`, so the cells without it keep their hashes.
    #[serde(skip_serializing_if = "PolicyShape::is_flat")]
    pub policy: PolicyShape,
    /// Which action components the surrogate's log-density covers: `all`, or `decided`: at
    /// each step only those the env says decided something ([`mecbench_sdk::MoEnv::decided`]:
    /// under `action: gd-score`, the scores only where a target was picked, and only the
    /// candidates'), so that the scores that changed nothing add no noise to the ratio.
    /// Written out only when `decided`, so the cells without it keep their hashes.
    #[serde(skip_serializing_if = "LogDensity::is_all")]
    pub log_density: LogDensity,
}

/// Which action components PPO's log-density sums over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LogDensity {
    /// Every component at every step.
    #[default]
    All,
    /// At each step the components that decided something there ([`mecbench_sdk::MoEnv::decided`];
    /// every component where the env does not say).
    Decided,
}

impl LogDensity {
    /// Whether it is the default, `all`.
    pub fn is_all(&self) -> bool {
        *self == LogDensity::All
    }
}

/// The shape of an on-policy learner's networks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyShape {
    /// One actor and one critic over the whole observation.
    #[default]
    Flat,
    /// A set policy over the GDs: one network scores every GD from its own features and the
    /// pooled ones, the speed and the upload share and the values are means of its rows'
    /// outputs ([`mecbench_backend::set`]); renaming the GDs renames the scores.
    Set,
}

impl PolicyShape {
    /// Whether it is the default, `flat`.
    pub fn is_flat(&self) -> bool {
        *self == PolicyShape::Flat
    }
}

impl Default for Ppo {
    fn default() -> Self {
        Ppo {
            learning_rate: 3e-4,
            adam_eps: 1e-5,
            gamma: 0.995,
            use_gae: true,
            gae_lambda: 0.95,
            clip_param: 0.2,
            value_loss_coef: 0.5,
            entropy_coef: 0.0,
            max_grad_norm: 0.5,
            steps_per_iter: 2048,
            epochs: 10,
            num_minibatches: 32,
            num_envs: 4,
            hidden: vec![64, 64],
            activation: Activation::Tanh,
            init_log_std: 0.0,
            init_action_mean: None,
            backend: Backend::Auto,
            policy: PolicyShape::Flat,
            log_density: LogDensity::All,
        }
    }
}

mecbench_sdk::register_plugin! {
    kind: Learner,
    name: "ppo",
    config: Ppo,
    summary: "multi-objective PPO: clipped surrogate on w . A of a vector critic, GAE",
    params: [
        "learning_rate" => "Adam learning rate (3e-4)",
        "adam_eps" => "Adam epsilon (1e-5)",
        "gamma" => "discount factor (0.995)",
        "use_gae" => "advantages by GAE, else discounted returns minus the critic (true)",
        "gae_lambda" => "GAE lambda (0.95)",
        "clip_param" => "surrogate clip range (0.2)",
        "value_loss_coef" => "value loss weight (0.5)",
        "entropy_coef" => "entropy bonus weight (0)",
        "max_grad_norm" => "gradient norm clip (0.5)",
        "steps_per_iter" => "env steps per iteration, over all copies (2048)",
        "epochs" => "passes over each batch (10)",
        "num_minibatches" => "minibatches per pass (32)",
        "num_envs" => "env copies stepped together (4)",
        "hidden" => "hidden layer sizes of actor and critic ([64, 64])",
        "activation" => "hidden activation, tanh or relu (tanh)",
        "init_log_std" => "initial log-std of the Gaussian (0)",
        "init_action_mean" => "initial mean action, one value per action dimension (absent: near 0)",
        "backend" => "auto, cpu (the project's kernels, CPU only) or torch (libtorch) (auto)",
        "policy" => "flat, or set: one network shared by the GDs scores each (action: gd-score, observation.gd_set) (flat)",
        "log_density" => "all, or decided: the ratio counts only the components that decided (gd-score: the candidates' scores at a pick) (all)",
    ],
}

#[typetag::serde(name = "ppo")]
impl Learner for Ppo {
    fn build(&self, ctx: &BuildContext) -> Result<LearnerInstance, PluginError> {
        Ok(LearnerInstance::Agent(Box::new(PpoAgent::new(
            self.clone(),
            ctx,
        )?)))
    }

    fn workload(&self) -> LearnerWorkload {
        LearnerWorkload {
            num_envs: self.num_envs,
            hidden: self.hidden.clone(),
            replay: 0,
            steps_per_iter: self.steps_per_iter,
            ..LearnerWorkload::default()
        }
    }
}

/// The PPO clipped surrogate loss (Schulman et al. 2017, eq. 7, negated for minimisation):
/// -mean(min(rho A, clip(rho, 1 - eps, 1 + eps) A)) for probability ratios `ratio` rho, in
/// libtorch: the oracle of [`clipped_surrogate`]'s gradient (tests).
#[cfg(test)]
pub(crate) fn clipped_surrogate_loss(ratio: &Tensor, adv: &Tensor, clip: f64) -> Tensor {
    -surrogate_terms(ratio, adv, clip).mean(tch::Kind::Float)
}

/// min(rho A, clip(rho, 1 - eps, 1 + eps) A) per entry.
#[cfg(test)]
fn surrogate_terms(ratio: &Tensor, adv: &Tensor, clip: f64) -> Tensor {
    let surr1 = ratio * adv;
    let surr2 = ratio.clamp(1.0 - clip, 1.0 + clip) * adv;
    surr1.minimum(&surr2)
}

/// The log-density of a diagonal Gaussian without its constant, per row (`[B, 1]`):
/// -0.5 sum(((a - mu) / sigma)^2) - sum(log sigma), in libtorch: the oracle of
/// [`Gaussian::log_density`] (tests).
#[cfg(test)]
pub(crate) fn log_density(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    ((actions - mean) / log_std.exp())
        .square()
        .sum_dim_intlist(-1, true, tch::Kind::Float)
        * -0.5
        - log_std.sum_dim_intlist(-1, true, tch::Kind::Float)
}

/// A PPO agent built by [`Ppo`]: the shared on-policy agent running PPO's update.
pub type PpoAgent = OnPolicyAgent<Ppo>;

/// PPO's state-independent log-std (a trainable variable of the shared core).
fn log_std(core: &Core) -> &Tensor {
    core.log_std.as_ref().expect("ppo has a log-std")
}

/// sigma = exp(log_std) as plain values.
fn ppo_sigma(core: &Core) -> Vec<f32> {
    core.expand_sigma(mecbench_nn::nn::to_vec(&log_std(core).exp()))
}

/// Each agent's losses by name, or the update's error.
type PopulationLosses = Result<Vec<Vec<(String, f64)>>, PluginError>;

/// [`update`] on `pop`, or on the set policy over it ([`SetActorCritics`]) when `set` is
/// given; the backend comes back with the losses.
fn update_on<P: ActorCritics>(
    cfg: &Ppo,
    pop: P,
    set: Option<SetLayout>,
    cores: &mut [&mut Core],
    ros: &[Rollout],
    lrs: &[f64],
) -> (P, PopulationLosses) {
    match set {
        None => {
            let mut pop = pop;
            let losses = update(cfg, &mut pop, cores, ros, lrs);
            (pop, losses)
        }
        Some(l) => {
            let mut s = SetActorCritics::new(pop, l);
            let losses = update(cfg, &mut s, cores, ros, lrs);
            (s.into_inner(), losses)
        }
    }
}

/// The standardised weighted advantages A_w (paper eq. 24) and the critic's returns of a
/// rollout `ro` whose critic values are `values` (and `last_values` after its last step).
fn targets(
    cfg: &Ppo,
    core: &Core,
    ro: &rollout::Rollout,
    values: &[f64],
    last_values: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let (n, m) = (ro.n, core.dims.m);
    let (adv, returns) = if cfg.use_gae {
        let adv = advantage::gae(
            &ro.rewards,
            values,
            &ro.dones,
            last_values,
            (n, m),
            cfg.gamma,
            cfg.gae_lambda,
        );
        let ret = adv
            .iter()
            .zip(values)
            .map(|(a, v)| a + v)
            .collect::<Vec<_>>();
        (adv, ret)
    } else {
        let ret =
            advantage::discounted_returns(&ro.rewards, &ro.dones, last_values, n, m, cfg.gamma);
        let adv = ret
            .iter()
            .zip(values)
            .map(|(r, v)| r - v)
            .collect::<Vec<_>>();
        (adv, ret)
    };
    let mut aw = advantage::weighted_advantages(&adv, &core.weight, &core.norm.ret_scale());
    advantage::standardise(&mut aw);
    (aw, returns)
}

/// One minibatch's rows of one agent.
#[derive(Default)]
struct Minibatch {
    obs: Vec<f32>,
    act: Vec<f32>,
    /// Under `log_density: decided`, which components count, `b x ad` (else empty).
    mask: Vec<f32>,
    logp: Vec<f32>,
    adv: Vec<f32>,
    ret: Vec<f32>,
}

/// PPO's update, its one definition, over any backend ([`ActorCritics`]) and for a population
/// of `pop.agents()` agents (agent i: `cores[i]`, its rollout `ros[i]`, its step size
/// `lrs[i]`; one agent is a population of one): the evaluation of each rollout by the networks
/// that collected it, the targets, then `epochs` passes of minibatches, each agent in its own
/// order from its own RNG. Each minibatch step is the heads of [`mecbench_backend::heads`] on
/// the networks' outputs (the Gaussian log-density, the clipped surrogate, the entropy bonus,
/// the value loss: forward and gradient), then the backend's step (backward from the heads'
/// gradients, the gradient-norm clip, Adam). Returns each agent's losses (policy, value, std).
fn update<P: ActorCritics>(
    cfg: &Ppo,
    pop: &mut P,
    cores: &mut [&mut Core],
    ros: &[Rollout],
    lrs: &[f64],
) -> Result<Vec<Vec<(String, f64)>>, PluginError> {
    let AcDims { od, ad, m } = pop.dims();
    let na = pop.agents();
    let (rows, n) = (ros[0].len(), ros[0].n);
    let no_log_std = || PluginError::Training("ppo: no log-std".into());

    // The evaluation by the networks that collected the rollouts, and the targets.
    let obs: Vec<&[f32]> = ros.iter().map(|r| r.obs.as_slice()).collect();
    let ev = pop.evaluate(&obs, rows, true, true);
    let last: Vec<&[f32]> = ros.iter().map(|r| r.last_obs.as_slice()).collect();
    let lv = pop.evaluate(&last, n, false, true);
    let log_std = pop.log_std().ok_or_else(no_log_std)?;
    let mut z = vec![0f32; ad];
    let mut data = Vec::with_capacity(na);
    for i in 0..na {
        let g = Gaussian::new(&log_std[i]);
        let (act, mean) = (&ros[i].actions, &ev.means[i]);
        let old_logp: Vec<f32> = (0..rows)
            .map(|r| {
                let ra = r * ad..(r + 1) * ad;
                match mask_of(cfg, &ros[i]) {
                    None => g.log_density(&act[ra.clone()], &mean[ra], &mut z),
                    Some(mask) => g.masked_log_density(
                        &act[ra.clone()],
                        &mean[ra.clone()],
                        (&mask[ra], &log_std[i]),
                        &mut z,
                    ),
                }
            })
            .collect();
        let values: Vec<f64> = ev.values[i].iter().map(|&v| f64::from(v)).collect();
        let last_values: Vec<f64> = lv.values[i].iter().map(|&v| f64::from(v)).collect();
        let (aw, returns) = targets(cfg, cores[i], &ros[i], &values, &last_values);
        data.push((old_logp, aw, returns));
    }

    let mb_size = (rows / cfg.num_minibatches).max(1);
    // The critic's loss 0.5 * sum over objectives of the batch-mean squared error is
    // m * 0.5 * (mean over all entries); its weight folded into its gradient.
    let vl_scale = m as f64 * 0.5;
    let mut mbs: Vec<Minibatch> = (0..na).map(|_| Minibatch::default()).collect();
    let (mut dmean, mut dvalue, mut dls) = (
        vec![Vec::new(); na],
        vec![Vec::new(); na],
        vec![Vec::new(); na],
    );
    let mut sums = vec![(0.0f64, 0.0f64); na];
    let mut count = 0usize;
    for _ in 0..cfg.epochs {
        let orders: Vec<Vec<i64>> = cores
            .iter_mut()
            .map(|c| {
                rollout::minibatches(rows, mb_size, &mut c.rng)
                    .into_iter()
                    .flatten()
                    .collect()
            })
            .collect();
        let size = orders[0].len().min(mb_size);
        for k in 0..orders[0].len() / size {
            for (i, (mb, order)) in mbs.iter_mut().zip(&orders).enumerate() {
                let (old_logp, aw, returns) = &data[i];
                let ro = &ros[i];
                mb.obs.clear();
                mb.act.clear();
                mb.mask.clear();
                mb.logp.clear();
                mb.adv.clear();
                mb.ret.clear();
                for &r in &order[k * size..(k + 1) * size] {
                    let r = r as usize;
                    mb.obs.extend_from_slice(&ro.obs[r * od..(r + 1) * od]);
                    mb.act.extend_from_slice(&ro.actions[r * ad..(r + 1) * ad]);
                    if let Some(mask) = mask_of(cfg, ro) {
                        mb.mask.extend_from_slice(&mask[r * ad..(r + 1) * ad]);
                    }
                    mb.logp.push(old_logp[r]);
                    mb.adv.push(aw[r] as f32);
                    mb.ret
                        .extend(returns[r * m..(r + 1) * m].iter().map(|&x| x as f32));
                }
            }
            let b = size;
            let x: Vec<&[f32]> = mbs.iter().map(|mb| mb.obs.as_slice()).collect();
            let log_std = pop.log_std().ok_or_else(no_log_std)?;
            let out = pop.forward(&x, b, true);
            for i in 0..na {
                let (pl, mse) = minibatch_heads(
                    cfg,
                    &mbs[i],
                    (&out.means[i], &out.values[i], &log_std[i]),
                    (ad, m, b),
                    (&mut dmean[i], &mut dvalue[i], &mut dls[i]),
                );
                sums[i].0 += f64::from(pl);
                sums[i].1 += f64::from(mse) * vl_scale;
            }
            let grads = AcGrads {
                dmean: &dmean,
                dvalue: Some(&dvalue),
                dlog_std: Some(&dls),
            };
            let step = AdamStep {
                lr: lrs,
                max_grad_norm: Some(cfg.max_grad_norm),
            };
            pop.step(&x, b, &grads, &step);
            count += 1;
        }
    }
    let log_std = pop.log_std().ok_or_else(no_log_std)?;
    Ok(sums
        .iter()
        .zip(&log_std)
        .map(|(&(pl, vl), ls)| {
            let std_mean = ls.iter().map(|l| f64::from(l.exp())).sum::<f64>() / ls.len() as f64;
            vec![
                ("policy".into(), pl / count.max(1) as f64),
                ("value".into(), vl / count.max(1) as f64),
                ("std".into(), std_mean),
            ]
        })
        .collect())
}

/// The rollout's masks of the components that decided ([`Rollout::decided`]) under
/// `log_density: decided`, else `None`.
fn mask_of<'a>(cfg: &Ppo, ro: &'a Rollout) -> Option<&'a [f32]> {
    (cfg.log_density == LogDensity::Decided).then_some(ro.decided.as_slice())
}

/// PPO's loss heads on one agent's minibatch of `b` rows (`mb`) given its networks' outputs
/// (`mean`, `b x ad`; `value`, `b x m`) and its log-std: the Gaussian log-density, the clipped
/// surrogate, the entropy bonus and the value loss, each forward and gradient by
/// [`mecbench_backend::heads`]. Writes d loss / d mean, d loss / d value and d loss / d log-std,
/// where loss = -mean(surrogate) + m/2 mean((V - R)^2) value_loss_coef - entropy_coef H, and
/// returns (policy loss, mean squared value error).
fn minibatch_heads(
    cfg: &Ppo,
    mb: &Minibatch,
    (mean, value, log_std): (&[f32], &[f32], &[f32]),
    (ad, m, b): (usize, usize, usize),
    (dmean, dvalue, dls): (&mut Vec<f32>, &mut Vec<f32>, &mut Vec<f32>),
) -> (f32, f32) {
    let g = Gaussian::new(log_std);
    let (lo, hi) = ((1.0 - cfg.clip_param) as f32, (1.0 + cfg.clip_param) as f32);
    let inv_b = 1.0 / b as f32;
    let vl_scale = m as f64 * 0.5;
    let dv = (vl_scale * cfg.value_loss_coef) as f32 * 2.0 / (b * m) as f32;
    dmean.resize(b * ad, 0.0);
    dvalue.resize(b * m, 0.0);
    dls.clear();
    dls.resize(ad, 0.0);
    let mut z = vec![0f32; ad];
    let (mut pl, mut mse) = (0f32, 0f32);
    for r in 0..b {
        let (ra, rm) = (r * ad..(r + 1) * ad, r * m..(r + 1) * m);
        if mb.mask.is_empty() {
            let logp = g.log_density(&mb.act[ra.clone()], &mean[ra.clone()], &mut z);
            let (term, dlogp) = clipped_surrogate(logp, mb.logp[r], mb.adv[r], lo, hi, inv_b);
            pl -= term;
            g.log_density_grad(dlogp, &z, &mut dmean[ra], dls);
        } else {
            let mask = &mb.mask[ra.clone()];
            let (a, mu) = (&mb.act[ra.clone()], &mean[ra.clone()]);
            let logp = g.masked_log_density(a, mu, (mask, log_std), &mut z);
            let (term, dlogp) = clipped_surrogate(logp, mb.logp[r], mb.adv[r], lo, hi, inv_b);
            pl -= term;
            g.masked_log_density_grad(dlogp, &z, mask, &mut dmean[ra], dls);
        }
        squared_error(
            &value[rm.clone()],
            &mb.ret[rm.clone()],
            dv,
            &mut dvalue[rm],
            &mut mse,
        );
    }
    Gaussian::entropy_grad(cfg.entropy_coef as f32, dls);
    (pl * inv_b, mse / (b * m) as f32)
}

impl Ppo {
    /// One iteration of one agent: a batch of `steps_per_iter` steps, then [`update`] on its
    /// backend.
    fn iterate_one(
        &self,
        core: &mut Core,
        opt: &mut FlatAdam,
        ro: &Rollout,
    ) -> Result<Vec<(String, f64)>, PluginError> {
        let lr = [opt.lr()];
        let set = core.set;
        let mut losses = if core.fused {
            let ac = fused::take(core, opt)?;
            let (ac, losses) = update_on(
                self,
                ac,
                set,
                &mut [&mut *core],
                std::slice::from_ref(ro),
                &lr,
            );
            fused::put(ac, core, opt)?;
            losses?
        } else {
            let pop = lockstep::PopNet::gather(&[&*core], &[&*opt])?;
            let (pop, losses) = update_on(
                self,
                pop,
                set,
                &mut [&mut *core],
                std::slice::from_ref(ro),
                &lr,
            );
            pop.scatter(&mut [&mut *opt]);
            core.iteration += 1;
            core.refresh_cpu()?;
            losses?
        };
        check_losses(losses.pop().unwrap_or_default())
    }
}

/// Parameter combinations that cannot work.
fn check(cfg: &Ppo) -> Result<(), PluginError> {
    if cfg.num_envs > cfg.steps_per_iter {
        return Err(invalid("ppo", "num_envs", "exceeds steps_per_iter"));
    }
    if cfg.num_minibatches > cfg.steps_per_iter {
        return Err(invalid("ppo", "num_minibatches", "exceeds steps_per_iter"));
    }
    if let Some(m) = &cfg.init_action_mean {
        if let Some(x) = m.iter().find(|x| !x.is_finite()) {
            return Err(invalid(
                "ppo",
                "init_action_mean",
                format!("must hold finite numbers, got {x}"),
            ));
        }
    }
    Ok(())
}

/// Sets the actor's output bias (member 0 of the last layer of [`ActorCritic`]) to `mean`, one
/// value per action dimension, and refreshes the CPU copy of the actor.
fn set_initial_mean(core: &mut Core, mean: &[f64]) -> Result<(), PluginError> {
    let ad = core.dims.ad;
    if mean.len() != ad {
        return Err(invalid(
            "ppo",
            "init_action_mean",
            format!("has {} entries for {ad} action dimensions", mean.len()),
        ));
    }
    let name = format!(
        "{}.bias",
        snn::last_layer(ActorCritic::PREFIX, core.hidden.len() + 1)
    );
    let vars = core.vs.variables();
    let bias = vars.get(&name).ok_or_else(|| {
        PluginError::Training(format!("ppo: the actor's output bias `{name}` is missing"))
    })?;
    let values: Vec<f32> = mean.iter().map(|&x| x as f32).collect();
    let t = Tensor::from_slice(&values)
        .to_device(core.device)
        .view([1, ad as i64]);
    tch::no_grad(|| {
        bias.select(0, 0).narrow(1, 0, ad as i64).copy_(&t);
    });
    core.refresh_cpu()
}

impl OnPolicy for Ppo {
    const KIND: &'static str = "ppo";

    fn num_envs(&self) -> usize {
        self.num_envs
    }

    fn build_core(&self, ctx: &BuildContext) -> Result<Core, PluginError> {
        check(self)?;
        let mut core = Core::new(
            "ppo",
            ctx,
            &self.hidden,
            self.activation,
            Some(self.init_log_std),
            self.backend,
            self.policy == PolicyShape::Set,
        )?;
        if let Some(m) = &self.init_action_mean {
            if core.set.is_some() {
                return Err(invalid(
                    "ppo",
                    "init_action_mean",
                    "is for the flat policy (the set policy's actions are read out of its rows)",
                ));
            }
            set_initial_mean(&mut core, m)?;
        }
        Ok(core)
    }

    fn optimiser(&self, core: &Core) -> Result<FlatAdam, PluginError> {
        FlatAdam::new(
            &core.vs,
            AdamConfig::new(self.learning_rate).with_eps(self.adam_eps),
        )
        .map_err(|e| PluginError::Training(format!("ppo: building Adam: {e}")))
    }

    fn sigma(&self, core: &Core) -> Vec<f32> {
        ppo_sigma(core)
    }

    /// One iteration: a batch of `steps_per_iter` steps, then `epochs` passes of minibatches
    /// ([`update`], on the agent's backend).
    fn iterate(
        &mut self,
        core: &mut Core,
        opt: &mut FlatAdam,
        envs: &mut VecEnv,
    ) -> Result<Vec<(String, f64)>, PluginError> {
        let steps = (self.steps_per_iter / envs.len()).max(1);
        let sigma = ppo_sigma(core);
        let ro = core.collect(envs, steps, &sigma, self.gamma);
        self.iterate_one(core, opt, &ro)
    }

    fn lockstep_with(&self, other: &Self) -> bool {
        self == other
    }

    /// [`OnPolicy::iterate`] for every agent of `batch` at once (see `crate::lockstep`): the
    /// same rollout, targets, minibatch orders and steps per agent. On the CPU backend each
    /// agent's update is its own computation, the agents in parallel; on libtorch's, one
    /// [`update`] of the whole population, each layer of all agents one batched call.
    fn iterate_lockstep(
        batch: &mut [&mut PpoAgent],
        envs: &mut [VecEnv],
    ) -> Result<Vec<Vec<(String, f64)>>, PluginError> {
        let cfg = batch[0].algo.clone();
        let n = envs[0].len();
        let steps = (cfg.steps_per_iter / n).max(1);
        let sigmas: Vec<Vec<f32>> = batch.iter().map(|a| ppo_sigma(&a.core)).collect();
        let ros = lockstep::collect_all(batch, envs, steps, &sigmas, cfg.gamma);
        if batch[0].core.fused {
            return batch
                .par_iter_mut()
                .zip(ros.par_iter())
                .map(|(a, ro)| {
                    let a = &mut **a;
                    cfg.iterate_one(&mut a.core, &mut a.opt, ro)
                })
                .collect();
        }
        let pop = lockstep::gather(batch)?;
        let set = batch[0].core.set;
        let lrs: Vec<f64> = batch.iter().map(|a| a.opt.lr()).collect();
        let mut cores: Vec<&mut Core> = batch.iter_mut().map(|a| &mut a.core).collect();
        let (pop, losses) = update_on(&cfg, pop, set, &mut cores, &ros, &lrs);
        lockstep::scatter(&pop, batch)?;
        losses?.into_iter().map(check_losses).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{bandit, cfg_from_env, env_or, evaluate, pendulum, same_params, scratch};
    use mecbench_sdk::mo::Pendulum;
    use mecbench_sdk::Agent;
    use mecbench_sdk::EnvFactory;
    use tch::Kind;

    fn ctx(factory: &EnvFactory, weight: &[f64], seed: u64) -> BuildContext {
        let env = factory();
        BuildContext {
            obs_dim: env.obs_dim(),
            act_dim: env.act_dim(),
            num_objectives: env.num_objectives(),
            weight: weight.to_vec(),
            seed,
            cuda: false,
        }
    }

    fn tiny() -> Ppo {
        Ppo {
            steps_per_iter: 256,
            epochs: 2,
            num_minibatches: 4,
            num_envs: 2,
            hidden: vec![16, 16],
            ..Ppo::default()
        }
    }

    #[test]
    fn clipped_loss_by_hand() {
        // eps = 0.2; (ratio, A) -> min(rho A, clip(rho) A):
        // (0.5, 1) -> min(0.5, 0.8) = 0.5      (1.0, -1) -> -1
        // (1.5, 1) -> min(1.5, 1.2) = 1.2      (1.5, -1) -> min(-1.5, -1.2) = -1.5
        // (0.5, -1) -> min(-0.5, -0.8) = -0.8
        // mean = (0.5 - 1 + 1.2 - 1.5 - 0.8) / 5 = -0.32, loss = 0.32.
        let ratio = Tensor::from_slice(&[0.5f32, 1.0, 1.5, 1.5, 0.5]);
        let adv = Tensor::from_slice(&[1.0f32, -1.0, 1.0, -1.0, -1.0]);
        let l = clipped_surrogate_loss(&ratio, &adv, 0.2).double_value(&[]);
        assert!((l - 0.32).abs() < 1e-6, "{l}");
        // Gradient only where the unclipped term is the minimum: d/d rho of -rho A / 5 at
        // entries 0, 1, 3 (-0.2, 0.2, 0.2), none at entries 2 and 4 (clipped).
        let r = ratio.set_requires_grad(true);
        clipped_surrogate_loss(&r, &adv, 0.2).backward();
        let g = mecbench_nn::nn::to_vec(&r.grad());
        let expect = [-0.2f32, 0.2, 0.0, 0.2, 0.0];
        for (a, b) in g.iter().zip(&expect) {
            assert!((a - b).abs() < 1e-6, "{g:?}");
        }
    }

    /// a = (1, 0), mu = (0, 0), sigma = (2, 1): z = (0.5, 0); -0.5 * 0.25 - ln 2 = -0.81815;
    /// the full Gaussian log-density differs by the constant d/2 ln(2 pi) = ln(2 pi).
    #[test]
    fn log_density_by_hand() {
        let a = Tensor::from_slice(&[1.0f32, 0.0]).view([1, 2]);
        let mu = Tensor::zeros([1, 2], (Kind::Float, tch::Device::Cpu));
        let ls = Tensor::from_slice(&[2.0f32.ln(), 0.0]);
        let got = log_density(&a, &mu, &ls);
        assert_eq!(got.size(), vec![1, 1]);
        let got = got.double_value(&[0, 0]);
        assert!((got - (-0.125 - 2f64.ln())).abs() < 1e-6, "{got}");
        let full = mecbench_nn::nn::gaussian_log_prob(&a, &mu, &ls).double_value(&[0]);
        assert!((got - full - (2.0 * std::f64::consts::PI).ln()).abs() < 1e-5);
    }

    #[test]
    fn init_action_mean_sets_the_first_policys_mean_action() {
        // Pendulum: 3 observations, 1 action. The actor's last layer starts at 0.01 of its
        // PyTorch initialisation (uniform in +-1/sqrt(16) on 16 tanh units, |h| <= 1), so the
        // first mean action lies within 0.01 x 16 x 0.25 = 0.04 of the output bias: the given
        // mean with the option, PyTorch's own bias (also within +-0.25) without it.
        let f = pendulum();
        let obs = [[0.3f32, -0.8, 1.5], [-1.0, 0.2, -4.0], [0.0, 1.0, 8.0]];
        let first_means = |p: Ppo| {
            let mut a = OnPolicyAgent::new(p, &ctx(&f, &[1.0], 7)).expect("agent");
            obs.map(|o| {
                let mut out = [0f32];
                a.act(&o, true, &mut out);
                out[0]
            })
        };
        let warm = Ppo {
            init_action_mean: Some(vec![-0.9]),
            ..tiny()
        };
        for m in first_means(warm.clone()) {
            assert!((m + 0.9).abs() <= 0.04, "{m}");
        }
        for m in first_means(tiny()) {
            assert!(m.abs() <= 0.25 + 0.04, "{m}");
        }
        // Everything else is the default initialisation: the same seed gives the same weights
        // but the output bias.
        let a = tiny().build_core(&ctx(&f, &[1.0], 7)).expect("core");
        let b = warm.build_core(&ctx(&f, &[1.0], 7)).expect("core");
        let diff: Vec<String> =
            a.vs.variables()
                .iter()
                .filter(|(k, v)| !v.equal(&b.vs.variables()[*k]))
                .map(|(k, _)| k.clone())
                .collect();
        assert_eq!(diff, vec!["ac.l2.bias".to_string()]);
        // The wrong length or a non-finite value is refused, naming the key.
        let e = Ppo {
            init_action_mean: Some(vec![0.0, 0.0]),
            ..tiny()
        }
        .build_core(&ctx(&f, &[1.0], 7))
        .err()
        .expect("two values for one action");
        assert!(e.to_string().contains("init_action_mean"), "{e}");
        assert!(e.to_string().contains("2 entries for 1 action"), "{e}");
        let e = Ppo {
            init_action_mean: Some(vec![f64::NAN]),
            ..tiny()
        }
        .build_core(&ctx(&f, &[1.0], 7))
        .err()
        .expect("NaN");
        assert!(e.to_string().contains("finite"), "{e}");
        // Not given, it is not written out: the cells without it keep their hashes.
        let yaml = serde_yaml::to_string(&tiny()).expect("yaml");
        assert!(!yaml.contains("init_action_mean"), "{yaml}");
    }

    #[test]
    fn config_defaults_and_validation() {
        let l: Box<dyn Learner> = serde_yaml::from_str("kind: ppo").unwrap();
        assert_eq!(l.label(), "ppo");
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: ppo\nlr: -1").is_err());
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: ppo\nlearning_rate: -1").is_err());
        // Today's names keep working: each old name sets the field of its new name.
        let old: Ppo =
            serde_yaml::from_str("lr: 1.0e-4\neps: 1.0e-6\nminibatches: 8\nlog_std_init: -0.5")
                .unwrap();
        let new: Ppo = serde_yaml::from_str(
            "learning_rate: 1.0e-4\nadam_eps: 1.0e-6\nnum_minibatches: 8\ninit_log_std: -0.5",
        )
        .unwrap();
        assert_eq!(old, new);
        assert_eq!(
            (
                old.learning_rate,
                old.adam_eps,
                old.num_minibatches,
                old.init_log_std
            ),
            (1e-4, 1e-6, 8, -0.5)
        );
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: ppo\nhidden: []").is_err());
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: ppo\nepochs: 0").is_err());
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: ppo\nclip: 0.1").is_err());
        let p: Ppo = serde_yaml::from_str("gamma: 0.9").unwrap();
        assert_eq!(p.gamma, 0.9);
        assert_eq!(p.steps_per_iter, 2048);
        let bad = Ppo {
            num_minibatches: 4096,
            ..Ppo::default()
        };
        let c = ctx(&pendulum(), &[1.0], 1);
        assert!(matches!(
            bad.build(&c),
            Err(PluginError::InvalidParam { .. })
        ));
        let wrong = BuildContext {
            weight: vec![0.5, 0.5],
            ..c
        };
        assert!(matches!(
            Ppo::default().build(&wrong),
            Err(PluginError::InvalidParam { .. })
        ));
    }

    fn agent(cfg: &Ppo, factory: &EnvFactory, weight: &[f64], seed: u64) -> PpoAgent {
        PpoAgent::new(cfg.clone(), &ctx(factory, weight, seed)).unwrap()
    }

    fn trained(seed: u64) -> PpoAgent {
        let f = pendulum();
        let mut a = agent(&tiny(), &f, &[1.0], seed);
        let mut envs = VecEnv::new(&f, 2, 5);
        let rep = a.train(&mut envs, 2).unwrap();
        assert_eq!(rep.env_steps, 512);
        assert_eq!(rep.episode_returns.len(), 2);
        assert!(rep.losses.iter().all(|(_, v)| v.is_finite()));
        a
    }

    #[test]
    fn training_is_deterministic() {
        let (a, b, c) = crate::testutil::trained_twice_and_once_more(trained, 7);
        assert!(same_params(&a.core.vs, &b.core.vs));
        assert!(!same_params(&a.core.vs, &c.core.vs));
        assert_eq!(a.core.norm, b.core.norm);
    }

    /// Three tasks (their own seeds, hence weights, noise and minibatch orders) trained two
    /// iterations in lockstep end with the parameters each gets trained alone, to float
    /// tolerance (only the rounding of the per-task gradient norm differs), and with the same
    /// normalisers; training moved them far more than that tolerance.
    #[test]
    fn lockstep_population_matches_training_alone() {
        tch::set_num_threads(1);
        let f = pendulum();
        let cfg = tiny();
        let seeds = [3u64, 4, 5];
        let envs = |k: usize| VecEnv::new(&f, 2, 20 + k as u64);
        let alone: Vec<PpoAgent> = seeds
            .iter()
            .enumerate()
            .map(|(k, &s)| {
                let mut a = agent(&cfg, &f, &[1.0], s);
                a.train(&mut envs(k), 2).unwrap();
                a
            })
            .collect();
        let mut boxed: Vec<Box<dyn Agent>> = seeds
            .iter()
            .map(|&s| Box::new(agent(&cfg, &f, &[1.0], s)) as Box<dyn Agent>)
            .collect();
        let mut all_envs: Vec<VecEnv> = (0..seeds.len()).map(envs).collect();
        let (first, rest) = boxed.split_first_mut().unwrap();
        let reports = first
            .train_lockstep(rest, &mut all_envs, 2)
            .expect("ppo trains in lockstep")
            .unwrap();
        assert_eq!(reports.len(), 3);
        assert!(reports.iter().all(|r| r.env_steps == 512));
        let fresh = agent(&cfg, &f, &[1.0], seeds[0]);
        for (k, (b, a)) in boxed.iter_mut().zip(&alone).enumerate() {
            let b = b.as_any_mut().unwrap().downcast_mut::<PpoAgent>().unwrap();
            let diff = crate::testutil::max_param_diff(&a.core.vs, &b.core.vs);
            assert!(diff < 1e-5, "task {k}: {diff}");
            // The second rollout acts with parameters equal to float tolerance, so the
            // statistics it folds in agree to about the same relative tolerance.
            let (na, nb) = (&a.core.norm, &b.core.norm);
            for (x, y) in [(&na.obs.mean, &nb.obs.mean), (&na.obs.var, &nb.obs.var)]
                .into_iter()
                .chain([(&na.ret.mean, &nb.ret.mean), (&na.ret.var, &nb.ret.var)])
                .flat_map(|(x, y)| x.iter().zip(y.iter()))
            {
                assert!(
                    (x - y).abs() <= 1e-6 * (1.0 + x.abs()),
                    "task {k}: {x} vs {y}"
                );
            }
            assert_eq!(a.core.iteration, b.core.iteration);
            assert_eq!(a.opt.steps(), b.opt.steps());
        }
        let moved = crate::testutil::max_param_diff(&fresh.core.vs, &alone[0].core.vs);
        assert!(moved > 1e-3, "training moved the parameters by {moved}");
        // Agents of another configuration do not train together: the caller trains each alone.
        let other = Ppo {
            gamma: 0.9,
            ..tiny()
        };
        let mut mixed: Vec<Box<dyn Agent>> = vec![Box::new(agent(&other, &f, &[1.0], 1))];
        let mut two: Vec<VecEnv> = (0..2).map(envs).collect();
        assert!(boxed[0].train_lockstep(&mut mixed, &mut two, 1).is_none());
    }

    /// libtorch's autograd is the oracle of PPO's hand-derived heads: on a minibatch of 32
    /// random rows with some ratios clipped on each side, the gradients of the loss
    /// -mean(min(rho A, clip(rho) A)) + m/2 mean((V - R)^2) c_v - c_e sum(log sigma), written in
    /// libtorch and differentiated by it, equal [`minibatch_heads`]' with respect to the means,
    /// the values and the log-std, and so do the two losses. The same under
    /// `log_density: decided`, with random masks (the oracle's log-density then sums
    /// mask_j (-1/2 z_j^2 - log sigma_j)).
    #[test]
    fn the_heads_gradients_are_libtorchs_autograd() {
        heads_against_autograd(false);
        heads_against_autograd(true);
    }

    fn heads_against_autograd(masked: bool) {
        use mecbench_sdk::rand::{Rng, SeedableRng};
        let (ad, m, b) = (3usize, 2usize, 32usize);
        let cfg = Ppo {
            entropy_coef: 0.01,
            value_loss_coef: 0.7,
            ..Ppo::default()
        };
        let mut rng = mecbench_sdk::SimRng::seed_from_u64(5);
        let mut draw = |n: usize, s: f32| -> Vec<f32> {
            (0..n)
                .map(|_| (rng.random::<f32>() * 2.0 - 1.0) * s)
                .collect()
        };
        let (mean, value, log_std) = (draw(b * ad, 1.0), draw(b * m, 2.0), draw(ad, 0.5));
        let mask: Vec<f32> = if masked {
            draw(b * ad, 1.0)
                .iter()
                .map(|&u| if u < 0.0 { 0.0 } else { 1.0 })
                .collect()
        } else {
            Vec::new()
        };
        let mb = Minibatch {
            obs: Vec::new(),
            act: draw(b * ad, 1.0),
            mask,
            // log pi_old spread so that rho = exp(logp - logp_old) falls on both sides of the
            // clip range for some rows.
            logp: draw(b, 1.5),
            adv: draw(b, 1.0),
            ret: draw(b * m, 2.0),
        };
        let (mut dmean, mut dvalue, mut dls) = (Vec::new(), Vec::new(), Vec::new());
        let (pl, mse) = minibatch_heads(
            &cfg,
            &mb,
            (&mean, &value, &log_std),
            (ad, m, b),
            (&mut dmean, &mut dvalue, &mut dls),
        );
        let t = |v: &[f32], r: i64, c: i64| Tensor::from_slice(v).view([r, c]);
        let mean_t = t(&mean, b as i64, ad as i64).set_requires_grad(true);
        let value_t = t(&value, b as i64, m as i64).set_requires_grad(true);
        let ls_t = Tensor::from_slice(&log_std).set_requires_grad(true);
        let old = t(&mb.logp, b as i64, 1);
        let act_t = t(&mb.act, b as i64, ad as i64);
        let logp_t = if masked {
            let mask_t = t(&mb.mask, b as i64, ad as i64);
            let per = ((&act_t - &mean_t) / ls_t.exp()).square() * -0.5 - &ls_t;
            (per * mask_t).sum_dim_intlist(-1, true, Kind::Float)
        } else {
            log_density(&act_t, &mean_t, &ls_t)
        };
        let ratio = (logp_t - &old).exp();
        let clipped = ratio
            .gt(1.0 + cfg.clip_param)
            .logical_or(&ratio.lt(1.0 - cfg.clip_param))
            .sum(Kind::Int64)
            .int64_value(&[]);
        assert!(clipped >= 4, "only {clipped} ratios outside the clip range");
        let pl_t = clipped_surrogate_loss(&ratio, &t(&mb.adv, b as i64, 1), cfg.clip_param);
        let mse_t = value_t.mse_loss(&t(&mb.ret, b as i64, m as i64), tch::Reduction::Mean);
        let loss = &pl_t + &mse_t * (m as f64 * 0.5 * cfg.value_loss_coef)
            - ls_t.sum(Kind::Float) * cfg.entropy_coef;
        loss.backward();
        let close = |hand: &[f32], oracle: &Tensor, what: &str| {
            let o = snn::to_vec(oracle);
            assert_eq!(hand.len(), o.len(), "{what}");
            for (k, (h, o)) in hand.iter().zip(&o).enumerate() {
                assert!(
                    (h - o).abs() <= 1e-6 + 1e-5 * o.abs(),
                    "{what}[{k}]: {h} by hand, {o} by autograd"
                );
            }
        };
        close(&dmean, &mean_t.grad(), "d/d mean");
        close(&dvalue, &value_t.grad(), "d/d value");
        close(&dls, &ls_t.grad(), "d/d log-std");
        assert!((pl as f64 - pl_t.double_value(&[])).abs() < 1e-6);
        assert!((mse as f64 - mse_t.double_value(&[])).abs() < 1e-5);
    }

    /// The CPU backend and libtorch's run the one update to the same loss and gradients: from
    /// the same agent and rollout (same seed, same env), two iterations of `tiny` (16
    /// minibatch steps each) by each end with parameters equal to float tolerance, the same
    /// Adam step count and losses that agree, while training moved the parameters far more
    /// than that.
    #[test]
    fn the_cpu_and_torch_backends_agree() {
        tch::set_num_threads(1);
        let f = pendulum();
        let cfg = Ppo {
            entropy_coef: 0.01,
            ..tiny()
        };
        let run = |fused: bool| {
            let mut a = agent(&cfg, &f, &[1.0], 9);
            a.core.fused = fused;
            a.core.refresh_cpu().unwrap();
            let mut envs = VecEnv::new(&f, 2, 31);
            let mut losses = Vec::new();
            let mut algo = cfg.clone();
            for _ in 0..2 {
                losses = algo.iterate(&mut a.core, &mut a.opt, &mut envs).unwrap();
            }
            (a, losses)
        };
        let (by_torch, lt) = run(false);
        let (by_rust, lr) = run(true);
        let diff = crate::testutil::max_param_diff(&by_torch.core.vs, &by_rust.core.vs);
        assert!(diff < 1e-6, "fused against libtorch: {diff}");
        assert_eq!(by_torch.opt.steps(), by_rust.opt.steps());
        assert_eq!(by_torch.core.iteration, by_rust.core.iteration);
        for ((kt, vt), (kr, vr)) in lt.iter().zip(&lr) {
            assert_eq!(kt, kr);
            assert!(
                (vt - vr).abs() <= 1e-4 * (1.0 + vt.abs()),
                "{kt}: {vt} against {vr}"
            );
        }
        let fresh = agent(&cfg, &f, &[1.0], 9);
        let moved = crate::testutil::max_param_diff(&fresh.core.vs, &by_rust.core.vs);
        assert!(moved > 1e-3, "training moved the parameters by {moved}");
    }

    #[test]
    fn training_is_deterministic_across_threads() {
        tch::set_num_threads(1);
        let h1 = std::thread::spawn(|| trained(11));
        let h2 = std::thread::spawn(|| trained(11));
        let (a, b) = (h1.join().unwrap(), h2.join().unwrap());
        assert!(same_params(&a.core.vs, &b.core.vs));
    }

    #[test]
    fn save_load_and_child() {
        tch::set_num_threads(1);
        let mut a = trained(3);
        let dir = scratch("ppo-save");
        a.save(&dir).unwrap();
        let f = pendulum();
        let mut b = agent(&tiny(), &f, &[1.0], 99);
        b.load(&dir).unwrap();
        assert!(same_params(&a.core.vs, &b.core.vs));
        let mut env = Pendulum::new(false);
        let mut obs = [0f32; 3];
        mecbench_sdk::MoEnv::reset(&mut env, 4, &mut obs);
        let (mut x, mut y) = ([0f32; 1], [0f32; 1]);
        for k in 0..20 {
            let o = [obs[0], obs[1], obs[2] + k as f32 * 0.3];
            a.act(&o, true, &mut x);
            b.act(&o, true, &mut y);
            assert_eq!(x, y);
        }
        // A save from another learner is refused.
        let tdl_dir = scratch("ppo-load-wrong");
        a.core
            .save("tdl", &tdl_dir, serde_json::Value::Null)
            .unwrap();
        assert!(b.load(&tdl_dir).is_err());
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&tdl_dir);

        let child = a.child(&[1.0], 42).unwrap();
        assert_eq!(child.weight(), &[1.0]);
        assert_eq!(child.num_envs(), 2);
        // Parameters and normalisers are inherited exactly: same deterministic actions.
        let mut child = child;
        a.act(&obs, true, &mut x);
        child.act(&obs, true, &mut y);
        assert_eq!(x, y);
        let fb = bandit();
        let two = agent(&tiny(), &fb, &[0.5, 0.5], 1);
        let c2 = two.child(&[0.2, 0.8], 5).unwrap();
        assert_eq!(c2.weight(), &[0.2, 0.8]);
        assert!(two.child(&[1.0], 5).is_err());
    }

    #[test]
    fn child_copies_parameters() {
        let f = bandit();
        let a = agent(&tiny(), &f, &[0.5, 0.5], 1);
        let c = a.core.child("ppo", &[0.1, 0.9], 2).unwrap();
        assert!(same_params(&a.core.vs, &c.vs));
        assert_eq!(c.weight, vec![0.1, 0.9]);
        assert_eq!(c.norm, a.core.norm);
    }

    #[test]
    fn learns_the_weighted_bandit_optimum() {
        // Objectives -(a - 0.9)^2 and -(a + 0.5)^2 with w = (0.75, 0.25): the optimum of
        // w . r is a* = 0.75 * 0.9 - 0.25 * 0.5 = 0.55. The untrained mean is about 0.
        tch::set_num_threads(1);
        let f = bandit();
        let cfg = Ppo {
            steps_per_iter: 256,
            epochs: 4,
            num_minibatches: 4,
            num_envs: 4,
            learning_rate: 3e-3,
            hidden: vec![16],
            ..Ppo::default()
        };
        let mut a = agent(&cfg, &f, &[0.75, 0.25], 1);
        let mut act = [0f32];
        a.act(&[1.0], true, &mut act);
        assert!(act[0].abs() < 0.1, "{act:?}");
        let mut envs = VecEnv::new(&f, 4, 1);
        a.train(&mut envs, 30).unwrap();
        a.act(&[1.0], true, &mut act);
        assert!(
            (act[0] - 0.55).abs() < 0.08,
            "mean action {} (optimum 0.55)",
            act[0]
        );
        // The best weighted return is -(0.75 * 0.35^2 + 0.25 * 1.05^2) = -0.3675, and an action
        // off the optimum by d loses exactly d^2.
        let r = evaluate(&mut a, &f, 1);
        let d = f64::from(act[0]) - 0.55;
        assert!(
            (0.75 * r[0] + 0.25 * r[1] - (-0.3675 - d * d)).abs() < 1e-6,
            "{r:?}"
        );
    }

    /// The real check (docs/algorithms.md: "validate every learner on Pendulum"):
    /// `cargo test --release -p mecbench-learners -- --ignored --nocapture ppo_pendulum`.
    /// Set `PENDULUM_STEPS` to change the budget (300,000 by default).
    #[test]
    #[ignore]
    fn ppo_pendulum_validation() {
        tch::set_num_threads(1);
        let budget: u64 = env_or("PENDULUM_STEPS", 300_000);
        let f = pendulum();
        // `PENDULUM_CFG` (YAML, e.g. "gamma: 0.9") overrides the defaults.
        let cfg: Ppo = cfg_from_env("PENDULUM_CFG");
        println!("ppo pendulum config: {cfg:?}");
        let mut a = agent(&cfg, &f, &[1.0], 1);
        let mut envs = VecEnv::new(&f, cfg.num_envs, 1);
        let t0 = std::time::Instant::now();
        let mut it = 0;
        let mut last = evaluate(&mut a, &f, 10)[0];
        println!("ppo pendulum: iter 0 steps 0 eval {last:.1}");
        while envs.steps() < budget {
            let rep = a.train(&mut envs, 1).unwrap();
            it += 1;
            if it % 20 == 0 || envs.steps() >= budget {
                last = evaluate(&mut a, &f, 10)[0];
                let tr: f64 = rep.episode_returns.iter().map(|r| r[0]).sum::<f64>()
                    / rep.episode_returns.len().max(1) as f64;
                println!(
                    "ppo pendulum: iter {it} steps {} eval {last:.1} train {tr:.1} losses {:?} ({:.1} s)",
                    envs.steps(),
                    rep.losses,
                    t0.elapsed().as_secs_f64()
                );
            }
        }
        println!(
            "ppo pendulum final: {last:.1} after {} steps, {:.1} s",
            envs.steps(),
            t0.elapsed().as_secs_f64()
        );
        assert!(last > -700.0, "ppo reached only {last:.1} on Pendulum");
    }
}
