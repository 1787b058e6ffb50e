//! `action: gd-score`, `observation.gd_set` and `load` (env-model.md section 4) in the
//! simulator. A child of `sim`, so that it can place the UAV and the GDs.

use super::*;
use crate::env::{GdPick, ObservationOptions, Preset, Uneven};
use crate::testsched::TestOrder::Fifo;

fn parse(text: &str) -> EnvConfig {
    serde_yaml::from_str(text).unwrap_or_else(|e| panic!("{text}: {e}"))
}

/// A simulator for `cfg` whose UAV starts at `uav` over GDs at `gds` (episode seed 1).
pub(super) fn placed(cfg: EnvConfig, uav: [f64; 2], gds: &[[f64; 2]]) -> UavMecEnv {
    let cfg = EnvConfig {
        gds: gds.len(),
        ..cfg
    };
    let mut e = UavMecEnv::new(&cfg, 1, Arc::new(Fifo));
    e.reset(1);
    e.uav = pos(uav[0], uav[1]);
    e.gd_pos = gds.iter().map(|p| pos(p[0], p[1])).collect();
    e
}

fn at(e: &UavMecEnv, x: f64, y: f64) -> bool {
    let p = e.uav_position();
    (p[0] - x).abs() < 1e-9 && (p[1] - y).abs() < 1e-9
}

/// `preset: learnable` with `action: gd-score` and every GD generating a task every slot.
fn score_cfg() -> EnvConfig {
    EnvConfig {
        preset: Preset::Learnable,
        action: Some(ActionMode::GdScore),
        arrival_prob: 1.0,
        ..EnvConfig::default()
    }
}

#[test]
fn gd_score_flies_to_the_highest_scored_candidate() {
    // From (100, 100): GD 0 at (400, 500) (500 m along (0.6, 0.8)), GD 1 at (900, 100) (800 m
    // east), GD 2 at (150, 100) inside the coverage disc (no candidate, whatever its score).
    let gds = [[400.0, 500.0], [900.0, 100.0], [150.0, 100.0]];
    let mut e = placed(score_cfg(), [100.0, 100.0], &gds);
    assert_eq!(e.config().act_dim(), 5);
    // Scores (0.1, 0.5, 9): GD 1; a_4 = 1 is 30 m/s: 30 m east.
    e.step_action(&[0.1, 0.5, 9.0, 1.0, 1.0]).expect("step");
    assert!(at(&e, 130.0, 100.0), "{:?}", e.uav_position());
    // `on-arrival` (the default) keeps GD 1 while it is a candidate, whatever the scores.
    e.step_action(&[1.0, -1.0, 0.0, 1.0, 1.0]).expect("step");
    assert!(at(&e, 160.0, 100.0), "{:?}", e.uav_position());
    // Under `every-slot`, all NaN ties: the lowest index, GD 0 (GD 2 is covered at the start).
    let every = EnvConfig {
        gd_pick: Some(GdPick::EverySlot),
        ..score_cfg()
    };
    let mut e = placed(every.clone(), [100.0, 100.0], &gds);
    e.step_action(&[0.1, 0.5, 9.0, 1.0, 1.0]).expect("step");
    let nan = f64::NAN;
    e.step_action(&[nan, nan, nan, 1.0, 1.0]).expect("step");
    let (dx, dy) = (400.0f64 - 130.0, 400.0f64);
    let n = dx.hypot(dy);
    assert!(at(&e, 130.0 + 30.0 * dx / n, 100.0 + 30.0 * dy / n));
    // A number beats NaN; ties between numbers go to the lowest index.
    let mut e = placed(every.clone(), [100.0, 100.0], &gds);
    e.step_action(&[nan, -5.0, 0.0, 1.0, 1.0]).expect("step");
    assert!(at(&e, 130.0, 100.0));
    let mut e = placed(every, [100.0, 100.0], &gds);
    e.step_action(&[2.0, 2.0, 0.0, 1.0, 1.0]).expect("step");
    assert!(at(&e, 118.0, 124.0), "{:?}", e.uav_position());
    // a_4 = -1 flies v_e (the `endurance` floor of `learnable`), as gd-speed's a2.
    // (a_5 = -1: alpha 0, GD 2 does not upload, so the slot costs the flight alone.)
    let mut e = placed(score_cfg(), [100.0, 100.0], &gds);
    let out = e.step_action(&[0.0, 1.0, 0.0, -1.0, -1.0]).expect("step");
    let p = e.uav_position();
    assert!((p[0] - 110.212_472).abs() < 1e-5 && p[1] == 100.0, "{p:?}");
    assert!(
        (out.energy_j - 126.002_722).abs() < 1e-4,
        "{}",
        out.energy_j
    );
    // The action's length is N + 2: `step`'s 3 values are refused for N = 3.
    let mut e = placed(score_cfg(), [100.0, 100.0], &gds);
    assert_eq!(
        e.step([0.0; 3]),
        Err(StepError::ActionLength {
            expected: 5,
            got: 3
        })
    );
    assert!(e.step_action(&[0.0; 4]).is_err());
}

