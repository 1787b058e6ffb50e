//! `tour`: a closed tour through every GD, built by nearest neighbour and improved by 2-opt.

pub use mecbench_sdk::geometry::{closed_tour, tour_length, MAX_TOUR_GDS};
use mecbench_sdk::geometry::{pos, Position};
use mecbench_sdk::trajectory::{step_length, Curve, Follower};
use mecbench_sdk::{MapContext, Move, PluginError, SimRng, Trajectory, TrajectoryPlan};
use serde::{Deserialize, Serialize};

/// Euclidean distance (m), with the argument order the tour has always been built with.
fn dist(a: Position, b: Position) -> f64 {
    mecbench_sdk::geometry::distance(&b, &a)
}

/// Flies a closed tour through every GD position: from the start straight to the GD nearest it,
/// then round the tour again and again at `speed_mps`. The tour is built by nearest neighbour
/// from that GD and improved by 2-opt until no exchange of two edges shortens it. The UAV keeps
/// its speed through the corners: the slot that reaches a GD continues towards the next one,
/// each move a chord of length `speed_mps * slot_s` between two points of the tour. With no
/// GDs it hovers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tour {
    /// Ground speed (m/s), at most the UAV's maximum speed.
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub speed_mps: f64,
}

impl Default for Tour {
    fn default() -> Self {
        Tour {
            speed_mps: crate::default_speed(),
        }
    }
}

mecbench_sdk::register_plugin! {
    kind: Trajectory,
    name: "tour",
    config: Tour,
    summary: "closed tour through every GD (nearest neighbour + 2-opt), flown round and round",
    params: [
        "speed_mps" => "ground speed (m/s), at most the UAV's maximum speed",
    ],
}

/// The tour as a curve: u is the distance flown along it from its first GD (m).
struct TourPath {
    /// The GDs in tour order.
    points: Vec<Position>,
    /// `cum[k]`: distance along the tour from the first GD to the k-th; `cum[n]` closes it.
    cum: Vec<f64>,
}

impl TourPath {
    fn new(points: Vec<Position>) -> Self {
        let n = points.len();
        let mut cum = Vec::with_capacity(n + 1);
        cum.push(0.0);
        for k in 0..n {
            let last = cum[k];
            cum.push(last + dist(points[k], points[(k + 1) % n]));
        }
        TourPath { points, cum }
    }
}

