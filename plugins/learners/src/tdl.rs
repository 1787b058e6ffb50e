//! `tdl`: target distribution learning, direct method (Zhang, Li, Li, AAAI 2020), extended to
//! multiple objectives by the paper (its Algorithm 4, eqs. 24-31): actions a = mu(s) + y sigma
//! with y ~ N(0, I) and a state-independent sigma; from the sign of the weighted advantage
//! A_w = w . A (eq. 24) each sample gets a target mean (eq. 28) and a target variance (eq. 27);
//! the actor regresses mu(s) onto the target means, the vector critic onto the returns, and
//! sigma moves towards the batch's target variance (eqs. 31 and 30).

use crate::onpolicy::{Core, OnPolicy, OnPolicyAgent};
use crate::rollout::Rollout;
use crate::validate::{check_losses, hidden_layers, invalid};
use crate::{advantage, fused, lockstep, rollout};
use mecbench_backend::heads::squared_error;
use mecbench_backend::{AcDims, AcGrads, ActorCritics, AdamStep};
use mecbench_nn::nn::Activation;
use mecbench_nn::optim::{AdamConfig, FlatAdam};
use mecbench_sdk::{
    validate, Backend, BuildContext, Learner, LearnerInstance, LearnerWorkload, PluginError, VecEnv,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Target distribution learning, direct method. Defaults are the reference code's
/// (docs/algorithms.md, "MOPG").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tdl {
    /// Initial Adam learning rate (formerly `lr`).
    #[serde(alias = "lr", deserialize_with = "validate::positive")]
    pub learning_rate: f64,
    /// Learning rate reached after `learning_rate_decay_iters` iterations (linear decay; the
    /// reference decays to 0 over its whole run; formerly `lr_final`).
    #[serde(alias = "lr_final", deserialize_with = "validate::non_negative")]
    pub learning_rate_final: f64,
    /// Iterations of the linear decay from `learning_rate` to `learning_rate_final` (0:
    /// `learning_rate_final` throughout; formerly `lr_decay_iters`). A child task continues its
    /// parent's count.
    #[serde(alias = "lr_decay_iters")]
    pub learning_rate_decay_iters: usize,
    /// Discount factor gamma.
    #[serde(deserialize_with = "validate::unit_open")]
    pub gamma: f64,
    /// GAE's lambda (the reference's `lamda`).
    #[serde(deserialize_with = "validate::probability")]
    pub gae_lambda: f64,
    /// Environment steps per iteration T (the reference's `batch_size`), over all copies.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub steps_per_iter: usize,
    /// Passes E over each batch (the reference's `num_epoch`).
    #[serde(deserialize_with = "validate::at_least_one")]
    pub epochs: usize,
    /// Minibatch size M: rows per gradient step, drawn from the iteration's batch
    /// (`steps_per_iter` rows; PPO sets the count instead, `num_minibatches`).
    #[serde(deserialize_with = "validate::at_least_one")]
    pub minibatch_size: usize,
    /// y2_max = 2 alpha: the bound on ||y||^2 of a target mean's step (eq. 28).
    #[serde(deserialize_with = "validate::positive")]
    pub y2_max: f64,
    /// phi of eq. 30: sigma_new = sigma^(1/(phi+1)) sigma_old^(phi/(phi+1)).
    #[serde(deserialize_with = "validate::positive")]
    pub phi: f64,
    /// Initial sigma (the reference's `init_std`).
    #[serde(deserialize_with = "validate::positive")]
    pub init_std: f64,
    /// Weight of the critic's squared error in the loss.
    #[serde(deserialize_with = "validate::non_negative")]
    pub value_loss_coef: f64,
    /// Passes after which the critic stops training within an iteration (the reference: 30 of
    /// its 60).
    pub value_epochs: usize,
    /// Environment copies stepped together (the reference collects from one).
    #[serde(deserialize_with = "validate::at_least_one")]
    pub num_envs: usize,
    /// Hidden layer sizes of the actor and of the critic.
    #[serde(deserialize_with = "hidden_layers")]
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// How a sample's advantage sets its target mean's step: `sign` (the paper's eq. 28) or
    /// `scaled` (a departure: the step times A_w / mean |A_w| of the batch, capped at 3).
    pub mean_target: MeanTarget,
    /// Which arithmetic trains it: `auto` (the project's CPU kernels on the CPU, libtorch on
    /// CUDA), `cpu` or `torch` ([`mecbench_sdk::Backend`]). Written out only when not `auto`,
    /// so the cells without it keep their hashes.
    #[serde(skip_serializing_if = "Backend::is_auto")]
    pub backend: Backend,
}

/// How eq. 28 turns a sample's weighted advantage A_w into the size of its target mean's step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeanTarget {
    /// The paper's eq. 28: sign(A_w); every improving sample pulls the mean equally far.
    #[default]
    Sign,
    /// sign(A_w) replaced by A_w / mean |A_w| over the iteration's batch, clamped to [-3, 3]:
    /// samples with large advantages pull further, so rare large gains are not cancelled by
    /// many small losses of the other sign (docs/design.md, "What TDL does on UAV-MEC").
    Scaled,
}

/// The largest |A_w| / mean |A_w| that [`MeanTarget::Scaled`] lets one sample pull with.
pub const SCALED_TARGET_CAP: f64 = 3.0;

impl Default for Tdl {
    fn default() -> Self {
        Tdl {
            learning_rate: 1e-4,
            learning_rate_final: 0.0,
            learning_rate_decay_iters: 500,
            gamma: 0.995,
            gae_lambda: 0.97,
            steps_per_iter: 2048,
            epochs: 60,
            minibatch_size: 256,
            y2_max: 0.05,
            phi: 1.0,
            init_std: 0.3,
            value_loss_coef: 0.5,
            value_epochs: 30,
            num_envs: 1,
            hidden: vec![64, 64],
            activation: Activation::Tanh,
            mean_target: MeanTarget::Sign,
            backend: Backend::Auto,
        }
    }
}

