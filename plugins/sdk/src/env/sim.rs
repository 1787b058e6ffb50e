//! The slot-by-slot simulator of env-model.md section 2.

use super::buffers::{BufferedTask, GdBuffers};
use super::gd_action;
use super::physics::Physics;
use super::{
    ActionMode, AlphaMode, BitsFeature, BoundaryMode, EnvConfig, GdRank, MinSpeed, Uneven,
};
use crate::geometry::{self, pos, Position};
use crate::rng::{stream_rng, SimRng};
use crate::scheduler::{is_permutation, QueuedTask, Scheduler};
use crate::trajectory::MapContext;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use thiserror::Error;

/// The direct control of one slot: a move and at most one GD to serve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectControl {
    /// Heading (rad).
    pub heading_rad: f64,
    /// Distance (m), clipped by the simulator to [0, v_max tau].
    pub distance_m: f64,
    /// The GD that uploads this slot, if any; ignored unless it is eligible.
    pub serve: Option<usize>,
}

/// Why a step could not be taken.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StepError {
    /// The scheduler's order is not a permutation of the queue.
    #[error("scheduler `{0}` returned an order that is not a permutation of its queue")]
    BadOrder(String),
    /// `step` after the last slot.
    #[error("the episode is over: reset the environment first")]
    EpisodeOver,
    /// An action whose length is not the configuration's [`EnvConfig::act_dim`].
    #[error("the action has {got} values, the environment takes {expected} (`act_dim`)")]
    ActionLength {
        /// The length the environment takes.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

/// What one slot cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlotOutcome {
    /// The reward vector (-D_t / D_ref, -E_t / E_ref), minus the penalty W on each component.
    pub reward: [f64; 2],
    /// D_t: task-seconds accrued in the slot.
    pub delay_task_s: f64,
    /// E_t: UAV energy of the slot (J).
    pub energy_j: f64,
    /// True when the move would have left the area (the UAV hovered instead, or with
    /// `boundary: clip` stopped at the border).
    pub penalised: bool,
    /// True after the last slot.
    pub done: bool,
}

/// The objectives and breakdowns of one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    /// f1: total task delay (task-s); unfinished tasks count up to the horizon.
    pub f1_task_s: f64,
    /// f2: total UAV energy (J).
    pub f2_j: f64,
    /// Propulsion energy (J).
    pub flight_j: f64,
    /// Computing energy (J).
    pub compute_j: f64,
    /// Receiving energy (J).
    pub receive_j: f64,
    /// Tasks generated.
    pub generated: u64,
    /// Tasks uploaded to the UAV.
    pub uploaded: u64,
    /// Tasks completed.
    pub completed: u64,
    /// Tasks not completed at the end (at their GD, in the UAV queue or in service).
    pub unfinished: u64,
    /// Slots whose move would have left the area.
    pub penalised_slots: u64,
    /// Sum over completed tasks of completion minus generation time (s).
    pub completed_delay_sum_s: f64,
    /// Sum over uploaded tasks of their transmit time D^G2A (s).
    pub g2a_sum_s: f64,
    /// Sum of the episode's reward vectors.
    pub reward_sum: [f64; 2],
}

impl EpisodeStats {
    /// Mean delay of the completed tasks (s); 0 when none completed.
    pub fn mean_task_delay_s(&self) -> f64 {
        if self.completed == 0 {
            0.0
        } else {
            self.completed_delay_sum_s / self.completed as f64
        }
    }
}

/// A task that has started on the CPU and had not completed at the current slot's start.
#[derive(Clone, Copy, Debug)]
struct Running {
    start_s: f64,
    end_s: f64,
    generated_s: f64,
}

/// Draws the hot GDs of `load` from the stream `gd-load` of `seed` (a partial Fisher-Yates
/// shuffle of 0..n: `hot` draws, the k-th uniform over the n - k places left) into `hot` (sorted)
/// and sets every GD's arrival probability in `prob`.
fn draw_load(prob: &mut Vec<f64>, hot: &mut Vec<usize>, n: usize, load: &Uneven, seed: u64) {
    let mut rng = stream_rng(seed, "gd-load", 0);
    let mut idx: Vec<usize> = (0..n).collect();
    let k = load.hot.min(n);
    for j in 0..k {
        let r = rng.random_range(j..n);
        idx.swap(j, r);
    }
    hot.clear();
    hot.extend_from_slice(&idx[..k]);
    hot.sort_unstable();
    prob.clear();
    prob.resize(n, load.cold_prob);
    for &i in hot.iter() {
        prob[i] = load.hot_prob;
    }
}

/// The UAV-MEC simulator: one UAV with an edge server over N GDs (env-model.md).
///
/// The GD map is fixed by the map seed given to [`UavMecEnv::new`]; [`UavMecEnv::reset`] starts
/// an episode (UAV start, arrivals, the scheduler's draws) from an episode seed.
///
/// A clone is a second simulator on the same map, in the same state, that shares the first's
/// configuration, physics constants and GD positions (read-only, behind `Arc`s): copies of one
/// cell (a vector environment) then hold only their episode state, and the constants every
/// slot reads stay in one place in the cache.
#[derive(Clone)]
pub struct UavMecEnv {
    cfg: Arc<EnvConfig>,
    phys: Arc<Physics>,
    scheduler: Arc<dyn Scheduler>,
    gd_pos: Arc<[Position]>,
    slot: usize,
    uav: Position,
    start: Position,
    gds: GdBuffers,
    queue: Vec<QueuedTask>,
    cpu_free_s: f64,
    running: Option<Running>,
    outstanding: u64,
    seq: u64,
    stats: EpisodeStats,
    arrivals_rng: SimRng,
    sched_rng: SimRng,
    record_path: bool,
    path: Vec<Position>,
    /// The shortest move of an action (m): v_e tau under `min_speed: endurance`, else 0.
    min_move_m: f64,
    /// The heading of the last action's move (rad), kept by a zero move under the floor.
    last_heading: f64,
    /// The GD `action: gd-speed` flies to (module `gd_action`).
    gd_target: Option<usize>,
    /// Under `action: gd-score`, the candidates whose scores the last slot's pick compared
    /// (empty when it kept its target, or had fewer than two candidates to choose from).
    picked_from: Vec<usize>,
    /// `tour_pos[i]`: GD i's place in the episode's closed tour, for `gd_rank: tour` (built at
    /// each reset from the UAV's start; empty under the other ranks).
    tour_pos: Vec<usize>,
    /// `gd_prob[i]`: GD i's arrival probability under `load` (empty under the uniform load,
    /// which reads `arrival_prob`).
    gd_prob: Vec<f64>,
    /// The hot GDs of `load`, in index order (empty under the uniform load).
    hot: Vec<usize>,
    // scratch, reused every slot
    order: Vec<usize>,
    started: Vec<bool>,
    eligible: Vec<(f64, f64, usize)>,
    active: Vec<(usize, f64)>,
    deduct_s: f64,
}

impl UavMecEnv {
    /// A simulator for `cfg` whose GD positions are drawn (uniform over the area) from
    /// `map_seed`, with `scheduler` ordering the UAV's queue. Call [`reset`](Self::reset) next.
    pub fn new(cfg: &EnvConfig, map_seed: u64, scheduler: Arc<dyn Scheduler>) -> UavMecEnv {
        let cfg = cfg.resolved();
        let mut map_rng = stream_rng(map_seed, "gd-map", 0);
        let gd_pos: Vec<Position> = (0..cfg.gds)
            .map(|_| {
                pos(
                    map_rng.random::<f64>() * cfg.area_m[0],
                    map_rng.random::<f64>() * cfg.area_m[1],
                )
            })
            .collect();
        let n = cfg.gds;
        let phys = Physics::new(&cfg);
        let min_move_m = match cfg.min_speed_mode() {
            MinSpeed::Zero => 0.0,
            MinSpeed::Endurance => phys.max_endurance_speed(cfg.max_speed_mps) * cfg.slot_s,
        };
        let (mut gd_prob, mut hot) = (Vec::new(), Vec::new());
        if let Some(l) = cfg.load_mode().filter(|l| !l.moving) {
            draw_load(&mut gd_prob, &mut hot, n, &l, map_seed);
        }
        UavMecEnv {
            gd_prob,
            hot,
            phys: Arc::new(phys),
            min_move_m,
            last_heading: 0.0,
            gd_target: None,
            picked_from: Vec::with_capacity(n),
            tour_pos: Vec::new(),
            scheduler,
            gd_pos: gd_pos.into(),
            slot: 0,
            uav: Position::origin(),
            start: Position::origin(),
            gds: GdBuffers::new(n),
            queue: Vec::with_capacity(64),
            cpu_free_s: 0.0,
            running: None,
            outstanding: 0,
            seq: 0,
            stats: EpisodeStats::default(),
            arrivals_rng: stream_rng(0, "arrivals", 0),
            sched_rng: stream_rng(0, "scheduler", 0),
            record_path: false,
            path: Vec::new(),
            order: Vec::with_capacity(64),
            started: Vec::with_capacity(64),
            eligible: Vec::with_capacity(n),
            active: Vec::with_capacity(n),
            deduct_s: 0.0,
            cfg: Arc::new(cfg),
        }
    }

