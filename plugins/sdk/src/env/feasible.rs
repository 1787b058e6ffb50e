//! The feasible box of a UAV-MEC cell: the largest f1 and f2 any policy can reach on the cell's
//! evaluation episodes. It is a hypervolume reference point fixed by the problem (the map, the
//! arrivals, the constants), not by the methods that happen to run beside each other.

use super::physics::Physics;
use super::{DirectControl, EnvConfig, EnvKind, UavMecEnv};
use crate::scheduler::Scheduler;
use std::sync::Arc;

/// The most energy one episode of `cfg` can cost (J): the bound of every slot's energy,
/// `(max(P(0), P(v_max)) + kappa f_U^3 + N P_RX) tau`, over the `T` slots. `None` for an
/// environment that can spend more: `drain: true` (the CPU runs on after the horizon) or not
/// UAV-MEC.
///
/// Each term bounds the simulator's slot energy (env-model.md step 7):
/// - flight `P(v) tau` with `v` in `[0, v_max]` (a move is clipped to `v_max tau`; a clipped
///   or refused move is slower). `P` is quasi-convex on `[0, inf)`, so its maximum over
///   `[0, v_max]` is at an end: `P'(v) / v = 6 P1 / v_tip^2 + 3 c v + (P2 / v0^2) g'(u) / u`
///   with `u = v / v0`, `c` the parasite factor and `g(u) = (sqrt(1 + u^4 / 4) - u^2 / 2)^(1/2)`
///   the induced term, and `g'(u) / u = -sqrt(w) / (2 sqrt(1 + u^4 / 4))` with `w = g^2`
///   decreasing in `u`, so `P'(v) / v` never decreases: `P'` changes sign at most once, from
///   negative to positive;
/// - computing `kappa f_U^3 busy` with the CPU busy at most `tau` of the slot (one task at a
///   time);
/// - receiving `P_RX` times the summed upload time of the GDs, at most `N tau` (each of the
///   `N` GDs uploads at most the whole slot).
pub fn max_episode_energy_j(cfg: &EnvConfig) -> Option<f64> {
    if cfg.kind != EnvKind::UavMec || cfg.drain {
        return None;
    }
    let c = cfg.resolved();
    let phys = Physics::new(&c);
    let flight_w = phys
        .propulsion_power_w(0.0)
        .max(phys.propulsion_power_w(c.max_speed_mps));
    let compute_w = c.kappa * c.cpu_hz.powi(3);
    let receive_w = c.gds as f64 * c.rx_power_w;
    Some((flight_w + compute_w + receive_w) * c.slot_s * c.slots as f64)
}

impl UavMecEnv {
    /// f1 of serving nothing in episode `episode_seed` (task-s): the UAV hovers and no GD
    /// uploads, so every task waits until the horizon and counts `T tau - ` its arrival time.
    /// The arrivals come from the episode seed alone, so this is the most delay any policy can
    /// have in that episode. Leaves the simulator at the end of that episode.
    pub fn idle_f1_task_s(&mut self, episode_seed: u64) -> f64 {
        self.reset(episode_seed);
        let idle = DirectControl {
            heading_rad: 0.0,
            distance_m: 0.0,
            serve: None,
        };
        while !self.is_done() {
            // Hovering and serving nothing runs no scheduler and cannot fail.
            if self.step_direct(idle).is_err() {
                break;
            }
        }
        self.stats().f1_task_s
    }
}