#[test]
fn the_scores_that_decide_are_the_candidates_at_a_pick() {
    // The map of the test above: GDs 0 and 1 are candidates, GD 2 is inside the disc.
    let gds = [[400.0, 500.0], [900.0, 100.0], [150.0, 100.0]];
    let mut e = placed(score_cfg(), [100.0, 100.0], &gds);
    let mut mask = [9f32; 5];
    // The first slot picks (no target yet) between GDs 0 and 1; GD 2's score changed nothing.
    e.step_action(&[0.1, 0.5, 9.0, 1.0, 1.0]).expect("step");
    assert!(e.decided(&mut mask));
    assert_eq!(mask, [1.0, 1.0, 0.0, 1.0, 1.0]);
    // `on-arrival` keeps GD 1: no score decided, the speed and alpha did.
    e.step_action(&[1.0, -1.0, 0.0, 1.0, 1.0]).expect("step");
    assert!(e.decided(&mut mask));
    assert_eq!(mask, [0.0, 0.0, 0.0, 1.0, 1.0]);
    // `every-slot` picks in every slot.
    let every = EnvConfig {
        gd_pick: Some(GdPick::EverySlot),
        ..score_cfg()
    };
    let mut e = placed(every, [100.0, 100.0], &gds);
    for _ in 0..2 {
        e.step_action(&[1.0, -1.0, 0.0, 1.0, 1.0]).expect("step");
        assert!(e.decided(&mut mask));
        assert_eq!(mask, [1.0, 1.0, 0.0, 1.0, 1.0]);
    }
    // One candidate (GD 0 alone outside the disc) is no choice: its score decides nothing.
    let mut e = placed(score_cfg(), [100.0, 100.0], &gds[..1]);
    let mut mask = [9f32; 3];
    e.step_action(&[0.3, 1.0, 1.0]).expect("step");
    assert!(e.decided(&mut mask));
    assert_eq!(mask, [0.0, 1.0, 1.0]);
    // The other actions do not say (every component counts): the mask is left alone.
    let mut e = placed(EnvConfig::default(), [100.0, 100.0], &gds);
    e.step([0.0, 0.5, 1.0]).expect("step");
    let mut mask = [9f32; 3];
    assert!(!e.decided(&mut mask));
    assert_eq!(mask, [9.0; 3]);
}

#[test]
fn gd_score_without_candidates_flies_to_the_centre() {
    let idle = EnvConfig {
        arrival_prob: 0.0,
        ..score_cfg()
    };
    let mut e = placed(idle, [100.0, 200.0], &[[900.0, 900.0]]);
    // N = 1: `step`'s 3 values are (score, speed, alpha).
    e.step([0.7, 1.0, 0.0]).expect("step");
    assert!(at(&e, 124.0, 218.0), "{:?}", e.uav_position());
}

/// One episode of `cfg` on map seed 3 and episode seed `ep`, with `act` giving the action of
/// each slot; returns the path and the statistics.
fn run(
    cfg: &EnvConfig,
    ep: u64,
    mut act: impl FnMut(&UavMecEnv) -> Vec<f64>,
) -> (Vec<Position>, EpisodeStats) {
    let mut e = UavMecEnv::new(cfg, 3, Arc::new(Fifo));
    e.set_record_path(true);
    e.reset(ep);
    while !e.is_done() {
        let a = act(&e);
        e.step_action(&a).expect("step");
    }
    (e.path().to_vec(), e.stats().clone())
}

