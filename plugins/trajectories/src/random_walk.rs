//! `random-walk`: a uniformly random heading every slot, never leaving the area.

use mecbench_sdk::geometry::{pos, Position};
use mecbench_sdk::trajectory::{lands_inside, safe_move, step_length};
use mecbench_sdk::{MapContext, Move, PluginError, SimRng, Trajectory, TrajectoryPlan};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// How many headings a slot draws before it gives up and heads for the area's centre.
const MAX_TRIES: usize = 16;

/// Each slot flies `speed_mps * slot_s` along a uniformly random heading. A heading whose move
/// would leave the area is drawn again, up to 16 times; then the UAV heads for the
/// centre of the area instead, so the walk never leaves it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomWalk {
    /// Ground speed (m/s), at most the UAV's maximum speed.
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub speed_mps: f64,
}

impl Default for RandomWalk {
    fn default() -> Self {
        RandomWalk {
            speed_mps: crate::default_speed(),
        }
    }
}

mecbench_sdk::register_plugin! {
    kind: Trajectory,
    name: "random-walk",
    config: RandomWalk,
    summary: "a uniformly random heading every slot, redrawn when it would leave the area",
    params: [
        "speed_mps" => "ground speed (m/s), at most the UAV's maximum speed",
    ],
}

/// The per-episode state of [`RandomWalk`].
struct RandomWalkPlan {
    step: f64,
    area: [f64; 2],
}

impl TrajectoryPlan for RandomWalkPlan {
    fn next_move(&mut self, pos_m: Position, _slot: usize, rng: &mut SimRng) -> Move {
        for _ in 0..MAX_TRIES {
            let m = Move {
                heading_rad: rng.random::<f64>() * TAU,
                distance_m: self.step,
            };
            if lands_inside(pos_m, m, self.area) {
                return m;
            }
        }
        let centre = pos(self.area[0] / 2.0, self.area[1] / 2.0);
        safe_move(pos_m, centre, self.step, self.area)
    }
}

#[typetag::serde(name = "random-walk")]
impl Trajectory for RandomWalk {
    fn plan(&self, map: &MapContext<'_>) -> Result<Box<dyn TrajectoryPlan>, PluginError> {
        let step = step_length("random-walk", self.speed_mps, map)?;
        Ok(Box::new(RandomWalkPlan {
            step,
            area: map.area_m,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{dist, fly, map};

    #[test]
    fn stays_inside_for_ten_thousand_steps() {
        for (start, speed) in [
            (pos(0.0, 0.0), 10.0),
            (pos(1000.0, 512.0), 30.0),
            (pos(500.0, 500.0), 10.0),
        ] {
            let m = map(&[], start);
            let mut plan = RandomWalk { speed_mps: speed }.plan(&m).unwrap();
            // `fly` asserts that every move stays inside the area.
            let path = fly(plan.as_mut(), &m, 10_000, 42);
            // Random headings give full-length moves except for the rare fallback.
            let full = path
                .windows(2)
                .filter(|w| (dist(w[0], w[1]) - speed).abs() < 1e-9);
            assert!(full.count() > 9_900);
        }
    }

    #[test]
    fn a_tiny_area_falls_back_to_the_centre() {
        // The area is smaller than a step: no heading fits, so it heads for the centre.
        let mut m = map(&[], pos(0.5, 0.5));
        m.area_m = [4.0, 4.0];
        let mut plan = RandomWalk::default().plan(&m).unwrap();
        let path = fly(plan.as_mut(), &m, 5, 1);
        assert!(path[1..].iter().all(|&p| dist(p, pos(2.0, 2.0)) < 1e-9));
    }

    #[test]
    fn the_same_seed_gives_the_same_walk() {
        let m = map(&[], pos(400.0, 600.0));
        let walk = |seed| {
            let mut plan = RandomWalk::default().plan(&m).unwrap();
            fly(plan.as_mut(), &m, 100, seed)
        };
        assert_eq!(walk(3), walk(3));
        assert_ne!(walk(3), walk(4));
    }
}
