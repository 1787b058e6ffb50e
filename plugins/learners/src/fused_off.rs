//! SAC's and TD3's training in plain Rust on the CPU (the fused path of the off-policy
//! learners, [`mecbench_nn::cpu`]): for a whole `train` call the actor, the twin critics, their
//! targets and the Adam states live in plain buffers, and each environment step's exploration
//! and each gradient update (forwards, the losses, their gradients by hand, Adam and the soft
//! target updates) run with no libtorch call. The parameters are read out of the agent's
//! stores at the start of the call and written back at its end.
//!
//! Where it runs: as the on-policy fused update ([`crate::fused::fused_update`]), the CPU in
//! either mode (the reproducible mode's products by [`mecbench_nn::exact`]); CUDA keeps the
//! libtorch update of `sac.rs` and `td3.rs`, which computes the same losses (the two agree to
//! float tolerance, tested). A population trains its agents in parallel on the thread pool, each exactly as it
//! trains alone.
//!
//! The networks' layout: [`CpuNet`] reads a member's layer as weights `[in, out]` and biases
//! `[out]`; the actors are `tch::nn::Linear` layers (weights `[out, in]`), the stacked critics
//! `[k, in, out]`. [`Layout`] maps the optimiser's flat buffer (variables by name) to this
//! canonical order and back, so that Adam's moments travel with their parameters.

use crate::offpolicy::Core;
use crate::replay::RawBatch;
use mecbench_nn::cpu::{self, AdamState, CpuNet, LayerAt};
use mecbench_nn::nn::{normal_vec, Activation};
use mecbench_nn::optim::{AdamConfig, FlatAdam, FlatStore};
use mecbench_sdk::PluginError;
use tch::nn::VarStore;

/// What the off-policy training loop asks of a fused algorithm.
pub(crate) trait FusedOff: Send {
    /// Exploration actions (`n x act_dim`, in [-1, 1]) for the observations `obs`
    /// (`n x obs_dim`) into `out`, the noise from the agent's RNG as the libtorch path draws it.
    fn explore(&mut self, core: &mut Core, obs: &[f32], n: usize, out: &mut [f32]);
    /// One gradient update on `b`; the losses by name, as the libtorch path reports them.
    fn update(&mut self, core: &mut Core, b: &RawBatch) -> Vec<(&'static str, f64)>;
}

fn err(what: &str, e: impl std::fmt::Display) -> PluginError {
    PluginError::Training(format!("fused update: {what}: {e}"))
}

/// Each variable of `vs` by name: its offset in the flat buffer of a [`FlatAdam`] or
/// [`FlatStore`] over `vs` (the variables in name order) and its shape; and the values in all.
pub(crate) fn flat_order(
    vs: &VarStore,
) -> (std::collections::HashMap<String, (usize, Vec<i64>)>, usize) {
    let mut named: Vec<(String, Vec<i64>)> = vs
        .variables()
        .into_iter()
        .map(|(k, t)| (k, t.size()))
        .collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let mut at = std::collections::HashMap::new();
    let mut total = 0usize;
    for (name, shape) in named {
        let n = shape.iter().product::<i64>() as usize;
        at.insert(name, (total, shape));
        total += n;
    }
    (at, total)
}

/// Where the layers of one network (one member or a stack of them) lie in a canonical buffer
/// read by [`CpuNet`] (per layer: weights `[k, in, out]`, then biases `[k, out]`), and which
/// value of the store's flat buffer (variables by name) each canonical value is.
pub(crate) struct Layout {
    /// The layers, input to output.
    pub layers: Vec<LayerAt>,
    /// `canonical[i] = flat[perm[i]]`.
    perm: Vec<usize>,
}

impl Layout {
    /// The layout of the network under `prefixes` in `vs`: one prefix of stacked layers
    /// (`<p>.l<i>.weight` `[k, in, out]`, `.bias` `[k, 1, out]`), or one `tch::nn::Linear`
    /// network per prefix (`.weight` `[out, in]`, `.bias` `[out]`), each a member. The
    /// variables must be exactly these layers.
    pub fn of(vs: &VarStore, prefixes: &[&str]) -> Result<Layout, PluginError> {
        let (at, total) = flat_order(vs);
        let get = |k: String| {
            at.get(&k)
                .cloned()
                .ok_or_else(|| err("layout", format!("no variable {k}")))
        };
        let (mut layers, mut perm) = (Vec::new(), Vec::with_capacity(total));
        for l in 0.. {
            if !at.contains_key(&format!("{}.l{l}.weight", prefixes[0])) {
                break;
            }
            let (w0, s0) = get(format!("{}.l{l}.weight", prefixes[0]))?;
            let stacked = s0.len() == 3;
            let (k, inp, out) = if stacked {
                (s0[0] as usize, s0[1] as usize, s0[2] as usize)
            } else {
                (prefixes.len(), s0[1] as usize, s0[0] as usize)
            };
            let wc = perm.len();
            if stacked {
                perm.extend(w0..w0 + k * inp * out);
                let (b0, _) = get(format!("{}.l{l}.bias", prefixes[0]))?;
                perm.extend(b0..b0 + k * out);
            } else {
                let mut biases = Vec::with_capacity(k * out);
                for p in prefixes {
                    let (w, s) = get(format!("{p}.l{l}.weight"))?;
                    let (b, _) = get(format!("{p}.l{l}.bias"))?;
                    if s != s0 {
                        return Err(err("layout", format!("{p}.l{l} differs from the others")));
                    }
                    for i in 0..inp {
                        perm.extend((0..out).map(|o| w + o * inp + i));
                    }
                    biases.extend(b..b + out);
                }
                perm.extend(biases);
            }
            layers.push(LayerAt {
                w: wc,
                b: wc + k * inp * out,
                inp,
                out,
            });
        }
        if layers.is_empty() || perm.len() != total {
            return Err(err(
                "layout",
                format!(
                    "{prefixes:?} are {} of the store's {total} values",
                    perm.len()
                ),
            ));
        }
        Ok(Layout { layers, perm })
    }