#[test]
fn scores_that_rank_by_distance_fly_as_gd_speed_nearest_with_a1_minus_one() {
    // gd-speed, `gd_rank: nearest`, a1 = -1: the nearest candidate (ties by index). gd-score
    // with score_i = -d^h_i picks the same GD (the argmax's ties go by index too); a2 and a3
    // vary slot by slot and are passed to both.
    let a23 = |e: &UavMecEnv| {
        let t = e.slot() as f64;
        [(0.37 * t).sin(), (0.11 * t).cos()]
    };
    for pick in [GdPick::OnArrival, GdPick::EverySlot] {
        for ep in [1, 2] {
            let speed_cfg = EnvConfig {
                preset: Preset::LearnableGd,
                gd_rank: Some(GdRank::Nearest),
                gd_pick: Some(pick),
                ..EnvConfig::default()
            };
            let want = run(&speed_cfg, ep, |e| {
                let [a2, a3] = a23(e);
                vec![-1.0, a2, a3]
            });
            let score_cfg = EnvConfig {
                preset: Preset::Learnable,
                action: Some(ActionMode::GdScore),
                gd_pick: Some(pick),
                ..EnvConfig::default()
            };
            let got = run(&score_cfg, ep, |e| {
                let n = e.gd_positions().len();
                let mut a: Vec<f64> = (0..n).map(|i| -e.horizontal_distance(i)).collect();
                a.extend(a23(e));
                a
            });
            assert_eq!(got, want, "{pick:?} episode {ep}");
            assert!(want.1.completed > 100, "the episode serves GDs");
        }
    }
}

#[test]
fn gd_score_config_rules() {
    let c = parse("preset: learnable\naction: gd-score");
    assert!(c.check().is_ok());
    assert_eq!(c.act_dim(), 12);
    assert_eq!(parse("preset: learnable").act_dim(), 3);
    let r = c.resolved();
    assert_eq!((r.gd_rank, r.gd_pick), (None, Some(GdPick::OnArrival)));
    let yaml = serde_yaml::to_string(&r).expect("yaml");
    assert!(yaml.contains("action: gd-score\n") && !yaml.contains("gd_rank"));
    assert_eq!(parse(&yaml).resolved(), r);
    let c = parse("action: gd-score\ngd_pick: every-slot");
    assert_eq!(c.resolved().gd_pick, Some(GdPick::EverySlot));
    // `gd_rank` has no meaning under gd-score: refused, naming the key.
    let (key, why) = parse("preset: learnable-gd\naction: gd-score\ngd_rank: nearest")
        .check()
        .expect_err("gd_rank under gd-score");
    assert_eq!(key, "gd_rank");
    assert!(why.contains("gd-score"), "{why}");
}

/// Three GDs with one 3 Mbit task each, `log` bits over 5 Mbit, nearest GD and the GD set on.
fn set_cfg() -> EnvConfig {
    EnvConfig {
        gds: 3,
        arrival_prob: 1.0,
        task_bits: crate::env::UniformRange { min: 3e6, max: 3e6 },
        observation: ObservationOptions {
            nearest_gd: Some(true),
            bits_scale_bits: Some(5e6),
            bits: Some(BitsFeature::Log),
            gd_positions: None,
            gd_set: Some(true),
        },
        ..EnvConfig::default()
    }
}

