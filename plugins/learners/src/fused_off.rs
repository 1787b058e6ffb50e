//! The glue of the off-policy learners' CPU backend
//! ([`mecbench_kernels::off_policy::CpuOffPolicy`]): for a whole `train` call the actor, the
//! twin critics, their targets and the Adam states are read out of the agent's libtorch stores
//! into plain buffers ([`take`]) and written back at its end ([`put`]); in between, SAC's and
//! TD3's one update (`sac.rs`, `td3.rs`, over [`mecbench_backend::OffPolicyNets`]) runs with
//! no libtorch call.
//!
//! The networks' layout: [`mecbench_nn::cpu::CpuNet`] reads a member's layer as weights
//! `[in, out]` and biases `[out]`; the actors are `tch::nn::Linear` layers (weights
//! `[out, in]`), the stacked critics `[k, in, out]`. [`Layout`] maps the optimiser's flat
//! buffer (variables by name) to this canonical order and back, so that Adam's moments travel
//! with their parameters.

use crate::offpolicy::Core;
use mecbench_backend::OffDims;
use mecbench_kernels::off_policy::{Adam, CpuOffPolicy, Trained};
use mecbench_nn::cpu::{AdamState, LayerAt};
use mecbench_nn::optim::{FlatAdam, FlatStore};
use mecbench_sdk::PluginError;
use tch::nn::VarStore;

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

/// The trained network of `vs` (layout `layout`) and its optimiser, for the CPU backend.
fn trained(layout: &Layout, opt: &FlatAdam) -> Trained {
    Trained {
        layers: layout.layers.clone(),
        st: layout.adam(opt),
        adam: adam_of(opt),
    }
}

/// The CPU backend's Adam settings of `opt`.
fn adam_of(opt: &FlatAdam) -> Adam {
    let c = opt.config();
    Adam {
        lr: c.lr,
        beta1: c.beta1,
        beta2: c.beta2,
        eps: c.eps,
    }
}

/// What [`take`] reads: an off-policy agent's stores and optimisers.
pub(crate) struct OffStores<'a> {
    /// The actor (variables under `pi`) and its optimiser.
    pub actor: (&'a VarStore, &'a FlatAdam),
    /// The target actor (TD3).
    pub actor_target: Option<&'a FlatStore>,
    /// The twin critics and their optimiser.
    pub critic: (&'a VarStore, &'a FlatAdam),
    /// The target critics.
    pub target: &'a FlatStore,
    /// The log-temperature's optimiser (SAC).
    pub alpha: Option<&'a FlatAdam>,
}

/// What [`put`] writes: the same, to write into.
pub(crate) struct OffParts<'a> {
    /// The actor (variables under `pi`) and its optimiser.
    pub actor: (&'a VarStore, &'a mut FlatAdam),
    /// The target actor (TD3).
    pub actor_target: Option<&'a mut FlatStore>,
    /// The twin critics and their optimiser.
    pub critic: (&'a VarStore, &'a mut FlatAdam),
    /// The target critics.
    pub target: &'a mut FlatStore,
    /// The log-temperature's optimiser (SAC).
    pub alpha: Option<&'a mut FlatAdam>,
}

/// The agent taken out of libtorch for a `train` call on the CPU backend (see the module
/// docs): its parameters and Adam states in the canonical order.
pub(crate) fn take(
    p: OffStores<'_>,
    core: &Core,
    actor_out: usize,
) -> Result<CpuOffPolicy, PluginError> {
    let al = Layout::of(p.actor.0, &["pi"])?;
    let cl = critic_layout(p.critic.0)?;
    let alpha = match p.alpha {
        Some(a) => {
            let st = a.export_state();
            if st.params.len() != 1 {
                return Err(err("sac", "log_alpha is not one value"));
            }
            Some(Trained {
                layers: Vec::new(),
                st,
                adam: adam_of(a),
            })
        }
        None => None,
    };
    let dims = OffDims {
        od: core.obs_dim,
        ad: core.act_dim,
        m: core.m,
        actor_out,
    };
    Ok(CpuOffPolicy::new(
        dims,
        core.s.activation,
        trained(&al, p.actor.1),
        p.actor_target.map(|t| al.store(t)),
        (trained(&cl, p.critic.1), cl.store(p.target)),
        alpha,
    ))
}