    fn to_canonical(&self, flat: &[f32]) -> Vec<f32> {
        self.perm.iter().map(|&i| flat[i]).collect()
    }

    fn to_flat(&self, canonical: &[f32]) -> Vec<f32> {
        let mut flat = vec![0f32; canonical.len()];
        for (&i, &v) in self.perm.iter().zip(canonical) {
            flat[i] = v;
        }
        flat
    }

    /// The optimiser's state in the canonical order.
    pub fn adam(&self, opt: &FlatAdam) -> AdamState {
        let st = opt.export_state();
        AdamState {
            grads: vec![0.0; st.params.len()],
            params: self.to_canonical(&st.params),
            m: self.to_canonical(&st.m),
            v: self.to_canonical(&st.v),
            steps: st.steps,
        }
    }

    /// Writes `st` (canonical order) back into the optimiser (and so the variables).
    pub fn put_adam(&self, st: &AdamState, opt: &mut FlatAdam) -> Result<(), PluginError> {
        let flat = AdamState {
            params: self.to_flat(&st.params),
            m: self.to_flat(&st.m),
            v: self.to_flat(&st.v),
            grads: Vec::new(),
            steps: st.steps,
        };
        opt.import_state(&flat).map_err(|e| err("write back", e))
    }

    /// A target network's values in the canonical order.
    pub fn store(&self, fs: &FlatStore) -> Vec<f32> {
        self.to_canonical(&fs.values())
    }

    /// Writes a target network's values back.
    pub fn put_store(&self, v: &[f32], fs: &mut FlatStore) -> Result<(), PluginError> {
        fs.set_values(&self.to_flat(v))
            .map_err(|e| err("write back", e))
    }
}

/// The critic's layout: one stacked pair under `q`, or two networks under `q1`, `q2`.
pub(crate) fn critic_layout(vs: &VarStore) -> Result<Layout, PluginError> {
    if vs.variables().contains_key("q.l0.weight") {
        Layout::of(vs, &["q"])
    } else {
        Layout::of(vs, &["q1", "q2"])
    }
}

/// One Adam step over `st` with the optimiser settings `cfg`.
fn adam_step(st: &mut AdamState, cfg: AdamConfig) {
    st.step(cfg.lr, cfg.beta1, cfg.beta2, cfg.eps);
}

/// `rows` rows of `[a | b]` (widths `wa`, `wb`) into `out`.
fn concat(a: &[f32], wa: usize, b: &[f32], wb: usize, rows: usize, out: &mut Vec<f32>) {
    out.clear();
    for r in 0..rows {
        out.extend_from_slice(&a[r * wa..(r + 1) * wa]);
        out.extend_from_slice(&b[r * wb..(r + 1) * wb]);
    }
}

/// `w . q` of row `r` of `q` (`rows x m`).
fn wdot(q: &[f32], r: usize, w: &[f32]) -> f32 {
    let m = w.len();
    q[r * m..(r + 1) * m]
        .iter()
        .zip(w)
        .map(|(a, b)| a * b)
        .sum()
}

/// Twin critics and their target over canonical buffers, and what their losses share.
struct Critics {
    layout: Layout,
    /// Parameters and Adam state.
    st: AdamState,
    cfg: AdamConfig,
    /// The target critics' values.
    target: Vec<f32>,
    /// One pass each for the two members (kept for the backward pass) and the target.
    nets: [CpuNet; 2],
    tnet: CpuNet,
    /// Inputs `[obs | act]`, outputs of both members, the output gradient, the input gradient.
    x: Vec<f32>,
    q: [Vec<f32>; 2],
    dy: Vec<f32>,
    dx: Vec<f32>,
    /// The weight, m.
    w: Vec<f32>,
}

impl Critics {
    fn take(
        vs: &VarStore,
        opt: &FlatAdam,
        target: &FlatStore,
        core: &Core,
    ) -> Result<Self, PluginError> {
        let layout = critic_layout(vs)?;
        let act = core.s.activation;
        let net = || CpuNet::new(layout.layers.clone(), act);
        Ok(Critics {
            st: layout.adam(opt),
            cfg: opt.config(),
            target: layout.store(target),
            nets: [net(), net()],
            tnet: net(),
            layout,
            x: Vec::new(),
            q: [Vec::new(), Vec::new()],
            dy: Vec::new(),
            dx: Vec::new(),
            w: core.weight.iter().map(|&v| v as f32).collect(),
        })
    }

