//! `spiral`: an Archimedean spiral out from its centre to a radius and back in, repeating.

use mecbench_sdk::geometry::{pos, Position};
use mecbench_sdk::trajectory::{centre_inside, step_length, Curve, DiscNames, Follower};
use mecbench_sdk::{MapContext, PluginError, Trajectory, TrajectoryPlan};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The names in [`centre_inside`]'s error.
const NAMES: DiscNames = DiscNames {
    plugin: "spiral",
    radius_param: "max_radius_m",
    what: "a spiral out to",
};

/// Flies from the start straight to the centre, then along the Archimedean spiral
/// r = pitch_m * phi / (2 pi) at constant ground speed `speed_mps`: outward to `max_radius_m`,
/// back inward along the same curve to the centre, and so on. Every move on the spiral is a
/// chord of length `speed_mps * slot_s` between two of its points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Spiral {
    /// Centre of the spiral (m); `None` for the centre of the area.
    #[serde(deserialize_with = "mecbench_sdk::validate::finite_pair_opt")]
    pub centre_m: Option<[f64; 2]>,
    /// Radial gap between successive turns (m).
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub pitch_m: f64,
    /// Radius at which the spiral turns back (m). The disc of this radius around the centre
    /// must lie inside the area.
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub max_radius_m: f64,
    /// Ground speed (m/s), at most the UAV's maximum speed.
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub speed_mps: f64,
}

impl Default for Spiral {
    fn default() -> Self {
        Spiral {
            centre_m: None,
            pitch_m: 100.0,
            max_radius_m: 400.0,
            speed_mps: crate::default_speed(),
        }
    }
}

mecbench_sdk::register_plugin! {
    kind: Trajectory,
    name: "spiral",
    config: Spiral,
    summary: "Archimedean spiral from its centre out to a radius and back, repeating",
    params: [
        "centre_m" => "centre [x, y] (m); null for the centre of the area",
        "pitch_m" => "radial gap between successive turns (m)",
        "max_radius_m" => "radius at which the spiral turns back inward (m); must fit the area",
        "speed_mps" => "ground speed (m/s), at most the UAV's maximum speed",
    ],
}

/// The most turns a spiral may make out to its `max_radius_m`. The follower marches along the
/// curve in steps of an eighth of a slot's flight at the outer end's rate, so near the centre a
/// slot costs work in proportion to the turns; 1000 turns keep that under a millisecond.
pub const MAX_TURNS: f64 = 1000.0;

/// The smallest pitch (m) of a spiral out to `max_radius_m`: 1 m, or the pitch of
/// [`MAX_TURNS`] turns if that is larger. Below 1 m (a hundredth of the paper's coverage
/// radius, H tan(theta_max) = 100 m) successive turns cover the same ground.
pub fn min_pitch_m(max_radius_m: f64) -> f64 {
    (max_radius_m / MAX_TURNS).max(1.0)
}

/// The out-and-back spiral as a curve: u runs over [0, 2 phi_max); the polar angle is u on the
/// way out and 2 phi_max - u on the way back.
struct SpiralPath {
    centre: Position,
    /// pitch / (2 pi): metres of radius per radian.
    growth: f64,
    /// The polar angle at which r = max_radius (rad).
    phi_max: f64,
}

impl SpiralPath {
    /// The polar angle at parameter `u`.
    fn angle(&self, u: f64) -> f64 {
        let period = 2.0 * self.phi_max;
        let u = u - (u / period).floor() * period;
        if u <= self.phi_max {
            u
        } else {
            period - u
        }
    }
}

impl Curve for SpiralPath {
    fn point(&self, u: f64) -> Position {
        let phi = self.angle(u);
        let r = self.growth * phi;
        pos(
            self.centre[0] + r * phi.cos(),
            self.centre[1] + r * phi.sin(),
        )
    }
    fn period(&self) -> f64 {
        2.0 * self.phi_max
    }
    fn max_rate(&self) -> f64 {
        // |dP/dphi| = sqrt(r^2 + growth^2), largest at the outer end.
        (self.growth * self.phi_max).hypot(self.growth)
    }
}