mecbench_sdk::register_plugin! {
    kind: Learner,
    name: "tdl",
    config: Tdl,
    summary: "target distribution learning (direct method, the paper's Algorithm 4) on w . A",
    params: [
        "learning_rate" => "initial Adam learning rate (1e-4)",
        "learning_rate_final" => "learning rate at the end of the linear decay (0)",
        "learning_rate_decay_iters" => "iterations of the linear decay (500)",
        "gamma" => "discount factor (0.995)",
        "gae_lambda" => "GAE lambda (0.97)",
        "steps_per_iter" => "env steps per iteration T, over all copies (2048)",
        "epochs" => "passes E over each batch (60)",
        "minibatch_size" => "minibatch size M (256)",
        "y2_max" => "2 alpha, bound on the squared step of a target mean, eq. 28 (0.05)",
        "phi" => "phi of the sigma update, eq. 30 (1)",
        "init_std" => "initial sigma (0.3)",
        "value_loss_coef" => "critic loss weight (0.5)",
        "value_epochs" => "passes that train the critic (30)",
        "num_envs" => "env copies stepped together (1)",
        "hidden" => "hidden layer sizes of actor and critic ([64, 64])",
        "activation" => "hidden activation, tanh or relu (tanh)",
        "mean_target" => "eq. 28's step per sample: sign (the paper's) or scaled by A_w / mean |A_w| (sign)",
        "backend" => "auto, cpu (the project's kernels, CPU only) or torch (libtorch) (auto)",
    ],
}

