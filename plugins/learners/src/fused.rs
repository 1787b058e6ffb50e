//! The CPU backend of the on-policy learners (PPO, TDL): an agent's networks and Adam state
//! taken out of libtorch into [`CpuActorCritic`] (`mecbench-kernels`, plain Rust) for a whole
//! update, and written back at its end. The update itself is the algorithm's one definition,
//! generic over [`mecbench_backend::ActorCritics`] (`ppo.rs`, `tdl.rs`); this is where an agent
//! whose backend is `cpu` ([`Core::fused`]) enters it, in both modes (the reproducible mode's
//! products by [`mecbench_nn::exact`]). Each agent's update is its own computation, so a
//! lockstep population runs its agents' updates in parallel on the thread pool, and an agent
//! ends with the weights it gets alone, bit for bit.

use crate::onpolicy::Core;
use crate::policy::ActorCritic;
use mecbench_backend::AcDims;
use mecbench_kernels::actor_critic::CpuActorCritic;
use mecbench_nn::cpu::LayerAt;
use mecbench_nn::optim::FlatAdam;
use mecbench_sdk::PluginError;

/// The stacked actor-critic's layers in the flat order of the agent's [`FlatAdam`] (variables
/// by name), and the offset of the log-std.
fn layout(core: &Core) -> Result<(Vec<LayerAt>, Option<usize>), PluginError> {
    let offsets: std::collections::HashMap<String, usize> = crate::fused_off::flat_order(&core.vs)
        .0
        .into_iter()
        .map(|(k, (off, _))| (k, off))
        .collect();
    let missing = |k: &str| PluginError::Training(format!("fused update: no variable {k}"));
    let mut widths = vec![core.net.od];
    widths.extend_from_slice(&core.hidden);
    widths.push(core.net.ad.max(core.net.m));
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

/// The agent's networks and Adam state on the CPU backend.
pub(crate) fn take(core: &Core, opt: &FlatAdam) -> Result<CpuActorCritic, PluginError> {
    let (layers, log_std_at) = layout(core)?;
    let c = opt.config();
    let d = core.net;
    Ok(CpuActorCritic::new(
        layers,
        core.activation,
        opt.export_state(),
        log_std_at,
        AcDims {
            od: d.od,
            ad: d.ad,
            m: d.m,
        },
        (c.beta1, c.beta2, c.eps),
    ))
}

/// Writes the trained state back into the agent: parameters and Adam's moments and count, the
/// CPU actor, the iteration count.
pub(crate) fn put(
    ac: CpuActorCritic,
    core: &mut Core,
    opt: &mut FlatAdam,
) -> Result<(), PluginError> {
    opt.import_state(&ac.st)
        .map_err(|e| PluginError::Training(format!("cpu backend: {e}")))?;
    core.iteration += 1;
    core.refresh_cpu()
}
