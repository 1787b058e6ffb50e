//! `action: gd-speed` in the simulator, by hand-worked numbers (module `gd_action`). A child of
//! `sim`'s tests, so that it can place the UAV and the GDs.

use super::*;
use crate::env::{GdPick, GdRank, Preset};

/// P(v) of eq. 12 with the paper's constants, computed independently (Python, the formula of
/// env-model.md step 7): P(0), P(5), P(v_e), P(30).
const P0: f64 = 168.4842;
const P5: f64 = 143.608_298;
const P_VE: f64 = 126.002_722;
const P30: f64 = 356.283_975;
/// v_e = argmin P(v) with the paper's constants (the floor of `min_speed: endurance`).
const V_E: f64 = 10.212_472;

/// A `preset: learnable-gd` simulator whose UAV starts at `uav` over GDs at `gds`.
fn placed(cfg: EnvConfig, uav: [f64; 2], gds: &[[f64; 2]]) -> UavMecEnv {
    let cfg = EnvConfig {
        preset: Preset::LearnableGd,
        ..cfg
    };
    super::route_tests::placed(cfg, uav, gds)
}

fn at(e: &UavMecEnv, x: f64, y: f64) -> bool {
    let p = e.uav_position();
    (p[0] - x).abs() < 1e-5 && (p[1] - y).abs() < 1e-5
}

#[test]
fn flies_toward_the_picked_gd_at_the_picked_speed() {
    // Every GD has a task every slot. From (100, 100): GD 0 at (400, 500) is 500 m away along
    // (0.6, 0.8), GD 1 at (900, 100) 800 m due east; both heads were made at t = 0, so
    // `oldest` ties go by distance: rank 0 is GD 0, rank 1 GD 1.
    let cfg = EnvConfig {
        arrival_prob: 1.0,
        ..EnvConfig::default()
    };
    let gds = [[400.0, 500.0], [900.0, 100.0]];
    let mut e = placed(cfg.clone(), [100.0, 100.0], &gds);
    // a2 = 1: 30 m/s over tau = 1 s, 30 m toward GD 0: (118, 124); nothing uploads, P(30) tau.
    let out = e.step([-1.0, 1.0, 1.0]).expect("step");
    assert!(at(&e, 118.0, 124.0), "{:?}", e.uav_position());
    assert!((out.energy_j - P30).abs() < 1e-5 && !out.penalised);
    // `gd_pick: on-arrival` (the preset's) keeps GD 0 while it is a candidate, whatever a1
    // says; a2 = -1 flies v_min = v_e, 10.212472 m.
    let out = e.step([1.0, -1.0, 1.0]).expect("step");
    assert!(at(&e, 118.0 + 0.6 * V_E, 124.0 + 0.8 * V_E));
    assert!((out.energy_j - P_VE).abs() < 1e-5);
    // `every-slot`: a1 = 1 picks the last rank, GD 1, now (782, -24) away, v_e along
    // (782, -24) / 782.368.
    let every = EnvConfig {
        gd_pick: Some(GdPick::EverySlot),
        ..cfg.clone()
    };
    let mut e = placed(every, [100.0, 100.0], &gds);
    e.step([-1.0, 1.0, 1.0]).expect("step");
    let out = e.step([1.0, -1.0, 1.0]).expect("step");
    let n = 782f64.hypot(24.0);
    assert!(
        at(&e, 118.0 + V_E * 782.0 / n, 124.0 - V_E * 24.0 / n),
        "{:?}",
        e.uav_position()
    );
    assert!((out.energy_j - P_VE).abs() < 1e-5);
    // a2 = 0 is halfway, (v_e + 30) / 2 = 20.106236 m/s; tau = 2 s doubles the move to 40.212472 m.
    let cfg2 = EnvConfig {
        slot_s: 2.0,
        ..cfg.clone()
    };
    let mut e = placed(cfg2, [100.0, 100.0], &gds);
    e.step([-1.0, 0.0, 1.0]).expect("step");
    let d = 2.0 * (V_E + 30.0) / 2.0;
    assert!(
        at(&e, 100.0 + 0.6 * d, 100.0 + 0.8 * d),
        "{:?}",
        e.uav_position()
    );
    // Under `min_speed: zero` v_min is 0: a2 = -1 asks for no move at all (it hovers, P(0)).
    let zero = EnvConfig {
        min_speed: Some(MinSpeed::Zero),
        ..cfg
    };
    let mut e = placed(zero, [100.0, 100.0], &gds);
    let out = e.step([-1.0, -1.0, 1.0]).expect("step");
    assert!(at(&e, 100.0, 100.0) && (out.energy_j - P0).abs() < 1e-4);
}