    fn put(&self, opt: &mut FlatAdam, target: &mut FlatStore) -> Result<(), PluginError> {
        self.layout.put_adam(&self.st, opt)?;
        self.layout.put_store(&self.target, target)
    }

    /// The target critics on `(obs, act)`: per row the twin whose `w . Q'` is smaller (the
    /// first on ties), `rows x m`, into `out`.
    fn target_min(
        &mut self,
        obs: &[f32],
        act: &[f32],
        dims: (usize, usize),
        rows: usize,
        out: &mut Vec<f32>,
    ) {
        let (od, ad) = dims;
        let m = self.w.len();
        concat(obs, od, act, ad, rows, &mut self.x);
        for k in 0..2 {
            let y = self.tnet.forward(&self.target, k, &self.x, rows);
            self.q[k].clear();
            self.q[k].extend_from_slice(y);
        }
        out.clear();
        for r in 0..rows {
            let pick = if wdot(&self.q[0], r, &self.w) <= wdot(&self.q[1], r, &self.w) {
                0
            } else {
                1
            };
            out.extend_from_slice(&self.q[pick][r * m..(r + 1) * m]);
        }
    }

    /// One regression step of both critics onto `y` (`rows x m`) on `(obs, act)`: the loss
    /// 0.5 (L1 + L2), L the batch mean of the squared error summed over objectives.
    fn regress(
        &mut self,
        obs: &[f32],
        act: &[f32],
        dims: (usize, usize),
        y: &[f32],
        rows: usize,
    ) -> f64 {
        let (od, ad) = dims;
        concat(obs, od, act, ad, rows, &mut self.x);
        self.st.zero_grad();
        let scale = 1.0 / rows as f32;
        let mut loss = 0f64;
        for k in 0..2 {
            let q = self.nets[k].forward(&self.st.params, k, &self.x, rows);
            self.dy.clear();
            let mut l = 0f64;
            for (qv, yv) in q.iter().zip(y) {
                let e = qv - yv;
                l += f64::from(e * e);
                self.dy.push(e * scale);
            }
            loss += 0.5 * l / rows as f64;
            self.nets[k].backward(
                &self.st.params,
                k,
                &self.x,
                rows,
                &self.dy,
                &mut self.st.grads,
            );
        }
        adam_step(&mut self.st, self.cfg);
        loss
    }

    /// The critics (frozen) on `(obs, act)`, `members` of them; each member's outputs are left
    /// in `self.q` for [`Critics::action_grad`].
    fn evaluate(
        &mut self,
        obs: &[f32],
        act: &[f32],
        dims: (usize, usize),
        rows: usize,
        members: usize,
    ) {
        let (od, ad) = dims;
        concat(obs, od, act, ad, rows, &mut self.x);
        for k in 0..members {
            let y = self.nets[k].forward(&self.st.params, k, &self.x, rows);
            self.q[k].clear();
            self.q[k].extend_from_slice(y);
        }
    }

