//! The CPU backend of [`mecbench_backend::OffPolicyNets`]: one off-policy agent's actor (with,
//! for TD3, its target copy), twin critics (two members of one stacked MLP) with their target
//! copy, and, for SAC, its log-temperature, each trained network over one flat buffer with its
//! Adam state ([`AdamState`]), forward and backward by [`CpuNet`]. A population of several
//! agents is several of these, trained side by side on the thread pool: each agent's training
//! is its own computation, so it ends bit for bit as it would alone.

use crate::cpu::{AdamState, CpuNet, LayerAt};
use crate::Activation;
use mecbench_backend::{Blocks, OffDims, OffPolicyNets};

/// Adam's step size, betas and epsilon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adam {
    /// Step size.
    pub lr: f64,
    /// Decay of the first moment.
    pub beta1: f64,
    /// Decay of the second moment.
    pub beta2: f64,
    /// Added to the root of the second moment.
    pub eps: f64,
}

/// One trained network: where its layers lie in its flat buffer, and its parameters with
/// their Adam state and hyperparameters.
#[derive(Clone, Debug)]
pub struct Trained {
    /// The layers, input to output (the critics': two members each).
    pub layers: Vec<LayerAt>,
    /// Parameters, gradients and moments.
    pub st: AdamState,
    /// Adam's hyperparameters.
    pub adam: Adam,
}

impl Trained {
    fn step(&mut self) {
        let a = self.adam;
        self.st.step(a.lr, a.beta1, a.beta2, a.eps);
    }
}

/// One off-policy agent's networks on the CPU (see the module documentation).
#[derive(Clone, Debug)]
pub struct CpuOffPolicy {
    dims: OffDims,
    /// The actor.
    pub actor: Trained,
    /// The target actor's parameters (TD3), in the actor's layout.
    pub actor_target: Option<Vec<f32>>,
    /// The twin critics (members 0 and 1).
    pub critic: Trained,
    /// The target critics' parameters, in the critics' layout.
    pub critic_target: Vec<f32>,
    /// The log-temperature (SAC): one parameter.
    pub alpha: Option<Trained>,
    /// The actor's pass on the minibatch (kept for its backward pass), and any other.
    net: CpuNet,
    other: CpuNet,
    /// One pass per critic member (kept for the backward pass) and the targets' pass.
    nets: [CpuNet; 2],
    tnet: CpuNet,
    /// The critics' input rows `[obs | act]` of the last pass, and an input gradient.
    x: Vec<f32>,
    dx: Vec<f32>,
}

/// `rows` rows of `[a | b]` (widths `wa`, `wb`) into `out`.
fn concat(a: &[f32], wa: usize, b: &[f32], wb: usize, rows: usize, out: &mut Vec<f32>) {
    out.clear();
    for r in 0..rows {
        out.extend_from_slice(&a[r * wa..(r + 1) * wa]);
        out.extend_from_slice(&b[r * wb..(r + 1) * wb]);
    }
}

/// `target <- target + tau (source - target)` (libtorch's `lerp_`).
fn soft_update(target: &mut [f32], source: &[f32], tau: f32) {
    for (t, s) in target.iter_mut().zip(source) {
        *t += tau * (s - *t);
    }
}

impl CpuOffPolicy {
    /// An agent of dimensions `dims` with hidden activation `act` over its trained `actor`
    /// and `critic` (two members), their targets' parameters, and the log-temperature `alpha`
    /// (SAC).
    pub fn new(
        dims: OffDims,
        act: Activation,
        actor: Trained,
        actor_target: Option<Vec<f32>>,
        critic: (Trained, Vec<f32>),
        alpha: Option<Trained>,
    ) -> CpuOffPolicy {
        let (critic, critic_target) = critic;
        let cnet = || CpuNet::new(critic.layers.clone(), act);
        CpuOffPolicy {
            dims,
            net: CpuNet::new(actor.layers.clone(), act),
            other: CpuNet::new(actor.layers.clone(), act),
            nets: [cnet(), cnet()],
            tnet: cnet(),
            actor,
            actor_target,
            critic_target,
            critic,
            alpha,
            x: Vec::new(),
            dx: Vec::new(),
        }
    }

    fn inputs(&mut self, obs: &[f32], act: &[f32], rows: usize) {
        let OffDims { od, ad, .. } = self.dims;
        concat(obs, od, act, ad, rows, &mut self.x);
    }
}

impl OffPolicyNets for CpuOffPolicy {
    fn agents(&self) -> usize {
        1
    }

    fn dims(&self) -> OffDims {
        self.dims
    }

    fn actor_forward(&mut self, obs: &[&[f32]], rows: usize) -> Blocks {
        vec![self
            .net
            .forward(&self.actor.st.params, 0, obs[0], rows)
            .to_vec()]
    }

    fn actor_evaluate(&mut self, obs: &[&[f32]], rows: usize, target: bool) -> Blocks {
        let params = match (&self.actor_target, target) {
            (Some(t), true) => t,
            (None, true) => panic!("this agent has no target actor"),
            (_, false) => &self.actor.st.params,
        };
        vec![self.other.forward(params, 0, obs[0], rows).to_vec()]
    }

    fn actor_step(&mut self, obs: &[&[f32]], rows: usize, dy: &[Vec<f32>]) {
        let st = &mut self.actor.st;
        st.zero_grad();
        self.net
            .backward(&st.params, 0, obs[0], rows, &dy[0], &mut st.grads);
        self.actor.step();
    }

