//! `circle`: straight to the nearest point of a circle, then round it counter-clockwise.

use mecbench_sdk::geometry::{pos, Position};
use mecbench_sdk::trajectory::{centre_inside, step_length, Curve, DiscNames, Follower};
use mecbench_sdk::{MapContext, PluginError, Trajectory, TrajectoryPlan};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The names in [`centre_inside`]'s error.
const NAMES: DiscNames = DiscNames {
    plugin: "circle",
    radius_param: "radius_m",
    what: "a circle of radius",
};

/// Flies from the start straight to the nearest point of a circle, then along the circle
/// counter-clockwise at `speed_mps`. Every move on the circle is a chord of length
/// `speed_mps * slot_s` between two points of the circle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Circle {
    /// Centre of the circle (m); `None` for the centre of the area.
    #[serde(deserialize_with = "mecbench_sdk::validate::finite_pair_opt")]
    pub centre_m: Option<[f64; 2]>,
    /// Radius (m). The whole circle must lie inside the area.
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub radius_m: f64,
    /// Ground speed (m/s), at most the UAV's maximum speed.
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub speed_mps: f64,
}

impl Default for Circle {
    fn default() -> Self {
        Circle {
            centre_m: None,
            radius_m: 300.0,
            speed_mps: crate::default_speed(),
        }
    }
}

mecbench_sdk::register_plugin! {
    kind: Trajectory,
    name: "circle",
    config: Circle,
    summary: "straight to the nearest point of a circle, then round it counter-clockwise",
    params: [
        "centre_m" => "centre [x, y] (m); null for the centre of the area",
        "radius_m" => "radius (m); the circle must fit inside the area",
        "speed_mps" => "ground speed (m/s), at most the UAV's maximum speed",
    ],
}

/// The circle as a curve: u is the angle (rad) counter-clockwise from the entry point's angle.
struct CirclePath {
    centre: Position,
    radius: f64,
    entry_angle: f64,
}

impl Curve for CirclePath {
    fn point(&self, u: f64) -> Position {
        let a = self.entry_angle + u;
        pos(
            self.centre[0] + self.radius * a.cos(),
            self.centre[1] + self.radius * a.sin(),
        )
    }
    fn period(&self) -> f64 {
        TAU
    }
    fn max_rate(&self) -> f64 {
        self.radius
    }
}

#[typetag::serde(name = "circle")]
impl Trajectory for Circle {
    fn plan(&self, map: &MapContext<'_>) -> Result<Box<dyn TrajectoryPlan>, PluginError> {
        let step = step_length("circle", self.speed_mps, map)?;
        let r = self.radius_m;
        let c = centre_inside(&NAMES, self.centre_m, r, map.area_m)?;
        let (dx, dy) = (map.start_m[0] - c[0], map.start_m[1] - c[1]);
        // From the centre itself every point is nearest: enter at angle 0.
        let entry_angle = if dx == 0.0 && dy == 0.0 {
            0.0
        } else {
            dy.atan2(dx)
        };
        let path = CirclePath {
            centre: c,
            radius: r,
            entry_angle,
        };
        Ok(Box::new(Follower::new(path, 0.0, step, map.area_m)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{dist, fly, inside, map};

    #[test]
    fn approaches_then_stays_on_the_circle_at_constant_speed() {
        for start in [
            pos(20.0, 30.0),
            pos(500.0, 500.0),
            pos(510.0, 480.0),
            pos(990.0, 640.0),
            pos(500.0, 800.0),
        ] {
            let m = map(&[], start);
            let cfg = Circle::default();
            let mut plan = cfg.plan(&m).unwrap();
            let path = fly(plan.as_mut(), &m, 1000, 1);
            let c = pos(500.0, 500.0);
            let on = |p: Position| (dist(p, c) - cfg.radius_m).abs() < 1e-6;
            let first = path
                .iter()
                .position(|&p| on(p))
                .expect("reaches the circle");
            // The approach is straight at full speed: at most ceil(gap / step) + 1 slots.
            let gap = (dist(start, c) - cfg.radius_m).abs();
            assert!(
                first as f64 <= (gap / 10.0).ceil() + 1.0,
                "start {start:?}: {first}"
            );
            for (k, w) in path.windows(2).enumerate() {
                assert!(
                    (dist(w[0], w[1]) - 10.0).abs() < 1e-6,
                    "start {start:?} slot {k}"
                );
            }
            for (k, &p) in path.iter().enumerate().skip(first) {
                assert!(
                    on(p),
                    "start {start:?} slot {k}: {} from the centre",
                    dist(p, c)
                );
            }
            // Counter-clockwise: the cross product of successive radius vectors is positive.
            for w in path[first..].windows(2) {
                let (a, b) = (
                    [w[0][0] - c[0], w[0][1] - c[1]],
                    [w[1][0] - c[0], w[1][1] - c[1]],
                );
                assert!(a[0] * b[1] - a[1] * b[0] > 0.0);
            }
        }
    }

    #[test]
    fn a_circle_touching_the_border_never_leaves_the_area() {
        let m = map(&[], pos(3.0, 997.0));
        let cfg = Circle {
            centre_m: Some([500.0, 500.0]),
            radius_m: 500.0,
            speed_mps: 30.0,
        };
        let mut plan = cfg.plan(&m).unwrap();
        let path = fly(plan.as_mut(), &m, 5000, 1);
        assert!(path.iter().all(|&p| inside(p, m.area_m)));
    }

    #[test]
    fn rejects_a_circle_that_leaves_the_area_or_too_fast_a_speed() {
        let m = map(&[], pos(0.0, 0.0));
        let big = Circle {
            radius_m: 501.0,
            ..Circle::default()
        };
        assert!(matches!(
            big.plan(&m),
            Err(PluginError::InvalidParam { .. })
        ));
        let off = Circle {
            centre_m: Some([100.0, 500.0]),
            ..Circle::default()
        };
        let err = off.plan(&m).err().unwrap();
        assert!(matches!(&err, PluginError::InvalidParam { param, .. } if param == "centre_m"));
        let fast = Circle {
            speed_mps: 31.0,
            ..Circle::default()
        };
        assert!(matches!(
            fast.plan(&m),
            Err(PluginError::InvalidParam { .. })
        ));
    }
}