    /// Adds into `ga` (`rows x ad`) the gradient with respect to the actions of the last
    /// [`Critics::evaluate`] for the output gradient `dq[k]` of member `k` (rows x m; `None`:
    /// zero); no parameter gradients.
    fn action_grad(
        &mut self,
        dq: [Option<&[f32]>; 2],
        dims: (usize, usize),
        rows: usize,
        ga: &mut [f32],
    ) {
        let (od, ad) = dims;
        for (k, d) in dq.iter().enumerate() {
            let Some(d) = d else { continue };
            self.nets[k].backward_into(
                &self.st.params,
                k,
                &self.x,
                rows,
                d,
                None,
                Some(&mut self.dx),
            );
            let iw = od + ad;
            for r in 0..rows {
                for j in 0..ad {
                    ga[r * ad + j] += self.dx[r * iw + od + j];
                }
            }
        }
    }

    /// theta' <- theta' + tau (theta - theta'), as libtorch's `lerp_`.
    fn soft_update(&mut self, tau: f32) {
        soft_update(&mut self.target, &self.st.params, tau);
    }
}

/// `target <- target + tau (source - target)`.
fn soft_update(target: &mut [f32], source: &[f32], tau: f32) {
    for (t, s) in target.iter_mut().zip(source) {
        *t += tau * (s - *t);
    }
}

/// An actor over a canonical buffer, with two passes (the minibatch's observations, kept for
/// the backward pass, and any other).
struct Actor {
    layout: Layout,
    st: AdamState,
    cfg: AdamConfig,
    net: CpuNet,
    other: CpuNet,
    dy: Vec<f32>,
}

impl Actor {
    fn take(vs: &VarStore, opt: &FlatAdam, act: Activation) -> Result<Self, PluginError> {
        let layout = Layout::of(vs, &["pi"])?;
        Ok(Actor {
            st: layout.adam(opt),
            cfg: opt.config(),
            net: CpuNet::new(layout.layers.clone(), act),
            other: CpuNet::new(layout.layers.clone(), act),
            layout,
            dy: Vec::new(),
        })
    }

    /// The backward pass of the last `net` forward for `self.dy`, then Adam.
    fn step(&mut self, obs: &[f32], rows: usize) {
        self.st.zero_grad();
        self.net
            .backward(&self.st.params, 0, obs, rows, &self.dy, &mut self.st.grads);
        adam_step(&mut self.st, self.cfg);
    }
}

/// `(tanh(mu + sigma eps), log pi)` of SAC's squashed Gaussian for one actor output row
/// (`[mu | raw log-std]`), and what its gradient needs.
#[derive(Default)]
struct Squashed {
    /// Actions, rows x ad.
    a: Vec<f32>,
    /// Log-densities, rows.
    logp: Vec<f32>,
    /// sigma, z = (u - mu) / sigma, and whether the raw log-std was inside the clamp.
    sigma: Vec<f32>,
    z: Vec<f32>,
    inside: Vec<bool>,
}

impl Squashed {
    /// From the actor's outputs `y` (rows x 2 ad) and the noise `eps` (rows x ad): the
    /// log-density log N(u; mu, sigma) - sum log(1 - tanh(u)^2), the correction written as
    /// 2 (log 2 - u - softplus(-2 u)) (as `sac::squashed_log_prob`).
    fn of(y: &[f32], eps: &[f32], ad: usize, rows: usize) -> Squashed {
        let mut s = Squashed::default();
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        for r in 0..rows {
            let mut lp = 0f32;
            for j in 0..ad {
                let mu = y[r * 2 * ad + j];
                let raw = y[r * 2 * ad + ad + j];
                let ls = raw.clamp(-20.0, 2.0);
                let sigma = ls.exp();
                let u = mu + sigma * eps[r * ad + j];
                let z = (u - mu) / sigma;
                let x = -2.0 * u;
                let softplus = if x > 20.0 { x } else { x.exp().ln_1p() };
                let corr = 2.0 * (std::f32::consts::LN_2 - u - softplus);
                lp += -0.5 * z * z - ls - half_log_2pi as f32 - corr;
                s.a.push(cpu::tanh(u));
                s.sigma.push(sigma);
                s.z.push(z);
                s.inside.push((-20.0..=2.0).contains(&raw));
            }
            s.logp.push(lp);
        }
        s
    }