#[test]
fn gd_set_rows_by_hand() {
    // Three slots later (without a step: the heads stay those of t = 0): ages 3 / 300.
    let three = |cfg| {
        let mut e = placed(
            cfg,
            [500.0, 500.0],
            &[[590.0, 500.0], [500.0, 450.0], [900.0, 900.0]],
        );
        e.slot = 3;
        e.gds.clear_gd(2);
        e
    };
    let e = three(set_cfg());
    let mut obs = vec![0f32; e.obs_dim()];
    assert_eq!(obs.len(), 5 + 2 * 3 + 4 + 6 * 3);
    e.observe(&mut obs);
    let rows = &obs[obs.len() - 18..];
    let (age, bits) = (0.01f32, 0.470_004f32);
    // GD 0: 90 m east, covered (H tan(pi/4) is a hair under 100 m); GD 1: 50 m south,
    // covered; GD 2: 400 m east and north, not covered, no work.
    // No target yet: every row's last value is 0.
    let want = [
        [0.09, 0.0, age, bits, 1.0, 0.0],
        [0.0, -0.05, age, bits, 1.0, 0.0],
        [0.4, 0.4, 0.0, 0.0, 0.0, 0.0],
    ];
    for (i, w) in want.iter().enumerate() {
        let r = &rows[6 * i..6 * i + 6];
        assert_eq!([r[0], r[1], r[4], r[5]], [w[0], w[1], w[4], w[5]], "GD {i}");
        assert!(
            (r[2] - w[2]).abs() < 1e-7 && (r[3] - w[3]).abs() < 1e-6,
            "GD {i}: {r:?}"
        );
        // The age and bits are the base observation's values for the GD.
        assert_eq!((r[2], r[3]), (obs[5 + 2 * i], obs[6 + 2 * i]));
    }
    // The nearest-GD block is still where it was, before the rows.
    assert_eq!(&obs[11..15], &[0.0, -0.05, 1.0, 1.0]);
    // With the GD positions on too, the rows are still the last 6N values.
    let both = EnvConfig {
        observation: ObservationOptions {
            gd_positions: Some(true),
            ..set_cfg().observation
        },
        ..set_cfg()
    };
    let f = three(both);
    let mut obs2 = vec![0f32; f.obs_dim()];
    assert_eq!(obs2.len(), 5 + 4 * 3 + 4 + 6 * 3);
    f.observe(&mut obs2);
    assert_eq!(&obs2[obs2.len() - 18..], rows);
    // Off (the default), the observation is as before and the key is not written out.
    let off = EnvConfig {
        observation: ObservationOptions {
            gd_set: None,
            ..set_cfg().observation
        },
        ..set_cfg()
    };
    assert_eq!(off.obs_dim(), 15);
    let yaml = serde_yaml::to_string(&off.resolved()).expect("yaml");
    assert!(!yaml.contains("gd_set"), "{yaml}");
    let r = set_cfg().resolved();
    let yaml = serde_yaml::to_string(&r).expect("yaml");
    assert!(yaml.contains("gd_set: true"), "{yaml}");
    assert_eq!(parse(&yaml).resolved(), r);
    assert_eq!(
        parse("observation: {gd_set: false}").resolved(),
        EnvConfig::default().resolved()
    );
}

#[test]
fn permuting_the_gds_permutes_the_rows() {
    let p = [
        [590.0, 500.0],
        [500.0, 450.0],
        [900.0, 900.0],
        [120.0, 40.0],
        [530.0, 560.0],
    ];
    let cfg = EnvConfig {
        gds: 5,
        ..set_cfg()
    };
    let mut a = placed(cfg.clone(), [500.0, 500.0], &p);
    // sigma: B's GD k is A's GD sigma[k].
    let sigma = [3, 0, 4, 2, 1];
    let q: Vec<[f64; 2]> = sigma.iter().map(|&s| p[s]).collect();
    let mut b = placed(cfg, [500.0, 500.0], &q);
    a.slot = 2;
    b.slot = 2;
    // A's GDs 1 and 3 have no work; in B that is GDs 4 and 0.
    a.gds.clear_gd(1);
    a.gds.clear_gd(3);
    b.gds.clear_gd(4);
    b.gds.clear_gd(0);
    let (mut oa, mut ob) = (vec![0f32; a.obs_dim()], vec![0f32; b.obs_dim()]);
    a.observe(&mut oa);
    b.observe(&mut ob);
    let (ra, rb) = (&oa[oa.len() - 30..], &ob[ob.len() - 30..]);
    for (k, &s) in sigma.iter().enumerate() {
        assert_eq!(&rb[6 * k..6 * k + 6], &ra[6 * s..6 * s + 6], "row {k}");
    }
    // The rows differ from GD to GD (the test would be empty otherwise).
    assert_ne!(&ra[6..12], &ra[0..6]);
}

/// Arrivals at every GD over `slots` slots with nothing ever uploading (a coverage disc of
/// about 1e-4 m): the tasks buffered at each GD.
fn arrival_counts(cfg: &EnvConfig, slots: usize) -> (UavMecEnv, Vec<usize>) {
    let cfg = EnvConfig {
        slots,
        max_elevation_off_nadir_rad: 1e-6,
        ..cfg.clone()
    };
    let mut e = UavMecEnv::new(&cfg, 7, Arc::new(Fifo));
    e.reset(11);
    while !e.is_done() {
        e.step_direct(DirectControl {
            heading_rad: 0.0,
            distance_m: 0.0,
            serve: None,
        })
        .expect("step");
    }
    let counts = (0..cfg.gds).map(|i| e.buffered_tasks(i)).collect();
    (e, counts)
}