impl Curve for TourPath {
    fn point(&self, u: f64) -> Position {
        let n = self.points.len();
        let len = self.cum[n];
        if len <= 0.0 {
            return self.points[0];
        }
        let u = (u - (u / len).floor() * len).clamp(0.0, len);
        // The segment k with cum[k] <= u < cum[k + 1].
        let k = self
            .cum
            .partition_point(|&c| c <= u)
            .saturating_sub(1)
            .min(n - 1);
        let seg = self.cum[k + 1] - self.cum[k];
        let (a, b) = (self.points[k], self.points[(k + 1) % n]);
        if seg <= 0.0 {
            return a;
        }
        let f = ((u - self.cum[k]) / seg).clamp(0.0, 1.0);
        pos(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
    }
    fn period(&self) -> f64 {
        self.cum[self.points.len()]
    }
    fn max_rate(&self) -> f64 {
        1.0
    }
}

/// The per-episode state of [`Tour`].
enum TourPlan {
    /// No GDs: hover in place.
    Hover,
    /// Follow the tour.
    Fly(Follower<TourPath>),
}

impl TrajectoryPlan for TourPlan {
    fn next_move(&mut self, pos_m: Position, _slot: usize, _rng: &mut SimRng) -> Move {
        match self {
            TourPlan::Hover => Move::HOVER,
            TourPlan::Fly(f) => f.next_move(pos_m),
        }
    }
}

#[typetag::serde(name = "tour")]
impl Trajectory for Tour {
    fn plan(&self, map: &MapContext<'_>) -> Result<Box<dyn TrajectoryPlan>, PluginError> {
        let step = step_length("tour", self.speed_mps, map)?;
        if map.gd_positions.is_empty() {
            return Ok(Box::new(TourPlan::Hover));
        }
        if map.gd_positions.len() > MAX_TOUR_GDS {
            return Err(PluginError::InvalidParam {
                plugin: "tour".into(),
                param: "gds".into(),
                reason: format!(
                    "{} GDs are over the tour's limit of {MAX_TOUR_GDS} GDs (time: 2-opt \
                     grows as the cube of the GDs, about 55 s for 10000 GDs on this machine, \
                     every episode)",
                    map.gd_positions.len()
                ),
            });
        }
        // A GD outside the area would pull the UAV out of it: keep the waypoints inside.
        let [w, h] = map.area_m;
        let points: Vec<Position> = closed_tour(map.gd_positions, map.start_m)
            .into_iter()
            .map(|i| {
                let p = map.gd_positions[i];
                pos(p[0].clamp(0.0, w), p[1].clamp(0.0, h))
            })
            .collect();
        Ok(Box::new(TourPlan::Fly(Follower::new(
            TourPath::new(points),
            0.0,
            step,
            map.area_m,
        ))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{fly, map};
    use mecbench_sdk::SimRng;
    use rand::{Rng, SeedableRng};

    /// The shortest closed tour by trying every order with point 0 first.
    fn brute_force(points: &[Position]) -> f64 {
        fn go(points: &[Position], order: &mut Vec<usize>, used: &mut [bool], best: &mut f64) {
            if order.len() == points.len() {
                *best = best.min(tour_length(points, order));
                return;
            }
            for i in 1..points.len() {
                if !used[i] {
                    used[i] = true;
                    order.push(i);
                    go(points, order, used, best);
                    order.pop();
                    used[i] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        let mut used = vec![false; points.len()];
        used[0] = true;
        go(points, &mut vec![0], &mut used, &mut best);
        best
    }

    #[test]
    fn more_gds_than_the_limit_are_refused_at_once() {
        let gds = random_points(MAX_TOUR_GDS + 1, 3);
        let m = map(&gds, pos(10.0, 10.0));
        match Tour::default().plan(&m) {
            Err(PluginError::InvalidParam { reason, .. }) => {
                assert!(reason.contains("limit of 2000 GDs"), "{reason}")
            }
            other => panic!("{:?}", other.map(|_| ())),
        }
    }

    fn random_points(n: usize, seed: u64) -> Vec<Position> {
        let mut rng = SimRng::seed_from_u64(seed);
        (0..n)
            .map(|_| pos(rng.random::<f64>() * 1000.0, rng.random::<f64>() * 1000.0))
            .collect()
    }

    fn is_permutation(order: &[usize], n: usize) -> bool {
        let mut o = order.to_vec();
        o.sort_unstable();
        o == (0..n).collect::<Vec<_>>()
    }

    #[test]
    fn two_opt_finds_the_optimal_tour_of_seven_points() {
        let points = random_points(7, 7);
        let order = closed_tour(&points, pos(500.0, 500.0));
        assert!(is_permutation(&order, 7));
        let got = tour_length(&points, &order);
        let best = brute_force(&points);
        println!("7 points, seed 7: 2-opt tour {got:.3} m, optimal {best:.3} m");
        assert!((got - best).abs() < 1e-6, "2-opt {got}, optimal {best}");
    }

    #[test]
    fn two_opt_against_brute_force_over_many_seeds() {
        // 2-opt is a local search: it need not find the optimum. Record how often it does and
        // how far off it is otherwise; the tour must always be 2-optimal.
        let (mut optimal, mut worst) = (0, 1.0f64);
        let seeds = 200;
        for seed in 0..seeds {
            let points = random_points(7, 1000 + seed);
            let order = closed_tour(&points, pos(0.0, 0.0));
            assert!(is_permutation(&order, 7));
            let got = tour_length(&points, &order);
            let best = brute_force(&points);
            assert!(got >= best - 1e-6);
            assert!(
                is_two_optimal(&points, &order),
                "seed {seed}: an improving 2-opt move is left"
            );
            if got - best < 1e-6 {
                optimal += 1;
            }
            worst = worst.max(got / best);
        }
        // Recorded, not asserted: 2-opt is a heuristic with no fixed ratio bound.
        println!("7 points, {seeds} seeds: 2-opt optimal in {optimal}, worst ratio {worst:.4}");
    }

    /// No exchange of two edges (i, i+1), (j, j+1) of the closed tour shortens it.
    fn is_two_optimal(points: &[Position], order: &[usize]) -> bool {
        let n = order.len();
        let d = |a: usize, b: usize| {
            let (p, q) = (points[order[a % n]], points[order[b % n]]);
            (p[0] - q[0]).hypot(p[1] - q[1])
        };
        for i in 0..n {
            for j in i + 2..n {
                if i == 0 && j == n - 1 {
                    continue;
                }
                let delta = d(i, j) + d(i + 1, j + 1) - d(i, i + 1) - d(j, j + 1);
                if delta < -1e-9 {
                    return false;
                }
            }
        }
        true
    }

    #[test]
    fn the_corners_of_a_square_give_its_perimeter() {
        let points = [
            pos(100.0, 100.0),
            pos(900.0, 900.0),
            pos(900.0, 100.0),
            pos(100.0, 900.0),
        ];
        let order = closed_tour(&points, pos(150.0, 880.0));
        assert_eq!(order[0], 3, "starts at the corner nearest the start");
        assert!((tour_length(&points, &order) - 3200.0).abs() < 1e-9);
        // Neighbours on the tour are neighbours on the square (no diagonal).
        for k in 0..4 {
            let (a, b) = (points[order[k]], points[order[(k + 1) % 4]]);
            assert!((dist(a, b) - 800.0).abs() < 1e-9);
        }
    }

    #[test]
    fn flies_the_tour_at_constant_speed_through_every_gd() {
        let gds = random_points(10, 3);
        let m = map(&gds, pos(20.0, 970.0));
        let mut plan = Tour::default().plan(&m).unwrap();
        let order = closed_tour(&gds, m.start_m);
        let len = tour_length(&gds, &order);
        let approach = dist(m.start_m, gds[order[0]]);
        let slots = ((approach + 2.0 * len) / 10.0) as usize;
        let path = fly(plan.as_mut(), &m, slots, 1);
        for (k, w) in path.windows(2).enumerate() {
            assert!((dist(w[0], w[1]) - 10.0).abs() < 1e-6, "slot {k}");
        }
        // Every GD is passed within a step (the chord cuts its corner by less than that).
        for (i, g) in gds.iter().enumerate() {
            let closest = path
                .iter()
                .map(|&p| dist(p, *g))
                .fold(f64::INFINITY, f64::min);
            assert!(closest < 10.0, "GD {i}: {closest}");
        }
    }

    #[test]
    fn hovers_without_gds_and_sits_on_a_single_gd() {
        let m = map(&[], pos(300.0, 300.0));
        let mut plan = Tour::default().plan(&m).unwrap();
        let path = fly(plan.as_mut(), &m, 10, 1);
        assert!(path.iter().all(|&p| p == pos(300.0, 300.0)));
        let one = [pos(700.0, 300.0)];
        let m = map(&one, pos(300.0, 300.0));
        let mut plan = Tour::default().plan(&m).unwrap();
        let path = fly(plan.as_mut(), &m, 60, 1);
        assert!(dist(path[60], one[0]) < 1e-9);
        let two = [pos(700.0, 300.0), pos(704.0, 300.0)];
        let m = map(&two, pos(300.0, 300.0));
        let mut plan = Tour::default().plan(&m).unwrap();
        fly(plan.as_mut(), &m, 100, 1);
    }
}