    /// The gradient at the actor's outputs (rows x 2 ad, into `dy`) of a loss with gradient
    /// `ga` at the actions and `gl` at every log-density, by the chain rule autograd takes
    /// through u = mu + sigma eps, z = (u - mu) / sigma and the correction
    /// (d/du of -log(1 - tanh(u)^2) is 2 tanh(u)).
    fn grad(&self, ga: &[f32], gl: f32, eps: &[f32], ad: usize, rows: usize, dy: &mut Vec<f32>) {
        dy.clear();
        dy.resize(rows * 2 * ad, 0.0);
        for r in 0..rows {
            for j in 0..ad {
                let i = r * ad + j;
                let (a, sigma, z) = (self.a[i], self.sigma[i], self.z[i]);
                let gz = -gl * z;
                let gu = ga[i] * (1.0 - a * a) + gl * 2.0 * a + gz / sigma;
                let gmu = gu - gz / sigma;
                let gls = gu * sigma * eps[i] - gz * z - gl;
                dy[r * 2 * ad + j] = gmu;
                dy[r * 2 * ad + ad + j] = if self.inside[i] { gls } else { 0.0 };
            }
        }
    }
}

/// SAC taken out of libtorch (see the module docs): the update of `sac.rs`, line for line.
pub(crate) struct SacFused {
    actor: Actor,
    critics: Critics,
    /// log alpha and its Adam state.
    alpha: AdamState,
    alpha_cfg: AdamConfig,
    target_entropy: f64,
    y: Vec<f32>,
    ga: Vec<f32>,
    dq: Vec<f32>,
}

/// What [`SacFused::take`] reads: the agent's stores and optimisers.
pub(crate) struct SacParts<'a> {
    pub actor: (&'a VarStore, &'a FlatAdam),
    pub critic: (&'a VarStore, &'a FlatAdam),
    pub target: &'a FlatStore,
    pub alpha: &'a FlatAdam,
    pub target_entropy: f64,
}

impl SacFused {
    /// Reads the agent's parameters and Adam states.
    pub fn take(p: SacParts<'_>, core: &Core) -> Result<SacFused, PluginError> {
        let alpha = p.alpha.export_state();
        if alpha.params.len() != 1 {
            return Err(err("sac", "log_alpha is not one value"));
        }
        Ok(SacFused {
            actor: Actor::take(p.actor.0, p.actor.1, core.s.activation)?,
            critics: Critics::take(p.critic.0, p.critic.1, p.target, core)?,
            alpha,
            alpha_cfg: p.alpha.config(),
            target_entropy: p.target_entropy,
            y: Vec::new(),
            ga: Vec::new(),
            dq: Vec::new(),
        })
    }

    /// Writes the trained state back.
    pub fn put(
        &self,
        actor: &mut FlatAdam,
        critic: &mut FlatAdam,
        target: &mut FlatStore,
        alpha: &mut FlatAdam,
    ) -> Result<(), PluginError> {
        self.actor.layout.put_adam(&self.actor.st, actor)?;
        self.critics.put(critic, target)?;
        alpha
            .import_state(&self.alpha)
            .map_err(|e| err("write back", e))
    }
}

impl FusedOff for SacFused {
    fn explore(&mut self, core: &mut Core, obs: &[f32], n: usize, out: &mut [f32]) {
        let ad = core.act_dim;
        let eps = normal_vec(&mut core.rng, n * ad);
        let y = self.actor.other.forward(&self.actor.st.params, 0, obs, n);
        out[..n * ad].copy_from_slice(&Squashed::of(y, &eps, ad, n).a);
    }

