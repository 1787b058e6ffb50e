//! The generic multi-objective environment interface the learners train on, a vectorised wrapper
//! that steps several copies at once (one network call serves the batch), and two environments:
//! the UAV-MEC simulator and Gymnasium's Pendulum-v1.

use crate::env::{EnvConfig, UavMecEnv};
use crate::rng::{derive_seed, SimRng};
use crate::scheduler::Scheduler;
use rand::Rng;
use std::sync::Arc;

/// A multi-objective environment with a box action in [-1, 1]^act_dim.
pub trait MoEnv: Send {
    /// Observation length.
    fn obs_dim(&self) -> usize;
    /// Action length.
    fn act_dim(&self) -> usize;
    /// Number of objectives (length of the reward vector).
    fn num_objectives(&self) -> usize;
    /// Starts an episode from `seed`, writing the first observation.
    fn reset(&mut self, seed: u64, obs: &mut [f32]);
    /// Applies `action`, writes the next observation and the reward vector; returns true when
    /// the episode ended.
    fn step(&mut self, action: &[f32], obs: &mut [f32], reward: &mut [f64]) -> bool;
    /// Whether the episode the last [`MoEnv::step`] ended was cut by a time limit that the
    /// observation does not show (Gymnasium's `truncated`, as for Pendulum): the state then
    /// still has a value, and learners bootstrap from the final observation instead of treating
    /// the end as terminal. False by default: the UAV-MEC observation carries the slot index,
    /// so its last slot is a true terminal of the time-aware problem.
    fn truncated(&self) -> bool {
        false
    }
    /// Which components of the action of the last [`MoEnv::step`] decided anything: writes 1
    /// or 0 per component into `mask` (`act_dim` values) and returns true, or returns false
    /// and leaves `mask` alone when every component counts (the default). A learner whose
    /// log-density should cover only what decided (PPO's `log_density: decided`) reads it; the
    /// UAV-MEC simulator answers under `action: gd-score`
    /// ([`UavMecEnv::decided`](crate::env::UavMecEnv::decided)).
    fn decided(&self, _mask: &mut [f32]) -> bool {
        false
    }
}

/// Builds fresh copies of one environment (same map or constants), for vectorising.
pub type EnvFactory = Arc<dyn Fn() -> Box<dyn MoEnv> + Send + Sync>;

/// Several copies of an environment stepped together; each resets itself when its episode ends,
/// with episode seeds drawn from the wrapper's own stream.
pub struct VecEnv {
    envs: Vec<Box<dyn MoEnv>>,
    obs: Vec<f32>,
    seed: u64,
    episodes: u64,
    /// Undiscounted return of the episode in progress, per copy and objective.
    running: Vec<f64>,
    /// Returns of the episodes finished since the last [`VecEnv::take_finished`].
    finished: Vec<Vec<f64>>,
    steps: u64,
    /// Last observation of each copy whose episode ended on the last step (before its reset).
    final_obs: Vec<f32>,
    /// Whether each copy's episode was truncated on the last step.
    truncated: Vec<bool>,
    /// Per copy, which components of its last step's action decided ([`MoEnv::decided`]; all
    /// ones where the env does not say), `len() * act_dim()`.
    decided: Vec<f32>,
}

/// What one vectorised step produced, row-major per copy.
pub struct VecStep<'a> {
    /// Next observations (after an automatic reset for copies whose episode ended).
    pub obs: &'a [f32],
    /// Reward vectors, `n * num_objectives`.
    pub rewards: &'a [f64],
    /// Whether each copy's episode ended on this step.
    pub dones: &'a [bool],
}

impl VecEnv {
    /// `n` copies from `factory`; episode seeds derive from `seed`.
    pub fn new(factory: &EnvFactory, n: usize, seed: u64) -> VecEnv {
        let envs: Vec<Box<dyn MoEnv>> = (0..n.max(1)).map(|_| factory()).collect();
        let od = envs[0].obs_dim();
        let m = envs[0].num_objectives();
        let mut v = VecEnv {
            obs: vec![0.0; od * envs.len()],
            final_obs: vec![0.0; od * envs.len()],
            truncated: vec![false; envs.len()],
            decided: vec![1.0; envs[0].act_dim() * envs.len()],
            running: vec![0.0; m * envs.len()],
            envs,
            seed,
            episodes: 0,
            finished: Vec::new(),
            steps: 0,
        };
        for i in 0..v.envs.len() {
            let s = v.next_seed();
            v.envs[i].reset(s, &mut v.obs[i * od..(i + 1) * od]);
        }
        v
    }

