//! Helpers for the trajectory tests: a map and a flight loop that moves like the simulator.

use mecbench_sdk::geometry::{self, Position};
use mecbench_sdk::trajectory::landing;
use mecbench_sdk::{MapContext, SimRng, TrajectoryPlan};
use rand::SeedableRng;

/// Euclidean distance (m).
pub(crate) fn dist(a: Position, b: Position) -> f64 {
    geometry::distance(&b, &a)
}

/// True when `p` lies in [0, x_max] x [0, y_max] (the simulator's test, env-model.md step 6).
pub(crate) fn inside(p: Position, area: [f64; 2]) -> bool {
    geometry::inside(area, &p)
}

/// The default map: 1000 m square, v_max tau = 30 m, tau = 1 s, coverage 100 m.
pub(crate) fn map<'a>(gds: &'a [Position], start: Position) -> MapContext<'a> {
    MapContext {
        area_m: [1000.0, 1000.0],
        gd_positions: gds,
        start_m: start,
        max_step_m: 30.0,
        slot_s: 1.0,
        coverage_radius_m: 100.0,
    }
}

/// Flies `slots` moves of `plan` from the map's start, as the simulator would, checking
/// that every move is at most `max_step_m` and stays inside the area. Returns the positions
/// at every slot start and after the last move (`slots + 1` points).
pub(crate) fn fly(
    plan: &mut dyn TrajectoryPlan,
    map: &MapContext<'_>,
    slots: usize,
    seed: u64,
) -> Vec<Position> {
    let mut rng = SimRng::seed_from_u64(seed);
    let mut pos = map.start_m;
    let mut path = vec![pos];
    for t in 0..slots {
        let m = plan.next_move(pos, t, &mut rng);
        assert!(
            m.distance_m.is_finite() && m.heading_rad.is_finite(),
            "slot {t}: {m:?}"
        );
        assert!(m.distance_m >= 0.0, "slot {t}: {m:?}");
        assert!(
            m.distance_m <= map.max_step_m * (1.0 + 1e-12),
            "slot {t}: {m:?}"
        );
        let q = landing(pos, m);
        assert!(
            inside(q, map.area_m),
            "slot {t}: {pos:?} -> {q:?} leaves the area"
        );
        pos = q;
        path.push(pos);
    }
    path
}