    fn update(&mut self, core: &mut Core, b: &RawBatch) -> Vec<(&'static str, f64)> {
        let (rows, od, ad, m) = (b.len, core.obs_dim, core.act_dim, core.m);
        let dims = (od, ad);
        let eps = normal_vec(&mut core.rng, rows * ad);
        let eps_next = normal_vec(&mut core.rng, rows * ad);

        // The current policy's actions on obs (kept for the actor loss).
        let pi = Squashed::of(
            self.actor
                .net
                .forward(&self.actor.st.params, 0, &b.obs, rows),
            &eps,
            ad,
            rows,
        );

        // Temperature: d/d log alpha of -mean(log alpha (log pi + H)) is -mean(log pi + H).
        let log_alpha = self.alpha.params[0];
        let alpha = log_alpha.exp();
        let mean_lp: f64 = pi
            .logp
            .iter()
            .map(|&l| f64::from(l) + self.target_entropy)
            .sum::<f64>()
            / rows as f64;
        let alpha_loss = -f64::from(log_alpha) * mean_lp;
        self.alpha.grads[0] = -mean_lp as f32;
        adam_step(&mut self.alpha, self.alpha_cfg);

        // Critics: the soft Bellman target with the weighted twin minimum.
        let next = Squashed::of(
            self.actor
                .other
                .forward(&self.actor.st.params, 0, &b.next_obs, rows),
            &eps_next,
            ad,
            rows,
        );
        let mut y = std::mem::take(&mut self.y);
        self.critics
            .target_min(&b.next_obs, &next.a, dims, rows, &mut y);
        let gamma = core.s.gamma as f32;
        for r in 0..rows {
            let not_done = 1.0 - b.done[r];
            for k in 0..m {
                let i = r * m + k;
                let next_q = y[i] - alpha * next.logp[r];
                y[i] = b.rew[i] + not_done * next_q * gamma;
            }
        }
        let c_loss = self.critics.regress(&b.obs, &b.act, dims, &y, rows);
        self.y = y;

        // Actor: maximise min(w . Q1, w . Q2) - alpha log pi through the updated, frozen
        // critics.
        self.critics.evaluate(&b.obs, &pi.a, dims, rows, 2);
        let w = self.critics.w.clone();
        let scale = 1.0 / rows as f32;
        let mut dq = std::mem::take(&mut self.dq);
        dq.clear();
        dq.resize(2 * rows * m, 0.0);
        let mut a_loss = 0f64;
        for r in 0..rows {
            let (v1, v2) = (
                wdot(&self.critics.q[0], r, &w),
                wdot(&self.critics.q[1], r, &w),
            );
            let k = if v1 <= v2 { 0 } else { 1 };
            a_loss += f64::from(alpha * pi.logp[r] - v1.min(v2));
            for (j, wj) in w.iter().enumerate() {
                dq[k * rows * m + r * m + j] = -wj * scale;
            }
        }
        a_loss /= rows as f64;
        let mut ga = std::mem::take(&mut self.ga);
        ga.clear();
        ga.resize(rows * ad, 0.0);
        let (d0, d1) = dq.split_at(rows * m);
        self.critics
            .action_grad([Some(d0), Some(d1)], dims, rows, &mut ga);
        pi.grad(&ga, alpha * scale, &eps, ad, rows, &mut self.actor.dy);
        self.actor.step(&b.obs, rows);
        self.ga = ga;
        self.dq = dq;

        self.critics.soft_update(core.s.tau as f32);
        vec![
            ("critic", c_loss),
            ("actor", a_loss),
            ("ent_coef_loss", alpha_loss),
            ("ent_coef", f64::from(alpha)),
        ]
    }
}

/// TD3's noise settings and delay, as its config gives them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Td3Noise {
    pub exploration: f64,
    pub target: f64,
    pub clip: f64,
    pub policy_delay: usize,
}

/// TD3 taken out of libtorch (see the module docs): the update of `td3.rs`, line for line.
pub(crate) struct Td3Fused {
    actor: Actor,
    /// The target actor's values (canonical order of `actor.layout`).
    actor_target: Vec<f32>,
    critics: Critics,
    noise: Td3Noise,
    /// The last actor loss (reported between delayed updates).
    pub last_actor_loss: f64,
    y: Vec<f32>,
    a2: Vec<f32>,
    ga: Vec<f32>,
    dq: Vec<f32>,
}

/// What [`Td3Fused::take`] reads: the agent's stores and optimisers.
pub(crate) struct Td3Parts<'a> {
    pub actor: (&'a VarStore, &'a FlatAdam),
    pub actor_target: &'a FlatStore,
    pub critic: (&'a VarStore, &'a FlatAdam),
    pub target: &'a FlatStore,
    pub noise: Td3Noise,
    pub last_actor_loss: f64,
}

impl Td3Fused {
    /// Reads the agent's parameters and Adam states.
    pub fn take(p: Td3Parts<'_>, core: &Core) -> Result<Td3Fused, PluginError> {
        let actor = Actor::take(p.actor.0, p.actor.1, core.s.activation)?;
        Ok(Td3Fused {
            actor_target: actor.layout.store(p.actor_target),
            actor,
            critics: Critics::take(p.critic.0, p.critic.1, p.target, core)?,
            noise: p.noise,
            last_actor_loss: p.last_actor_loss,
            y: Vec::new(),
            a2: Vec::new(),
            ga: Vec::new(),
            dq: Vec::new(),
        })
    }

    /// Writes the trained state back.
    pub fn put(
        &self,
        actor: &mut FlatAdam,
        actor_target: &mut FlatStore,
        critic: &mut FlatAdam,
        target: &mut FlatStore,
    ) -> Result<(), PluginError> {
        self.actor.layout.put_adam(&self.actor.st, actor)?;
        self.actor
            .layout
            .put_store(&self.actor_target, actor_target)?;
        self.critics.put(critic, target)
    }
}

impl FusedOff for Td3Fused {
    fn explore(&mut self, core: &mut Core, obs: &[f32], n: usize, out: &mut [f32]) {
        let ad = core.act_dim;
        let noise = normal_vec(&mut core.rng, n * ad);
        let y = self.actor.other.forward(&self.actor.st.params, 0, obs, n);
        let s = self.noise.exploration as f32;
        for (i, o) in out[..n * ad].iter_mut().enumerate() {
            *o = (cpu::tanh(y[i]) + noise[i] * s).clamp(-1.0, 1.0);
        }
    }

