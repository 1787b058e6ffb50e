//! `action: gd-speed` (`preset: learnable-gd`, env-model.md section 4) on the harness's cells:
//! a constant action is a heuristic policy, and the fronts such policies make show whether the
//! action can represent the greedy tour's front at all, before anything is trained on it.

use mecbench::pareto::{cardinality, hypervolume_2d, non_dominated_points};
use mecbench::sdk::env::{feasible_box, EnvConfig, EpisodeStats, GdRank, UavMecEnv};
use mecbench::suite::{cells, parse, Cell};
use mecbench_trajectories::closed_tour;
use std::path::Path;

/// The cells of seeds `seeds` on `env` (YAML flow map), SA, `episodes` evaluation episodes.
fn cells_of(env: &str, seeds: &str, episodes: usize) -> Vec<Cell> {
    let text = format!(
        "name: gd-action\nseeds: {seeds}\nenv: {env}\nframework: {{eval_episodes: {episodes}}}\n\
         methods:\n  - {{name: fixed, learner: {{kind: greedy, trajectory: {{kind: tour}}}}, \
         scheduler: {{kind: sa}}}}\n"
    );
    cells(
        &parse(&text, Path::new("gd-action.yaml"))
            .expect("suite")
            .suite,
    )
}

/// The statistics of evaluation episode `e` of the cell (its map and episode, as the harness
/// evaluates every method of the seed) under the constant action `a`.
fn episode(cell: &Cell, e: usize, a: [f64; 3]) -> EpisodeStats {
    let mut env = UavMecEnv::new(&cell.env, cell.map_seed(), cell.method.scheduler.clone());
    env.reset(cell.eval_seed(e));
    while !env.is_done() {
        env.step(a).expect("step");
    }
    env.stats().clone()
}

/// The mean (f1, f2) of the constant action `a` over the cell's first `episodes` evaluation
/// episodes.
fn fixed_action(cell: &Cell, episodes: usize, a: [f64; 3]) -> [f64; 2] {
    let mut sum = [0.0; 2];
    for e in 0..episodes {
        let s = episode(cell, e, a);
        sum[0] += s.f1_task_s;
        sum[1] += s.f2_j;
    }
    sum.map(|s| s / episodes as f64)
}

/// a1 under `gd_rank: nearest` that picks GD `want`: its rank j among the candidates (GDs with
/// work outside the coverage disc, by distance then index) as the middle of its bin,
/// `-1 + (2 j + 1) / K`; `None` when `want` is not a candidate.
fn a1_for(env: &UavMecEnv, want: usize) -> Option<f64> {
    let r = env.physics().coverage_radius_m;
    let mut c: Vec<(f64, usize)> = (0..env.gd_positions().len())
        .filter(|&i| env.buffered_tasks(i) > 0 && env.horizontal_distance(i) > r)
        .map(|i| (env.horizontal_distance(i), i))
        .collect();
    c.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let j = c.iter().position(|&(_, i)| i == want)?;
    Some(-1.0 + (2 * j + 1) as f64 / c.len() as f64)
}

/// The mean (f1, f2) of the greedy tour's visiting order flown under `action: gd-speed`
/// (`gd_rank: nearest`) at the constant a2: the closed tour of the trajectory `tour` (nearest
/// neighbour and 2-opt from the UAV's start), each slot's a1 picking the next GD of the tour
/// that is a candidate (a GD in the coverage disc or without work is passed over).
fn tour_order(cell: &Cell, episodes: usize, a2: f64) -> [f64; 2] {
    let mut env = UavMecEnv::new(&cell.env, cell.map_seed(), cell.method.scheduler.clone());
    let mut sum = [0.0; 2];
    for e in 0..episodes {
        env.reset(cell.eval_seed(e));
        let order = closed_tour(env.gd_positions(), env.uav_position());
        let mut k = 0;
        while !env.is_done() {
            let mut a1 = 0.0;
            for _ in 0..order.len() {
                if let Some(a) = a1_for(&env, order[k]) {
                    a1 = a;
                    break;
                }
                k = (k + 1) % order.len();
            }
            env.step([a1, a2, -0.8]).expect("step");
        }
        sum[0] += env.stats().f1_task_s;
        sum[1] += env.stats().f2_j;
    }
    sum.map(|s| s / episodes as f64)
}

/// a2 for the speed `v` in [v_min, v_max] (`gd_action::speed` inverted).
fn a2_of(v: f64, v_min: f64, v_max: f64) -> f64 {
    2.0 * (v - v_min) / (v_max - v_min) - 1.0
}

