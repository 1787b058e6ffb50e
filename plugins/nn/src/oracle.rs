//! The plain-Rust CPU kernels of `mecbench-kernels` ([`crate::cpu`]) against libtorch, the
//! oracle: one member's forward and backward pass of a stacked MLP and Adam with the clip
//! agree with `StackedMlp`'s autograd and [`crate::optim::FlatAdam`] to float tolerance. Here
//! because the kernels' crate has no tch.

use crate::cpu::{CpuNet, LayerAt};
use crate::nn::Activation;

/// A stacked network of 2 members, 7 -> 16 -> 12 -> 3, seeded, its flat Adam and the
/// layout of its layers in Adam's buffer (name order: l0.bias, l0.weight, l1..., l2...).
fn stacked(
    act: Activation,
) -> (
    tch::nn::VarStore,
    crate::nn::StackedMlp,
    crate::optim::FlatAdam,
    Vec<LayerAt>,
) {
    use rand::SeedableRng;
    let vs = tch::nn::VarStore::new(tch::Device::Cpu);
    let net = crate::nn::StackedMlp::new(&(vs.root() / "ac"), 2, 7, &[16, 12], 3, act);
    let mut rng = mecbench_sdk::SimRng::seed_from_u64(11);
    crate::nn::seeded_init(&vs, &mut rng, &[], 1.0);
    // Non-zero biases, so that their gradients and the ReLU's kinks are exercised.
    tch::no_grad(|| {
        for (name, t) in vs.variables() {
            if name.ends_with("bias") {
                t.shallow_clone().copy_(
                    &(crate::nn::normal_tensor(&mut rng, 1, t.numel(), tch::Device::Cpu)
                        .view(t.size().as_slice())
                        * 0.3),
                );
            }
        }
    });
    let opt = crate::optim::FlatAdam::new(&vs, crate::optim::AdamConfig::new(1e-2)).unwrap();
    let mut layers = Vec::new();
    let mut off = 0;
    for (inp, out) in [(7, 16), (16, 12), (12, 3)] {
        let b = off;
        off += 2 * out;
        layers.push(LayerAt {
            w: off,
            b,
            inp,
            out,
        });
        off += 2 * inp * out;
    }
    (vs, net, opt, layers)
}

#[test]
fn forward_backward_and_adam_agree_with_libtorch() {
    use tch::{Kind, Tensor};
    for act in [Activation::Tanh, Activation::Relu] {
        let (_vs, net, mut opt, layers) = stacked(act);
        let rows = 10;
        let x: Vec<f32> = (0..rows * 7)
            .map(|i| (i as f32 * 0.73).sin() * 2.0)
            .collect();
        // Loss: sum over both members' outputs of c * y, c fixed, so dL/dy = c.
        let c: Vec<f32> = (0..2 * rows * 3).map(|i| (i as f32 * 0.29).cos()).collect();
        let xt = crate::nn::matrix(&x, rows, 7, tch::Device::Cpu);
        let ct = Tensor::from_slice(&c).view([2, rows as i64, 3]);
        let y = net.forward(&xt);
        opt.zero_grad();
        (&y * &ct).sum(Kind::Float).backward();
        let want_y = crate::nn::to_vec(&y.detach());
        let want_g = crate::nn::to_vec(opt.grads());
        let mut state = opt.export_state();
        let mut cpu = CpuNet::new(layers.clone(), act);
        for member in 0..2 {
            let out = cpu.forward(&state.params, member, &x, rows).to_vec();
            for (a, b) in out.iter().zip(&want_y[member * rows * 3..]) {
                assert!((a - b).abs() < 1e-5, "{act:?} forward {a} against {b}");
            }
            let params = state.params.clone();
            cpu.backward(
                &params,
                member,
                &x,
                rows,
                &c[member * rows * 3..(member + 1) * rows * 3],
                &mut state.grads,
            );
        }
        for (a, b) in state.grads.iter().zip(&want_g) {
            assert!(
                (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                "{act:?} gradient {a} against {b}"
            );
        }
        // Three clipped Adam steps each way.
        let grads = state.grads.clone();
        for _ in 0..3 {
            opt.clip_grad_norm(0.5);
            opt.step();
            state.grads.copy_from_slice(&grads);
            state.clip_grad_norm(0.5);
            state.step(1e-2, 0.9, 0.999, 1e-8);
            opt.grads()
                .shallow_clone()
                .copy_(&Tensor::from_slice(&grads));
        }
        let want_p = crate::nn::to_vec(opt.params());
        for (a, b) in state.params.iter().zip(&want_p) {
            assert!(
                (a - b).abs() < 1e-6 * (1.0 + b.abs()),
                "{act:?} Adam {a} against {b}"
            );
        }
        assert_eq!(state.steps, 3);
        let mut back = opt.export_state();
        back.params[0] += 1.0;
        opt.import_state(&back).unwrap();
        assert_eq!(opt.export_state().params, back.params);
    }
}
