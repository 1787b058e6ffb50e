//! PPO's update in plain Rust on the CPU (the fused path, [`mecbench_nn::cpu`]): the
//! evaluation of the rollout, the targets and every minibatch step (forward, the clipped
//! surrogate and value losses, their gradients by hand, the gradient-norm clip and Adam) over
//! buffers allocated once, with no libtorch call between reading the agent's parameters and
//! Adam state at the start and writing them back at the end.
//!
//! It runs where the device is the CPU ([`fused_update`]), in both modes (the reproducible
//! mode's products by [`mecbench_nn::exact`]); CUDA keeps the libtorch update of `ppo.rs`,
//! which computes the same loss (the two agree to float tolerance, tested). Each agent's update
//! is its own computation, so a lockstep population runs its agents' updates in parallel on
//! the thread pool, and an agent ends with the weights it gets alone, bit for bit.

use crate::onpolicy::Core;
use crate::policy::{ActorCritic, Dims};
use crate::rollout::{self, Rollout};
use crate::validate::check_losses;
use mecbench_nn::cpu::{AdamState, CpuNet, LayerAt};
use mecbench_nn::optim::FlatAdam;
use mecbench_sdk::PluginError;
use tch::Device;

/// Whether an agent on `device` takes the fused update: the CPU, in either mode, unless
/// `MECBENCH_CPU_UPDATE=libtorch` asks for the libtorch update (kept for comparisons; the
/// provenance records the variable). Where libtorch's kernels are its portable ones (the
/// reproducible mode) the fused products are [`mecbench_nn::exact`]'s, whose bits hold on any
/// x86-64 CPU.
pub(crate) fn fused_update(device: Device) -> bool {
    static LIBTORCH: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let asked = *LIBTORCH.get_or_init(|| {
        std::env::var("MECBENCH_CPU_UPDATE")
            .map(|v| v.trim() == "libtorch")
            .unwrap_or(false)
    });
    device == Device::Cpu && !asked
}

/// The stacked actor-critic's layers in the flat order of the agent's [`FlatAdam`] (variables
/// by name), and the offset of the log-std.
fn layout(core: &Core) -> Result<(Vec<LayerAt>, Option<usize>), PluginError> {
    let offsets: std::collections::HashMap<String, usize> = crate::fused_off::flat_order(&core.vs)
        .0
        .into_iter()
        .map(|(k, (off, _))| (k, off))
        .collect();
    let missing = |k: &str| PluginError::Training(format!("fused update: no variable {k}"));
    let mut widths = vec![core.dims.od];
    widths.extend_from_slice(&core.hidden);
    widths.push(core.dims.ad.max(core.dims.m));
    let mut layers = Vec::with_capacity(widths.len() - 1);
    for (l, w) in widths.windows(2).enumerate() {
        let key = |what: &str| format!("{}.l{l}.{what}", ActorCritic::PREFIX);
        let (kw, kb) = (key("weight"), key("bias"));
        layers.push(LayerAt {
            w: *offsets.get(&kw).ok_or_else(|| missing(&kw))?,
            b: *offsets.get(&kb).ok_or_else(|| missing(&kb))?,
            inp: w[0],
            out: w[1],
        });
    }
    Ok((layers, offsets.get("log_std").copied()))
}

/// PPO's hyperparameters the update uses.
pub(crate) struct PpoStep {
    /// Passes over the batch.
    pub epochs: usize,
    /// Rows per minibatch.
    pub mb_size: usize,
    /// Clip range epsilon.
    pub clip: f64,
    /// Weight of the value loss.
    pub value_coef: f64,
    /// Weight of the entropy bonus.
    pub entropy_coef: f64,
    /// Gradient-norm clip.
    pub max_grad_norm: f64,
}