    /// Asks the CPU to bring what this simulator's next slot reads and writes into its caches
    /// (a hint, with no effect on any number): a caller that steps many copies in turn calls it
    /// on the next copy before stepping the current one, so that the next copy's state (which
    /// the other copies' slots have pushed out of the nearest caches) arrives meanwhile.
    pub fn prefetch(&self) {
        super::prefetch(self as *const UavMecEnv, 1);
        self.gds.prefetch();
        super::prefetch(self.queue.as_ptr(), self.queue.len().clamp(1, 4));
        super::prefetch(self.order.as_ptr(), 1);
        super::prefetch(self.started.as_ptr(), 1);
        super::prefetch(self.eligible.as_ptr(), self.eligible.capacity().min(8));
        super::prefetch(self.active.as_ptr(), 1);
    }

    /// Records the UAV's position at every slot (for trajectory plots) when `on`.
    pub fn set_record_path(&mut self, on: bool) {
        self.record_path = on;
    }

    /// Starts an episode: the UAV's start position (uniform over the area), the task arrivals
    /// and the scheduler's draws all come from `episode_seed`. The first slot's arrivals are
    /// drawn here, so the first observation shows them.
    pub fn reset(&mut self, episode_seed: u64) {
        self.arrivals_rng = stream_rng(episode_seed, "arrivals", 0);
        self.sched_rng = stream_rng(episode_seed, "scheduler", 0);
        self.uav = pos(
            self.arrivals_rng.random::<f64>() * self.cfg.area_m[0],
            self.arrivals_rng.random::<f64>() * self.cfg.area_m[1],
        );
        self.start = self.uav;
        self.last_heading = 0.0;
        self.gd_target = None;
        self.picked_from.clear();
        if self.cfg.action_mode() == ActionMode::GdSpeed && self.cfg.gd_rank_mode() == GdRank::Tour
        {
            let order = geometry::closed_tour(&self.gd_pos, self.start);
            self.tour_pos.resize(order.len(), 0);
            for (k, &i) in order.iter().enumerate() {
                self.tour_pos[i] = k;
            }
        }
        if let Some(l) = self.cfg.load_mode().filter(|l| l.moving) {
            draw_load(
                &mut self.gd_prob,
                &mut self.hot,
                self.gd_pos.len(),
                &l,
                episode_seed,
            );
        }
        self.slot = 0;
        self.gds.clear();
        self.queue.clear();
        self.cpu_free_s = 0.0;
        self.running = None;
        self.outstanding = 0;
        self.seq = 0;
        self.stats = EpisodeStats::default();
        self.path.clear();
        if self.record_path {
            self.path.push(self.uav);
        }
        self.arrivals();
    }

    /// The resolved configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The channel and power model.
    pub fn physics(&self) -> &Physics {
        &self.phys
    }

    /// GD positions (m).
    pub fn gd_positions(&self) -> &[Position] {
        &self.gd_pos
    }

    /// The UAV's current position (m).
    pub fn uav_position(&self) -> Position {
        self.uav
    }

    /// The current slot index t (the next slot to run).
    pub fn slot(&self) -> usize {
        self.slot
    }

    /// True once all T slots have run.
    pub fn is_done(&self) -> bool {
        self.slot >= self.cfg.slots
    }

    /// The episode's statistics so far.
    pub fn stats(&self) -> &EpisodeStats {
        &self.stats
    }

    /// The UAV's positions at the start of every slot and after the last (when recording).
    pub fn path(&self) -> &[Position] {
        &self.path
    }

    /// GD `i`'s probability of generating a task in a slot: `arrival_prob`, or under `load`
    /// its hot or cold probability (of the episode in progress with `moving: true`).
    pub fn arrival_prob_of(&self, i: usize) -> f64 {
        self.gd_prob
            .get(i)
            .copied()
            .unwrap_or(self.cfg.arrival_prob)
    }

    /// The hot GDs of `load`, in index order: drawn with the map, or with `moving: true` at
    /// each [`reset`](Self::reset) (empty before the first one, and under the uniform load).
    pub fn hot_gds(&self) -> &[usize] {
        &self.hot
    }

    /// Number of tasks waiting in GD `i`'s buffer.
    pub fn buffered_tasks(&self, i: usize) -> usize {
        self.gds.len(i)
    }

    /// Number of tasks in the UAV queue, not yet started.
    pub fn queued_tasks(&self) -> usize {
        self.queue.len()
    }

    /// Horizontal distance from the UAV to GD `i` (m).
    pub fn horizontal_distance(&self, i: usize) -> f64 {
        geometry::distance(&self.uav, &self.gd_pos[i])
    }

    /// True when GD `i` has a task waiting and lies inside the coverage disc.
    pub fn is_eligible(&self, i: usize) -> bool {
        !self.gds.is_empty(i) && self.horizontal_distance(i) <= self.phys.coverage_radius_m
    }

    /// The nearest eligible GD, if any (ties by index).
    pub fn nearest_eligible(&self) -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        for i in 0..self.gd_pos.len() {
            if self.gds.is_empty(i) {
                continue;
            }
            let d = self.horizontal_distance(i);
            if d <= self.phys.coverage_radius_m && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
        best.map(|(_, i)| i)
    }

