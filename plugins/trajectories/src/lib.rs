//! The trajectory plugins of mecbench: fixed flight rules for the greedy baselines.
//!
//! | tag | rule |
//! |---|---|
//! | `random-walk` | a uniformly random heading every slot, never leaving the area |
//! | `circle` | straight to the nearest point of a circle, then round it counter-clockwise |
//! | `spiral` | an Archimedean spiral from its centre out to a radius and back, repeating |
//! | `tour` | a closed tour through every GD (nearest neighbour, then 2-opt) |
//!
//! Every move is at most the map's `max_step_m` long and keeps the UAV inside the area, so a
//! trajectory of this crate never earns the simulator's out-of-area penalty. The followers of
//! `circle`, `spiral` and `tour` keep the configured ground speed exactly: each slot's move is a
//! chord of length `speed_mps * slot_s` between two points of the path.

#![warn(missing_docs)]

mod circle;
mod random_walk;
mod spiral;
#[cfg(test)]
mod testing;
mod tour;

pub use circle::Circle;
pub use random_walk::RandomWalk;
pub use spiral::{min_pitch_m, Spiral, MAX_TURNS};
pub use tour::{closed_tour, tour_length, Tour, MAX_TOUR_GDS};

/// The default ground speed of every trajectory (m/s): near the rotary-wing UAV's maximum
/// endurance speed (10.21 m/s, env-model.md section 1).
pub const DEFAULT_SPEED_MPS: f64 = 10.0;

fn default_speed() -> f64 {
    DEFAULT_SPEED_MPS
}

#[cfg(test)]
mod tests {
    use mecbench_sdk::registry::{check_registry, names_of, PluginKind};
    use mecbench_sdk::Trajectory;

    fn parse(yaml: &str) -> Result<Box<dyn Trajectory>, serde_yaml::Error> {
        serde_yaml::from_str(yaml)
    }

    #[test]
    fn every_trajectory_is_registered_and_deserialises() {
        assert_eq!(
            names_of(PluginKind::Trajectory),
            ["circle", "random-walk", "spiral", "tour"]
        );
        assert_eq!(check_registry(), Vec::<String>::new());
    }

    #[test]
    fn parameters_are_checked_while_reading() {
        assert!(parse("kind: circle\nradius_m: 250\ncentre_m: [400, 600]").is_ok());
        assert!(parse("kind: circle\ncentre_m: null").is_ok());
        assert!(parse("kind: circle\nradius_m: -1").is_err());
        assert!(parse("kind: spiral\npitch_m: 0").is_err());
        assert!(parse("kind: spiral\ncentre_m: [.nan, 3]").is_err());
        assert!(parse("kind: tour\nspeed: 3").is_err(), "unknown field");
        assert!(parse("kind: random-walk\nspeed_mps: .inf").is_err());
        let t = parse("kind: tour").unwrap();
        assert_eq!(t.typetag_name(), "tour");
    }
}