/// The feasible box `[f1_box, f2_box]` of a cell: f1 of serving nothing
/// ([`UavMecEnv::idle_f1_task_s`]) averaged over the evaluation episodes `episode_seeds` on the
/// GD map of `map_seed` (the episodes every method of the seed is evaluated on, averaged as f1
/// is), and [`max_episode_energy_j`]. Every policy's (f1, f2) on those episodes lies in
/// `[0, f1_box] x [0, f2_box]`. `None` where [`max_episode_energy_j`] is `None` (`drain: true`,
/// where the delay after the horizon is unbounded too, or not UAV-MEC) or without episodes.
/// `scheduler` is the cell's (an idle UAV never calls it).
pub fn feasible_box(
    cfg: &EnvConfig,
    map_seed: u64,
    episode_seeds: &[u64],
    scheduler: Arc<dyn Scheduler>,
) -> Option<[f64; 2]> {
    let f2 = max_episode_energy_j(cfg)?;
    if episode_seeds.is_empty() {
        return None;
    }
    let mut env = UavMecEnv::new(cfg, map_seed, scheduler);
    let total: f64 = episode_seeds.iter().map(|&s| env.idle_f1_task_s(s)).sum();
    Some([total / episode_seeds.len() as f64, f2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream_rng;
    use crate::testsched::TestOrder::AsQueued;
    use rand::Rng;

    fn small(gds: usize, slots: usize, slot_s: f64, p: f64) -> EnvConfig {
        EnvConfig {
            gds,
            slots,
            slot_s,
            arrival_prob: p,
            ..EnvConfig::default()
        }
    }

    #[test]
    fn idle_delay_hand_worked() {
        // p = 1: each of the 2 GDs gets a task at t = 0, 2, 4 (tau = 2 s, T = 3); each waits to
        // the horizon T tau = 6 s: 6 + 4 + 2 = 12 task-s per GD, 24 in all.
        let cfg = small(2, 3, 2.0, 1.0);
        let b = feasible_box(&cfg, 1, &[7, 8], Arc::new(AsQueued)).expect("box");
        assert_eq!(b[0], 24.0);
        // No arrivals: no delay.
        let none = feasible_box(&small(2, 3, 2.0, 0.0), 1, &[7], Arc::new(AsQueued));
        assert_eq!(none.expect("box")[0], 0.0);
        assert_eq!(feasible_box(&cfg, 1, &[], Arc::new(AsQueued)), None);
    }

    #[test]
    fn energy_bound_from_the_paper_constants() {
        // 2 GDs, 5 slots of 1 s, v_max 30 m/s, the paper's rotor (env-model.md step 7).
        let cfg = small(2, 5, 1.0, 0.5);
        let (p1, p2, v_tip, v0, v): (f64, f64, f64, f64, f64) =
            (79.8563, 88.6279, 120.0, 4.03, 30.0);
        let parasite = 0.5 * 0.6 * 1.225 * 0.05 * 0.503;
        let induced =
            p2 * ((1.0 + v.powi(4) / (4.0 * v0.powi(4))).sqrt() - v * v / (2.0 * v0 * v0)).sqrt();
        let p_vmax = p1 * (1.0 + 3.0 * v * v / (v_tip * v_tip)) + induced + parasite * v.powi(3);
        // P(30) = 356.28 W (sim.rs's hand-worked slot) is above P(0) = P1 + P2 = 168.48 W.
        assert!((p_vmax - 356.28).abs() < 0.01, "{p_vmax}");
        let compute_w = 1e-28 * 3e9_f64.powi(3); // 2.7 W
        let receive_w = 2.0 * 0.1;
        let expect = (p_vmax + compute_w + receive_w) * 5.0;
        let got = max_episode_energy_j(&cfg).expect("bound");
        assert!((got - expect).abs() < 1e-9 * expect, "{got} vs {expect}");
        // A slow UAV: P(v_max) < P(0), the hover power bounds the flight.
        let slow = EnvConfig {
            max_speed_mps: 5.0,
            ..cfg.clone()
        };
        let hover = (p1 + p2 + compute_w + receive_w) * 5.0;
        let got = max_episode_energy_j(&slow).expect("bound");
        assert!((got - hover).abs() < 1e-9 * hover, "{got} vs {hover}");
        // drain: the CPU runs past the horizon, no bound.
        let drain = EnvConfig { drain: true, ..cfg };
        assert_eq!(max_episode_energy_j(&drain), None);
    }

    #[test]
    fn propulsion_power_peaks_at_an_end_of_the_speed_range() {
        // The quasi-convexity argument of max_episode_energy_j, checked on a fine grid for the
        // paper's rotor and for rotors dominated by each term.
        for (blade, induced) in [
            (79.8563, 88.6279),
            (0.0, 88.6279),
            (79.8563, 0.0),
            (5.0, 300.0),
        ] {
            let cfg = EnvConfig {
                blade_power_w: blade,
                induced_power_w: induced,
                ..EnvConfig::default()
            };
            let phys = Physics::new(&cfg);
            let ends = phys
                .propulsion_power_w(0.0)
                .max(phys.propulsion_power_w(30.0));
            for k in 0..=30_000 {
                let v = k as f64 * 1e-3;
                assert!(phys.propulsion_power_w(v) <= ends * (1.0 + 1e-12), "{v}");
            }
        }
    }

    #[test]
    fn no_policy_leaves_the_box() {
        // Random actions (every GD may upload at once) on the paper's constants, short
        // episodes on a small area (the GDs mostly in reach): f1 and f2 stay inside the box of
        // the same episodes.
        let cfg = EnvConfig {
            area_m: [200.0, 200.0],
            ..small(6, 60, 1.0, 0.5)
        };
        let seeds = [3, 4, 5];
        let f2_box = max_episode_energy_j(&cfg).expect("bound");
        let mut env = UavMecEnv::new(&cfg, 2, Arc::new(AsQueued));
        let mut rng = stream_rng(9, "test-actions", 0);
        for &s in &seeds {
            let f1_box = feasible_box(&cfg, 2, &[s], Arc::new(AsQueued)).expect("box")[0];
            env.reset(s);
            while !env.is_done() {
                let a = [
                    rng.random::<f64>() * 2.0 - 1.0,
                    1.0,
                    rng.random::<f64>() * 2.0 - 1.0,
                ];
                env.step(a).expect("step");
            }
            let st = env.stats();
            assert!(st.completed > 0, "the test should serve some tasks");
            assert!(st.f1_task_s < f1_box, "{} vs {f1_box}", st.f1_task_s);
            assert!(st.f2_j <= f2_box, "{} vs {f2_box}", st.f2_j);
        }
    }
}
