//! `ppo`: multi-objective PPO, the policy optimiser of PGMORL's MOPG (Xu et al. 2020) and of the
//! paper's rival EMO-PPO-SA: a clipped surrogate (Schulman et al. 2017, eq. 7) on the weighted
//! advantage A_w = w . A of a vector critic (paper eq. 24), GAE (Schulman et al. 2016), a
//! state-independent log-std diagonal Gaussian, observation and per-objective return
//! normalisation (see `normalise`).

use crate::onpolicy::{Core, OnPolicy, OnPolicyAgent};
use crate::policy::{ActorCritic, Dims};
use crate::validate::{check_losses, hidden_layers, invalid};
use crate::{advantage, fused, lockstep, rollout};
use mecbench_nn::nn::{self as snn, Activation};
use mecbench_nn::optim::{AdamConfig, FlatAdam};
use mecbench_sdk::{
    validate, BuildContext, Learner, LearnerInstance, LearnerWorkload, PluginError, VecEnv,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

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
/// -mean(min(rho A, clip(rho, 1 - eps, 1 + eps) A)) for probability ratios `ratio` rho.
pub(crate) fn clipped_surrogate_loss(ratio: &Tensor, adv: &Tensor, clip: f64) -> Tensor {
    -surrogate_terms(ratio, adv, clip).mean(Kind::Float)
}

/// min(rho A, clip(rho, 1 - eps, 1 + eps) A) per entry.
fn surrogate_terms(ratio: &Tensor, adv: &Tensor, clip: f64) -> Tensor {
    let surr1 = ratio * adv;
    let surr2 = ratio.clamp(1.0 - clip, 1.0 + clip) * adv;
    surr1.minimum(&surr2)
}

/// The log-density of a diagonal Gaussian without its constant, per row (`[B, 1]`):
/// -0.5 sum(((a - mu) / sigma)^2) - sum(log sigma). Ratios of densities need no constant.
pub(crate) fn log_density(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    ((actions - mean) / log_std.exp())
        .square()
        .sum_dim_intlist(-1, true, Kind::Float)
        * -0.5
        - log_std.sum_dim_intlist(-1, true, Kind::Float)
}

/// A PPO agent built by [`Ppo`]: the shared on-policy agent running PPO's update.
pub type PpoAgent = OnPolicyAgent<Ppo>;

/// PPO's state-independent log-std (a trainable variable of the shared core).
fn log_std(core: &Core) -> &Tensor {
    core.log_std.as_ref().expect("ppo has a log-std")
}

/// sigma = exp(log_std) as plain values.
fn ppo_sigma(core: &Core) -> Vec<f32> {
    mecbench_nn::nn::to_vec(&log_std(core).exp())
}

/// The consecutive column blocks of `t` along `dim`, of the widths `widths`, in order (views of
/// `t`, nothing computed): an epoch's gathered rows cut into observations, actions, ...
fn column_blocks<const N: usize>(t: &Tensor, dim: i64, widths: [usize; N]) -> [Tensor; N] {
    let mut start = 0i64;
    widths.map(|w| {
        let block = t.narrow(dim, start, w as i64);
        start += w as i64;
        block
    })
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

impl Ppo {
    /// [`OnPolicy::iterate`] by the fused update (`fused`) or by libtorch's.
    fn iterate_by(
        &self,
        core: &mut Core,
        opt: &mut FlatAdam,
        envs: &mut VecEnv,
        fused: bool,
    ) -> Result<Vec<(String, f64)>, PluginError> {
        let cfg = self;
        let n = envs.len();
        let m = core.dims.m;
        let steps = (cfg.steps_per_iter / n).max(1);
        let sigma = ppo_sigma(core);
        let ro = core.collect(envs, steps, &sigma, cfg.gamma);
        if fused {
            return fused::ppo_update(&cfg.fused_step(ro.len()), core, opt, &ro, |c, v, lv| {
                targets(cfg, c, &ro, v, lv)
            });
        }
        let ev = core.evaluate(&ro);
        let rows = ro.len();
        let old_logp = tch::no_grad(|| log_density(&ev.actions, &ev.means, log_std(core)));

        let (aw, returns) = targets(cfg, core, &ro, &ev.values, &ev.last_values);
        let dev = core.device;
        let aw_t =
            Tensor::from_slice(&aw.iter().map(|&x| x as f32).collect::<Vec<_>>()).to_device(dev);
        let ret32: Vec<f32> = returns.iter().map(|&x| x as f32).collect();
        let ret_t = mecbench_nn::nn::matrix(&ret32, rows, m, dev);

        let mb_size = (rows / cfg.num_minibatches).max(1);
        // Everything a minibatch needs in one matrix:
        // [obs | actions | old log-density | weighted advantage | returns].
        let (od, ad) = (core.dims.od, core.dims.ad);
        let data = Tensor::cat(
            &[
                ev.obs.shallow_clone(),
                ev.actions.shallow_clone(),
                old_logp,
                aw_t.unsqueeze(1),
                ret_t,
            ],
            1,
        );
        // The critic's loss 0.5 * sum over objectives of the batch-mean squared error is
        // m * 0.5 * (mean over all entries), one fused call; its weight folded in.
        let vl_scale = m as f64 * 0.5;
        let (mut pl_sum, mut vl_sum, mut count) = (0.0, 0.0, 0usize);
        for _ in 0..cfg.epochs {
            // One gather per epoch: the epoch's shuffle (cut into minibatches, the remainder
            // dropped) laid out in order, so that each minibatch is a slice of it.
            let order: Vec<i64> = rollout::minibatches(rows, mb_size, &mut core.rng)
                .into_iter()
                .flatten()
                .collect();
            let size = (order.len() as i64).min(mb_size as i64);
            let shuffled = data.index_select(0, &Tensor::from_slice(&order).to_device(dev));
            let [obs_e, act_e, logp_e, adv_e, ret_e] =
                column_blocks(&shuffled, 1, [od, ad, 1, 1, m]);
            for k in 0..order.len() as i64 / size {
                let rows_k = |t: &Tensor| t.narrow(0, k * size, size);
                let obs = rows_k(&obs_e);
                let (mean, values) = core.ac.forward(&obs);
                let log_std = log_std(core);
                let ratio = (log_density(&rows_k(&act_e), &mean, log_std) - rows_k(&logp_e)).exp();
                let pl = clipped_surrogate_loss(&ratio, &rows_k(&adv_e), cfg.clip_param);
                let mse = values.mse_loss(&rows_k(&ret_e), tch::Reduction::Mean);
                let mut loss = &pl + &mse * (vl_scale * cfg.value_loss_coef);
                if cfg.entropy_coef > 0.0 {
                    // Entropy of the diagonal Gaussian: sum(log sigma) + d/2 (1 + ln 2 pi).
                    loss -= log_std.sum(Kind::Float) * cfg.entropy_coef;
                }
                opt.zero_grad();
                loss.backward();
                opt.clip_grad_norm(cfg.max_grad_norm);
                opt.step();
                pl_sum += pl.double_value(&[]);
                vl_sum += mse.double_value(&[]) * vl_scale;
                count += 1;
            }
        }
        core.iteration += 1;
        core.refresh_cpu()?;
        let std_mean = {
            let s = ppo_sigma(core);
            s.iter().map(|&x| x as f64).sum::<f64>() / s.len() as f64
        };
        check_losses(vec![
            ("policy".into(), pl_sum / count as f64),
            ("value".into(), vl_sum / count as f64),
            ("std".into(), std_mean),
        ])
    }

    /// The hyperparameters of the fused update for a rollout of `rows` rows.
    fn fused_step(&self, rows: usize) -> fused::PpoStep {
        fused::PpoStep {
            epochs: self.epochs,
            mb_size: (rows / self.num_minibatches).max(1),
            clip: self.clip_param,
            value_coef: self.value_loss_coef,
            entropy_coef: self.entropy_coef,
            max_grad_norm: self.max_grad_norm,
        }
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
        )?;
        if let Some(m) = &self.init_action_mean {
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
    /// (by the fused update where [`fused::fused_update`] says so).
    fn iterate(
        &mut self,
        core: &mut Core,
        opt: &mut FlatAdam,
        envs: &mut VecEnv,
    ) -> Result<Vec<(String, f64)>, PluginError> {
        let fused = fused::fused_update(core.device);
        self.iterate_by(core, opt, envs, fused)
    }

    fn lockstep_with(&self, other: &Self) -> bool {
        self == other
    }

    /// [`OnPolicy::iterate`] for every agent of `batch` at once (see `crate::lockstep`): the
    /// same rollout, targets, minibatch orders and steps per agent, each layer of all agents one
    /// batched call.
    fn iterate_lockstep(
        batch: &mut [&mut PpoAgent],
        envs: &mut [VecEnv],
    ) -> Result<Vec<Vec<(String, f64)>>, PluginError> {
        let cfg = batch[0].algo.clone();
        let na = batch.len();
        let n = envs[0].len();
        let Dims { od, ad, m } = batch[0].core.dims;
        let steps = (cfg.steps_per_iter / n).max(1);
        let sigmas: Vec<Vec<f32>> = batch.iter().map(|a| ppo_sigma(&a.core)).collect();
        let ros = lockstep::collect_all(batch, envs, steps, &sigmas, cfg.gamma);
        if fused::fused_update(batch[0].core.device) {
            // Each agent's update is its own computation: the agents in parallel.
            let hp = cfg.fused_step(ros[0].len());
            return batch
                .par_iter_mut()
                .zip(ros.par_iter())
                .map(|(a, ro)| {
                    let a = &mut **a;
                    fused::ppo_update(&hp, &mut a.core, &mut a.opt, ro, |c, v, lv| {
                        targets(&cfg, c, ro, v, lv)
                    })
                })
                .collect();
        }
        let mut pop = lockstep::gather(batch)?;
        let ev = lockstep::evaluate(&pop, &ros);
        let rows = ros[0].len();
        let dev = pop.device;
        let log_std = pop
            .log_std
            .as_ref()
            .map(Tensor::shallow_clone)
            .ok_or_else(|| PluginError::Training("ppo: no log-std".into()))?;
        let old_logp = tch::no_grad(|| log_density(&ev.actions, &ev.means, &log_std));
        let mut parts = Vec::with_capacity(na);
        for (i, a) in batch.iter().enumerate() {
            let (aw, returns) = targets(&cfg, &a.core, &ros[i], &ev.values[i], &ev.last_values[i]);
            let aw32: Vec<f32> = aw.iter().map(|&x| x as f32).collect();
            let ret32: Vec<f32> = returns.iter().map(|&x| x as f32).collect();
            let i = i as i64;
            parts.push(Tensor::cat(
                &[
                    ev.obs.select(0, i),
                    ev.actions.select(0, i),
                    old_logp.select(0, i),
                    mecbench_nn::nn::matrix(&aw32, rows, 1, dev),
                    mecbench_nn::nn::matrix(&ret32, rows, m, dev),
                ],
                1,
            ));
        }
        let data = Tensor::stack(&parts, 0);
        let mb_size = (rows / cfg.num_minibatches).max(1);
        let vl_scale = m as f64 * 0.5;
        let lrs: Vec<f64> = batch.iter().map(|a| a.opt.lr()).collect();
        let zeros = || Tensor::zeros([na as i64], (Kind::Float, dev));
        let (mut pl_sum, mut vl_sum, mut count) = (zeros(), zeros(), 0usize);
        let dims: &[i64] = &[1, 2];
        for _ in 0..cfg.epochs {
            let orders: Vec<Vec<i64>> = batch
                .iter_mut()
                .map(|a| {
                    rollout::minibatches(rows, mb_size, &mut a.core.rng)
                        .into_iter()
                        .flatten()
                        .collect()
                })
                .collect();
            let len = orders[0].len() as i64;
            let size = len.min(mb_size as i64);
            let shuffled = lockstep::gather_epoch(&data, &orders, rows);
            let [obs_e, act_e, logp_e, adv_e, ret_e] =
                column_blocks(&shuffled, 2, [od, ad, 1, 1, m]);
            for k in 0..len / size {
                let rows_k = |t: &Tensor| t.narrow(1, k * size, size);
                let (mean, values) = pop.forward(&rows_k(&obs_e));
                let ratio = (log_density(&rows_k(&act_e), &mean, &log_std) - rows_k(&logp_e)).exp();
                let pl = -surrogate_terms(&ratio, &rows_k(&adv_e), cfg.clip_param).mean_dim(
                    dims,
                    false,
                    Kind::Float,
                );
                let mse = (values - rows_k(&ret_e))
                    .square()
                    .mean_dim(dims, false, Kind::Float);
                let mut loss = &pl + &mse * (vl_scale * cfg.value_loss_coef);
                if cfg.entropy_coef > 0.0 {
                    loss -= log_std.sum_dim_intlist(dims, false, Kind::Float) * cfg.entropy_coef;
                }
                pop.step(&loss, Some(cfg.max_grad_norm), &lrs);
                tch::no_grad(|| {
                    pl_sum += pl.detach();
                    vl_sum += mse.detach();
                });
                count += 1;
            }
        }
        lockstep::scatter(&pop, batch)?;
        let (pl_sum, vl_sum) = (
            mecbench_nn::nn::to_vec(&pl_sum),
            mecbench_nn::nn::to_vec(&vl_sum),
        );
        batch
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let s = ppo_sigma(&a.core);
                let std_mean = s.iter().map(|&x| x as f64).sum::<f64>() / s.len() as f64;
                check_losses(vec![
                    ("policy".into(), f64::from(pl_sum[i]) / count as f64),
                    (
                        "value".into(),
                        f64::from(vl_sum[i]) * vl_scale / count as f64,
                    ),
                    ("std".into(), std_mean),
                ])
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{bandit, cfg_from_env, env_or, evaluate, pendulum, same_params, scratch};
    use mecbench_sdk::mo::Pendulum;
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

    /// The fused update and libtorch's compute the same loss and gradients: from the same
    /// agent and rollout (same seed, same env), two iterations of `tiny` (16 minibatch steps
    /// each) by each end with parameters equal to float tolerance, the same Adam step count
    /// and losses that agree, while training moved the parameters far more than that.
    #[test]
    fn the_fused_update_agrees_with_libtorchs() {
        tch::set_num_threads(1);
        let f = pendulum();
        let cfg = Ppo {
            entropy_coef: 0.01,
            ..tiny()
        };
        let run = |fused: bool| {
            let mut a = agent(&cfg, &f, &[1.0], 9);
            let mut envs = VecEnv::new(&f, 2, 31);
            let mut losses = Vec::new();
            for _ in 0..2 {
                losses = cfg
                    .iterate_by(&mut a.core, &mut a.opt, &mut envs, fused)
                    .unwrap();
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