#[test]
fn the_rank_sees_only_gds_with_work_outside_the_coverage_disc() {
    // GDs A (100, 500), B (400, 500), C (100, 100); the UAV starts over A and flies east at
    // 30 m/s toward B (rank 0 both ways: A is covered, B and C tie at t = 0 and B is nearer).
    // At slots 0-3 (x = 100, 130, 160, 190) A lies within the 100 m disc and uploads its task
    // of each slot; at slot 4 (x = 220) it is 120 m away with a head made at t = 4, B 180 m
    // away and C 417.6 m away with heads from t = 0. Picking anew (`every-slot`), `oldest`
    // keeps B (east, to x = 250) and `nearest` turns back to A (west, to x = 190);
    // `on-arrival` keeps B under both, as B is still a candidate.
    let gds = [[100.0, 500.0], [400.0, 500.0], [100.0, 100.0]];
    let mut ends = Vec::new();
    for (rank, pick) in [
        (GdRank::Oldest, GdPick::EverySlot),
        (GdRank::Nearest, GdPick::EverySlot),
        (GdRank::Nearest, GdPick::OnArrival),
    ] {
        let cfg = EnvConfig {
            arrival_prob: 1.0,
            gd_rank: Some(rank),
            gd_pick: Some(pick),
            ..EnvConfig::default()
        };
        let mut e = placed(cfg, [100.0, 500.0], &gds);
        for t in 0..4 {
            e.step([-1.0, 1.0, 1.0]).expect("step");
            assert!(
                at(&e, 130.0 + 30.0 * t as f64, 500.0),
                "{rank:?} {pick:?} slot {t}"
            );
        }
        assert_eq!(e.stats().uploaded, 4, "A uploads in each of slots 0-3");
        e.step([-1.0, 1.0, 1.0]).expect("step");
        ends.push(e.uav_position()[0]);
    }
    let want = [250.0, 190.0, 250.0];
    assert!(
        ends.iter().zip(want).all(|(x, w)| (x - w).abs() < 1e-9),
        "{ends:?}"
    );
}

#[test]
fn stops_over_the_target_and_over_the_centre_without_work() {
    // A coverage radius of H tan(0.05) = 5.004 m lets a candidate lie within one slot's
    // flight: GD 0 is 20 m away along (0.6, 0.8). At 30 m/s the UAV flies 20 m and stops
    // over it (v = 20 m/s), not 10 m past.
    let narrow = EnvConfig {
        arrival_prob: 1.0,
        max_elevation_off_nadir_rad: 0.05,
        ..EnvConfig::default()
    };
    let mut e = placed(narrow, [500.0, 500.0], &[[512.0, 516.0]]);
    e.step([0.0, 1.0, 1.0]).expect("step");
    assert!(at(&e, 512.0, 516.0), "{:?}", e.uav_position());
    // No GD has work: the UAV flies to the area's centre (500, 500) at the chosen speed. From
    // (100, 200) that is along (0.8, 0.6): 30 m to (124, 218), or v_e to (108.17, 206.13).
    let idle = EnvConfig {
        arrival_prob: 0.0,
        ..EnvConfig::default()
    };
    let mut e = placed(idle.clone(), [100.0, 200.0], &[[900.0, 900.0]]);
    let out = e.step([0.3, 1.0, 0.0]).expect("step");
    assert!(at(&e, 124.0, 218.0) && (out.energy_j - P30).abs() < 1e-5);
    e.step([0.3, -1.0, 0.0]).expect("step");
    assert!(at(&e, 124.0 + 0.8 * V_E, 218.0 + 0.6 * V_E));
    // 5 m from the centre it stops there (5 m/s, P(5)), then hovers over it (P(0)).
    let mut e = placed(idle, [500.0, 505.0], &[[900.0, 900.0]]);
    let out = e.step([0.0, 1.0, 0.0]).expect("step");
    assert!(at(&e, 500.0, 500.0) && (out.energy_j - P5).abs() < 1e-5);
    let out = e.step([0.0, 1.0, 0.0]).expect("step");
    assert!(at(&e, 500.0, 500.0) && (out.energy_j - P0).abs() < 1e-4);
    assert_eq!(e.stats().penalised_slots, 0);
}