#[typetag::serde(name = "tdl")]
impl Learner for Tdl {
    fn build(&self, ctx: &BuildContext) -> Result<LearnerInstance, PluginError> {
        Ok(LearnerInstance::Agent(Box::new(tdl_agent(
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

/// A linear schedule from `start` to `end` over `iters` iterations, `end` afterwards (the TDL
/// reference code's `Schduler('linear')`).
pub(crate) fn linear_schedule(start: f64, end: f64, iter: u64, iters: usize) -> f64 {
    if iters == 0 || iter >= iters as u64 {
        return end;
    }
    end + (start - end) * (1.0 - iter as f64 / iters as f64)
}

/// sign(x) with sign(0) = 0.
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Eq. 28, the target means: mu_hat_t = mu_old(s_t) + sign(A_w,t) min(1, sqrt(y2_max) / ||y_t||)
/// y_t sigma_old, with y2_max = 2 alpha. `mu_old` and `y` are rows of `sigma_old.len()` values,
/// one row per entry of `adv_w`.
#[cfg(test)]
pub(crate) fn target_means(
    mu_old: &[f32],
    y: &[f32],
    sigma_old: &[f64],
    adv_w: &[f64],
    y2_max: f64,
) -> Vec<f32> {
    target_means_with(mu_old, y, sigma_old, adv_w, y2_max, MeanTarget::Sign)
}

/// Eq. 28's target means (see `target_means`) with the step size of `mode`: under [`MeanTarget::Scaled`] sign(A_w,t) is
/// replaced by clamp(A_w,t / mean_k |A_w,k|, -3, 3).
pub(crate) fn target_means_with(
    mu_old: &[f32],
    y: &[f32],
    sigma_old: &[f64],
    adv_w: &[f64],
    y2_max: f64,
    mode: MeanTarget,
) -> Vec<f32> {
    let ad = sigma_old.len();
    let mean_abs = adv_w.iter().map(|a| a.abs()).sum::<f64>() / adv_w.len().max(1) as f64;
    let mut out = Vec::with_capacity(mu_old.len());
    for (i, &a) in adv_w.iter().enumerate() {
        let yr = &y[i * ad..(i + 1) * ad];
        let norm = yr.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt();
        let scale = if norm > 0.0 {
            (y2_max.sqrt() / norm).min(1.0)
        } else {
            1.0
        };
        let s = match mode {
            MeanTarget::Sign => sign(a),
            MeanTarget::Scaled if mean_abs > 0.0 => {
                (a / mean_abs).clamp(-SCALED_TARGET_CAP, SCALED_TARGET_CAP)
            }
            MeanTarget::Scaled => 0.0,
        };
        for j in 0..ad {
            out.push((mu_old[i * ad + j] as f64 + s * scale * yr[j] as f64 * sigma_old[j]) as f32);
        }
    }
    out
}

/// What the batch's targets ask of the mean, per action dimension j (diagnostics): `drive_j`,
/// the batch mean of (mu_hat - mu_old)_j / sigma_old_j, i.e. of eq. 28's step sign(A_w)
/// min(1, sqrt(y2_max) / ||y||) y_j: how far, in units of sigma, the targets pull the mean on
/// average; and `spread_j`, the batch mean of sign(A_w) (|y_j| - sqrt(2 / pi)), positive when
/// samples far from the mean on either side do better than samples near it (E|y_j| =
/// sqrt(2 / pi) for y_j ~ N(0, 1)). A spread well above zero with a drive near zero is a
/// symmetric saddle: both directions of dimension j improve, so the sign-only targets of eq. 28
/// cancel while eq. 27 widens sigma. Rows as in [`target_means_with`].
pub(crate) fn target_drive(
    mu_old: &[f32],
    mu_hat: &[f32],
    y: &[f32],
    sigma_old: &[f64],
    adv_w: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    let ad = sigma_old.len();
    let mut drive = vec![0.0; ad];
    let mut spread = vec![0.0; ad];
    let half_normal_mean = (2.0 / std::f64::consts::PI).sqrt();
    for (i, &a) in adv_w.iter().enumerate() {
        for j in 0..ad {
            let k = i * ad + j;
            drive[j] += (f64::from(mu_hat[k]) - f64::from(mu_old[k])) / sigma_old[j];
            spread[j] += sign(a) * (f64::from(y[k]).abs() - half_normal_mean);
        }
    }
    let rows = adv_w.len().max(1) as f64;
    drive.iter_mut().for_each(|d| *d /= rows);
    spread.iter_mut().for_each(|d| *d /= rows);
    (drive, spread)
}

/// Eq. 27, the target variances: sigma_hat_t^2 = (a_t - mu_old(s_t))^2 where A_w,t > 0, else
/// sigma_old^2; rows as in [`target_means_with`].
pub(crate) fn target_variances(
    actions: &[f32],
    mu_old: &[f32],
    sigma_old: &[f64],
    adv_w: &[f64],
) -> Vec<f64> {
    let ad = sigma_old.len();
    let mut out = Vec::with_capacity(actions.len());
    for (i, &a) in adv_w.iter().enumerate() {
        for j in 0..ad {
            out.push(if a > 0.0 {
                (actions[i * ad + j] as f64 - mu_old[i * ad + j] as f64).powi(2)
            } else {
                sigma_old[j] * sigma_old[j]
            });
        }
    }
    out
}

/// Eq. 31: sigma = sqrt(mean over the batch of sigma_hat_t^2), per action dimension.
pub(crate) fn batch_sigma(target_var: &[f64], ad: usize) -> Vec<f64> {
    let rows = (target_var.len() / ad).max(1) as f64;
    (0..ad)
        .map(|j| (target_var.iter().skip(j).step_by(ad).sum::<f64>() / rows).sqrt())
        .collect()
}

/// Eq. 30: sigma_new = sigma^(1/(phi+1)) sigma_old^(phi/(phi+1)), per dimension.
pub(crate) fn sigma_update(sigma: &[f64], sigma_old: &[f64], phi: f64) -> Vec<f64> {
    sigma
        .iter()
        .zip(sigma_old)
        .map(|(s, o)| s.powf(1.0 / (phi + 1.0)) * o.powf(phi / (phi + 1.0)))
        .collect()
}

/// A TDL agent built by [`Tdl`]: the shared on-policy agent running Algorithm 4.
pub type TdlAgent = OnPolicyAgent<TdlState>;

/// What a TDL agent keeps besides the shared core: its config and the state-independent
/// standard deviation sigma, per action dimension (a child inherits both).
#[derive(Clone, Debug)]
pub struct TdlState {
    cfg: Tdl,
    sigma: Vec<f64>,
}

impl TdlState {
    /// The initial state: sigma = `init_std` in each of `act_dim` dimensions.
    fn new(cfg: Tdl, act_dim: usize) -> Self {
        let sigma = vec![cfg.init_std; act_dim];
        TdlState { cfg, sigma }
    }
}

/// A fresh TDL agent of `cfg` for `ctx`.
fn tdl_agent(cfg: Tdl, ctx: &BuildContext) -> Result<TdlAgent, PluginError> {
    TdlAgent::new(TdlState::new(cfg, ctx.act_dim), ctx)
}

fn sigma32(sigma: &[f64]) -> Vec<f32> {
    sigma.iter().map(|&s| s as f32).collect()
}

/// Lines 2-4 of Algorithm 4 for one rollout: the weighted advantages, the returns and the
/// target means and variances, from the critic's `values` and `last_values` and the actor's
/// means `mu_old` (rows x ad) of the networks that collected it.
struct TdlTargets {
    aw: Vec<f64>,
    returns: Vec<f64>,
    mu_old: Vec<f32>,
    mu_hat: Vec<f32>,
    var_hat: Vec<f64>,
}

/// [`TdlTargets`] of the rollout `ro` (of `n` env copies), collected with exploration
/// `sigma_old`.
#[allow(clippy::too_many_arguments)]
fn targets(
    cfg: &Tdl,
    core: &Core,
    ro: &crate::rollout::Rollout,
    n: usize,
    sigma_old: &[f64],
    values: &[f64],
    last_values: &[f64],
    mu_old: Vec<f32>,
) -> TdlTargets {
    let m = core.dims.m;
    // Line 2: the (weighted) advantage; only its sign is used, so it is not standardised.
    let adv = advantage::gae(
        &ro.rewards,
        values,
        &ro.dones,
        last_values,
        (n, m),
        cfg.gamma,
        cfg.gae_lambda,
    );
    let aw = advantage::weighted_advantages(&adv, &core.weight, &core.norm.ret_scale());
    let returns =
        advantage::discounted_returns(&ro.rewards, &ro.dones, last_values, n, m, cfg.gamma);
    // Lines 3-4: targets.
    let mu_hat = target_means_with(
        &mu_old,
        &ro.noise,
        sigma_old,
        &aw,
        cfg.y2_max,
        cfg.mean_target,
    );
    let var_hat = target_variances(&ro.actions, &mu_old, sigma_old, &aw);
    TdlTargets {
        aw,
        returns,
        mu_old,
        mu_hat,
        var_hat,
    }
}

/// TDL's regressions (lines 5-9 of Algorithm 4), their one definition, over any backend
/// ([`ActorCritics`]) and for a population of `pop.agents()` agents (agent i: `cores[i]`, its
/// rollout `ros[i]` collected with exploration `sigma_old[i]`, its step size `lrs[i]`; one
/// agent is a population of one): the evaluation of each rollout by the networks that
/// collected it and its targets (lines 2-4), then E T / M regressions of the actor's mean onto
/// the target means and (for the first `value_epochs` epochs) of the critic onto the returns,
/// each agent in its own minibatch order: the squared-error head of
/// [`mecbench_backend::heads`] on the networks' outputs, then the backend's step (backward,
/// Adam; no clip). Returns each agent's targets and its regressions' sums and counts
/// `(policy, n, value, n)`.
#[allow(clippy::type_complexity)]
fn update<P: ActorCritics>(
    cfg: &Tdl,
    pop: &mut P,
    cores: &mut [&mut Core],
    ros: &[Rollout],
    sigma_old: &[Vec<f64>],
    lrs: &[f64],
) -> Vec<(TdlTargets, (f64, usize, f64, usize))> {
    let AcDims { od, ad, m } = pop.dims();
    let na = pop.agents();
    let (rows, n) = (ros[0].len(), ros[0].n);
    let obs: Vec<&[f32]> = ros.iter().map(|r| r.obs.as_slice()).collect();
    let mut ev = pop.evaluate(&obs, rows, true, true);
    let last: Vec<&[f32]> = ros.iter().map(|r| r.last_obs.as_slice()).collect();
    let lv = pop.evaluate(&last, n, false, true);
    let mut out = Vec::with_capacity(na);
    for i in 0..na {
        let values: Vec<f64> = ev.values[i].iter().map(|&v| f64::from(v)).collect();
        let last_values: Vec<f64> = lv.values[i].iter().map(|&v| f64::from(v)).collect();
        let mu_old = std::mem::take(&mut ev.means[i]);
        let t = targets(
            cfg,
            cores[i],
            &ros[i],
            n,
            &sigma_old[i],
            &values,
            &last_values,
            mu_old,
        );
        out.push((t, (0.0, 0usize, 0.0, 0usize)));
    }
    let ret32: Vec<Vec<f32>> = out
        .iter()
        .map(|(t, _)| t.returns.iter().map(|&x| x as f32).collect())
        .collect();
    let mut mbs: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = vec![Default::default(); na];
    let (mut dmean, mut dvalue) = (vec![Vec::new(); na], vec![Vec::new(); na]);
    for epoch in 0..cfg.epochs {
        let train_critic = epoch < cfg.value_epochs && cfg.value_loss_coef > 0.0;
        let orders: Vec<Vec<Vec<i64>>> = cores
            .iter_mut()
            .map(|c| rollout::minibatches(rows, cfg.minibatch_size, &mut c.rng))
            .collect();
        for (k, first) in orders[0].iter().enumerate() {
            for (i, (obs, target, ret)) in mbs.iter_mut().enumerate() {
                obs.clear();
                target.clear();
                ret.clear();
                let mu_hat = &out[i].0.mu_hat;
                for &r in &orders[i][k] {
                    let r = r as usize;
                    obs.extend_from_slice(&ros[i].obs[r * od..(r + 1) * od]);
                    target.extend_from_slice(&mu_hat[r * ad..(r + 1) * ad]);
                    ret.extend_from_slice(&ret32[i][r * m..(r + 1) * m]);
                }
            }
            let b = first.len();
            let x: Vec<&[f32]> = mbs.iter().map(|mb| mb.0.as_slice()).collect();
            let y = pop.forward(&x, b, train_critic);
            let scale = 2.0 / (b * ad) as f32;
            let scale_v = (cfg.value_loss_coef * 2.0 / b as f64) as f32;
            for i in 0..na {
                let (_, target, ret) = &mbs[i];
                dmean[i].resize(b * ad, 0.0);
                let mut pl = 0f32;
                for r in 0..b {
                    let ra = r * ad..(r + 1) * ad;
                    let (y, t) = (&y.means[i][ra.clone()], &target[ra.clone()]);
                    squared_error(y, t, scale, &mut dmean[i][ra], &mut pl);
                }
                let sums = &mut out[i].1;
                sums.0 += f64::from(pl / (b * ad) as f32);
                sums.1 += 1;
                if train_critic {
                    dvalue[i].resize(b * m, 0.0);
                    let mut vl = 0f32;
                    for r in 0..b {
                        let rm = r * m..(r + 1) * m;
                        let (v, t) = (&y.values[i][rm.clone()], &ret[rm.clone()]);
                        squared_error(v, t, scale_v, &mut dvalue[i][rm], &mut vl);
                    }
                    sums.2 += f64::from(vl / (b * m) as f32 * m as f32);
                    sums.3 += 1;
                }
            }
            let grads = AcGrads {
                dmean: &dmean,
                dvalue: train_critic.then_some(dvalue.as_slice()),
                dlog_std: None,
            };
            let step = AdamStep {
                lr: lrs,
                max_grad_norm: None,
            };
            pop.step(&x, b, &grads, &step);
        }
    }
    out
}

impl TdlState {
    /// The step size of the iteration an agent at `iteration` starts (line 5's schedule).
    fn lr(&self, iteration: u64) -> f64 {
        let cfg = &self.cfg;
        linear_schedule(
            cfg.learning_rate,
            cfg.learning_rate_final,
            iteration,
            cfg.learning_rate_decay_iters,
        )
    }

    /// Lines 2-11 of Algorithm 4 for one agent on its rollout `ro`: [`update`] on its backend,
    /// then [`TdlState::finish`].
    fn iterate_one(
        &mut self,
        core: &mut Core,
        opt: &mut FlatAdam,
        ro: &Rollout,
    ) -> Result<Vec<(String, f64)>, PluginError> {
        let sigma_old = vec![self.sigma.clone()];
        let lr = self.lr(core.iteration);
        opt.set_lr(lr);
        let mut res = if core.fused {
            let mut ac = fused::take(core, opt)?;
            let res = update(
                &self.cfg,
                &mut ac,
                &mut [&mut *core],
                std::slice::from_ref(ro),
                &sigma_old,
                &[lr],
            );
            fused::put(ac, core, opt)?;
            res
        } else {
            let mut pop = lockstep::PopNet::gather(&[&*core], &[&*opt])?;
            let res = update(
                &self.cfg,
                &mut pop,
                &mut [&mut *core],
                std::slice::from_ref(ro),
                &sigma_old,
                &[lr],
            );
            pop.scatter(&mut [&mut *opt]);
            core.iteration += 1;
            core.refresh_cpu()?;
            res
        };
        let (t, sums) = res
            .pop()
            .ok_or_else(|| PluginError::Training("tdl: no agent".into()))?;
        self.finish(&t, &ro.noise, &sigma_old[0], sums, lr)
    }

    /// Lines 10-11 of Algorithm 4 after the regressions (sigma from the batch's target
    /// variance, eq. 31, damped by eq. 30) and the iteration's losses: the regressions' sums and
    /// counts `(policy, n, value, n)`, the step size `lr`, the targets' statistics.
    fn finish(
        &mut self,
        t: &TdlTargets,
        noise: &[f32],
        sigma_old: &[f64],
        (pl_sum, pl_n, vl_sum, vl_n): (f64, usize, f64, usize),
        lr: f64,
    ) -> Result<Vec<(String, f64)>, PluginError> {
        let ad = sigma_old.len();
        let rows = t.aw.len();
        let sigma_batch = batch_sigma(&t.var_hat, ad);
        self.sigma = sigma_update(&sigma_batch, sigma_old, self.cfg.phi);
        let positive = t.aw.iter().filter(|&&a| a > 0.0).count() as f64 / rows.max(1) as f64;
        let (drive, spread) = target_drive(&t.mu_old, &t.mu_hat, noise, sigma_old, &t.aw);
        let mut losses = vec![
            ("policy".into(), pl_sum / pl_n.max(1) as f64),
            ("value".into(), vl_sum / vl_n.max(1) as f64),
            ("sigma".into(), self.sigma.iter().sum::<f64>() / ad as f64),
            ("positive_adv".into(), positive),
            ("lr".into(), lr),
        ];
        losses.extend((0..ad).map(|j| (format!("drive_{j}"), drive[j])));
        losses.extend((0..ad).map(|j| (format!("spread_{j}"), spread[j])));
        check_losses(losses)
    }
}

/// What `agent.json` keeps beyond the shared state.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TdlExtra {
    sigma: Vec<f64>,
}

impl OnPolicy for TdlState {
    const KIND: &'static str = "tdl";

    fn num_envs(&self) -> usize {
        self.cfg.num_envs
    }

    fn build_core(&self, ctx: &BuildContext) -> Result<Core, PluginError> {
        let cfg = &self.cfg;
        if cfg.num_envs > cfg.steps_per_iter {
            return Err(invalid("tdl", "num_envs", "exceeds steps_per_iter"));
        }
        Core::new(
            "tdl",
            ctx,
            &cfg.hidden,
            cfg.activation,
            None,
            cfg.backend,
            false,
        )
    }

    fn optimiser(&self, core: &Core) -> Result<FlatAdam, PluginError> {
        FlatAdam::new(&core.vs, AdamConfig::new(self.cfg.learning_rate))
            .map_err(|e| PluginError::Training(format!("tdl: building Adam: {e}")))
    }

    fn sigma(&self, _core: &Core) -> Vec<f32> {
        sigma32(&self.sigma)
    }

    /// One iteration of Algorithm 4 (line 1: T transitions; then [`TdlState::iterate_one`]).
    fn iterate(
        &mut self,
        core: &mut Core,
        opt: &mut FlatAdam,
        envs: &mut VecEnv,
    ) -> Result<Vec<(String, f64)>, PluginError> {
        let steps = (self.cfg.steps_per_iter / envs.len()).max(1);
        let ro = core.collect(envs, steps, &sigma32(&self.sigma), self.cfg.gamma);
        self.iterate_one(core, opt, &ro)
    }

    fn lockstep_with(&self, other: &Self) -> bool {
        self.cfg == other.cfg && self.sigma.len() == other.sigma.len()
    }

    /// [`OnPolicy::iterate`] for every agent of `batch` at once (see `crate::lockstep`): each
    /// agent's rollout, targets, sigma, step size and minibatch order as alone. On the CPU
    /// backend each agent's update is its own computation, the agents in parallel; on
    /// libtorch's, one [`update`] of the whole population, each layer of all agents one
    /// batched call.
    fn iterate_lockstep(
        batch: &mut [&mut TdlAgent],
        envs: &mut [VecEnv],
    ) -> Result<Vec<Vec<(String, f64)>>, PluginError> {
        let cfg = batch[0].algo.cfg.clone();
        let n = envs[0].len();
        let steps = (cfg.steps_per_iter / n).max(1);
        let sigmas: Vec<Vec<f32>> = batch.iter().map(|a| sigma32(&a.algo.sigma)).collect();
        let ros = lockstep::collect_all(batch, envs, steps, &sigmas, cfg.gamma);
        if batch[0].core.fused {
            return batch
                .par_iter_mut()
                .zip(ros.par_iter())
                .map(|(a, ro)| {
                    let a = &mut **a;
                    a.algo.iterate_one(&mut a.core, &mut a.opt, ro)
                })
                .collect();
        }
        let sigma_old: Vec<Vec<f64>> = batch.iter().map(|a| a.algo.sigma.clone()).collect();
        let lrs: Vec<f64> = batch.iter().map(|a| a.algo.lr(a.core.iteration)).collect();
        for (a, &lr) in batch.iter_mut().zip(&lrs) {
            a.opt.set_lr(lr);
        }
        let mut pop = lockstep::gather(batch)?;
        let mut cores: Vec<&mut Core> = batch.iter_mut().map(|a| &mut a.core).collect();
        let res = update(&cfg, &mut pop, &mut cores, &ros, &sigma_old, &lrs);
        lockstep::scatter(&pop, batch)?;
        batch
            .iter_mut()
            .zip(res)
            .enumerate()
            .map(|(i, (a, (t, sums)))| {
                a.algo
                    .finish(&t, &ros[i].noise, &sigma_old[i], sums, lrs[i])
            })
            .collect()
    }

    fn extra(&self) -> Result<serde_json::Value, PluginError> {
        serde_json::to_value(TdlExtra {
            sigma: self.sigma.clone(),
        })
        .map_err(|e| PluginError::Format {
            context: "tdl: saving sigma".into(),
            source: Box::new(e),
        })
    }

    fn restore(
        &mut self,
        extra: serde_json::Value,
        core: &Core,
        dir: &Path,
    ) -> Result<(), PluginError> {
        let x: TdlExtra = serde_json::from_value(extra).map_err(|e| PluginError::Format {
            context: dir.display().to_string(),
            source: Box::new(e),
        })?;
        if x.sigma.len() != core.dims.ad {
            return Err(PluginError::Mismatch(format!(
                "{}: sigma of the wrong length",
                dir.display()
            )));
        }
        self.sigma = x.sigma;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{bandit, cfg_from_env, env_or, evaluate, pendulum, same_params, scratch};
    use mecbench_sdk::Agent;
    use mecbench_sdk::EnvFactory;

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

    fn agent(cfg: &Tdl, factory: &EnvFactory, weight: &[f64], seed: u64) -> TdlAgent {
        tdl_agent(cfg.clone(), &ctx(factory, weight, seed)).unwrap()
    }

    fn tiny() -> Tdl {
        Tdl {
            steps_per_iter: 256,
            epochs: 2,
            minibatch_size: 64,
            num_envs: 2,
            hidden: vec![16, 16],
            ..Tdl::default()
        }
    }

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn linear_schedule_by_hand() {
        assert_eq!(linear_schedule(1e-4, 0.0, 0, 500), 1e-4);
        assert!((linear_schedule(1e-4, 0.0, 250, 500) - 5e-5).abs() < 1e-18);
        assert_eq!(linear_schedule(1e-4, 1e-5, 600, 500), 1e-5);
    }

    #[test]
    fn target_mean_eq28_by_hand() {
        // sigma_old = (0.5, 2), y2_max = 0.25 (sqrt = 0.5).
        // Row 0: mu = (0, 1), y = (0.3, 0.4), ||y|| = 0.5 -> factor min(1, 1) = 1, A > 0:
        //        mu_hat = (0 + 0.3 * 0.5, 1 + 0.4 * 2) = (0.15, 1.8).
        // Row 1: mu = (1, -1), y = (3, 4), ||y|| = 5 -> factor 0.1, A < 0:
        //        mu_hat = (1 - 0.1 * 3 * 0.5, -1 - 0.1 * 4 * 2) = (0.85, -1.8).
        // Row 2: A = 0 -> mu_hat = mu = (2, 2).
        let mu = [0.0f32, 1.0, 1.0, -1.0, 2.0, 2.0];
        let y = [0.3f32, 0.4, 3.0, 4.0, 1.0, 1.0];
        let out = target_means(&mu, &y, &[0.5, 2.0], &[2.0, -1.0, 0.0], 0.25);
        let expect = [0.15f32, 1.8, 0.85, -1.8, 2.0, 2.0];
        for (a, b) in out.iter().zip(&expect) {
            assert!((a - b).abs() < 1e-6, "{out:?}");
        }
    }

    #[test]
    fn scaled_mean_target_by_hand() {
        // The rows of `target_mean_eq28_by_hand` with advantages (2, -1, 0): mean |A| = 1, so
        // the steps are scaled by 2, -1 and 0: row 0 mu_hat = (0 + 2 * 0.15, 1 + 2 * 0.8) =
        // (0.3, 2.6); row 1 as under sign; row 2 unchanged.
        let mu = [0.0f32, 1.0, 1.0, -1.0, 2.0, 2.0];
        let y = [0.3f32, 0.4, 3.0, 4.0, 1.0, 1.0];
        let out = target_means_with(
            &mu,
            &y,
            &[0.5, 2.0],
            &[2.0, -1.0, 0.0],
            0.25,
            MeanTarget::Scaled,
        );
        let expect = [0.3f32, 2.6, 0.85, -1.8, 2.0, 2.0];
        for (a, b) in out.iter().zip(&expect) {
            assert!((a - b).abs() < 1e-6, "{out:?}");
        }
        // One large gain among small losses: A = (10, -1, -1, -1, -1), mean |A| = 2.8, so the
        // gain's step is capped at 3 (not 3.571) and each loss steps -1 / 2.8 = -0.357143.
        let mu = [0.0f32; 5];
        let y = [0.1f32, 0.1, 0.1, 0.1, 0.1];
        let out = target_means_with(
            &mu,
            &y,
            &[1.0],
            &[10.0, -1.0, -1.0, -1.0, -1.0],
            0.25,
            MeanTarget::Scaled,
        );
        assert!((out[0] - 0.3).abs() < 1e-6, "{out:?}");
        assert!((out[1] + 0.0357143).abs() < 1e-6, "{out:?}");
        // The sign rule on the same batch: the four losses outweigh the gain.
        let out = target_means(&mu, &y, &[1.0], &[10.0, -1.0, -1.0, -1.0, -1.0], 0.25);
        let drive: f32 = out.iter().sum::<f32>() / 5.0;
        assert!((drive + 0.06).abs() < 1e-6, "{drive}");
    }

    #[test]
    fn target_variance_eq27_eq31_by_hand() {
        // Rows as above with a = mu + y sigma_old: row 0 a = (0.15, 1.8), A > 0:
        // (a - mu)^2 = (0.0225, 0.64); rows 1 (A < 0) and 2 (A = 0): sigma_old^2 = (0.25, 4).
        // Eq. 31: sigma^2 = ((0.0225 + 0.25 + 0.25) / 3, (0.64 + 4 + 4) / 3) = (0.174167, 2.88).
        let mu = [0.0f32, 1.0, 1.0, -1.0, 2.0, 2.0];
        let a = [0.15f32, 1.8, 2.5, 7.0, 3.0, 3.0];
        let v = target_variances(&a, &mu, &[0.5, 2.0], &[2.0, -1.0, 0.0]);
        assert!(
            close(&v, &[0.0225, 0.64, 0.25, 4.0, 0.25, 4.0], 1e-6),
            "{v:?}"
        );
        let s = batch_sigma(&v, 2);
        assert!(
            close(&s, &[(0.5225f64 / 3.0).sqrt(), 2.88f64.sqrt()], 1e-6),
            "{s:?}"
        );
        // Eq. 30 with phi = 1: sqrt(sigma sigma_old) = (sqrt(0.417333 * 0.5), sqrt(1.697056 * 2))
        // = (0.456800, 1.842309).
        let new = sigma_update(&s, &[0.5, 2.0], 1.0);
        assert!(close(&new, &[0.456800, 1.842309], 1e-5), "{new:?}");
    }

    #[test]
    fn sigma_update_eq30_by_hand() {
        // sigma = 4, sigma_old = 1: phi = 1 -> 4^(1/2) = 2; phi = 3 -> 4^(1/4) = 1.414214.
        assert!(close(&sigma_update(&[4.0], &[1.0], 1.0), &[2.0], 1e-12));
        assert!(close(
            &sigma_update(&[4.0], &[1.0], 3.0),
            &[2f64.sqrt()],
            1e-12
        ));
        // A fixed point: sigma = sigma_old stays.
        assert!(close(&sigma_update(&[0.3], &[0.3], 1.0), &[0.3], 1e-12));
    }

    #[test]
    fn config_defaults_and_validation() {
        let l: Box<dyn Learner> = serde_yaml::from_str("kind: tdl").unwrap();
        assert_eq!(l.label(), "tdl");
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: tdl\ny2_max: 0").is_err());
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: tdl\ngamma: 1.5").is_err());
        assert!(serde_yaml::from_str::<Box<dyn Learner>>("kind: tdl\nbatch: 10").is_err());
        let t: Tdl = serde_yaml::from_str("phi: 2").unwrap();
        assert_eq!((t.phi, t.epochs, t.minibatch_size), (2.0, 60, 256));
        // Today's names keep working: each old name sets the field of its new name.
        let old: Tdl =
            serde_yaml::from_str("lr: 2.0e-4\nlr_final: 1.0e-5\nlr_decay_iters: 7").unwrap();
        let new: Tdl = serde_yaml::from_str(
            "learning_rate: 2.0e-4\nlearning_rate_final: 1.0e-5\nlearning_rate_decay_iters: 7",
        )
        .unwrap();
        assert_eq!(old, new);
        assert_eq!(
            (
                old.learning_rate,
                old.learning_rate_final,
                old.learning_rate_decay_iters
            ),
            (2e-4, 1e-5, 7)
        );
        assert!(serde_yaml::from_str::<Tdl>("lr: -1").is_err());
    }

    fn trained(seed: u64) -> TdlAgent {
        let f = pendulum();
        let mut a = agent(&tiny(), &f, &[1.0], seed);
        let mut envs = VecEnv::new(&f, 2, 5);
        let rep = a.train(&mut envs, 2).unwrap();
        assert_eq!(rep.env_steps, 512);
        assert!(rep.losses.iter().all(|(_, v)| v.is_finite()));
        a
    }

    /// The fused update and libtorch's compute the same targets, regressions and sigma: from
    /// the same agent and env, two iterations of `tiny` (with the critic trained in the first
    /// of three epochs only) by each end with parameters and sigma equal to float tolerance,
    /// and losses that agree, while training moved the parameters far more than that.
    /// The CPU backend and libtorch's run the one update to the same weights, sigma, step
    /// count and losses, to float tolerance.
    #[test]
    fn the_cpu_and_torch_backends_agree() {
        tch::set_num_threads(1);
        let f = pendulum();
        let cfg = Tdl {
            epochs: 3,
            value_epochs: 1,
            ..tiny()
        };
        let run = |fused: bool| {
            let mut a = agent(&cfg, &f, &[1.0], 9);
            a.core.fused = fused;
            a.core.refresh_cpu().unwrap();
            let mut envs = VecEnv::new(&f, 2, 31);
            let mut losses = Vec::new();
            for _ in 0..2 {
                losses = a.algo.iterate(&mut a.core, &mut a.opt, &mut envs).unwrap();
            }
            (a, losses)
        };
        let (by_torch, lt) = run(false);
        let (by_rust, lr) = run(true);
        let diff = crate::testutil::max_param_diff(&by_torch.core.vs, &by_rust.core.vs);
        assert!(diff < 1e-6, "fused against libtorch: {diff}");
        assert!(close(&by_torch.algo.sigma, &by_rust.algo.sigma, 1e-6));
        assert_eq!(by_torch.opt.steps(), by_rust.opt.steps());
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
    fn training_is_deterministic() {
        let (a, b, c) = crate::testutil::trained_twice_and_once_more(trained, 7);
        assert!(same_params(&a.core.vs, &b.core.vs));
        assert_eq!(a.algo.sigma, b.algo.sigma);
        assert!(!same_params(&a.core.vs, &c.core.vs));
    }

    /// Three tasks of three weights trained three iterations in lockstep (the critic trained
    /// in the first of two epochs only, a decaying step size) end with the parameters and sigma
    /// each gets trained alone, to float tolerance; training moved them far more than that.
    #[test]
    fn lockstep_population_matches_training_alone() {
        tch::set_num_threads(1);
        let f = bandit();
        let cfg = Tdl {
            learning_rate: 3e-3,
            learning_rate_decay_iters: 4,
            value_epochs: 1,
            ..tiny()
        };
        let weights = [[0.2, 0.8], [0.5, 0.5], [0.9, 0.1]];
        let envs = |k: usize| VecEnv::new(&f, 2, 30 + k as u64);
        let alone: Vec<TdlAgent> = weights
            .iter()
            .enumerate()
            .map(|(k, w)| {
                let mut a = agent(&cfg, &f, w, 7 + k as u64);
                a.train(&mut envs(k), 3).unwrap();
                a
            })
            .collect();
        let mut boxed: Vec<Box<dyn Agent>> = weights
            .iter()
            .enumerate()
            .map(|(k, w)| Box::new(agent(&cfg, &f, w, 7 + k as u64)) as Box<dyn Agent>)
            .collect();
        let mut all_envs: Vec<VecEnv> = (0..3).map(envs).collect();
        let (first, rest) = boxed.split_first_mut().unwrap();
        let reports = first
            .train_lockstep(rest, &mut all_envs, 3)
            .expect("tdl trains in lockstep")
            .unwrap();
        assert!(reports.iter().all(|r| r.env_steps == 768));
        let fresh = agent(&cfg, &f, &weights[0], 7);
        for (k, (b, a)) in boxed.iter_mut().zip(&alone).enumerate() {
            let b = b.as_any_mut().unwrap().downcast_mut::<TdlAgent>().unwrap();
            let diff = crate::testutil::max_param_diff(&a.core.vs, &b.core.vs);
            assert!(diff < 1e-5, "task {k}: {diff}");
            for (x, y) in a.algo.sigma.iter().zip(&b.algo.sigma) {
                assert!((x - y).abs() < 1e-6, "task {k}: sigma {x} vs {y}");
            }
            assert_eq!(a.opt.lr(), b.opt.lr());
        }
        let moved = crate::testutil::max_param_diff(&fresh.core.vs, &alone[0].core.vs);
        assert!(moved > 1e-3, "training moved the parameters by {moved}");
    }

    #[test]
    fn training_is_deterministic_across_threads() {
        tch::set_num_threads(1);
        let h1 = std::thread::spawn(|| trained(11));
        let h2 = std::thread::spawn(|| trained(11));
        let (a, b) = (h1.join().unwrap(), h2.join().unwrap());
        assert!(same_params(&a.core.vs, &b.core.vs));
        assert_eq!(a.algo.sigma, b.algo.sigma);
    }

    #[test]
    fn save_load_and_child() {
        tch::set_num_threads(1);
        let mut a = trained(3);
        assert_ne!(a.algo.sigma, vec![0.3]);
        let dir = scratch("tdl-save");
        a.save(&dir).unwrap();
        let f = pendulum();
        let mut b = agent(&tiny(), &f, &[1.0], 99);
        b.load(&dir).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(same_params(&a.core.vs, &b.core.vs));
        assert_eq!(a.algo.sigma, b.algo.sigma);
        let (mut x, mut y) = ([0f32; 1], [0f32; 1]);
        for k in 0..20 {
            let o = [(k as f32).cos(), (k as f32).sin(), k as f32 * 0.2 - 2.0];
            a.act(&o, true, &mut x);
            b.act(&o, true, &mut y);
            assert_eq!(x, y);
        }
        let c = a.core.child("tdl", &[1.0], 77).unwrap();
        assert!(same_params(&a.core.vs, &c.vs));
        let mut child = a.child(&[1.0], 77).unwrap();
        assert_eq!(child.weight(), &[1.0]);
        a.act(&[0.3, 0.4, 0.5], true, &mut x);
        child.act(&[0.3, 0.4, 0.5], true, &mut y);
        assert_eq!(x, y);
        let fb = bandit();
        let two = agent(&tiny(), &fb, &[0.5, 0.5], 1);
        assert_eq!(two.child(&[0.9, 0.1], 2).unwrap().weight(), &[0.9, 0.1]);
    }

    #[test]
    fn learns_the_weighted_bandit_optimum() {
        // As for PPO: w = (0.75, 0.25) on (-(a - 0.9)^2, -(a + 0.5)^2), optimum a* = 0.55.
        tch::set_num_threads(1);
        let f = bandit();
        let cfg = Tdl {
            steps_per_iter: 256,
            epochs: 10,
            minibatch_size: 64,
            num_envs: 4,
            learning_rate: 3e-3,
            learning_rate_decay_iters: 0,
            learning_rate_final: 3e-3,
            hidden: vec![16],
            ..Tdl::default()
        };
        let mut a = agent(&cfg, &f, &[0.75, 0.25], 1);
        let mut act = [0f32];
        a.act(&[1.0], true, &mut act);
        assert!(act[0].abs() < 0.1, "{act:?}");
        let mut envs = VecEnv::new(&f, 4, 1);
        a.train(&mut envs, 40).unwrap();
        a.act(&[1.0], true, &mut act);
        assert!(
            (act[0] - 0.55).abs() < 0.08,
            "mean action {} (optimum 0.55), sigma {:?}",
            act[0],
            a.algo.sigma
        );
        // Near the optimum few samples improve: sigma has shrunk.
        assert!(a.algo.sigma[0] < 0.3, "{:?}", a.algo.sigma);
        // The best weighted return is -(0.75 * 0.35^2 + 0.25 * 1.05^2) = -0.3675, and an action
        // off the optimum by d loses exactly d^2.
        let r = evaluate(&mut a, &f, 1);
        let d = f64::from(act[0]) - 0.55;
        assert!(
            (0.75 * r[0] + 0.25 * r[1] - (-0.3675 - d * d)).abs() < 1e-6,
            "{r:?}"
        );
    }

    #[test]
    fn target_drive_by_hand() {
        // y2_max = 0.25 (sqrt = 0.5), one action dimension, sigma_old = 2, mu_old = 1;
        // sqrt(2 / pi) = 0.7978846.
        // y = 0.3, A > 0: step 0.3, spread 0.3 - 0.7978846 = -0.4978846.
        // y = -2 and y = 2, A > 0: steps -0.5 and 0.5 (factor 0.25), spread 1.2021154 each.
        // y = 0.1, A < 0: step -0.1, spread -(0.1 - 0.7978846) = 0.6978846.
        // Means over 4 rows: drive 0.2 / 4 = 0.05, spread 2.6042309 / 4 = 0.6510577.
        let drive_of = |y: &[f32], adv: &[f64]| {
            let mu = vec![1.0f32; y.len()];
            let hat = target_means(&mu, y, &[2.0], adv, 0.25);
            target_drive(&mu, &hat, y, &[2.0], adv)
        };
        let (drive, spread) = drive_of(&[0.3, -2.0, 2.0, 0.1], &[1.0, 2.0, 0.5, -1.0]);
        assert!((drive[0] - 0.05).abs() < 1e-6, "{drive:?}");
        assert!((spread[0] - 0.651_057_7).abs() < 1e-6, "{spread:?}");
        // The symmetric saddle: both far samples win, both near ones lose: no drive, and a
        // spread of (2 (2 - 0.7978846) + 2 (0.7978846 - 0.1)) / 4 = 0.95.
        let (drive, spread) = drive_of(&[2.0, -2.0, 0.1, -0.1], &[1.0, 1.0, -1.0, -1.0]);
        assert!(drive[0].abs() < 1e-6, "{drive:?}");
        assert!((spread[0] - 0.95).abs() < 1e-7, "{spread:?}");
    }

    /// What eq. 28 asks of the mean on the small UAV-MEC instance of
    /// `benchmarks/learners.yaml` (5 GDs, 500 m x 500 m, 100 slots, FCFS, w = (0.5, 0.5)):
    /// `cargo test --release -p mecbench-learners -- --ignored --nocapture tdl_uav_drive`.
    /// Prints, every 5 iterations, the deterministic and stochastic returns and the batch's
    /// drive and spread per action dimension ([`target_drive`]). `TDL_UAV_ITERS` sets the
    /// iterations (60), `TDL_UAV_CFG` overrides settings.
    #[test]
    #[ignore]
    fn tdl_uav_drive_diagnostic() {
        use mecbench_sdk::mo::{MoEnv, UavMecMoEnv};
        use mecbench_sdk::EnvConfig;
        use std::sync::Arc;
        tch::set_num_threads(1);
        let iters: usize = env_or("TDL_UAV_ITERS", 60);
        // `TDL_UAV_ENV` (YAML, e.g. "{gds: 5, area_m: [500, 500], slots: 100, preset: learnable}")
        // replaces the small paper instance; `TDL_UAV_W1` sets w = (w1, 1 - w1).
        let env_cfg = match std::env::var("TDL_UAV_ENV") {
            Ok(_) => cfg_from_env::<EnvConfig>("TDL_UAV_ENV"),
            Err(_) => EnvConfig {
                gds: 5,
                area_m: [500.0, 500.0],
                slots: 100,
                ..EnvConfig::default()
            },
        };
        let f: EnvFactory = Arc::new(move || {
            Box::new(UavMecMoEnv::new(
                &env_cfg,
                1,
                Arc::new(mecbench_schedulers::Fcfs {}),
            )) as Box<dyn MoEnv>
        });
        let w1: f64 = env_or("TDL_UAV_W1", 0.5);
        let w = [w1, 1.0 - w1];
        // `TDL_UAV_CFG` (YAML, e.g. "init_std: 1.0") overrides the defaults.
        let cfg: Tdl = cfg_from_env("TDL_UAV_CFG");
        let mut a = agent(&cfg, &f, &w, 1);
        let mut envs = VecEnv::new(&f, cfg.num_envs, 1);
        let weighted = |r: &[f64]| w[0] * r[0] + w[1] * r[1];
        println!("iter det_return train_return sigma positive_adv drive[θ d α] spread[θ d α]");
        println!("0 {:.1}", weighted(&evaluate(&mut a, &f, 5)));
        for it in 1..=iters {
            let rep = a.train(&mut envs, 1).unwrap();
            if it % 5 == 0 {
                let det = weighted(&evaluate(&mut a, &f, 5));
                let tr = rep.episode_returns.iter().map(|r| weighted(r)).sum::<f64>()
                    / rep.episode_returns.len().max(1) as f64;
                let get = |k: &str| {
                    rep.losses
                        .iter()
                        .find(|(n, _)| n == k)
                        .map_or(f64::NAN, |(_, v)| *v)
                };
                println!(
                    "{it} {det:.1} {tr:.1} {:.3} {:.3} [{:+.4} {:+.4} {:+.4}] [{:+.4} {:+.4} {:+.4}]",
                    get("sigma"),
                    get("positive_adv"),
                    get("drive_0"),
                    get("drive_1"),
                    get("drive_2"),
                    get("spread_0"),
                    get("spread_1"),
                    get("spread_2"),
                );
            }
        }
    }

    /// The real check on Pendulum:
    /// `cargo test --release -p mecbench-learners -- --ignored --nocapture tdl_pendulum`.
    /// Set `PENDULUM_STEPS` to change the budget (300,000 by default).
    #[test]
    #[ignore]
    fn tdl_pendulum_validation() {
        tch::set_num_threads(1);
        let budget: u64 = env_or("PENDULUM_STEPS", 300_000);
        let f = pendulum();
        // `PENDULUM_CFG` (YAML, e.g. "gamma: 0.9") overrides the defaults.
        let cfg: Tdl = cfg_from_env("PENDULUM_CFG");
        println!("tdl pendulum config: {cfg:?}");
        let mut a = agent(&cfg, &f, &[1.0], 1);
        let mut envs = VecEnv::new(&f, cfg.num_envs, 1);
        let t0 = std::time::Instant::now();
        let mut it = 0;
        let mut last = evaluate(&mut a, &f, 10)[0];
        println!("tdl pendulum: iter 0 steps 0 eval {last:.1}");
        while envs.steps() < budget {
            let rep = a.train(&mut envs, 1).unwrap();
            it += 1;
            if it % 20 == 0 || envs.steps() >= budget {
                last = evaluate(&mut a, &f, 10)[0];
                let tr: f64 = rep.episode_returns.iter().map(|r| r[0]).sum::<f64>()
                    / rep.episode_returns.len().max(1) as f64;
                println!(
                    "tdl pendulum: iter {it} steps {} eval {last:.1} train {tr:.1} losses {:?} ({:.1} s)",
                    envs.steps(),
                    rep.losses,
                    t0.elapsed().as_secs_f64()
                );
            }
        }
        println!(
            "tdl pendulum final: {last:.1} after {} steps, {:.1} s",
            envs.steps(),
            t0.elapsed().as_secs_f64()
        );
        assert!(last > -700.0, "tdl reached only {last:.1} on Pendulum");
    }
}