    fn next_seed(&mut self) -> u64 {
        self.episodes += 1;
        derive_seed(self.seed, "train-episode", self.episodes)
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// True when there are no copies (never: at least one is made).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.envs[0].obs_dim()
    }

    /// Action length.
    pub fn act_dim(&self) -> usize {
        self.envs[0].act_dim()
    }

    /// Number of objectives.
    pub fn num_objectives(&self) -> usize {
        self.envs[0].num_objectives()
    }

    /// The current observations, `len() * obs_dim()`.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Environment steps taken, over all copies.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Steps every copy with its row of `actions` (`len() * act_dim()`), writing into the given
    /// buffers; copies whose episode ended are reset, and `obs()` then shows their first
    /// observation.
    pub fn step_into(&mut self, actions: &[f32], rewards: &mut [f64], dones: &mut [bool]) {
        let od = self.obs_dim();
        let ad = self.act_dim();
        let m = self.num_objectives();
        for i in 0..self.envs.len() {
            let done = self.envs[i].step(
                &actions[i * ad..(i + 1) * ad],
                &mut self.obs[i * od..(i + 1) * od],
                &mut rewards[i * m..(i + 1) * m],
            );
            for k in 0..m {
                self.running[i * m + k] += rewards[i * m + k];
            }
            dones[i] = done;
            self.truncated[i] = done && self.envs[i].truncated();
            let mask = &mut self.decided[i * ad..(i + 1) * ad];
            if !self.envs[i].decided(mask) {
                mask.fill(1.0);
            }
            if done {
                self.final_obs[i * od..(i + 1) * od]
                    .copy_from_slice(&self.obs[i * od..(i + 1) * od]);
                self.finished
                    .push(self.running[i * m..(i + 1) * m].to_vec());
                self.running[i * m..(i + 1) * m]
                    .iter_mut()
                    .for_each(|r| *r = 0.0);
                let s = self.next_seed();
                self.envs[i].reset(s, &mut self.obs[i * od..(i + 1) * od]);
            }
        }
        self.steps += self.envs.len() as u64;
    }

    /// Per copy, whether the last [`VecEnv::step_into`] ended its episode by truncation
    /// ([`MoEnv::truncated`]).
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// The observations that ended the episodes of the last [`VecEnv::step_into`], row-major
    /// like [`VecEnv::obs`]; a row is meaningful only where that step ended the copy's episode
    /// (`obs()` already shows the next episode's first observation there).
    pub fn final_obs(&self) -> &[f32] {
        &self.final_obs
    }

    /// Per copy, which components of the last [`VecEnv::step_into`]'s action decided anything
    /// (1 or 0, [`MoEnv::decided`]; all ones for an env that does not say), row-major like the
    /// actions; read before the copy's reset, so it describes the step that ended an episode too.
    pub fn decided(&self) -> &[f32] {
        &self.decided
    }

    /// The returns of the episodes finished since the last call.
    pub fn take_finished(&mut self) -> Vec<Vec<f64>> {
        std::mem::take(&mut self.finished)
    }
}

/// The UAV-MEC simulator as a [`MoEnv`]: observation of env-model.md, action (theta, d, alpha)
/// in [-1, 1]^3 (under `action: gd-score` N scores, the speed and alpha), reward (-D_t / D_ref, -E_t / E_ref) minus penalties. [`MoEnv::step`] panics
/// with the simulator's message when the scheduler returns an order that is not a permutation
/// of its queue ([`StepError::BadOrder`](crate::env::StepError)).
pub struct UavMecMoEnv {
    /// The simulator.
    pub env: UavMecEnv,
}

impl UavMecMoEnv {
    /// A simulator on the map of `map_seed`.
    pub fn new(cfg: &EnvConfig, map_seed: u64, scheduler: Arc<dyn Scheduler>) -> Self {
        UavMecMoEnv {
            env: UavMecEnv::new(cfg, map_seed, scheduler),
        }
    }
}

impl MoEnv for UavMecMoEnv {
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }
    fn act_dim(&self) -> usize {
        self.env.config().act_dim()
    }
    fn num_objectives(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.env.reset(seed);
        self.env.observe(obs);
    }
    fn decided(&self, mask: &mut [f32]) -> bool {
        self.env.decided(mask)
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32], reward: &mut [f64]) -> bool {
        let out = if action.len() == 3 {
            let a = [action[0] as f64, action[1] as f64, action[2] as f64];
            self.env.step(a)
        } else {
            // `action: gd-score`: a score per GD, then the speed and alpha.
            let a: Vec<f64> = action.iter().map(|&x| f64::from(x)).collect();
            self.env.step_action(&a)
        };
        match out {
            Ok(out) => {
                reward[0] = out.reward[0];
                reward[1] = out.reward[1];
                self.env.observe(obs);
                out.done
            }
            // A scheduler that broke its contract (or a step after the episode's end): `step`'s
            // `bool` cannot carry the error, and ending the episode quietly would score the
            // broken scheduler as a cheap one. The harness catches the panic and fails the cell
            // with this message.
            Err(e) => panic!("{e}"),
        }
    }
}

