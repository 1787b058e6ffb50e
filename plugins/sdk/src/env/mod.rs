//! The UAV-MEC environment of `docs/env-model.md`: configuration, physics and the simulator.

mod config;
mod feasible;
mod gd_action;
pub mod physics;
mod sim;

pub use config::{
    ActionMode, AlphaMode, BitsFeature, BoundaryMode, Departures, EnvConfig, EnvKind, MinSpeed,
    ObservationOptions, Preset, Propagation, UniformRange,
};
pub use config::{MAX_ALTITUDE_M, MAX_AREA_SIDE_M, MAX_GDS, MAX_SLOTS, MAX_SLOT_S, MAX_SPEED_MPS};
pub use feasible::{feasible_box, max_episode_energy_j};
pub use gd_action::{GdPick, GdRank};
pub use sim::{EpisodeStats, SlotOutcome, StepError, UavMecEnv};