    fn target_critics(&mut self, obs: &[&[f32]], act: &[&[f32]], rows: usize) -> [Blocks; 2] {
        self.inputs(obs[0], act[0], rows);
        let t = &self.critic_target;
        let q0 = self.tnet.forward(t, 0, &self.x, rows).to_vec();
        let q1 = self.tnet.forward(t, 1, &self.x, rows).to_vec();
        [vec![q0], vec![q1]]
    }

    fn critic_forward(&mut self, obs: &[&[f32]], act: &[&[f32]], rows: usize) -> [Blocks; 2] {
        self.inputs(obs[0], act[0], rows);
        let p = &self.critic.st.params;
        let [n0, n1] = &mut self.nets;
        [
            vec![n0.forward(p, 0, &self.x, rows).to_vec()],
            vec![n1.forward(p, 1, &self.x, rows).to_vec()],
        ]
    }

    fn critic_step(&mut self, rows: usize, dq: &[Blocks; 2]) {
        let st = &mut self.critic.st;
        st.zero_grad();
        for (k, net) in self.nets.iter_mut().enumerate() {
            net.backward(&st.params, k, &self.x, rows, &dq[k][0], &mut st.grads);
        }
        self.critic.step();
    }

    fn critic_frozen(
        &mut self,
        obs: &[&[f32]],
        act: &[&[f32]],
        rows: usize,
        twins: usize,
    ) -> Vec<Blocks> {
        self.inputs(obs[0], act[0], rows);
        let p = &self.critic.st.params;
        self.nets[..twins]
            .iter_mut()
            .enumerate()
            .map(|(k, n)| vec![n.forward(p, k, &self.x, rows).to_vec()])
            .collect()
    }

    fn action_grad(&mut self, rows: usize, dq: &[Blocks]) -> Blocks {
        let OffDims { od, ad, .. } = self.dims;
        let mut ga = vec![0f32; rows * ad];
        let iw = od + ad;
        for (k, d) in dq.iter().enumerate() {
            self.nets[k].backward_into(
                &self.critic.st.params,
                k,
                &self.x,
                rows,
                &d[0],
                None,
                Some(&mut self.dx),
            );
            for r in 0..rows {
                for j in 0..ad {
                    ga[r * ad + j] += self.dx[r * iw + od + j];
                }
            }
        }
        vec![ga]
    }

    fn soft_update_critics(&mut self, tau: f64) {
        soft_update(&mut self.critic_target, &self.critic.st.params, tau as f32);
    }

    fn soft_update_actor(&mut self, tau: f64) {
        if let Some(t) = &mut self.actor_target {
            soft_update(t, &self.actor.st.params, tau as f32);
        }
    }

    fn log_alpha(&self) -> Vec<f32> {
        self.alpha
            .as_ref()
            .map(|a| vec![a.st.params[0]])
            .unwrap_or_default()
    }

    fn alpha_step(&mut self, grad: &[f32]) {
        if let Some(a) = &mut self.alpha {
            a.st.grads[0] = grad[0];
            a.step();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-layer actor (2 -> 1) and critic pair ((2 + 1) -> 1, two members) by hand: the
    /// outputs, the action gradient and the soft update.
    #[test]
    fn one_layer_networks_by_hand() {
        let dims = OffDims {
            od: 2,
            ad: 1,
            m: 1,
            actor_out: 1,
        };
        let adam = Adam {
            lr: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        };
        let trained = |layers, params: Vec<f32>| Trained {
            layers,
            st: AdamState::fresh(params),
            adam,
        };
        let actor = trained(
            vec![LayerAt {
                w: 0,
                b: 2,
                inp: 2,
                out: 1,
            }],
            vec![1.0, 2.0, 0.5],
        );
        // Member 0: weights (1, 1, 1), member 1: (0, 0, 2); biases 0 and 1.
        let critic = trained(
            vec![LayerAt {
                w: 0,
                b: 6,
                inp: 3,
                out: 1,
            }],
            vec![1.0, 1.0, 1.0, 0.0, 0.0, 2.0, 0.0, 1.0],
        );
        let target = critic.st.params.iter().map(|p| p * 2.0).collect();
        let mut c = CpuOffPolicy::new(
            dims,
            Activation::Relu,
            actor,
            Some(vec![0.0; 3]),
            (critic, target),
            None,
        );
        let obs = [1.0f32, -1.0];
        assert_eq!(c.actor_forward(&[&obs], 1), vec![vec![-0.5]]);
        assert_eq!(c.actor_evaluate(&[&obs], 1, true), vec![vec![0.0]]);
        let q = c.critic_frozen(&[&obs], &[&[3.0]], 1, 2);
        assert_eq!(q, vec![vec![vec![3.0]], vec![vec![7.0]]]);
        // d/da of 1 Q1 + 0.5 Q2 = 1 + 0.5 x 2.
        let ga = c.action_grad(1, &[vec![vec![1.0]], vec![vec![0.5]]]);
        assert_eq!(ga, vec![vec![2.0]]);
        let t = c.target_critics(&[&obs], &[&[3.0]], 1);
        assert_eq!(t, [vec![vec![6.0]], vec![vec![14.0]]]);
        c.soft_update_critics(0.5);
        assert_eq!(c.critic_target, [1.5, 1.5, 1.5, 0.0, 0.0, 3.0, 0.0, 1.5]);
        assert!(c.log_alpha().is_empty());
    }
}