/// Gymnasium's Pendulum-v1: max speed 8, max torque 2, dt 0.05, g 10, m 1, l 1, 200 steps; cost
/// th^2 + 0.1 thdot^2 + 0.001 u^2 with th normalised to [-pi, pi). Observation (cos th, sin th,
/// thdot); action in [-1, 1] scaled to the torque. With two objectives the reward splits into
/// (-(th^2 + 0.1 thdot^2), -0.001 u^2): swing-up against torque energy.
pub struct Pendulum {
    th: f64,
    thdot: f64,
    t: usize,
    two_objectives: bool,
}

impl Pendulum {
    /// Steps per episode.
    pub const STEPS: usize = 200;
    const MAX_SPEED: f64 = 8.0;
    const MAX_TORQUE: f64 = 2.0;
    const DT: f64 = 0.05;
    const G: f64 = 10.0;

    /// A pendulum with one objective (Gymnasium's reward) or two.
    pub fn new(two_objectives: bool) -> Self {
        Pendulum {
            th: 0.0,
            thdot: 0.0,
            t: 0,
            two_objectives,
        }
    }

    fn write_obs(&self, obs: &mut [f32]) {
        obs[0] = self.th.cos() as f32;
        obs[1] = self.th.sin() as f32;
        obs[2] = self.thdot as f32;
    }
}

