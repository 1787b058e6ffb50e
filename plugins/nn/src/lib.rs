//! The tch (libtorch) building blocks of the mecbench learners: seeded MLPs, running
//! normalisers, the diagonal Gaussian's log-density and normal draws ([`nn`]), and Adam over one
//! flat parameter buffer with soft target updates ([`optim`]). The plain-Rust CPU kernels
//! ([`cpu`], [`exact`]) are the crate `mecbench-kernels`, which needs no libtorch; they are
//! re-exported here under their old paths, and tested against libtorch here.
//!
//! Only the learners depend on this crate: the sdk, and with it every scheduler and trajectory
//! plugin, builds without libtorch.

#![warn(missing_docs)]

pub use mecbench_kernels::{cpu, exact};
pub mod nn;
pub mod optim;
#[cfg(test)]
mod oracle;

#[cfg(test)]
mod tch_smoke {
    /// Proves that libtorch is installed and linked: a tensor is made and summed.
    #[test]
    fn libtorch_creates_a_tensor() {
        let t = tch::Tensor::from_slice(&[1.0f32, 2.0, 3.5]);
        assert_eq!(t.sum(tch::Kind::Float).double_value(&[]), 6.5);
    }
}