#[test]
fn hot_gds_arrive_at_hot_prob_and_the_others_at_cold_prob() {
    let cfg = parse("preset: uneven\nload: {hot: 3, hot_prob: 0.8, cold_prob: 0.2}");
    assert!(!cfg.load_mode().expect("load").moving);
    // T draws per GD (one per slot); a binomial count is within 5 standard deviations of T p
    // (5 sqrt(T p (1 - p)) = 283 tasks at T = 20,000, p = 0.2 or 0.8), seed fixed.
    let t = 20_000;
    let (e, counts) = arrival_counts(&cfg, t);
    let hot = e.hot_gds().to_vec();
    assert_eq!(hot.len(), 3);
    assert!(hot.windows(2).all(|w| w[0] < w[1]) && hot[2] < 10);
    for (i, &c) in counts.iter().enumerate() {
        let p = if hot.contains(&i) { 0.8 } else { 0.2 };
        assert_eq!(e.arrival_prob_of(i), p);
        let (mean, sd) = (t as f64 * p, (t as f64 * p * (1.0 - p)).sqrt());
        assert!(
            (c as f64 - mean).abs() <= 5.0 * sd,
            "GD {i}: {c} tasks, {mean} +- {}",
            5.0 * sd
        );
    }
    assert_eq!(e.stats().generated, counts.iter().sum::<usize>() as u64);
    // Every GD hot, or none: the cold probability nowhere, or everywhere.
    let all = parse("load: {hot: 10, hot_prob: 1.0, cold_prob: 0.0}");
    let (e, counts) = arrival_counts(&all, 50);
    assert_eq!(e.hot_gds(), &(0..10).collect::<Vec<_>>()[..]);
    assert!(counts.iter().all(|&c| c == 50));
    let none = parse("load: {hot: 0, hot_prob: 1.0, cold_prob: 0.0}");
    let (e, counts) = arrival_counts(&none, 50);
    assert!(e.hot_gds().is_empty() && counts.iter().all(|&c| c == 0));
}

#[test]
fn moving_redraws_the_hot_gds_at_every_reset() {
    let moving = parse("preset: uneven");
    assert_eq!(moving.load_mode(), Some(Uneven::PRESET));
    let mut e = UavMecEnv::new(&moving, 5, Arc::new(Fifo));
    let mut sets = Vec::new();
    for ep in 0..20 {
        e.reset(ep);
        assert_eq!(e.hot_gds().len(), 3);
        sets.push(e.hot_gds().to_vec());
    }
    sets.sort();
    sets.dedup();
    assert!(
        sets.len() > 10,
        "20 episodes drew only {} hot sets",
        sets.len()
    );
    // The same episode seed draws the same set, on any map.
    e.reset(4);
    let four = e.hot_gds().to_vec();
    e.reset(9);
    e.reset(4);
    assert_eq!(e.hot_gds(), &four[..]);
    let mut other_map = UavMecEnv::new(&moving, 6, Arc::new(Fifo));
    other_map.reset(4);
    assert_eq!(other_map.hot_gds(), &four[..]);
    // Not moving: drawn once with the map, the same in every episode.
    let fixed =
        parse("preset: uneven\nload: {hot: 3, hot_prob: 0.8, cold_prob: 0.2, moving: false}");
    let mut e = UavMecEnv::new(&fixed, 5, Arc::new(Fifo));
    let first = e.hot_gds().to_vec();
    assert_eq!(first.len(), 3);
    for ep in 0..20 {
        e.reset(ep);
        assert_eq!(e.hot_gds(), &first[..]);
    }
    let mut maps: Vec<Vec<usize>> = (0..20)
        .map(|m| UavMecEnv::new(&fixed, m, Arc::new(Fifo)).hot_gds().to_vec())
        .collect();
    maps.sort();
    maps.dedup();
    assert!(maps.len() > 10, "20 maps drew only {} hot sets", maps.len());
}