#[typetag::serde(name = "spiral")]
impl Trajectory for Spiral {
    fn plan(&self, map: &MapContext<'_>) -> Result<Box<dyn TrajectoryPlan>, PluginError> {
        let step = step_length("spiral", self.speed_mps, map)?;
        let r = self.max_radius_m;
        let c = centre_inside(&NAMES, self.centre_m, r, map.area_m)?;
        let min_pitch = min_pitch_m(r);
        if self.pitch_m < min_pitch {
            return Err(PluginError::InvalidParam {
                plugin: "spiral".into(),
                param: "pitch_m".into(),
                reason: format!(
                    "pitch_m = {} m is under the limit of {min_pitch} m (1 m, or max_radius_m / \
                     {MAX_TURNS} turns): a finer spiral covers nothing more, and following it \
                     costs a slot time in proportion to its turns",
                    self.pitch_m
                ),
            });
        }
        let growth = self.pitch_m / TAU;
        let path = SpiralPath {
            centre: c,
            growth,
            phi_max: r / growth,
        };
        Ok(Box::new(Follower::new(path, 0.0, step, map.area_m)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{dist, fly, map};

    /// Polar radius and unwrapped angle of the points of `path` after the first, relative to `c`.
    fn polar(path: &[Position], c: Position) -> Vec<(f64, f64)> {
        let mut out: Vec<(f64, f64)> = Vec::new();
        for p in path {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            let mut a = dy.atan2(dx);
            if let Some(&(_, prev)) = out.last() {
                while a - prev > std::f64::consts::PI {
                    a -= TAU;
                }
                while a - prev < -std::f64::consts::PI {
                    a += TAU;
                }
            }
            out.push((dx.hypot(dy), a));
        }
        out
    }

    #[test]
    fn radius_grows_by_the_pitch_per_turn_at_constant_speed() {
        let cfg = Spiral::default();
        let start = pos(120.0, 870.0);
        let m = map(&[], start);
        let mut plan = cfg.plan(&m).unwrap();
        // The outward leg is about 5000 m long: approach (~520 m) + out + back + a bit.
        let path = fly(plan.as_mut(), &m, 1300, 1);
        for (k, w) in path.windows(2).enumerate() {
            assert!((dist(w[0], w[1]) - 10.0).abs() < 1e-6, "slot {k}");
        }
        let c = pos(500.0, 500.0);
        // The approach flies straight at the centre while it is more than a step away; the slot
        // from the first point within a step of it continues onto the spiral.
        let last_approach = path
            .iter()
            .position(|&p| dist(p, c) <= 10.0)
            .expect("approaches");
        assert!(last_approach as f64 <= (dist(start, c) / 10.0).ceil());
        // The outward leg: from there until the radius stops growing.
        let after = &path[last_approach + 1..];
        let mut out_leg = vec![after[0]];
        for w in after.windows(2) {
            if dist(w[1], c) < dist(w[0], c) {
                break;
            }
            out_leg.push(w[1]);
        }
        let pol = polar(&out_leg, c);
        let growth = cfg.pitch_m / TAU;
        // Every point lies on r = pitch * phi / (2 pi) with phi the unwrapped polar angle.
        for &(r, a) in &pol {
            assert!((r - growth * a).abs() < 1e-6, "r {r}, phi {a}");
        }
        // Radius where the leg crosses phi = 2 pi k (r is linear in phi along the spiral, so
        // interpolating between two samples is exact).
        let mut crossings = Vec::new();
        for w in pol.windows(2) {
            let k = (w[1].1 / TAU).floor();
            if k >= 1.0 && w[0].1 < k * TAU {
                let f = (k * TAU - w[0].1) / (w[1].1 - w[0].1);
                crossings.push(w[0].0 + f * (w[1].0 - w[0].0));
            }
        }
        assert_eq!(crossings.len(), 3, "{crossings:?}");
        for w in crossings.windows(2) {
            assert!((w[1] - w[0] - cfg.pitch_m).abs() < 1e-6, "{crossings:?}");
        }
        // It turns back within a step of the maximum radius and comes back to the centre.
        let r_max = pol.last().unwrap().0;
        assert!(r_max <= cfg.max_radius_m + 1e-9 && r_max > cfg.max_radius_m - 10.0);
        let tail = &path[last_approach + 1 + out_leg.len()..];
        assert!(tail.iter().any(|&p| dist(p, c) < 10.0), "comes back in");
    }

    #[test]
    fn rejects_a_spiral_that_leaves_the_area() {
        let m = map(&[], pos(0.0, 0.0));
        let big = Spiral {
            max_radius_m: 600.0,
            ..Spiral::default()
        };
        assert!(matches!(
            big.plan(&m),
            Err(PluginError::InvalidParam { .. })
        ));
        let off = Spiral {
            centre_m: Some([900.0, 500.0]),
            ..Spiral::default()
        };
        assert!(matches!(
            off.plan(&m),
            Err(PluginError::InvalidParam { .. })
        ));
    }

    #[test]
    fn a_pitch_finer_than_the_limit_is_refused_before_flying() {
        let m = map(&[], pos(500.0, 500.0));
        for pitch_m in [0.000_000_1, 0.5] {
            let fine = Spiral {
                pitch_m,
                ..Spiral::default()
            };
            match fine.plan(&m) {
                Err(PluginError::InvalidParam { param, reason, .. }) => {
                    assert_eq!(param, "pitch_m");
                    assert!(reason.contains("limit of 1 m"), "{reason}");
                }
                other => panic!("pitch {pitch_m}: {:?}", other.map(|_| ())),
            }
        }
        let ok = Spiral {
            pitch_m: 1.0,
            ..Spiral::default()
        };
        let mut plan = ok.plan(&m).unwrap();
        fly(plan.as_mut(), &m, 50, 1);
        assert_eq!(min_pitch_m(400.0), 1.0);
        assert_eq!(min_pitch_m(5000.0), 5.0);
    }

    #[test]
    fn many_episodes_stay_inside_at_full_speed() {
        let cfg = Spiral {
            max_radius_m: 500.0,
            pitch_m: 37.0,
            speed_mps: 30.0,
            ..Spiral::default()
        };
        for s in 0..5 {
            let start = pos(200.0 * s as f64, 1000.0 - 150.0 * s as f64);
            let m = map(&[], start);
            let mut plan = cfg.plan(&m).unwrap();
            fly(plan.as_mut(), &m, 3000, s);
        }
    }
}