/// The buffers of one minibatch step.
#[derive(Default)]
struct Minibatch {
    obs: Vec<f32>,
    act: Vec<f32>,
    logp: Vec<f32>,
    adv: Vec<f32>,
    ret: Vec<f32>,
    dy_actor: Vec<f32>,
    dy_critic: Vec<f32>,
}

/// An agent's networks and Adam state taken out of libtorch for a fused update: the actor
/// (member 0) and the critic (member 1) of the stacked actor-critic, over one [`AdamState`].
pub(crate) struct Fused {
    actor: CpuNet,
    critic: CpuNet,
    /// Parameters, gradients and moments in the flat order of the agent's [`FlatAdam`].
    st: AdamState,
    /// Outputs of the stacked networks' last layer (max(ad, m)).
    out: usize,
    /// Where PPO's log-std lies in the flat buffer.
    ls_at: Option<usize>,
    dims: Dims,
}

/// A rollout evaluated by the networks that collected it.
pub(crate) struct FusedEval {
    /// Actor means mu_old(s), rows x ad.
    pub means: Vec<f32>,
    /// Critic values, rows x m.
    pub values: Vec<f64>,
    /// Critic values of the last observations, n x m.
    pub last_values: Vec<f64>,
}

impl Fused {
    /// Reads the agent's parameters and Adam state.
    pub(crate) fn take(core: &Core, opt: &FlatAdam) -> Result<Fused, PluginError> {
        let (layers, ls_at) = layout(core)?;
        Ok(Fused {
            out: layers.last().map_or(0, |l| l.out),
            actor: CpuNet::new(layers.clone(), core.activation),
            critic: CpuNet::new(layers, core.activation),
            st: opt.export_state(),
            ls_at,
            dims: core.dims,
        })
    }

    /// The first `w` columns of each row of a last-layer output.
    fn columns(y: &[f32], out: usize, w: usize) -> impl Iterator<Item = f32> + '_ {
        y.chunks_exact(out)
            .flat_map(move |r| r[..w].iter().copied())
    }

    /// Means, values and last values of the rollout `ro`.
    pub(crate) fn evaluate(&mut self, ro: &Rollout) -> FusedEval {
        let Dims { ad, m, .. } = self.dims;
        let (out, rows) = (self.out, ro.len());
        let means = Self::columns(
            self.actor.forward(&self.st.params, 0, &ro.obs, rows),
            out,
            ad,
        )
        .collect();
        let values = Self::columns(
            self.critic.forward(&self.st.params, 1, &ro.obs, rows),
            out,
            m,
        )
        .map(f64::from)
        .collect();
        let last_values = Self::columns(
            self.critic.forward(&self.st.params, 1, &ro.last_obs, ro.n),
            out,
            m,
        )
        .map(f64::from)
        .collect();
        FusedEval {
            means,
            values,
            last_values,
        }
    }

    /// Writes the trained state back into the agent: parameters and Adam's moments and count,
    /// the CPU actor, the iteration count.
    pub(crate) fn put(self, core: &mut Core, opt: &mut FlatAdam) -> Result<(), PluginError> {
        opt.import_state(&self.st)
            .map_err(|e| PluginError::Training(format!("fused update: {e}")))?;
        core.iteration += 1;
        core.refresh_cpu()
    }

    /// One regression step of TDL (its lines 5-9) on the `b` rows `obs`: the actor's mean onto
    /// `target` (mean squared error over all entries) and, when `returns` is given, the critic
    /// onto them (m times the mean squared error, weighted by `value_coef`); Adam as `cfg`
    /// says (its step size included), no gradient clip. Returns the two losses (the value
    /// loss 0 without returns).
    pub(crate) fn regression_step(
        &mut self,
        obs: &[f32],
        target: &[f32],
        returns: Option<&[f32]>,
        b: usize,
        value_coef: f64,
        cfg: mecbench_nn::optim::AdamConfig,
    ) -> (f64, f64) {
        let Dims { ad, m, .. } = self.dims;
        let out = self.out;
        self.st.zero_grad();
        let mean = self.actor.forward(&self.st.params, 0, obs, b);
        let mut dy = vec![0f32; b * out];
        let mut pl = 0f32;
        let scale = 2.0 / (b * ad) as f32;
        for r in 0..b {
            for j in 0..ad {
                let d = mean[r * out + j] - target[r * ad + j];
                pl += d * d;
                dy[r * out + j] = d * scale;
            }
        }
        let pl = pl / (b * ad) as f32;
        let params = std::mem::take(&mut self.st.params);
        self.actor
            .backward(&params, 0, obs, b, &dy, &mut self.st.grads);
        let mut vl = 0f32;
        if let Some(ret) = returns {
            let value = self.critic.forward(&params, 1, obs, b);
            dy.iter_mut().for_each(|d| *d = 0.0);
            let scale = (value_coef * 2.0 / b as f64) as f32;
            for r in 0..b {
                for k in 0..m {
                    let d = value[r * out + k] - ret[r * m + k];
                    vl += d * d;
                    dy[r * out + k] = d * scale;
                }
            }
            vl = vl / (b * m) as f32 * m as f32;
            self.critic
                .backward(&params, 1, obs, b, &dy, &mut self.st.grads);
        }
        self.st.params = params;
        self.st.step(cfg.lr, cfg.beta1, cfg.beta2, cfg.eps);
        (f64::from(pl), f64::from(vl))
    }
}