#[test]
fn the_uniform_load_is_untouched() {
    // An episode of `learnable` under a fixed action sequence.
    let act = |e: &UavMecEnv| {
        let t = e.slot() as f64;
        vec![(0.3 * t).sin(), (0.7 * t).cos(), (0.05 * t).sin()]
    };
    let learnable = parse("preset: learnable");
    let base = run(&learnable, 1, act);
    // A load whose probabilities are all `arrival_prob` draws the same arrivals (one draw per
    // GD per slot from the same stream) and the same UAV start: the same episode, bit for bit,
    // whether hot GDs exist or not, moving or not (the hot set's own stream `gd-load` leaves
    // the map's, the arrivals' and the scheduler's untouched).
    for text in [
        "preset: uneven\nload: {hot: 3, hot_prob: 0.5, cold_prob: 0.5, moving: true}",
        "preset: learnable\nload: {hot: 0, hot_prob: 0.9, cold_prob: 0.5}",
        "preset: learnable\nload: {hot: 10, hot_prob: 0.5, cold_prob: 0.1}",
    ] {
        assert_eq!(run(&parse(text), 1, act), base, "{text}");
    }
    // The real uneven preset changes the episode (and only the load departs from learnable).
    let uneven = parse("preset: uneven");
    assert_ne!(run(&uneven, 1, act).1, base.1);
    let as_learnable = EnvConfig {
        preset: Preset::Learnable,
        load: None,
        ..uneven.resolved()
    };
    assert_eq!(as_learnable, learnable.resolved());
    // The existing presets write out neither `load` nor `gd_set` (their cell hashes stand).
    for text in ["preset: paper", "preset: learnable", "preset: learnable-gd"] {
        let yaml = serde_yaml::to_string(&parse(text).resolved()).expect("yaml");
        assert!(!yaml.contains("load") && !yaml.contains("gd_set"), "{text}");
    }
    let r = uneven.resolved();
    let yaml = serde_yaml::to_string(&r).expect("yaml");
    assert!(
        yaml.contains("load:") && yaml.contains("hot_prob: 0.8"),
        "{yaml}"
    );
    assert_eq!(parse(&yaml).resolved(), r);
}

#[test]
fn the_load_is_validated() {
    let err = |text: &str| parse(text).check().expect_err(text);
    assert_eq!(
        err("load: {hot: 11, hot_prob: 0.8, cold_prob: 0.2}").0,
        "load.hot"
    );
    assert_eq!(err("preset: uneven\ngds: 2").0, "load.hot");
    assert!(parse("load: {hot: 10, hot_prob: 0.8, cold_prob: 0.2}")
        .check()
        .is_ok());
    for bad in [
        "load: {hot: 3, hot_prob: 1.5, cold_prob: 0.2}",
        "load: {hot: 3, hot_prob: 0.5, cold_prob: -0.1}",
        "load: {hot: 3, hot_prob: 0.5}",
        "load: {hot: 3, hot_prob: 0.5, cold_prob: 0.2, warm: 1}",
        "load: {hot: -1, hot_prob: 0.5, cold_prob: 0.2}",
        "preset: uneveen",
    ] {
        assert!(serde_yaml::from_str::<EnvConfig>(bad).is_err(), "{bad}");
    }
    let e = serde_yaml::from_str::<EnvConfig>("load: {hot: 3, hot_prob: 1.5, cold_prob: 0.2}")
        .expect_err("hot_prob")
        .to_string();
    assert!(e.contains("probability"), "{e}");
    // Built in code, out of range: `check` names the key.
    let c = EnvConfig {
        load: Some(Uneven {
            cold_prob: 2.0,
            ..Uneven::PRESET
        }),
        ..EnvConfig::default()
    };
    assert_eq!(c.check().expect_err("cold_prob").0, "load.cold_prob");
}

#[test]
fn the_gd_set_rows_mark_the_current_target() {
    // Under gd-score, GD 2 (400 m away, with work) gets the highest score: after the slot it is
    // the target, and its row's last value is 1, the others' 0.
    let cfg = EnvConfig {
        action: Some(ActionMode::GdScore),
        ..set_cfg()
    };
    let mut e = placed(
        cfg,
        [500.0, 500.0],
        &[[590.0, 500.0], [500.0, 450.0], [900.0, 900.0]],
    );
    e.step_action(&[0.0, 0.0, 1.0, 0.0, 1.0]).expect("step");
    let mut obs = vec![0f32; e.obs_dim()];
    e.observe(&mut obs);
    let rows = &obs[obs.len() - 18..];
    let flags: Vec<f32> = rows.chunks_exact(6).map(|r| r[5]).collect();
    assert_eq!(flags, [0.0, 0.0, 1.0]);
}