    /// What a trajectory sees at the start of this episode.
    pub fn map_context(&self) -> MapContext<'_> {
        MapContext {
            area_m: self.cfg.area_m,
            gd_positions: &self.gd_pos,
            start_m: self.start,
            max_step_m: self.cfg.max_speed_mps * self.cfg.slot_s,
            slot_s: self.cfg.slot_s,
            coverage_radius_m: self.phys.coverage_radius_m,
        }
    }

    /// Observation size ([`EnvConfig::obs_dim`]).
    pub fn obs_dim(&self) -> usize {
        self.cfg.obs_dim()
    }

    /// Writes the observation of env-model.md ("Observation") into `out` (length `obs_dim`).
    pub fn observe(&self, out: &mut [f32]) {
        let c = &self.cfg;
        let t0 = self.slot as f64 * c.slot_s;
        let horizon = c.slots as f64 * c.slot_s;
        let in_service = usize::from(self.running.is_some_and(|r| r.end_s > t0));
        out[0] = (self.uav[0] / c.area_m[0]) as f32;
        out[1] = (self.uav[1] / c.area_m[1]) as f32;
        out[2] = (self.slot as f64 / c.slots as f64) as f32;
        out[3] = ((self.queue.len() + in_service) as f64 / 50.0).min(1.0) as f32;
        out[4] = ((self.cpu_free_s - t0).max(0.0) / c.slot_s).min(1.0) as f32;
        let n = self.gd_pos.len();
        let (bits_scale, bits_log) = (c.bits_scale_bits(), c.bits_feature() == BitsFeature::Log);
        for (o, g) in out[5..5 + 2 * n].chunks_exact_mut(2).zip(self.gds.heads()) {
            let age = g.head_generated_s().map_or(0.0, |h| (t0 - h) / horizon);
            o[0] = age as f32;
            o[1] = if bits_log {
                (g.bits / bits_scale).ln_1p()
            } else {
                (g.bits / bits_scale).min(1.0)
            } as f32;
        }
        let mut next = 5 + 2 * n;
        if c.observes_gd_positions() {
            for (i, p) in self.gd_pos.iter().enumerate() {
                out[next + 2 * i] = ((p[0] - self.uav[0]) / c.area_m[0]) as f32;
                out[next + 1 + 2 * i] = ((p[1] - self.uav[1]) / c.area_m[1]) as f32;
            }
            next += 2 * n;
        }
        if c.observes_nearest_gd() {
            let f = self.nearest_with_work().map_or([0.0; 4], |(d, i)| {
                let p = self.gd_pos[i];
                [
                    (p[0] - self.uav[0]) / c.area_m[0],
                    (p[1] - self.uav[1]) / c.area_m[1],
                    1.0,
                    if d <= self.phys.coverage_radius_m {
                        1.0
                    } else {
                        0.0
                    },
                ]
            });
            for (o, v) in out[next..next + 4].iter_mut().zip(f) {
                *o = v as f32;
            }
            next += 4;
        }
        if c.observes_gd_set() {
            // The last 6N values: one row per GD, the age and bits copied from the base block.
            let r = self.phys.coverage_radius_m;
            let (base, rows) = out.split_at_mut(next);
            for (i, (row, p)) in rows[..super::GD_SET_ROW * n]
                .chunks_exact_mut(super::GD_SET_ROW)
                .zip(self.gd_pos.iter())
                .enumerate()
            {
                row[0] = ((p[0] - self.uav[0]) / c.area_m[0]) as f32;
                row[1] = ((p[1] - self.uav[1]) / c.area_m[1]) as f32;
                row[2] = base[5 + 2 * i];
                row[3] = base[6 + 2 * i];
                row[4] = if geometry::distance(&self.uav, p) <= r {
                    1.0
                } else {
                    0.0
                };
                row[5] = if self.gd_target == Some(i) { 1.0 } else { 0.0 };
            }
        }
    }

    /// The nearest GD with a buffered task, covered or not (ties by index), and its
    /// horizontal distance.
    fn nearest_with_work(&self) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for i in 0..self.gd_pos.len() {
            if self.gds.is_empty(i) {
                continue;
            }
            let d = self.horizontal_distance(i);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
        best
    }

    /// Runs one slot under a box action a in [-1, 1]^3 (clipped): theta = pi (a1 + 1),
    /// d = v_max tau (a2 + 1) / 2, alpha = (a3 + 1) / 2 sets how many eligible GDs upload,
    /// oldest head task first (env-model.md, steps 2-3). With `action: velocity` the move is
    /// v_max tau (a1, a2), scaled onto the unit disc when longer; with `action: gd-speed` it
    /// flies toward the GD a1 picks at the speed of a2 (module `gd_action`); with `alpha: single-nearest`
    /// the nearest eligible GD uploads alone (env-model.md section 4). Fails with
    /// [`StepError::BadOrder`] when the scheduler's order is not a permutation of the queue (in
    /// this slot, or with `drain` in the drain after the last slot). Under `action: gd-score`
    /// this is [`step_action`](Self::step_action) with the 3 values (so it takes N = 1 GD only,
    /// and fails with [`StepError::ActionLength`] otherwise).
    pub fn step(&mut self, action: [f64; 3]) -> Result<SlotOutcome, StepError> {
        if self.cfg.action_mode() == ActionMode::GdScore {
            return self.step_action(&action);
        }
        self.step_with(action, None)
    }

    /// Runs one slot under an action of [`EnvConfig::act_dim`] values: under `action: gd-score`
    /// a_1..a_N the GDs' scores, a_{N+1} the speed, a_{N+2} alpha (module `gd_action`); under
    /// the other actions the 3 values of [`step`](Self::step). Fails with
    /// [`StepError::ActionLength`] on another length, else as `step`.
    pub fn step_action(&mut self, action: &[f64]) -> Result<SlotOutcome, StepError> {
        let expected = self.cfg.act_dim();
        if action.len() != expected {
            return Err(StepError::ActionLength {
                expected,
                got: action.len(),
            });
        }
        if self.cfg.action_mode() != ActionMode::GdScore {
            return self.step_with([action[0], action[1], action[2]], None);
        }
        let n = self.gd_pos.len();
        // (unused, speed, alpha): the layout gd-speed's path reads.
        self.step_with([0.0, action[n], action[n + 1]], Some(&action[..n]))
    }

    /// Which components of the last slot's action decided anything (docs/env-model.md
    /// section 4, "Which scores decide"): under `action: gd-score`, writes 1 into `mask` for
    /// the scores of the candidates that the slot's pick compared, and for the speed and alpha,
    /// and 0 for every other score (a target kept under `on-arrival`, a GD that was no
    /// candidate, a pick from one candidate or none: changing those scores changes nothing),
    /// and returns true. Under the other actions it returns false and leaves `mask` as it is
    /// (every component counts). `mask` holds [`EnvConfig::act_dim`] values.
    pub fn decided(&self, mask: &mut [f32]) -> bool {
        if self.cfg.action_mode() != ActionMode::GdScore {
            return false;
        }
        let n = self.gd_pos.len();
        mask.fill(0.0);
        for &i in &self.picked_from {
            mask[i] = 1.0;
        }
        mask[n] = 1.0;
        mask[n + 1] = 1.0;
        true
    }

    /// [`step`](Self::step), with `scores` the GDs' scores under `action: gd-score`.
    fn step_with(
        &mut self,
        action: [f64; 3],
        scores: Option<&[f64]>,
    ) -> Result<SlotOutcome, StepError> {
        if self.is_done() {
            return Err(StepError::EpisodeOver);
        }
        let a = action.map(|x| if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) });
        let d_max = self.cfg.max_speed_mps * self.cfg.slot_s;
        let mode = self.cfg.action_mode();
        let (heading, distance) = match mode {
            ActionMode::Polar => (
                std::f64::consts::PI * (a[0] + 1.0),
                d_max * (a[1] + 1.0) / 2.0,
            ),
            ActionMode::Velocity => (a[1].atan2(a[0]), d_max * a[0].hypot(a[1]).min(1.0)),
            ActionMode::GdSpeed | ActionMode::GdScore => self.gd_speed_move(a, scores),
        };
        // `gd-speed` (and `gd-score`) keeps the floor by its speed range; its stop over a GD is
        // not stretched.
        let (heading, distance) = if distance < self.min_move_m && !mode.picks_gd() {
            let h = if distance > 0.0 || self.cfg.action_mode() == ActionMode::Polar {
                heading
            } else {
                self.last_heading
            };
            (h, self.min_move_m)
        } else {
            (heading, distance)
        };
        self.last_heading = heading;
        if self.cfg.alpha_mode() == AlphaMode::SingleNearest {
            self.active.clear();
            if let Some(i) = self.nearest_eligible() {
                let d = self.horizontal_distance(i);
                self.active
                    .push((i, self.phys.tx_power_w * self.phys.gain(d)));
            }
            return self.run_slot(heading, distance);
        }
        let alpha = (a[2] + 1.0) / 2.0;
        let n = self.gd_pos.len();
        let k_wanted = (alpha * n as f64 + 0.5).floor() as usize;
        self.eligible.clear();
        for i in 0..n {
            if let Some(h) = self.gds.head_generated_s(i) {
                let d = self.horizontal_distance(i);
                if d <= self.phys.coverage_radius_m {
                    self.eligible.push((h, d, i));
                }
            }
        }
        let k = k_wanted.min(self.eligible.len());
        if k < self.eligible.len() {
            self.eligible.sort_unstable_by(|x, y| {
                x.0.total_cmp(&y.0)
                    .then(x.1.total_cmp(&y.1))
                    .then(x.2.cmp(&y.2))
            });
        }
        self.active.clear();
        for j in 0..k {
            let (_, d, i) = self.eligible[j];
            self.active
                .push((i, self.phys.tx_power_w * self.phys.gain(d)));
        }
        self.run_slot(heading, distance)
    }

    /// The move (heading, distance) of `action: gd-speed` (module `gd_action`): toward the GD
    /// that a1 picks (or picked) among those with work outside the coverage disc, at the speed
    /// of a2. With `scores` (`action: gd-score`) the pick is the candidate of the highest score
    /// instead of a1's rank; all else is the same.
    fn gd_speed_move(&mut self, a: [f64; 3], scores: Option<&[f64]>) -> (f64, f64) {
        let r = self.phys.coverage_radius_m;
        self.eligible.clear();
        for i in 0..self.gds.gds() {
            if let Some(generated_s) = self.gds.head_generated_s(i) {
                let d = geometry::distance(&self.uav, &self.gd_pos[i]);
                if d > r {
                    self.eligible.push((generated_s, d, i));
                }
            }
        }
        let area = self.cfg.area_m;
        let (mode, rank) = (self.cfg.gd_pick_mode(), self.cfg.gd_rank_mode());
        self.gd_target = match scores {
            None => gd_action::target(
                &mut self.eligible,
                self.gd_target,
                mode,
                rank,
                a[0],
                &self.tour_pos,
            ),
            Some(s) => {
                let from = &mut self.picked_from;
                from.clear();
                gd_action::target_with(&mut self.eligible, self.gd_target, mode, |c| {
                    if c.len() > 1 {
                        from.extend(c.iter().map(|x| x.2));
                    }
                    gd_action::by_score(c, s)
                })
            }
        };
        let to = self
            .gd_target
            .map_or(pos(area[0] / 2.0, area[1] / 2.0), |i| self.gd_pos[i]);
        let tau = self.cfg.slot_s;
        let v = gd_action::speed(a[1], self.min_move_m / tau, self.cfg.max_speed_mps);
        gd_action::toward(&self.uav, &to, v, tau, self.last_heading)
    }

    /// Runs one slot under direct control (env-model.md step 3, for heuristic policies): the
    /// given move, and the given GD uploads alone if it is eligible. Fails as
    /// [`step`](Self::step) does on a scheduler's bad order.
    pub fn step_direct(&mut self, c: DirectControl) -> Result<SlotOutcome, StepError> {
        if self.is_done() {
            return Err(StepError::EpisodeOver);
        }
        self.active.clear();
        if let Some(i) = c.serve {
            if i < self.gd_pos.len() && self.is_eligible(i) {
                let d = self.horizontal_distance(i);
                self.active
                    .push((i, self.phys.tx_power_w * self.phys.gain(d)));
            }
        }
        let max_step = self.cfg.max_speed_mps * self.cfg.slot_s;
        let dist = if c.distance_m.is_finite() {
            c.distance_m.clamp(0.0, max_step)
        } else {
            0.0
        };
        let heading = if c.heading_rad.is_finite() {
            c.heading_rad
        } else {
            0.0
        };
        self.run_slot(heading, dist)
    }

    /// Step 1: Bernoulli arrivals at every GD for the current slot.
    fn arrivals(&mut self) {
        let c = &*self.cfg;
        let t0 = self.slot as f64 * c.slot_s;
        // The configuration's figures in locals, and the rng and buffers as separate borrows,
        // so that the loop keeps them in registers (the arithmetic is the same).
        let (p, cpu_hz) = (c.arrival_prob, c.cpu_hz);
        let (b_min, b_max) = (c.task_bits.min, c.task_bits.max);
        let (mu_min, mu_max) = (c.cycles_per_bit.min, c.cycles_per_bit.max);
        let (rng, gds) = (&mut self.arrivals_rng, &mut self.gds);
        // Under `load`, GD i's own probability; the uniform load reads `p` (the same one draw
        // per GD either way, so the stream's sequence does not depend on the load).
        let probs = self.gd_prob.as_slice();
        let mut arrived = 0;
        for i in 0..gds.gds() {
            let p = if probs.is_empty() { p } else { probs[i] };
            if rng.random::<f64>() < p {
                let bits = b_min + rng.random::<f64>() * (b_max - b_min);
                let mu = mu_min + rng.random::<f64>() * (mu_max - mu_min);
                gds.push_back(
                    i,
                    BufferedTask {
                        generated_s: t0,
                        bits_left: bits,
                        work_s: bits * mu / cpu_hz,
                        tx_s: 0.0,
                    },
                    bits,
                );
                arrived += 1;
            }
        }
        self.outstanding += arrived;
        self.stats.generated += arrived;
    }

    /// Steps 4-8 for the GDs in `self.active` and the given move.
    fn run_slot(&mut self, heading: f64, distance: f64) -> Result<SlotOutcome, StepError> {
        let tau = self.cfg.slot_s;
        let t0 = self.slot as f64 * tau;
        let t1 = t0 + tau;
        let outstanding_at_start = self.outstanding;
        self.deduct_s = 0.0;

        let rx_time_s = self.uplink(t0, t1);
        let busy_s = self.compute(t0, t1)?;

        // Step 6: the move.
        let q = geometry::advance(&self.uav, heading, distance);
        let inside = geometry::inside(self.cfg.area_m, &q);
        // The penalty's share of W: all of it for a refused move, the cut part of a clipped one.
        let mut pen_share = if inside { 0.0 } else { 1.0 };
        let speed = if inside {
            self.uav = q;
            distance / tau
        } else if self.cfg.boundary_mode() == BoundaryMode::Clip {
            let s = self.border_fraction(q);
            let area = self.cfg.area_m;
            for ((u, qk), max) in self.uav.coords.iter_mut().zip(q.coords.iter()).zip(area) {
                *u = (*u + s * (qk - *u)).clamp(0.0, max);
            }
            pen_share = 1.0 - s;
            s * distance / tau
        } else {
            0.0
        };

        // Step 7: the slot's costs.
        let delay = outstanding_at_start as f64 * tau - self.deduct_s;
        let compute_j = self.cfg.kappa * self.cfg.cpu_hz.powi(3) * busy_s;
        let receive_j = self.cfg.rx_power_w * rx_time_s;
        let flight_j = self.phys.propulsion_power_w(speed) * tau;
        let energy = compute_j + receive_j + flight_j;
        let pen = if inside {
            0.0
        } else {
            self.cfg.penalty * pen_share
        };
        let reward = [
            -delay / self.cfg.delay_scale - pen,
            -energy / self.cfg.energy_scale - pen,
        ];
        let s = &mut self.stats;
        s.f1_task_s += delay;
        s.f2_j += energy;
        s.compute_j += compute_j;
        s.receive_j += receive_j;
        s.flight_j += flight_j;
        s.penalised_slots += u64::from(!inside);
        s.reward_sum[0] += reward[0];
        s.reward_sum[1] += reward[1];

        self.slot += 1;
        if self.record_path {
            self.path.push(self.uav);
        }
        let done = self.is_done();
        if done {
            self.finish()?;
        } else {
            self.arrivals();
        }
        Ok(SlotOutcome {
            reward,
            delay_task_s: delay,
            energy_j: energy,
            penalised: !inside,
            done,
        })
    }

    /// The largest s in [0, 1] with the UAV + s (q - UAV) inside the area (the UAV is inside).
    fn border_fraction(&self, q: Position) -> f64 {
        let mut s: f64 = 1.0;
        for ((p, qk), max) in self
            .uav
            .coords
            .iter()
            .zip(q.coords.iter())
            .zip(self.cfg.area_m)
        {
            let (p, qk) = (*p, *qk);
            if qk < 0.0 {
                s = s.min(-p / (qk - p));
            } else if qk > max {
                s = s.min((max - p) / (qk - p));
            }
        }
        s.clamp(0.0, 1.0)
    }

    /// Step 4: event-driven uplink of the GDs in `self.active` over [t0, t1), with the channel
    /// frozen at the UAV's position. Returns the summed transmit time of the GDs (s).
    fn uplink(&mut self, t0: f64, t1: f64) -> f64 {
        let mut cursor = t0;
        let mut rx_time = 0.0;
        while !self.active.is_empty() && cursor < t1 {
            let total: f64 = self.active.iter().map(|a| a.1).sum();
            let mut dt = t1 - cursor;
            for &(i, sig) in &self.active {
                let rate = self.phys.rate_bps(sig, total - sig);
                dt = dt.min(self.gds.bits(i) / rate);
            }
            for k in 0..self.active.len() {
                let (i, sig) = self.active[k];
                let rate = self.phys.rate_bps(sig, total - sig);
                // The GD (or GDs) whose buffer set `dt` empties now, whatever rounding says.
                let empties = self.gds.bits(i) / rate <= dt;
                self.stream(i, rate, cursor, dt, empties);
            }
            rx_time += dt * self.active.len() as f64;
            cursor += dt;
            let gds = &self.gds;
            self.active.retain(|&(i, _)| !gds.is_empty(i));
        }
        rx_time
    }

    /// Sends `rate * dt` bits of GD `i`'s buffer, FIFO, from time `cursor`; a task whose last
    /// bit arrives joins the UAV queue at that time. With `empties` the whole buffer goes: the
    /// caller found that it fits in `dt`, so a rounding residue must not keep it open.
    fn stream(&mut self, i: usize, rate: f64, cursor: f64, dt: f64, empties: bool) {
        let mut budget = rate * dt;
        let mut used_s = 0.0;
        let g = &mut self.gds;
        while let Some(head) = g.front_mut(i) {
            if empties || head.bits_left <= budget * (1.0 + 1e-12) {
                let began = used_s;
                used_s = (used_s + head.bits_left / rate).min(dt);
                budget -= head.bits_left;
                let arrival = cursor + used_s;
                let t = g.pop_front(i).expect("head exists");
                *g.bits_mut(i) -= t.bits_left;
                self.stats.uploaded += 1;
                self.stats.g2a_sum_s += t.tx_s + (used_s - began);
                self.queue.push(QueuedTask {
                    arrival_s: arrival,
                    work_s: t.work_s,
                    generated_s: t.generated_s,
                    seq: self.seq,
                    gd: i as u32,
                });
                self.seq += 1;
            } else {
                head.bits_left -= budget;
                head.tx_s += dt - used_s;
                *g.bits_mut(i) -= budget;
                break;
            }
        }
        match g.front(i) {
            None => *g.bits_mut(i) = 0.0,
            Some(head) if g.bits(i) < head.bits_left => {
                // Rounding drift in the running total: recount it.
                let sum = g.iter(i).map(|t| t.bits_left).sum();
                *g.bits_mut(i) = sum;
            }
            Some(_) => {}
        }
    }

    /// Step 5: the scheduler orders the queue and the CPU runs it through [t0, t1).
    /// Returns the CPU's busy time inside the slot (s).
    fn compute(&mut self, t0: f64, t1: f64) -> Result<f64, StepError> {
        let mut busy = 0.0;
        if let Some(r) = self.running {
            busy += r.end_s.min(t1) - r.start_s.max(t0);
            if r.end_s < t1 {
                self.complete(r.end_s, r.generated_s, t1);
                self.running = None;
            }
        }
        if self.queue.is_empty() {
            return Ok(busy);
        }
        let b = self.cpu_free_s.max(t0);
        if b >= t1 {
            return Ok(busy);
        }
        self.scheduler
            .order(&self.queue, b, &mut self.sched_rng, &mut self.order);
        if !is_permutation(&self.order, self.queue.len()) {
            return Err(StepError::BadOrder(
                self.scheduler.typetag_name().to_string(),
            ));
        }
        self.started.clear();
        self.started.resize(self.queue.len(), false);
        let mut prev = b;
        for k in 0..self.order.len() {
            let i = self.order[k];
            let task = self.queue[i];
            let s = prev.max(task.arrival_s);
            if s >= t1 {
                break;
            }
            let end = s + task.work_s;
            busy += end.min(t1) - s;
            if end < t1 {
                self.complete(end, task.generated_s, t1);
            } else {
                self.running = Some(Running {
                    start_s: s,
                    end_s: end,
                    generated_s: task.generated_s,
                });
            }
            self.started[i] = true;
            prev = end;
        }
        self.cpu_free_s = prev;
        let started = &self.started;
        let mut idx = 0;
        self.queue.retain(|_| {
            let keep = !started[idx];
            idx += 1;
            keep
        });
        Ok(busy)
    }

    /// Books a completion at `end_s` inside the slot ending at `t1`.
    fn complete(&mut self, end_s: f64, generated_s: f64, t1: f64) {
        self.deduct_s += t1 - end_s;
        self.outstanding -= 1;
        self.stats.completed += 1;
        self.stats.completed_delay_sum_s += end_s - generated_s;
    }

    /// After the last slot: count what is left, or with `drain` run the UAV queue empty, in
    /// the scheduler's order (which must be a permutation of the queue, as in every slot).
    fn finish(&mut self) -> Result<(), StepError> {
        let horizon = self.cfg.slots as f64 * self.cfg.slot_s;
        if self.cfg.drain {
            let cpu_j_per_s = self.cfg.kappa * self.cfg.cpu_hz.powi(3);
            let mut t = self.cpu_free_s.max(horizon);
            if let Some(r) = self.running.take() {
                let busy = r.end_s - r.start_s.max(horizon);
                self.stats.compute_j += cpu_j_per_s * busy;
                self.stats.f2_j += cpu_j_per_s * busy;
                self.stats.f1_task_s += r.end_s - horizon;
                self.outstanding -= 1;
                self.stats.completed += 1;
                self.stats.completed_delay_sum_s += r.end_s - r.generated_s;
                t = t.max(r.end_s);
            }
            if !self.queue.is_empty() {
                self.scheduler
                    .order(&self.queue, t, &mut self.sched_rng, &mut self.order);
                if !is_permutation(&self.order, self.queue.len()) {
                    return Err(StepError::BadOrder(
                        self.scheduler.typetag_name().to_string(),
                    ));
                }
                for &i in &self.order {
                    let task = self.queue[i];
                    let s = t.max(task.arrival_s);
                    let end = s + task.work_s;
                    self.stats.compute_j += cpu_j_per_s * task.work_s;
                    self.stats.f2_j += cpu_j_per_s * task.work_s;
                    self.stats.f1_task_s += end - horizon;
                    self.outstanding -= 1;
                    self.stats.completed += 1;
                    self.stats.completed_delay_sum_s += end - task.generated_s;
                    t = end;
                }
                self.queue.clear();
            }
        }
        self.stats.unfinished = self.outstanding;
        Ok(())
    }
}