/// Writes the trained state of `nets` back into the agent's stores and optimisers.
pub(crate) fn put(nets: &CpuOffPolicy, p: OffParts<'_>) -> Result<(), PluginError> {
    let al = Layout::of(p.actor.0, &["pi"])?;
    let cl = critic_layout(p.critic.0)?;
    al.put_adam(&nets.actor.st, p.actor.1)?;
    if let (Some(t), Some(v)) = (p.actor_target, &nets.actor_target) {
        al.put_store(v, t)?;
    }
    cl.put_adam(&nets.critic.st, p.critic.1)?;
    cl.put_store(&nets.critic_target, p.target)?;
    if let (Some(a), Some(st)) = (p.alpha, &nets.alpha) {
        a.import_state(&st.st).map_err(|e| err("write back", e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::offpolicy::{train_by, OffPolicy, OffPolicyAgent};
    use crate::replay::RawBatch;
    use crate::testutil::{max_param_diff, pendulum_ctx, pendulum_envs};
    use crate::{Sac, Td3};
    use mecbench_backend::OffPolicyNets;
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

    /// `k` updates of `x` on the backend `nets` (its own minibatches, as the loop draws them):
    /// the losses.
    fn updates<A: OffPolicy, N: OffPolicyNets>(
        x: &mut OffPolicyAgent<A>,
        nets: &mut N,
        k: usize,
    ) -> Vec<(&'static str, f64)> {
        let mut raw = RawBatch::default();
        let mut out = Vec::new();
        for _ in 0..k {
            let c = &mut x.core;
            c.updates += 1;
            let idx = c.buffer.sample_indices(&mut c.rng, c.s.batch_size);
            c.buffer.gather_raw(&idx, &mut raw);
            out.extend(A::update_on(nets, &mut [&mut *x], &[&raw]).pop().unwrap());
        }
        out
    }

    /// `k` updates on the libtorch backend (the agent a population of one, autograd's
    /// gradients) and on the CPU backend (the hand-derived ones) from the same agent state:
    /// the largest difference of any parameter (all stores) and of any loss.
    fn both<A: OffPolicy>(
        mut a: OffPolicyAgent<A>,
        mut b: OffPolicyAgent<A>,
        k: usize,
    ) -> (f64, f64) {
        fill(&mut a, 300);
        fill(&mut b, 300);
        let mut pop = A::gather(&[&mut a]).unwrap();
        let la = updates(&mut a, &mut pop, k);
        A::scatter(&pop, &mut [&mut a]);
        let mut f = b.algo.fuse(&b.core).unwrap();
        let lb = updates(&mut b, &mut f, k);
        b.algo.unfuse(&f).unwrap();
        let params = a
            .stores()
            .iter()
            .zip(b.stores())
            .map(|(x, y)| max_param_diff(x, y))
            .fold(0.0, f64::max);
        let mut losses = 0f64;
        assert_eq!(la.len(), lb.len());
        for (x, y) in la.iter().zip(&lb) {
            assert_eq!(x.0, y.0);
            losses = losses.max((x.1 - y.1).abs() / (1.0 + x.1.abs()));
        }
        (params, losses)
    }

    /// Every off-policy head's forward and gradient against the loss written in libtorch ops
    /// (the forms the learners trained with before the heads: `sac::squashed_log_prob`,
    /// `critic::critic_loss`, ...) differentiated by autograd, at random points.
    #[test]
    fn the_off_policy_heads_gradients_are_libtorchs_autograd() {
        use crate::critic::weighted;
        use crate::critic::{bellman_target as bellman_t, critic_loss, twin_min as twin_min_t};
        use mecbench_backend::heads::*;
        use mecbench_nn::nn::to_vec;
        use tch::{Kind, Tensor};
        let (rows, ad, m) = (6usize, 2usize, 2usize);
        let mut rng = mecbench_sdk::rng::stream_rng(3, "heads", 0);
        let mut u = |n: usize, lo: f32, hi: f32| -> Vec<f32> {
            (0..n).map(|_| rng.random_range(lo..hi)).collect()
        };
        let t = |v: &[f32], c: usize| Tensor::from_slice(v).view([(v.len() / c) as i64, c as i64]);
        let leaf = |v: &[f32], c: usize| t(v, c).set_requires_grad(true);
        let close = |what: &str, a: &[f32], b: &[f32], tol: f32| {
            assert_eq!(a.len(), b.len(), "{what}");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert!(
                    (x - y).abs() <= tol * (1.0 + x.abs()),
                    "{what} {i}: {x} vs {y}"
                );
            }
        };

        // The squashed Gaussian: the loss sum(ga . a) + gl sum(log pi), one raw log-std past
        // the clamp (no gradient there).
        let mut y = u(rows * 2 * ad, -1.5, 1.5);
        y[2 * ad + ad] = 3.0;
        let (eps, ga, gl) = (u(rows * ad, -2.0, 2.0), u(rows * ad, -1.0, 1.0), 0.37f32);
        let yt = leaf(&y, 2 * ad);
        let mu = yt.narrow(1, 0, ad as i64);
        let ls = yt.narrow(1, ad as i64, ad as i64).clamp(-20.0, 2.0);
        let ut = &mu + ls.exp() * t(&eps, ad);
        let logp = crate::sac::squashed_log_prob(&ut, &mu, &ls);
        let at = ut.tanh();
        ((&at * t(&ga, ad)).sum(Kind::Float) + logp.sum(Kind::Float) * f64::from(gl)).backward();
        let s = Squashed::sample(&y, &eps, ad, rows, f32::tanh);
        close("squashed action", &s.a, &to_vec(&at), 1e-6);
        close("squashed log pi", &s.logp, &to_vec(&logp), 1e-5);
        let mut dy = Vec::new();
        s.grad(&ga, gl, &eps, ad, rows, &mut dy);
        close("squashed gradient", &dy, &to_vec(&yt.grad()), 1e-5);
        assert_eq!(dy[2 * ad + ad], 0.0);

        // The Bellman target (with SAC's entropy term) from the weighted twin minimum.
        let w = [0.3f32, 0.7];
        let wt = Tensor::from_slice(&w);
        let (q1, q2) = (u(rows * m, -2.0, 2.0), u(rows * m, -2.0, 2.0));
        let (rew, lp) = (u(rows * m, -1.0, 1.0), u(rows, -3.0, 1.0));
        let done: Vec<f32> = (0..rows).map(|r| (r % 3 == 2) as u8 as f32).collect();
        let mut yb = Vec::new();
        twin_min(&q1, &q2, &w, &mut yb);
        close(
            "twin min",
            &yb,
            &to_vec(&twin_min_t(&t(&q1, m), &t(&q2, m), &wt)),
            0.0,
        );
        bellman_target(&mut yb, &rew, &done, Some((0.2, &lp)), 0.9, m);
        let next = twin_min_t(&t(&q1, m), &t(&q2, m), &wt) - (t(&lp, 1) * 0.2);
        let want = bellman_t(&t(&rew, m), &t(&done, 1), &next, 0.9);
        close("bellman target", &yb, &to_vec(&want), 1e-6);

        // The twin critics' regression.
        let (q1t, q2t) = (leaf(&q1, m), leaf(&q2, m));
        let l = critic_loss(&q1t, &q2t, &t(&yb, m));
        l.backward();
        let mut dq = [Vec::new(), Vec::new()];
        let hl = twin_regression([&q1, &q2], &yb, rows, &mut dq);
        close(
            "critic loss",
            &[hl as f32],
            &[l.double_value(&[]) as f32],
            1e-6,
        );
        close("critic d Q1", &dq[0], &to_vec(&q1t.grad()), 1e-6);
        close("critic d Q2", &dq[1], &to_vec(&q2t.grad()), 1e-6);

        // The temperature.
        let la = Tensor::from_slice(&[0.4f32]).set_requires_grad(true);
        let l = -(&la * (t(&lp, 1).view([-1]) + -2.0)).mean(Kind::Float);
        l.backward();
        let (hl, hg) = temperature_loss(0.4, &lp, -2.0);
        close(
            "alpha loss",
            &[hl as f32],
            &[l.double_value(&[]) as f32],
            1e-6,
        );
        close("alpha gradient", &[hg], &to_vec(&la.grad()), 1e-6);

        // SAC's actor loss through the twins (alpha 0.2).
        let (q1t, q2t) = (leaf(&q1, m), leaf(&q2, m));
        let qpi = weighted(&q1t, &wt).minimum(&weighted(&q2t, &wt));
        let l = (t(&lp, 1).view([-1]) * 0.2 - qpi).mean(Kind::Float);
        l.backward();
        let hl = sac_actor_loss([&q1, &q2], &w, &lp, 0.2, &mut dq);
        close(
            "sac actor loss",
            &[hl as f32],
            &[l.double_value(&[]) as f32],
            1e-6,
        );
        close("sac actor d Q1", &dq[0], &to_vec(&q1t.grad()), 1e-6);
        close("sac actor d Q2", &dq[1], &to_vec(&q2t.grad()), 1e-6);

        // TD3's actor loss on the first twin, and the tanh of its actions.
        let q1t = leaf(&q1, m);
        let l = -weighted(&q1t, &wt).mean(Kind::Float);
        l.backward();
        let mut d = Vec::new();
        let hl = td3_actor_loss(&q1, &w, rows, &mut d);
        close(
            "td3 actor loss",
            &[hl as f32],
            &[l.double_value(&[]) as f32],
            1e-6,
        );
        close("td3 actor d Q1", &d, &to_vec(&q1t.grad()), 1e-6);
        let (yv, gav) = (u(rows * ad, -2.0, 2.0), u(rows * ad, -1.0, 1.0));
        let yt = leaf(&yv, ad);
        (yt.tanh() * t(&gav, ad)).sum(Kind::Float).backward();
        let a: Vec<f32> = yv.iter().map(|v| v.tanh()).collect();
        tanh_backward(&gav, &a, &mut d);
        close("tanh gradient", &d, &to_vec(&yt.grad()), 1e-6);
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