    fn update(&mut self, core: &mut Core, b: &RawBatch) -> Vec<(&'static str, f64)> {
        let (rows, od, ad, m) = (b.len, core.obs_dim, core.act_dim, core.m);
        let dims = (od, ad);
        let noise = normal_vec(&mut core.rng, rows * ad);
        // The smoothed target action and the clipped double-Q target.
        let (std, clip) = (self.noise.target as f32, self.noise.clip as f32);
        let t = self
            .actor
            .other
            .forward(&self.actor_target, 0, &b.next_obs, rows);
        self.a2.clear();
        self.a2.extend(
            t.iter()
                .zip(&noise)
                .map(|(&v, &e)| (cpu::tanh(v) + (e * std).clamp(-clip, clip)).clamp(-1.0, 1.0)),
        );
        let mut y = std::mem::take(&mut self.y);
        self.critics
            .target_min(&b.next_obs, &self.a2, dims, rows, &mut y);
        let gamma = core.s.gamma as f32;
        for r in 0..rows {
            let not_done = 1.0 - b.done[r];
            for k in 0..m {
                let i = r * m + k;
                y[i] = b.rew[i] + not_done * y[i] * gamma;
            }
        }
        let c_loss = self.critics.regress(&b.obs, &b.act, dims, &y, rows);
        self.y = y;

        if core.updates % self.noise.policy_delay as u64 == 0 {
            // The deterministic policy gradient on w . Q1 (critics frozen), then the soft
            // target updates of critics and actor.
            let a: Vec<f32> = self
                .actor
                .net
                .forward(&self.actor.st.params, 0, &b.obs, rows)
                .iter()
                .map(|&v| cpu::tanh(v))
                .collect();
            self.critics.evaluate(&b.obs, &a, dims, rows, 1);
            let w = self.critics.w.clone();
            let scale = 1.0 / rows as f32;
            let mut a_loss = 0f64;
            let mut dq = std::mem::take(&mut self.dq);
            dq.clear();
            for r in 0..rows {
                a_loss -= f64::from(wdot(&self.critics.q[0], r, &w));
                dq.extend(w.iter().map(|wj| -wj * scale));
            }
            a_loss /= rows as f64;
            let mut ga = std::mem::take(&mut self.ga);
            ga.clear();
            ga.resize(rows * ad, 0.0);
            self.critics
                .action_grad([Some(&dq), None], dims, rows, &mut ga);
            self.actor.dy.clear();
            self.actor
                .dy
                .extend(ga.iter().zip(&a).map(|(g, a)| g * (1.0 - a * a)));
            self.actor.step(&b.obs, rows);
            self.ga = ga;
            self.dq = dq;
            self.last_actor_loss = a_loss;
            let tau = core.s.tau as f32;
            self.critics.soft_update(tau);
            soft_update(&mut self.actor_target, &self.actor.st.params, tau);
        }
        vec![("critic", c_loss), ("actor", self.last_actor_loss)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::offpolicy::{train_by, OffPolicy, OffPolicyAgent};
    use crate::testutil::{max_param_diff, pendulum_ctx, pendulum_envs};
    use crate::{Sac, Td3};
    use mecbench_nn::nn::Activation;
    use mecbench_sdk::rand::Rng;
    use mecbench_sdk::BuildContext;

    /// Three observations, two actions, two objectives: every index of the update is used.
    fn ctx() -> BuildContext {
        BuildContext {
            obs_dim: 3,
            act_dim: 2,
            num_objectives: 2,
            weight: vec![0.3, 0.7],
            seed: 4,
            cuda: false,
        }
    }

    /// `n` random transitions (one in five terminal) into the agent's buffer.
    fn fill<A: OffPolicy>(a: &mut OffPolicyAgent<A>, n: usize) {
        let mut rng = mecbench_sdk::rng::stream_rng(8, "fill", 0);
        let mut u =
            |k: usize| -> Vec<f32> { (0..k).map(|_| rng.random_range(-1.0f32..1.0)).collect() };
        for i in 0..n {
            let (o, act, r, o2) = (u(3), u(2), u(2), u(3));
            let r: Vec<f64> = r.iter().map(|&x| f64::from(x)).collect();
            a.core.buffer.push(&o, &act, &r, &o2, i % 5 == 4);
        }
    }

    /// `k` updates by libtorch and by the fused path from the same agent state: the largest
    /// difference of any parameter (all stores) and of any loss.
    fn both<A: OffPolicy>(
        mut a: OffPolicyAgent<A>,
        mut b: OffPolicyAgent<A>,
        k: usize,
    ) -> (f64, f64) {
        fill(&mut a, 300);
        fill(&mut b, 300);
        let (mut la, mut lb) = (Vec::new(), Vec::new());
        for _ in 0..k {
            let c = &mut a.core;
            c.updates += 1;
            let batch = c.buffer.sample(&mut c.rng, c.s.batch_size, c.device);
            la.push(a.algo.update(&mut a.core, &batch));
        }
        let mut f = b.algo.fuse(&b.core).unwrap();
        let mut raw = RawBatch::default();
        for _ in 0..k {
            let c = &mut b.core;
            c.updates += 1;
            let idx = c.buffer.sample_indices(&mut c.rng, c.s.batch_size);
            c.buffer.gather_raw(&idx, &mut raw);
            lb.push(f.update(&mut b.core, &raw));
        }
        b.algo.unfuse(&f).unwrap();
        let params = a
            .stores()
            .iter()
            .zip(b.stores())
            .map(|(x, y)| max_param_diff(x, y))
            .fold(0.0, f64::max);
        let mut losses = 0f64;
        for (x, y) in la.iter().flatten().zip(lb.iter().flatten()) {
            assert_eq!(x.0, y.0);
            losses = losses.max((x.1 - y.1).abs() / (1.0 + x.1.abs()));
        }
        (params, losses)
    }

    #[test]
    fn sacs_fused_update_agrees_with_libtorchs() {
        tch::set_num_threads(1);
        for act in [Activation::Relu, Activation::Tanh] {
            let cfg = Sac {
                batch_size: 64,
                hidden: vec![16, 12],
                activation: act,
                learning_rate: 1e-3,
                ..Sac::default()
            };
            let new = || crate::sac::SacAgent::new(&cfg, &ctx()).unwrap();
            let (p, l) = both(new(), new(), 6);
            assert!(p < 1e-6, "{act:?}: parameters differ by {p}");
            assert!(l < 1e-4, "{act:?}: losses differ by {l}");
        }
    }

    #[test]
    fn td3s_fused_update_agrees_with_libtorchs() {
        tch::set_num_threads(1);
        // 256-wide hidden layers: the critics are two networks (q1, q2), not a stack.
        for hidden in [vec![16, 12], vec![256]] {
            let cfg = Td3 {
                batch_size: 64,
                hidden: hidden.clone(),
                learning_rate: 1e-3,
                ..Td3::default()
            };
            let new = || crate::td3::Td3Agent::new(&cfg, &ctx()).unwrap();
            let (p, l) = both(new(), new(), 6);
            assert!(p < 1e-6, "{hidden:?}: parameters differ by {p}");
            assert!(l < 1e-4, "{hidden:?}: losses differ by {l}");
        }
    }

    #[test]
    fn a_fused_training_call_agrees_with_libtorchs_and_moves_the_weights() {
        tch::set_num_threads(1);
        let cfg = Sac {
            learning_starts: 64,
            steps_per_iter: 120,
            batch_size: 32,
            hidden: vec![32, 32],
            ..Sac::default()
        };
        let run = |fused: bool| {
            let mut a = crate::sac::SacAgent::new(&cfg, &pendulum_ctx(3)).unwrap();
            let rep = train_by(&mut a, &mut pendulum_envs(2, 5), 2, fused).unwrap();
            (a, rep)
        };
        let ((t, rt), (f, rf)) = (run(false), run(true));
        assert_eq!(rt.env_steps, 240);
        assert_eq!(t.core.updates, f.core.updates);
        assert_eq!(t.core.updates, 240 - 64 + 2);
        let diff = t
            .stores()
            .iter()
            .zip(f.stores())
            .map(|(x, y)| max_param_diff(x, y))
            .fold(0.0, f64::max);
        assert!(diff < 1e-5, "fused against libtorch: {diff}");
        for ((kt, vt), (kf, vf)) in rt.losses.iter().zip(&rf.losses) {
            assert_eq!(kt, kf);
            assert!(
                (vt - vf).abs() <= 1e-3 * (1.0 + vt.abs()),
                "{kt}: {vt} against {vf}"
            );
        }
        let fresh = crate::sac::SacAgent::new(&cfg, &pendulum_ctx(3)).unwrap();
        let moved = max_param_diff(fresh.stores()[0], f.stores()[0]);
        assert!(moved > 1e-3, "training moved the actor by {moved}");
    }
}