#[cfg(test)]
#[path = "gd_action_tests.rs"]
mod gd_action_tests;

#[cfg(test)]
#[path = "route_tests.rs"]
mod route_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scheduler::Scheduler;
    use crate::testsched::TestOrder::{Fifo as TestFifo, RepeatsFirst};
    use rand::SeedableRng;
    use serde::{Deserialize, Serialize};

    /// Reverses the order: a deliberately poor but valid scheduler.
    #[derive(Debug, Serialize, Deserialize)]
    struct TestLifo;

    #[typetag::serde(name = "sdk-test-lifo")]
    impl Scheduler for TestLifo {
        fn order(&self, q: &[QueuedTask], _b: f64, _r: &mut SimRng, o: &mut Vec<usize>) {
            o.clear();
            o.extend((0..q.len()).rev());
        }
    }

    fn env(cfg: &EnvConfig, seed: u64) -> UavMecEnv {
        UavMecEnv::new(cfg, seed, Arc::new(TestFifo))
    }

    /// Sum over unfinished tasks of (horizon - generation time), and their count.
    fn unfinished_ages(e: &UavMecEnv) -> (f64, u64) {
        let horizon = e.cfg.slots as f64 * e.cfg.slot_s;
        let mut sum = 0.0;
        let mut n = 0;
        for i in 0..e.gds.gds() {
            for t in e.gds.iter(i) {
                sum += horizon - t.generated_s;
                n += 1;
            }
        }
        for t in &e.queue {
            sum += horizon - t.generated_s;
            n += 1;
        }
        if let Some(r) = e.running {
            sum += horizon - r.generated_s;
            n += 1;
        }
        (sum, n)
    }

    fn run_random_episode(e: &mut UavMecEnv, seed: u64) {
        let mut rng = SimRng::seed_from_u64(seed ^ 0xA5A5);
        e.reset(seed);
        while !e.is_done() {
            let a = [
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ];
            e.step(a).expect("step");
        }
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
    }

    /// What the simulator handed the scheduler at one call, and the order it got back.
    #[derive(Clone, Debug)]
    struct Call {
        queue: Vec<QueuedTask>,
        cpu_free_s: f64,
        order: Vec<usize>,
    }

    /// A uniformly random order (Fisher-Yates from the given rng) that records every call.
    #[derive(Debug, Default, Serialize, Deserialize)]
    struct Recorder {
        #[serde(skip)]
        calls: std::sync::Mutex<Vec<Call>>,
    }

    #[typetag::serde(name = "sdk-test-recorder")]
    impl Scheduler for Recorder {
        fn order(&self, q: &[QueuedTask], b: f64, r: &mut SimRng, o: &mut Vec<usize>) {
            o.clear();
            o.extend(0..q.len());
            for i in (1..o.len()).rev() {
                o.swap(i, r.random_range(0..=i));
            }
            self.calls.lock().expect("lock").push(Call {
                queue: q.to_vec(),
                cpu_free_s: b,
                order: o.clone(),
            });
        }
    }

    /// First come, first served in the slots; in the drain after the horizon `horizon_s` it
    /// leaves out the last task.
    #[derive(Debug, Serialize, Deserialize)]
    struct BadInDrain {
        horizon_s: f64,
    }

    #[typetag::serde(name = "sdk-test-bad-in-drain")]
    impl Scheduler for BadInDrain {
        fn order(&self, q: &[QueuedTask], b: f64, r: &mut SimRng, o: &mut Vec<usize>) {
            TestFifo.order(q, b, r, o);
            if b >= self.horizon_s {
                o.pop();
            }
        }
    }

    #[test]
    fn the_scheduler_contract_holds_slot_by_slot() {
        // The scheduler module's contract, checked on every call of 40 episodes of a busy UAV
        // (a small area, every GD always covered, a task per GD most slots, random orders):
        // - at most one call per slot, with cpu_free_s in [t0, t1) of its slot;
        // - the queue in upload order, every task already uploaded (arrival <= t1);
        // - the CPU runs the order as `schedule_cost` says: each task starts at the later of the
        //   previous end and its arrival (waiting for one not yet there), and the first task
        //   that cannot start before t1 and all after it stay queued, to be ordered again at
        //   the next call together with the new uploads; the next call's cpu_free_s is the
        //   end of the last task started (or that slot's start).
        let cfg = EnvConfig {
            area_m: [60.0, 60.0],
            gds: 4,
            slots: 80,
            arrival_prob: 0.9,
            ..EnvConfig::default()
        };
        let tau = cfg.slot_s;
        let (mut calls_total, mut waits, mut carried) = (0, 0, 0);
        for seed in 0..40u64 {
            let rec = Arc::new(Recorder::default());
            let mut e = UavMecEnv::new(&cfg, seed, rec.clone());
            let mut rng = SimRng::seed_from_u64(seed ^ 0xA5A5);
            let n_calls = || rec.calls.lock().expect("lock").len();
            // The slot of every call.
            let mut slots = Vec::new();
            e.reset(seed);
            while !e.is_done() {
                let (t, before) = (e.slot(), n_calls());
                let a = [(); 3].map(|_| rng.random_range(-1.0..1.0));
                e.step(a).expect("step");
                assert!(n_calls() <= before + 1, "two calls in slot {t}");
                slots.extend((n_calls() > before).then_some(t as f64));
            }
            let calls = rec.calls.lock().expect("lock").clone();
            calls_total += calls.len();
            for (k, c) in calls.iter().enumerate() {
                let (t0, t1) = (slots[k] * tau, (slots[k] + 1.0) * tau);
                assert!(c.cpu_free_s >= t0 && c.cpu_free_s < t1);
                assert!(!c.queue.is_empty());
                assert!(
                    c.queue.windows(2).all(|w| w[0].seq < w[1].seq),
                    "upload order"
                );
                assert!(c.queue.iter().all(|t| t.arrival_s <= t1));
                // Run the order as the contract says.
                let mut prev = c.cpu_free_s;
                let mut left = Vec::new();
                for (j, &i) in c.order.iter().enumerate() {
                    let t = c.queue[i];
                    let start = prev.max(t.arrival_s);
                    if start >= t1 {
                        left.extend(c.order[j..].iter().map(|&i| c.queue[i].seq));
                        break;
                    }
                    waits += usize::from(t.arrival_s > prev);
                    prev = start + t.work_s;
                }
                let Some(next) = calls.get(k + 1) else {
                    continue;
                };
                // What was not started is queued again, and nothing that was started.
                let seqs: Vec<u64> = next.queue.iter().map(|t| t.seq).collect();
                left.sort_unstable();
                assert_eq!(&seqs[..left.len()], &left[..], "seed {seed} call {k}");
                assert!(seqs[left.len()..]
                    .iter()
                    .all(|&q| q > c.queue.last().expect("").seq));
                carried += left.len();
                assert_eq!(
                    next.cpu_free_s,
                    prev.max(slots[k + 1] * tau),
                    "seed {seed} call {k}"
                );
            }
        }
        eprintln!("scheduler contract: {calls_total} calls, {waits} waits, {carried} carried over");
        // The checks above were exercised, not vacuous.
        assert!(
            calls_total > 1000 && waits > 50 && carried > 200,
            "{calls_total} {waits} {carried}"
        );
    }

    #[test]
    fn a_bad_order_stops_the_episode_with_an_error() {
        // Two GDs always covered, a task each every slot, both uploading: a queue of two forms
        // in the first slots, and [0, 0] is no permutation of it.
        let cfg = EnvConfig {
            area_m: [50.0, 50.0],
            gds: 2,
            arrival_prob: 1.0,
            slots: 40,
            ..EnvConfig::default()
        };
        let mut e = UavMecEnv::new(&cfg, 1, Arc::new(RepeatsFirst));
        e.reset(1);
        let err = loop {
            match e.step([0.0, -1.0, 1.0]) {
                Ok(out) => assert!(!out.done, "a queue of two never formed"),
                Err(err) => break err,
            }
        };
        assert_eq!(
            err.to_string(),
            "scheduler `sdk-test-order` returned an order that is not a permutation of \
             its queue"
        );
    }

    #[test]
    fn a_bad_order_in_the_drain_is_an_error_too() {
        // With `drain` the scheduler runs once more after the last slot, on what is left: two
        // GDs always covered with a task each every slot, on a CPU ten times slower than the
        // paper's (a task takes 0.33 to 3.3 s), so work piles up on the UAV. The scheduler is first come, first served until the horizon, then leaves a task
        // out: every slot steps, and the last one reports the drain's bad order.
        let cfg = EnvConfig {
            area_m: [50.0, 50.0],
            gds: 2,
            arrival_prob: 1.0,
            slots: 30,
            cpu_hz: 3e8,
            drain: true,
            ..EnvConfig::default()
        };
        let horizon_s = 30.0;
        let mut e = UavMecEnv::new(&cfg, 3, Arc::new(BadInDrain { horizon_s }));
        e.reset(3);
        for _ in 0..29 {
            e.step([0.0, -1.0, 1.0])
                .expect("first come, first served in the slots");
        }
        assert!(e.queued_tasks() > 0, "nothing left for the drain");
        assert_eq!(
            e.step([0.0, -1.0, 1.0]),
            Err(StepError::BadOrder("sdk-test-bad-in-drain".into()))
        );
        // Without drain the same episode ends cleanly: the scheduler is not called after T.
        let cfg = EnvConfig {
            drain: false,
            ..cfg
        };
        let mut e = UavMecEnv::new(&cfg, 3, Arc::new(BadInDrain { horizon_s }));
        e.reset(3);
        while !e.is_done() {
            e.step([0.0, -1.0, 1.0]).expect("step");
        }
    }

    #[test]
    fn conservation_over_many_seeds() {
        // A small area and more GDs than usual so that uploads, queueing, multi-GD interference
        // and penalised moves all happen.
        let cfg = EnvConfig {
            area_m: [300.0, 300.0],
            gds: 6,
            slots: 120,
            ..EnvConfig::default()
        };
        let mut any_penalty = false;
        for seed in 0..200u64 {
            let mut e = env(&cfg, seed);
            run_random_episode(&mut e, seed);
            let s = e.stats().clone();
            // Every task is completed or unfinished; none lost or counted twice.
            let (age_sum, n_left) = unfinished_ages(&e);
            assert_eq!(s.generated, s.completed + s.unfinished, "seed {seed}");
            assert_eq!(s.unfinished, n_left, "seed {seed}");
            // f1 is each completed task's delay plus each unfinished task's age at the horizon.
            assert!(
                close(s.f1_task_s, s.completed_delay_sum_s + age_sum, 1e-9),
                "seed {seed}"
            );
            // The energy breakdown adds up to f2.
            assert!(
                close(s.flight_j + s.compute_j + s.receive_j, s.f2_j, 1e-12),
                "seed {seed}"
            );
            // The rewards sum to -(f1 / D_ref, f2 / E_ref) minus the penalties.
            let pen = cfg.penalty * s.penalised_slots as f64;
            assert!(close(
                s.reward_sum[0],
                -s.f1_task_s / cfg.delay_scale - pen,
                1e-9
            ));
            assert!(close(
                s.reward_sum[1],
                -s.f2_j / cfg.energy_scale - pen,
                1e-9
            ));
            any_penalty |= s.penalised_slots > 0;
            assert!(s.uploaded >= s.completed);
        }
        assert!(
            any_penalty,
            "random moves in a small area should leave it sometimes"
        );
    }

    #[test]
    fn rounding_drift_in_a_buffer_does_not_stall_the_uplink() {
        // A regression test: on this map and episode (found by a search over 20,000 episodes of
        // random actions) rounding drift once left a GD's running bit count below its head
        // task, and the uplink loop spun forever on zero-length events.
        let cfg = EnvConfig::default();
        let mut e = env(&cfg, 1);
        run_random_episode(&mut e, 14_000);
        let s = e.stats().clone();
        let (age_sum, n_left) = unfinished_ages(&e);
        assert_eq!(s.generated, s.completed + s.unfinished);
        assert_eq!(s.unfinished, n_left);
        assert!(close(s.f1_task_s, s.completed_delay_sum_s + age_sum, 1e-9));
    }

    #[test]
    fn conservation_with_drain() {
        let cfg = EnvConfig {
            area_m: [150.0, 150.0],
            gds: 4,
            slots: 50,
            drain: true,
            ..EnvConfig::default()
        };
        for seed in 0..50u64 {
            let mut e = env(&cfg, seed);
            run_random_episode(&mut e, seed);
            let s = e.stats().clone();
            let (age_sum, n_left) = unfinished_ages(&e);
            // With drain nothing is left on the UAV: only GD buffers hold unfinished tasks.
            assert!(e.queue.is_empty() && e.running.is_none());
            assert_eq!(s.generated, s.completed + s.unfinished);
            assert_eq!(s.unfinished, n_left);
            assert!(
                close(s.f1_task_s, s.completed_delay_sum_s + age_sum, 1e-9),
                "seed {seed}"
            );
            assert!(close(s.flight_j + s.compute_j + s.receive_j, s.f2_j, 1e-12));
        }
    }

    #[test]
    fn one_slot_by_hand() {
        // One GD, one task per slot of exactly 1 Mbit at 100 cycles/bit, in an area so small
        // that the GD is always covered. Slot 0: the task is generated at 0, uploads alone at the
        // rate R(d^h) in 1e6 / R seconds, then computes for 1e6 * 100 / 3e9 s.
        let cfg = EnvConfig {
            area_m: [50.0, 50.0],
            gds: 1,
            arrival_prob: 1.0,
            task_bits: crate::env::UniformRange { min: 1e6, max: 1e6 },
            cycles_per_bit: crate::env::UniformRange {
                min: 100.0,
                max: 100.0,
            },
            ..EnvConfig::default()
        };
        let mut e = env(&cfg, 7);
        e.reset(3);
        let dh = e.horizontal_distance(0);
        assert!(dh <= 100.0);
        let rate = e.physics().rate_alone_bps(dh);
        let upload = 1e6 / rate;
        let work = 1e6 * 100.0 / 3e9;
        let out = e
            .step_direct(DirectControl {
                heading_rad: 0.0,
                distance_m: 0.0,
                serve: Some(0),
            })
            .expect("step");
        // D_0 = the task's whole delay, upload + compute (it completes inside the slot).
        assert!((out.delay_task_s - (upload + work)).abs() < 1e-12);
        // E_0 = kappa f^3 work + P_RX upload + P(0) tau.
        let expect_e = 1e-28 * 27e27 * work + 0.1 * upload + 168.4842;
        assert!(
            (out.energy_j - expect_e).abs() < 1e-3,
            "{} vs {expect_e}",
            out.energy_j
        );
        assert!(!out.penalised);
        assert_eq!(e.stats().completed, 1);
        assert!((e.stats().g2a_sum_s - upload).abs() < 1e-12);
    }

    #[test]
    fn g2a_counts_transmit_time_only() {
        // One GD always covered; its first task (300 Mbit) needs more than one slot of air time
        // at the lone-GD rate R. The UAV hovers, so R is the same in every slot. The GD sends in
        // slot 0, is not served in slot 1, and is served from slot 2 on until the task is up:
        // D^G2A = 300e6 / R (env-model.md step 4), not arrival minus first bit (which adds the
        // idle slot 1, 1 s).
        let cfg = EnvConfig {
            area_m: [50.0, 50.0],
            gds: 1,
            arrival_prob: 1.0,
            task_bits: crate::env::UniformRange {
                min: 300e6,
                max: 300e6,
            },
            ..EnvConfig::default()
        };
        let mut e = env(&cfg, 7);
        e.reset(3);
        let rate = e.physics().rate_alone_bps(e.horizontal_distance(0));
        let air = 300e6 / rate;
        assert!(air > 1.0 && air < 10.0, "air time {air}");
        let mut slot = 0;
        while e.stats().uploaded == 0 {
            let serve = if slot == 1 { None } else { Some(0) };
            e.step_direct(DirectControl {
                heading_rad: 0.0,
                distance_m: 0.0,
                serve,
            })
            .expect("step");
            slot += 1;
            assert!(slot < 20, "the task never arrived");
        }
        let g2a = e.stats().g2a_sum_s;
        assert!((g2a - air).abs() < 1e-9 * air, "{g2a} vs {air}");
    }

    #[test]
    fn leaving_the_area_is_penalised_and_hovers() {
        let cfg = EnvConfig {
            gds: 1,
            arrival_prob: 0.0,
            ..EnvConfig::default()
        };
        let mut e = env(&cfg, 1);
        e.reset(1);
        let p = e.uav_position();
        // Fly 30 m towards -x from x < 30 m, or a huge distance: clipped to 30 m, then checked.
        let heading = std::f64::consts::PI;
        let far = p[0] + 1.0;
        let out = e
            .step_direct(DirectControl {
                heading_rad: heading,
                distance_m: far,
                serve: None,
            })
            .expect("step");
        if p[0] < 30.0 {
            assert!(out.penalised);
            assert_eq!(e.uav_position(), p);
            assert!((out.reward[0] - (-10.0)).abs() < 1e-12);
            assert!((out.energy_j - 168.4842).abs() < 1e-3);
        } else {
            assert!(!out.penalised);
            assert!((e.uav_position()[0] - (p[0] - 30.0)).abs() < 1e-9);
            // P(30) tau = 356.28 J with nothing to compute or receive.
            assert!((out.energy_j - 356.28).abs() < 0.01);
        }
    }

    #[test]
    fn alpha_sets_how_many_upload() {
        // Four GDs in a tiny area, all eligible with one task each after the first arrivals.
        let cfg = EnvConfig {
            area_m: [20.0, 20.0],
            gds: 4,
            arrival_prob: 1.0,
            slots: 2,
            ..EnvConfig::default()
        };
        for (a3, expect) in [(-1.0, 0u64), (-0.5, 1), (0.0, 2), (1.0, 4)] {
            // alpha = (a3 + 1) / 2; k = round(alpha * 4): 0, 1 (0.25 * 4 = 1), 2, 4.
            let mut e = env(&cfg, 2);
            e.reset(2);
            e.step([0.0, -1.0, a3]).expect("step");
            assert_eq!(e.stats().uploaded, expect, "a3 = {a3}");
        }
    }

    #[test]
    fn the_scheduler_changes_delay_not_the_arrivals() {
        let cfg = EnvConfig {
            area_m: [200.0, 200.0],
            gds: 8,
            slots: 100,
            ..EnvConfig::default()
        };
        let mut fifo = UavMecEnv::new(&cfg, 5, Arc::new(TestFifo));
        let mut lifo = UavMecEnv::new(&cfg, 5, Arc::new(TestLifo));
        run_random_episode(&mut fifo, 9);
        run_random_episode(&mut lifo, 9);
        assert_eq!(fifo.stats().generated, lifo.stats().generated);
        assert_ne!(fifo.stats().f1_task_s, lifo.stats().f1_task_s);
    }

    #[test]
    fn same_seed_same_episode_different_seed_differs() {
        let cfg = EnvConfig::default();
        let mut a = env(&cfg, 1);
        let mut b = env(&cfg, 1);
        run_random_episode(&mut a, 4);
        run_random_episode(&mut b, 4);
        assert_eq!(a.stats(), b.stats());
        assert_eq!(a.gd_positions(), b.gd_positions());
        run_random_episode(&mut b, 5);
        assert_ne!(a.stats(), b.stats());
        let c = env(&cfg, 2);
        assert_ne!(a.gd_positions(), c.gd_positions());
    }

    #[test]
    fn observation_layout() {
        let cfg = EnvConfig {
            gds: 3,
            observe_gd_positions: true,
            ..EnvConfig::default()
        };
        let mut e = env(&cfg, 1);
        e.reset(1);
        let mut obs = vec![0f32; e.obs_dim()];
        assert_eq!(obs.len(), 5 + 4 * 3);
        e.observe(&mut obs);
        let p = e.uav_position();
        assert!((obs[0] as f64 - p[0] / 1000.0).abs() < 1e-6);
        assert_eq!(obs[2], 0.0);
        for (i, g) in e.gd_positions().iter().enumerate() {
            assert!((obs[5 + 6 + 2 * i] as f64 - (g[0] - p[0]) / 1000.0).abs() < 1e-6);
            // A fresh task has age 0; its bits show in the buffer column.
            assert_eq!(obs[5 + 2 * i], 0.0);
            let bits = e.gds.bits(i);
            assert!((obs[6 + 2 * i] as f64 - bits / 20e6).abs() < 1e-6);
        }
    }

    /// One GD, no arrivals, the UAV placed at `at`: only the move and its costs act.
    fn empty_env(cfg: EnvConfig, at: [f64; 2]) -> UavMecEnv {
        let cfg = EnvConfig {
            gds: 1,
            arrival_prob: 0.0,
            ..cfg
        };
        let mut e = env(&cfg, 1);
        e.reset(1);
        e.uav = pos(at[0], at[1]);
        e
    }

    #[test]
    fn velocity_action_by_hand() {
        let cfg = EnvConfig {
            action: Some(ActionMode::Velocity),
            ..EnvConfig::default()
        };
        // (0.3, 0.4) is inside the unit disc: the move is 30 m x (0.3, 0.4) = (9, 12), 15 m in
        // the slot, so P(15) tau = 138.543 J.
        let mut e = empty_env(cfg.clone(), [500.0, 500.0]);
        let out = e.step([0.3, 0.4, 0.0]).expect("step");
        let p = e.uav_position();
        assert!((p[0] - 509.0).abs() < 1e-9 && (p[1] - 512.0).abs() < 1e-9);
        assert!((out.energy_j - 138.5433).abs() < 1e-3, "{}", out.energy_j);
        // (1, 1) has length sqrt 2: scaled onto the disc, 30 m at 45 degrees, 21.2132 m each way.
        let out = e.step([1.0, 1.0, 0.0]).expect("step");
        let p = e.uav_position();
        assert!((p[0] - 530.2132).abs() < 1e-4 && (p[1] - 533.2132).abs() < 1e-4);
        assert!((out.energy_j - 356.2840).abs() < 1e-3);
        // (-0.6, 0.8) has length 1: (-18, 24). Out-of-box components are clipped first:
        // (-5, 0) is (-1, 0), 30 m due west.
        e.step([-0.6, 0.8, 0.0]).expect("step");
        e.step([-5.0, 0.0, 0.0]).expect("step");
        let p = e.uav_position();
        assert!((p[0] - 482.2132).abs() < 1e-4 && (p[1] - 557.2132).abs() < 1e-4);
        // The zero action hovers: P(0) tau = 168.4842 J, no penalty.
        let out = e.step([0.0, 0.0, 0.7]).expect("step");
        assert_eq!(e.uav_position(), p);
        assert!((out.energy_j - 168.4842).abs() < 1e-3 && !out.penalised);
        // The paper's polar action flies the zero action 15 m due west.
        let mut e = empty_env(EnvConfig::default(), [500.0, 500.0]);
        e.step([0.0, 0.0, 0.0]).expect("step");
        let p = e.uav_position();
        assert!((p[0] - 485.0).abs() < 1e-9 && (p[1] - 500.0).abs() < 1e-9);
    }

    #[test]
    fn endurance_floor_by_hand() {
        // v_e = argmin P(v) = 10.212472 m/s, P(v_e) = 126.002722 W (golden-section search on
        // eq. 12 with the paper's constants, done independently in Python).
        let cfg = EnvConfig {
            action: Some(ActionMode::Velocity),
            min_speed: Some(MinSpeed::Endurance),
            ..EnvConfig::default()
        };
        let mut e = empty_env(cfg.clone(), [500.0, 500.0]);
        // (0.1, 0) asks for 3 m east: stretched to 10.212472 m.
        let out = e.step([0.1, 0.0, 0.0]).expect("step");
        let p = e.uav_position();
        assert!(
            (p[0] - 510.212472).abs() < 1e-5 && (p[1] - 500.0).abs() < 1e-12,
            "{p:?}"
        );
        assert!((out.energy_j - 126.002722).abs() < 1e-5, "{}", out.energy_j);
        // The zero move keeps the last heading (east) instead of hovering.
        let out = e.step([0.0, 0.0, 0.0]).expect("step");
        let p = e.uav_position();
        assert!(
            (p[0] - 520.424945).abs() < 1e-5 && (p[1] - 500.0).abs() < 1e-12,
            "{p:?}"
        );
        assert!((out.energy_j - 126.002722).abs() < 1e-5);
        // A move longer than v_e tau is flown as asked: 15 m north, P(15) = 138.5433 W.
        let out = e.step([0.0, 0.5, 0.0]).expect("step");
        let p = e.uav_position();
        assert!(
            (p[0] - 520.424945).abs() < 1e-5 && (p[1] - 515.0).abs() < 1e-9,
            "{p:?}"
        );
        assert!((out.energy_j - 138.5433).abs() < 1e-3);
        // The first slot's zero move flies east; the polar action's zero distance keeps its
        // own heading: a1 = -0.5 is theta = pi / 2, north.
        let mut e = empty_env(cfg.clone(), [500.0, 500.0]);
        e.step([0.0, 0.0, 0.0]).expect("step");
        assert!((e.uav_position()[0] - 510.212472).abs() < 1e-5);
        let polar = EnvConfig {
            action: Some(ActionMode::Polar),
            ..cfg
        };
        let mut e = empty_env(polar, [500.0, 500.0]);
        e.step([-0.5, -1.0, 0.0]).expect("step");
        let p = e.uav_position();
        assert!(
            (p[0] - 500.0).abs() < 1e-9 && (p[1] - 510.212472).abs() < 1e-5,
            "{p:?}"
        );
        // Direct control (the greedy baselines) is not floored: a zero move hovers.
        let mut e = empty_env(
            EnvConfig {
                min_speed: Some(MinSpeed::Endurance),
                ..EnvConfig::default()
            },
            [500.0, 500.0],
        );
        let out = e
            .step_direct(DirectControl {
                heading_rad: 0.0,
                distance_m: 0.0,
                serve: None,
            })
            .expect("step");
        assert!((out.energy_j - 168.4842).abs() < 1e-3);
    }

    #[test]
    fn clip_boundary_by_hand() {
        let clip = EnvConfig {
            boundary: Some(BoundaryMode::Clip),
            ..EnvConfig::default()
        };
        // Polar (a1, a2) = (0, 1): 30 m due west from x = 10. Clip stops at x = 0 after 10 m:
        // v = 10 m/s, P(10) = 126.029 W; 20 of 30 m were cut, so the penalty is 10 x 2/3.
        let mut e = empty_env(clip.clone(), [10.0, 500.0]);
        let out = e.step([0.0, 1.0, 0.0]).expect("step");
        assert_eq!(e.uav_position(), pos(0.0, 500.0));
        assert!(out.penalised);
        assert!((out.energy_j - 126.0291).abs() < 1e-3, "{}", out.energy_j);
        assert!((out.reward[0] - (-20.0 / 3.0)).abs() < 1e-9);
        assert!((out.reward[1] - (-126.0291 / 200.0 - 20.0 / 3.0)).abs() < 1e-5);
        assert_eq!(e.stats().penalised_slots, 1);
        // Against the wall, the same move is cut whole: the UAV hovers, the full W.
        let out = e.step([0.0, 1.0, 0.0]).expect("step");
        assert_eq!(e.uav_position(), pos(0.0, 500.0));
        assert!((out.reward[0] - (-10.0)).abs() < 1e-9);
        assert!((out.energy_j - 168.4842).abs() < 1e-3);
        // Diagonal: velocity (1, 1) from (990, 995) asks for 21.2132 m on each axis; y meets the
        // border first, at s = 5 / 21.2132 = 0.235702, at (995, 1000): 7.0711 m flown
        // (P(7.0711) = 132.199 W) and a share 0.764298 of W.
        let mut e = empty_env(
            EnvConfig {
                action: Some(ActionMode::Velocity),
                ..clip
            },
            [990.0, 995.0],
        );
        let out = e.step([1.0, 1.0, 0.0]).expect("step");
        let p = e.uav_position();
        assert!((p[0] - 995.0).abs() < 1e-9 && p[1] == 1000.0, "{p:?}");
        assert!((out.energy_j - 132.1992).abs() < 1e-3, "{}", out.energy_j);
        assert!((out.reward[0] - (-7.642977)).abs() < 1e-6);
        // The paper's rule on the same first move: hover, full penalty.
        let mut e = empty_env(EnvConfig::default(), [10.0, 500.0]);
        let out = e.step([0.0, 1.0, 0.0]).expect("step");
        assert_eq!(e.uav_position(), pos(10.0, 500.0));
        assert!((out.reward[0] - (-10.0)).abs() < 1e-12);
    }

    #[test]
    fn single_nearest_uploads_one_gd() {
        // Four GDs, all covered and with one task each; alpha = 1 would upload all four.
        let cfg = EnvConfig {
            area_m: [20.0, 20.0],
            gds: 4,
            arrival_prob: 1.0,
            slots: 2,
            alpha: Some(AlphaMode::SingleNearest),
            ..EnvConfig::default()
        };
        let mut e = env(&cfg, 2);
        e.reset(2);
        let nearest = e.nearest_eligible().expect("all are covered");
        e.step([0.0, -1.0, 1.0]).expect("step");
        assert_eq!(e.stats().uploaded, 1);
        for i in 0..4 {
            // The next slot's arrivals came after the upload: the nearest GD holds only its new
            // task, the others two.
            assert_eq!(
                e.buffered_tasks(i),
                if i == nearest { 1 } else { 2 },
                "GD {i}"
            );
        }
    }

    #[test]
    fn nearest_gd_and_log_bits_observation() {
        let cfg = EnvConfig {
            gds: 3,
            arrival_prob: 1.0,
            task_bits: crate::env::UniformRange { min: 3e6, max: 3e6 },
            observation: crate::env::ObservationOptions {
                nearest_gd: Some(true),
                bits_scale_bits: Some(5e6),
                bits: Some(BitsFeature::Log),
                gd_positions: None,
                gd_set: None,
            },
            ..EnvConfig::default()
        };
        let mut e = env(&cfg, 1);
        e.reset(1);
        e.gd_pos = vec![pos(590.0, 500.0), pos(500.0, 450.0), pos(900.0, 900.0)].into();
        e.uav = pos(500.0, 500.0);
        let mut obs = vec![0f32; e.obs_dim()];
        assert_eq!(obs.len(), 5 + 2 * 3 + 4);
        e.observe(&mut obs);
        // Each GD holds one 3 Mbit task: ln(1 + 3/5) = 0.470004.
        for i in 0..3 {
            assert!((obs[6 + 2 * i] - 0.470004).abs() < 1e-6);
        }
        // GD 1 is 50 m south: (0, -0.05), one exists, covered.
        assert_eq!(&obs[11..15], &[0.0, -0.05, 1.0, 1.0]);
        // Without GD 1's task the nearest with work is GD 0, 90 m east: still covered (the
        // coverage radius 100 tan(pi/4) is a hair under 100 m in floating point).
        e.gds.clear_gd(1);
        e.observe(&mut obs);
        assert_eq!(&obs[11..15], &[0.09, 0.0, 1.0, 1.0]);
        assert_eq!(obs[8], 0.0);
        // GD 2 alone: 400 m east and north, outside the coverage disc.
        e.gds.clear_gd(0);
        e.observe(&mut obs);
        assert_eq!(&obs[11..15], &[0.4, 0.4, 1.0, 0.0]);
        // No work anywhere: all zero.
        e.gds.clear_gd(2);
        e.observe(&mut obs);
        assert_eq!(&obs[11..15], &[0.0; 4]);
        // With the GD positions too, the nearest-GD block comes after them.
        let both = EnvConfig {
            observation: crate::env::ObservationOptions {
                gd_positions: Some(true),
                ..cfg.observation
            },
            ..cfg
        };
        let mut e = env(&both, 1);
        e.reset(1);
        let mut obs = vec![0f32; e.obs_dim()];
        assert_eq!(obs.len(), 5 + 4 * 3 + 4);
        e.observe(&mut obs);
        let p = e.uav_position();
        let g = e.gd_positions()[0];
        assert!((obs[11] as f64 - (g[0] - p[0]) / 1000.0).abs() < 1e-6);
        assert_eq!(obs[19], 1.0);
    }

    /// What the untrained policy does: the mean action a = 0, on the suite's evaluation
    /// episodes (map and episode seeds derived as the runner does), FCFS. Prints, per setting,
    /// f1, tasks completed, penalised slots, how many GDs upload per slot and the rate each gets.
    /// Also a "fly to the nearest GD with work" controller under each alpha mapping, to measure
    /// what interference costs a policy that flies well.
    /// `cargo test --release -p mecbench-sdk untrained_behaviour -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn untrained_behaviour_diagnostic() {
        use crate::rng::derive_seed;
        let paper = EnvConfig::default();
        // (setting, config, controller): 0 = the zero action, 1 = chase the nearest GD with
        // work with a3 = `a3`.
        let velocity = EnvConfig {
            action: Some(ActionMode::Velocity),
            ..paper.clone()
        };
        let single = EnvConfig {
            alpha: Some(AlphaMode::SingleNearest),
            ..velocity.clone()
        };
        let cases: Vec<(&str, EnvConfig, bool, f64)> = vec![
            ("paper, a = 0", paper.clone(), false, 0.0),
            ("velocity, a = 0", velocity.clone(), false, 0.0),
            (
                "chase, velocity, alpha 0.5 (a3 = 0)",
                velocity.clone(),
                true,
                0.0,
            ),
            (
                "chase, velocity, alpha 0.1 (a3 = -0.8)",
                velocity.clone(),
                true,
                -0.8,
            ),
            (
                "chase, velocity, alpha 1 (a3 = 1)",
                velocity.clone(),
                true,
                1.0,
            ),
            ("chase, velocity, single-nearest", single, true, 0.0),
        ];
        for (name, cfg, chase, a3) in cases {
            for seed in [1u64, 2] {
                let mut e = env(&cfg, derive_seed(seed, "map", 0));
                let (mut f1, mut done, mut pen, mut up_slots, mut up_gds) = (0.0, 0, 0, 0, 0);
                let (mut multi_slots, mut rate_sum, mut rate_n, mut first_pen_s) = (0, 0.0, 0, 0.0);
                let mut saturated = 0;
                let eps = 5;
                for ep in 0..eps {
                    e.reset(derive_seed(seed, "eval", ep));
                    let mut reached = false;
                    while !e.is_done() {
                        let a = if chase {
                            match e.nearest_with_work() {
                                Some((d, i)) if d > 1e-9 => {
                                    let g = e.gd_pos[i];
                                    let s = (d / 30.0).min(1.0) / d;
                                    [(g[0] - e.uav[0]) * s, (g[1] - e.uav[1]) * s, a3]
                                }
                                _ => [0.0, 0.0, a3],
                            }
                        } else {
                            [0.0, 0.0, a3]
                        };
                        // Who uploads this slot, and at what rate (the paper's selection).
                        let alpha = (a[2] + 1.0) / 2.0;
                        let mut el: Vec<(f64, f64, usize)> = (0..e.gd_pos.len())
                            .filter(|&i| e.is_eligible(i))
                            .map(|i| {
                                let h = e.gds.front(i).expect("eligible");
                                (h.generated_s, e.horizontal_distance(i), i)
                            })
                            .collect();
                        el.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
                        let k = if cfg.alpha_mode() == AlphaMode::SingleNearest {
                            el.len().min(1)
                        } else {
                            el.len()
                                .min((alpha * cfg.gds as f64 + 0.5).floor() as usize)
                        };
                        if k > 0 {
                            let sig: Vec<f64> = if cfg.alpha_mode() == AlphaMode::SingleNearest {
                                vec![e.phys.gain(el.iter().map(|x| x.1).fold(f64::MAX, f64::min))]
                            } else {
                                el[..k].iter().map(|x| e.phys.gain(x.1)).collect()
                            };
                            let total: f64 = sig.iter().sum();
                            for g in &sig {
                                rate_sum += e.phys.rate_bps(0.1 * g, 0.1 * (total - g));
                                rate_n += 1;
                            }
                            up_slots += 1;
                            up_gds += k;
                            multi_slots += usize::from(k > 1);
                        }
                        // How many GDs' buffered-bits feature sits at the paper's 20 Mbit clip.
                        saturated += (0..e.gds.gds()).filter(|&i| e.gds.bits(i) >= 20e6).count();
                        let out = e.step(a).expect("step");
                        pen += usize::from(out.penalised);
                        if !reached && out.penalised {
                            reached = true;
                            first_pen_s += e.slot as f64;
                        }
                    }
                    f1 += e.stats().f1_task_s;
                    done += e.stats().completed;
                }
                let n = eps as f64;
                println!(
                    "{name} | seed {seed} | f1 {:.0} | completed {:.1} | penalised {:.1} | \
                     upload slots {:.1} | GDs per upload slot {:.2} | slots with >1 GD {:.1} | \
                     mean rate {:.1} Mbit/s | first penalised slot (mean, 0 if none) {:.1} | \
                     GD-slots with bits >= 20 Mbit {:.1}%",
                    f1 / n,
                    done as f64 / n,
                    pen as f64 / n,
                    up_slots as f64 / n,
                    up_gds as f64 / up_slots.max(1) as f64,
                    multi_slots as f64 / n,
                    rate_sum / rate_n.max(1) as f64 / 1e6,
                    first_pen_s / n,
                    100.0 * saturated as f64 / (n * cfg.slots as f64 * cfg.gds as f64)
                );
            }
        }
    }
}