fn angle_normalize(x: f64) -> f64 {
    (x + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

impl MoEnv for Pendulum {
    fn obs_dim(&self) -> usize {
        3
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn num_objectives(&self) -> usize {
        if self.two_objectives {
            2
        } else {
            1
        }
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng: SimRng = crate::rng::stream_rng(seed, "pendulum", 0);
        self.th = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        self.thdot = rng.random_range(-1.0..1.0);
        self.t = 0;
        self.write_obs(obs);
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32], reward: &mut [f64]) -> bool {
        let a = (action[0] as f64).clamp(-1.0, 1.0);
        let u = if a.is_nan() {
            0.0
        } else {
            a * Self::MAX_TORQUE
        };
        let th_cost = angle_normalize(self.th).powi(2) + 0.1 * self.thdot * self.thdot;
        let u_cost = 0.001 * u * u;
        // Gymnasium: m = l = 1, thdot += (3 g / (2 l) sin th + 3 / (m l^2) u) dt.
        let newthdot = (self.thdot + (3.0 * Self::G / 2.0 * self.th.sin() + 3.0 * u) * Self::DT)
            .clamp(-Self::MAX_SPEED, Self::MAX_SPEED);
        self.th += newthdot * Self::DT;
        self.thdot = newthdot;
        self.t += 1;
        if self.two_objectives {
            reward[0] = -th_cost;
            reward[1] = -u_cost;
        } else {
            reward[0] = -(th_cost + u_cost);
        }
        self.write_obs(obs);
        self.t >= Self::STEPS
    }
    fn truncated(&self) -> bool {
        // Gymnasium's TimeLimit: the 200-step end is not in the observation.
        self.t >= Self::STEPS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testsched::TestOrder::RepeatsFirst;

    #[test]
    #[should_panic(
        expected = "scheduler `sdk-test-order` returned an order that is not a permutation"
    )]
    fn a_bad_order_is_a_panic_not_a_quiet_end_of_episode() {
        // Two GDs always covered, a task each every slot, all uploading (a3 = 1): a queue of
        // two forms within the first slots.
        let cfg = EnvConfig {
            area_m: [50.0, 50.0],
            gds: 2,
            arrival_prob: 1.0,
            slots: 40,
            ..EnvConfig::default()
        };
        let mut env = UavMecMoEnv::new(&cfg, 1, Arc::new(RepeatsFirst));
        let mut obs = vec![0f32; env.obs_dim()];
        let mut r = [0f64; 2];
        env.reset(1, &mut obs);
        for _ in 0..40 {
            env.step(&[0.0, -1.0, 1.0], &mut obs, &mut r);
        }
    }

    #[test]
    fn the_vec_env_reads_what_decided_before_the_reset() {
        // gd-score, 2 GDs far from each other and from the start (map 1, episode seeds of the
        // wrapper), one-slot episodes: every step picks from both GDs and ends the episode, so
        // the copy resets (and forgets its pick) right after; the wrapper's mask is the step's.
        let cfg = EnvConfig {
            preset: crate::env::Preset::Learnable,
            action: Some(crate::env::ActionMode::GdScore),
            gds: 2,
            arrival_prob: 1.0,
            slots: 1,
            ..EnvConfig::default()
        };
        let factory: EnvFactory = Arc::new(move || {
            Box::new(UavMecMoEnv::new(
                &cfg,
                1,
                Arc::new(crate::testsched::TestOrder::Fifo),
            ))
        });
        let mut v = VecEnv::new(&factory, 2, 7);
        let (mut r, mut d) = ([0f64; 4], [false; 2]);
        v.step_into(&[0.5, -0.5, 1.0, 1.0, -0.5, 0.5, 1.0, 1.0], &mut r, &mut d);
        assert_eq!(d, [true, true]);
        assert_eq!(v.decided(), [1.0; 8]);
        // An env that does not say: every component counts.
        let factory: EnvFactory = Arc::new(|| Box::new(Pendulum::new(true)));
        let mut v = VecEnv::new(&factory, 2, 7);
        v.step_into(&[0.5, -0.5], &mut r, &mut d);
        assert_eq!(v.decided(), [1.0; 2]);
    }

    #[test]
    fn pendulum_step_by_hand() {
        // From th = pi/2, thdot = 0 with u = 2 (a = 1): cost (pi/2)^2 + 0.001 * 4;
        // thdot' = (15 sin(pi/2) + 6) * 0.05 = 1.05; th' = pi/2 + 1.05 * 0.05.
        let mut p = Pendulum::new(false);
        p.th = std::f64::consts::FRAC_PI_2;
        let mut obs = [0f32; 3];
        let mut r = [0f64; 1];
        let done = p.step(&[1.0], &mut obs, &mut r);
        assert!(!done);
        assert!((r[0] + (std::f64::consts::FRAC_PI_2.powi(2) + 0.004)).abs() < 1e-12);
        assert!((p.thdot - 1.05).abs() < 1e-12);
        assert!((p.th - (std::f64::consts::FRAC_PI_2 + 0.0525)).abs() < 1e-12);
        assert!((obs[2] - 1.05).abs() < 1e-6);
    }

    #[test]
    fn pendulum_two_objectives_split_the_cost() {
        let mut one = Pendulum::new(false);
        let mut two = Pendulum::new(true);
        let mut obs = [0f32; 3];
        one.reset(5, &mut obs);
        two.reset(5, &mut obs);
        let (mut r1, mut r2) = ([0f64; 1], [0f64; 2]);
        for k in 0..Pendulum::STEPS {
            let a = [((k as f32) * 0.1).sin()];
            let d1 = one.step(&a, &mut obs, &mut r1);
            let d2 = two.step(&a, &mut obs, &mut r2);
            assert!((r1[0] - (r2[0] + r2[1])).abs() < 1e-12);
            assert_eq!(d1, d2);
            assert_eq!(d1, k + 1 == Pendulum::STEPS);
        }
    }

    #[test]
    fn vec_env_resets_and_records_returns() {
        let factory: EnvFactory = Arc::new(|| Box::new(Pendulum::new(false)) as Box<dyn MoEnv>);
        let mut v = VecEnv::new(&factory, 3, 9);
        let mut rewards = vec![0.0; 3];
        let mut dones = vec![false; 3];
        let zero = vec![0f32; 3];
        for _ in 0..Pendulum::STEPS {
            v.step_into(&zero, &mut rewards, &mut dones);
        }
        assert!(dones.iter().all(|&d| d));
        // Pendulum's end is a time limit; the final observation is kept, the new episode shown.
        assert!(v.truncated().iter().all(|&t| t));
        // Copy 0 ran episode 1: the same pendulum stepped alone ends where final_obs says.
        let mut lone = Pendulum::new(false);
        let mut obs = [0f32; 3];
        let mut r = [0f64; 1];
        lone.reset(derive_seed(9, "train-episode", 1), &mut obs);
        for _ in 0..Pendulum::STEPS {
            lone.step(&[0.0], &mut obs, &mut r);
        }
        assert_eq!(&v.final_obs()[..3], &obs[..]);
        assert_ne!(&v.final_obs()[..3], &v.obs()[..3]);
        let fin = v.take_finished();
        assert_eq!(fin.len(), 3);
        assert!(fin.iter().all(|r| r[0] < 0.0));
        assert_eq!(v.steps(), 600);
        // Different episode seeds: different returns.
        assert_ne!(fin[0], fin[1]);
    }
}