#[test]
fn a_constant_speed_is_flown_in_every_slot_of_a_harness_cell() {
    // 3 GDs, 60 slots, the first evaluation episode of the harness's cell for seed 1: the
    // candidates lie outside the 100 m coverage disc, more than the 30 m one slot flies, so the
    // UAV never stops short and never meets the border (it flies between points of the area):
    // every slot flies the chosen speed. a2 = -1 is v_e (the energy floor of `min_speed:
    // endurance`, P(v_e) = 126.002722 W), a2 = 1 is v_max (P(30) = 356.283975 W); both values
    // are eq. 12 with the paper's constants, computed independently.
    let cell = &cells_of("{preset: learnable-gd, gds: 3, slots: 60}", "[1]", 1)[0];
    for (a2, p) in [(-1.0, 126.002_722), (1.0, 356.283_975)] {
        let s = episode(cell, 0, [-1.0, a2, 1.0]);
        assert!(
            (s.flight_j - 60.0 * p).abs() < 1e-3,
            "a2 {a2}: {}",
            s.flight_j
        );
        assert_eq!(s.penalised_slots, 0);
        assert!(s.uploaded > 0 && s.completed > 0, "{s:?}");
    }
}

#[test]
fn the_tour_rank_at_a1_minus_one_flies_the_tours_visiting_order() {
    // `gd_rank: tour` with the constant a1 = -1 is the controller [`tour_order`] (which steers
    // a1 slot by slot under `gd_rank: nearest` to the next GD of the closed tour that is a
    // candidate) built into the action: the same target in every slot, so the same moves and
    // the same objectives, bit for bit, on the harness's cells of seeds 1 and 2 at 15 and 30 m/s.
    for seed in ["[1]", "[2]"] {
        let by_hand = &cells_of("{preset: learnable-gd, gd_rank: nearest}", seed, 1)[0];
        let built_in = &cells_of("{preset: learnable-gd, gd_rank: tour}", seed, 1)[0];
        let v_max = built_in.env.max_speed_mps;
        for v in [15.0, 30.0] {
            let a2 = a2_of(v, 10.212_472, v_max);
            let want = tour_order(by_hand, 1, a2);
            let got = fixed_action(built_in, 1, [-1.0, a2, -0.8]);
            assert_eq!(
                got.map(f64::to_bits),
                want.map(f64::to_bits),
                "seed {seed} v {v}"
            );
            // And it is not a rank that any constant reproduces: `oldest` differs.
            let oldest = &cells_of("{preset: learnable-gd}", seed, 1)[0];
            assert_ne!(fixed_action(oldest, 1, [-1.0, a2, -0.8]), got);
        }
    }
}

/// Fixed-action fronts on `fronts.yaml`'s cells (seeds 1 to 3, 3 episodes, SA): for each rank,
/// a1 = -1 (the first of the rank) at speeds v_e, 12, 15, 20, 25 and 30 m/s (a3 = -0.8: one GD
/// uploads, k = round(0.1 N) = 1), and the tour's visiting order ([`tour_order`]) at the same
/// speeds; each point's (f1, f2), the front's HV fraction of the feasible box and its lowest
/// f1. Run: `cargo test --release --test gd_action -- --ignored
/// --nocapture`; docs/studies/fronts-fast-end.md has its numbers.
#[test]
#[ignore = "diagnostic: a few seconds; prints the fixed-action fronts of docs/studies/fronts-fast-end.md"]
fn fixed_action_fronts_diagnostic() {
    let speeds = [10.212_472, 12.0, 15.0, 20.0, 25.0, 30.0];
    for (rank, follow) in [
        (GdRank::Oldest, false),
        (GdRank::Nearest, false),
        (GdRank::Tour, false),
        (GdRank::Nearest, true),
    ] {
        let name = match follow {
            false => format!("{rank:?}").to_lowercase(),
            true => "tour order".to_string(),
        };
        let rank_name = format!("{rank:?}").to_lowercase();
        let env = format!("{{preset: learnable-gd, gd_rank: {rank_name}}}");
        for cell in cells_of(&env, "[1, 2, 3]", 3) {
            let cfg: &EnvConfig = &cell.env;
            let sched = cell.method.scheduler.clone();
            let bx = feasible_box(cfg, cell.map_seed(), &cell.eval_seeds(3), sched).expect("box");
            let mut points = Vec::new();
            for &v in &speeds {
                let a2 = a2_of(v, speeds[0], cfg.max_speed_mps);
                let p = match follow {
                    false => fixed_action(&cell, 3, [-1.0, a2, -0.8]),
                    true => tour_order(&cell, 3, a2),
                };
                println!(
                    "{name} seed {} v {v:.1}: f1 {:.0} f2 {:.0}",
                    cell.seed, p[0], p[1]
                );
                points.push(p.to_vec());
            }
            let front = non_dominated_points(&points).expect("front");
            let hv = hypervolume_2d(&front, &bx).expect("hv") / (bx[0] * bx[1]);
            let low = front.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
            println!(
                "{name} seed {}: HV fraction {hv:.3}, cardinality {}, lowest f1 {low:.0} \
                 (box {:.0} task-s x {:.0} J)",
                cell.seed,
                cardinality(&points).expect("cardinality"),
                bx[0],
                bx[1],
            );
        }
    }
}
