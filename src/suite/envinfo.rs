//! `bench env`: the resolved environment and the figures derived from it.

use mecbench_sdk::env::physics::Physics;
use mecbench_sdk::env::{ActionMode, GdPick, GdRank, MinSpeed};
use mecbench_sdk::EnvConfig;
use std::fmt::Write;

/// The resolved environment as YAML, then its derived figures.
pub fn describe(env: &EnvConfig) -> String {
    let env = env.resolved();
    let p = Physics::new(&env);
    let mut out = String::from("# resolved environment\n");
    out.push_str(&serde_yaml::to_string(&env).unwrap_or_default());
    let v_max = env.max_speed_mps;
    let _ = writeln!(out, "\n# derived figures");
    let _ = writeln!(
        out,
        "coverage radius d^h_max = H tan(theta_max): {:.2} m",
        p.coverage_radius_m
    );
    let _ = writeln!(
        out,
        "distance per slot at v_max, v_max tau: {:.2} m",
        v_max * env.slot_s
    );
    let _ = writeln!(out, "hover power P(0): {:.2} W", p.propulsion_power_w(0.0));
    let _ = writeln!(out, "propulsion power P(v):");
    for v in [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0] {
        let _ = writeln!(
            out,
            "  v = {v:>4.0} m/s: {:>8.2} W",
            p.propulsion_power_w(v)
        );
    }
    let v_me = p.max_endurance_speed(v_max);
    let v_mr = p.max_range_speed(v_max);
    let _ = writeln!(
        out,
        "max-endurance speed (min P(v)): {v_me:.2} m/s, P = {:.2} W",
        p.propulsion_power_w(v_me)
    );
    let _ = writeln!(
        out,
        "max-range speed (min P(v)/v): {v_mr:.2} m/s, {:.2} J/m",
        p.propulsion_power_w(v_mr) / v_mr
    );
    let v_min = match env.min_speed_mode() {
        MinSpeed::Endurance => v_me,
        MinSpeed::Zero => 0.0,
    };
    if env.action_mode() == ActionMode::GdScore {
        let _ = writeln!(
            out,
            "action gd-score: {} values; a_1..a_{} score the GDs, the target the highest-scored \
             GD with work outside the coverage disc (NaN lowest, ties by index), {}; a_{} = -1 \
             to 1 flies {v_min:.2} to {v_max:.2} m/s, a_{} is alpha",
            env.act_dim(),
            env.gds,
            match env.gd_pick_mode() {
                GdPick::OnArrival => "picked when the last one is reached",
                GdPick::EverySlot => "picked in every slot",
            },
            env.gds + 1,
            env.gds + 2
        );
    }
    if env.observes_gd_set() {
        let _ = writeln!(
            out,
            "observation gd_set: the last {} values are one row of {} per GD, in GD order \
             (dx / x_max, dy / y_max, head age, bits feature, covered, current target)",
            mecbench_sdk::env::GD_SET_ROW * env.gds,
            mecbench_sdk::env::GD_SET_ROW
        );
    }
    if let Some(l) = env.load_mode() {
        let _ = writeln!(
            out,
            "load: {} of {} GDs hot at {} tasks/slot, the others at {}; the hot GDs drawn {}",
            l.hot,
            env.gds,
            l.hot_prob,
            l.cold_prob,
            if l.moving {
                "anew every episode"
            } else {
                "once with the map"
            }
        );
    }
    if env.action_mode() == ActionMode::GdSpeed {
        let _ = writeln!(
            out,
            "action gd-speed: a2 = -1 to 1 flies {v_min:.2} to {v_max:.2} m/s; a1 picks among the \
             GDs with work outside the coverage disc, {}, {}",
            match env.gd_rank_mode() {
                GdRank::Oldest => "oldest head task first",
                GdRank::Nearest => "nearest first",
                GdRank::Tour => "in the closed tour's order after the last target",
            },
            match env.gd_pick_mode() {
                GdPick::OnArrival => "when the last one is reached",
                GdPick::EverySlot => "in every slot",
            }
        );
    }
    let _ = writeln!(
        out,
        "one GD straight below (d^h = 0): LoS {:.4}, path loss {:.2} dB, SNR {:.2} dB, rate {:.2} Mbit/s",
        p.los_probability(0.0),
        p.path_loss_db(0.0),
        10.0 * p.snr_alone(0.0).log10(),
        p.rate_alone_bps(0.0) / 1e6
    );
    let _ = writeln!(
        out,
        "one GD at the coverage edge (d^h = {:.0} m): rate {:.2} Mbit/s",
        p.coverage_radius_m,
        p.rate_alone_bps(p.coverage_radius_m) / 1e6
    );
    let mean_bits = 0.5 * (env.task_bits.min + env.task_bits.max);
    let mean_mu = 0.5 * (env.cycles_per_bit.min + env.cycles_per_bit.max);
    // Tasks per slot over all GDs: N p, or under `load` hot p_hot + (N - hot) p_cold.
    let per_slot = match env.load_mode() {
        None => env.arrival_prob * env.gds as f64,
        Some(l) => {
            let hot = l.hot.min(env.gds);
            hot as f64 * l.hot_prob + (env.gds - hot) as f64 * l.cold_prob
        }
    };
    let _ = writeln!(
        out,
        "offered load: {:.2} tasks/slot, mean compute {:.3} s/task, CPU utilisation if all served {:.2}",
        per_slot,
        mean_bits * mean_mu / env.cpu_hz,
        per_slot * mean_bits * mean_mu / env.cpu_hz / env.slot_s
    );
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn paper_figures_appear() {
        let s = super::describe(&mecbench_sdk::EnvConfig::default());
        for needle in [
            "coverage radius d^h_max = H tan(theta_max): 100.00 m",
            "hover power P(0): 168.48 W",
            "v =   30 m/s:   356.28 W",
            "max-endurance speed (min P(v)): 10.21 m/s, P = 126.00 W",
            "max-range speed (min P(v)/v): 18.3",
            "rate 137.65 Mbit/s",
        ] {
            assert!(s.contains(needle), "missing `{needle}` in\n{s}");
        }
        assert!(!s.contains("gd-speed"));
    }

    #[test]
    fn learnable_gd_resolves_as_documented() {
        let env: mecbench_sdk::EnvConfig =
            serde_yaml::from_str("preset: learnable-gd").expect("parses");
        let s = super::describe(&env);
        for needle in [
            "preset: learnable-gd\n",
            "action: gd-speed\n",
            "gd_rank: oldest\n",
            "gd_pick: on-arrival\n",
            "boundary: clip\n",
            "min_speed: endurance\n",
            "action gd-speed: a2 = -1 to 1 flies 10.21 to 30.00 m/s",
        ] {
            assert!(s.contains(needle), "missing `{needle}` in\n{s}");
        }
    }

    #[test]
    fn uneven_gd_score_and_gd_set_are_printed() {
        let env: mecbench_sdk::EnvConfig =
            serde_yaml::from_str("preset: uneven\naction: gd-score\nobservation: {gd_set: true}")
                .expect("parses");
        let s = super::describe(&env);
        for needle in [
            "preset: uneven\n",
            "action: gd-score\n",
            "gd_pick: on-arrival\n",
            "  gd_set: true\n",
            "load:\n  hot: 3\n  hot_prob: 0.8\n  cold_prob: 0.2\n  moving: true\n",
            "action gd-score: 12 values",
            "observation gd_set: the last 60 values are one row of 6 per GD",
            "load: 3 of 10 GDs hot at 0.8 tasks/slot, the others at 0.2",
            "offered load: 3.80 tasks/slot",
        ] {
            assert!(s.contains(needle), "missing `{needle}` in\n{s}");
        }
        assert!(!s.contains("gd_rank"));
    }
}
