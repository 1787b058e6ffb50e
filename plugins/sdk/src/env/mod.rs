//! The UAV-MEC environment of `docs/env-model.md`: configuration, physics and the simulator.

mod buffers;
mod config;
mod feasible;
mod gd_action;
pub mod physics;
mod sim;

pub use config::{
    ActionMode, AlphaMode, BitsFeature, BoundaryMode, Departures, EnvConfig, EnvKind, MinSpeed,
    ObservationOptions, Preset, Propagation, Uneven, UniformRange,
};
pub use config::{MAX_ALTITUDE_M, MAX_AREA_SIDE_M, MAX_GDS, MAX_SLOTS, MAX_SLOT_S, MAX_SPEED_MPS};
pub use feasible::{feasible_box, max_episode_energy_j};

/// Values per GD row of `observation.gd_set` (the observation's last `GD_SET_ROW x N` values):
/// relative x, relative y, head task age, bits, in the coverage disc, the current target.
pub const GD_SET_ROW: usize = 6;
pub use gd_action::{GdPick, GdRank};
pub use sim::{DirectControl, EpisodeStats, SlotOutcome, StepError, UavMecEnv};

/// Asks the CPU to bring the cache lines of `count` values from `p` into its caches: a hint,
/// with no effect on any value (a no-op off x86-64).
#[inline]
fn prefetch<T>(p: *const T, count: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let bytes = count * std::mem::size_of::<T>();
        let p = p.cast::<i8>();
        for off in (0..bytes).step_by(64) {
            // SAFETY: a prefetch reads nothing into the program and never faults, whatever the
            // address; the addresses are those of live values anyway.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(off)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, count);
}