/// One PPO update of `core` and `opt` on the rollout `ro`: the evaluation, then `targets`
/// (the weighted standardised advantages and the returns of the rollout given its critic
/// values and last values), then the epochs of minibatches. Returns the losses as the libtorch
/// update reports them.
pub(crate) fn ppo_update(
    hp: &PpoStep,
    core: &mut Core,
    opt: &mut FlatAdam,
    ro: &Rollout,
    targets: impl FnOnce(&Core, &[f64], &[f64]) -> (Vec<f64>, Vec<f64>),
) -> Result<Vec<(String, f64)>, PluginError> {
    let Dims { od, ad, m } = core.dims;
    let mut f = Fused::take(core, opt)?;
    let ls_at = f
        .ls_at
        .ok_or_else(|| PluginError::Training("ppo: no log-std".into()))?;
    let out = f.out;
    let rows = ro.len();

    // The evaluation by the networks that collected the rollout.
    let ev = f.evaluate(ro);
    let log_std: Vec<f32> = f.st.params[ls_at..ls_at + ad].to_vec();
    let sigma: Vec<f32> = log_std.iter().map(|l| l.exp()).collect();
    let ls_sum: f32 = log_std.iter().sum();
    let old_logp: Vec<f32> = (0..rows)
        .map(|r| {
            let q: f32 = (0..ad)
                .map(|j| {
                    let z = (ro.actions[r * ad + j] - ev.means[r * ad + j]) / sigma[j];
                    z * z
                })
                .sum();
            q * -0.5 - ls_sum
        })
        .collect();
    let (aw, returns) = targets(core, &ev.values, &ev.last_values);
    let Fused {
        actor, critic, st, ..
    } = &mut f;

    let vl_scale = m as f64 * 0.5;
    let cfg = opt.config();
    let (clip_lo, clip_hi) = ((1.0 - hp.clip) as f32, (1.0 + hp.clip) as f32);
    let mut mb = Minibatch::default();
    let (mut pl_sum, mut vl_sum, mut count) = (0.0f64, 0.0f64, 0usize);
    for _ in 0..hp.epochs {
        let order: Vec<i64> = rollout::minibatches(rows, hp.mb_size, &mut core.rng)
            .into_iter()
            .flatten()
            .collect();
        let size = order.len().min(hp.mb_size);
        for idx in order.chunks_exact(size) {
            let b = idx.len();
            mb.obs.clear();
            mb.act.clear();
            mb.logp.clear();
            mb.adv.clear();
            mb.ret.clear();
            for &r in idx {
                let r = r as usize;
                mb.obs.extend_from_slice(&ro.obs[r * od..(r + 1) * od]);
                mb.act.extend_from_slice(&ro.actions[r * ad..(r + 1) * ad]);
                mb.logp.push(old_logp[r]);
                mb.adv.push(aw[r] as f32);
                mb.ret
                    .extend(returns[r * m..(r + 1) * m].iter().map(|&x| x as f32));
            }
            let log_std = &st.params[ls_at..ls_at + ad];
            let sigma: Vec<f32> = log_std.iter().map(|l| l.exp()).collect();
            let ls_sum: f32 = log_std.iter().sum();
            let mean = actor.forward(&st.params, 0, &mb.obs, b);
            let value = critic.forward(&st.params, 1, &mb.obs, b);
            st.zero_grad();
            mb.dy_actor.clear();
            mb.dy_actor.resize(b * out, 0.0);
            mb.dy_critic.clear();
            mb.dy_critic.resize(b * out, 0.0);
            let mut dls = vec![0f32; ad];
            let (mut pl, mut mse) = (0f32, 0f32);
            let inv_b = 1.0 / b as f32;
            let mut z = vec![0f32; ad];
            for r in 0..b {
                let mut q = 0f32;
                for j in 0..ad {
                    z[j] = (mb.act[r * ad + j] - mean[r * out + j]) / sigma[j];
                    q += z[j] * z[j];
                }
                let logp = q * -0.5 - ls_sum;
                let ratio = (logp - mb.logp[r]).exp();
                let a = mb.adv[r];
                let (s1, s2) = (ratio * a, ratio.clamp(clip_lo, clip_hi) * a);
                pl -= s1.min(s2);
                // d min(s1, s2) / d ratio: A where the unclipped term is the smaller one or
                // the ratio is inside the clip range (there the two are equal), else 0.
                let inside = (clip_lo..=clip_hi).contains(&ratio);
                let dr = if inside || s1 < s2 { -a * inv_b } else { 0.0 };
                let dlogp = dr * ratio;
                for j in 0..ad {
                    mb.dy_actor[r * out + j] = dlogp * z[j] / sigma[j];
                    dls[j] += dlogp * (z[j] * z[j] - 1.0);
                }
                for k in 0..m {
                    let d = value[r * out + k] - mb.ret[r * m + k];
                    mse += d * d;
                    mb.dy_critic[r * out + k] = d;
                }
            }
            let pl = pl * inv_b;
            let mse = mse / (b * m) as f32;
            let dv = (vl_scale * hp.value_coef) as f32 * 2.0 / (b * m) as f32;
            mb.dy_critic.iter_mut().for_each(|d| *d *= dv);
            let params = std::mem::take(&mut st.params);
            actor.backward(&params, 0, &mb.obs, b, &mb.dy_actor, &mut st.grads);
            critic.backward(&params, 1, &mb.obs, b, &mb.dy_critic, &mut st.grads);
            st.params = params;
            for (j, d) in dls.iter().enumerate() {
                st.grads[ls_at + j] = d - hp.entropy_coef as f32;
            }
            st.clip_grad_norm(hp.max_grad_norm);
            st.step(cfg.lr, cfg.beta1, cfg.beta2, cfg.eps);
            pl_sum += f64::from(pl);
            vl_sum += f64::from(mse) * vl_scale;
            count += 1;
        }
    }
    let s: Vec<f64> = st.params[ls_at..ls_at + ad]
        .iter()
        .map(|l| f64::from(l.exp()))
        .collect();
    let std_mean = s.iter().sum::<f64>() / s.len() as f64;
    f.put(core, opt)?;
    check_losses(vec![
        ("policy".into(), pl_sum / count.max(1) as f64),
        ("value".into(), vl_sum / count.max(1) as f64),
        ("std".into(), std_mean),
    ])
}
