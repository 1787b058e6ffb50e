//! The environment's configuration: every constant of env-model.md section 1, with the preset
//! `paper` as default. Values are in SI units unless the field name says otherwise.

use super::gd_action::{GdPick, GdRank};
use crate::validate;
use serde::{Deserialize, Serialize};

/// The most GDs an environment may have. Memory, on the 24 GiB, 2-core machine the harness is
/// sized for: the simulator holds about 100 bytes per GD per cell, but a learner's observation
/// has 2 values per GD (4 with `observe_gd_positions`), so at 100,000 GDs one first layer of 256
/// units is already 51 M weights (about 200 MB, several times over with critics and Adam's
/// moments), for every policy of a population.
pub const MAX_GDS: usize = 100_000;

/// The most slots an episode may have. The first episode's path is recorded (16 bytes a slot,
/// about 40 more in `runs.jsonl`), so 10^8 slots is several GB per cell; `bench validate`
/// estimates the whole suite's memory against the machine's.
pub const MAX_SLOTS: usize = 100_000_000;

/// The highest flight altitude H (m). Low-altitude UAVs fly at some hundred metres; 10 km is
/// above any rotary-wing UAV's ceiling, and a far larger H only overflows the channel and the
/// plots' axes.
pub const MAX_ALTITUDE_M: f64 = 10_000.0;

/// The longest side of the area (m): 100 km is beyond a rotary-wing UAV's range; larger maps
/// only make the trajectories' geometry and the plots' axes degenerate.
pub const MAX_AREA_SIDE_M: f64 = 100_000.0;

/// The longest slot tau (s): one hour. The model assumes the UAV's position is constant within
/// a slot, so slots are seconds long; far longer ones overflow a slot's flight and energy.
pub const MAX_SLOT_S: f64 = 3_600.0;

/// The highest maximum speed v_max (m/s): the speed of sound, well above any rotary-wing UAV.
pub const MAX_SPEED_MPS: f64 = 340.0;

/// `v` for a message: plain when moderate, in exponent form when huge or tiny.
fn num(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// The size and physical limits of [`EnvConfig::check`], as (field, message).
fn check_limits(c: &EnvConfig) -> Result<(), (String, String)> {
    // (field, over its limit, value, limit, why), checked in this order.
    let limits = [
        (
            "gds",
            c.gds > MAX_GDS,
            c.gds.to_string(),
            format!("{MAX_GDS} GDs"),
            "memory: a learner's observation and networks grow with every GD; 24 GiB machine",
        ),
        (
            "slots",
            c.slots > MAX_SLOTS,
            c.slots.to_string(),
            format!("{MAX_SLOTS} slots"),
            "memory: every cell records its first episode's path, slot by slot",
        ),
        (
            "altitude_m",
            c.altitude_m > MAX_ALTITUDE_M,
            num(c.altitude_m),
            format!("{MAX_ALTITUDE_M} m"),
            "a UAV's altitude lies within (0, 10 km]",
        ),
        (
            "area_m",
            c.area_m.iter().any(|&x| x > MAX_AREA_SIDE_M),
            format!("[{}, {}]", num(c.area_m[0]), num(c.area_m[1])),
            format!("{MAX_AREA_SIDE_M} m a side"),
            "beyond a rotary-wing UAV's range",
        ),
        (
            "slot_s",
            c.slot_s > MAX_SLOT_S,
            num(c.slot_s),
            format!("{MAX_SLOT_S} s"),
            "the UAV's position is taken as constant within a slot",
        ),
        (
            "max_speed_mps",
            c.max_speed_mps > MAX_SPEED_MPS,
            num(c.max_speed_mps),
            format!("{MAX_SPEED_MPS} m/s"),
            "the speed of sound, above any rotary-wing UAV",
        ),
    ];
    match limits.into_iter().find(|l| l.1) {
        Some((k, _, v, limit, why)) => Err((
            k.to_string(),
            format!("{k} = {v} is over the limit of {limit} ({why})"),
        )),
        None => Ok(()),
    }
}

/// The named base configuration; every field may be overridden.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// env-model.md section 1.
    #[default]
    Paper,
    /// The paper's constants with the departures of env-model.md section 4 that the diagnosis
    /// in docs/design.md shows matter (see [`Departures::of`]).
    Learnable,
    /// `learnable` with `action: gd-speed`: a1 picks the next GD, a2 the speed (docs/design.md,
    /// "Learned fronts that reach the fast end", the action lever).
    LearnableGd,
    /// `learnable` with an uneven load, [`Uneven::PRESET`]: `load: {hot: 3, hot_prob: 0.8,
    /// cold_prob: 0.2, moving: true}` (env-model.md section 4).
    Uneven,
}

/// The uneven load of `load` (env-model.md section 4): `hot` of the N GDs generate a task in a
/// slot with probability `hot_prob`, the others with `cold_prob`, in place of the paper's
/// `arrival_prob` for every GD. Which GDs are hot is drawn from the environment's own stream
/// `gd-load` (of the episode seed at every reset with `moving: true`, else of the map seed,
/// once with the map); the other streams' draws are unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uneven {
    /// How many GDs are hot (at most `gds`).
    pub hot: usize,
    /// A hot GD's probability of generating a task in a slot.
    #[serde(deserialize_with = "validate::probability")]
    pub hot_prob: f64,
    /// Every other GD's probability of generating a task in a slot.
    #[serde(deserialize_with = "validate::probability")]
    pub cold_prob: f64,
    /// Redraw the hot GDs at every reset (episode) when true; else draw them once, with the map.
    #[serde(default)]
    pub moving: bool,
}

impl Uneven {
    /// The load of `preset: uneven`: 3 hot GDs at 0.8, the others at 0.2, redrawn every episode.
    pub const PRESET: Uneven = Uneven {
        hot: 3,
        hot_prob: 0.8,
        cold_prob: 0.2,
        moving: true,
    };
}

/// Which environment a suite runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EnvKind {
    /// The UAV-MEC simulator (every other field of [`EnvConfig`] applies).
    #[default]
    UavMec,
    /// Gymnasium's Pendulum-v1, to validate learners (only `pendulum_objectives` applies).
    Pendulum,
}

/// The propagation environment of Al-Hourani et al. (2014), setting `los_a`, `los_b`,
/// `eta_los_db`, `eta_nlos_db` unless those are given.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Propagation {
    /// a 4.88, b 0.43, eta 0.1 / 21 dB (the paper's pair).
    #[default]
    Suburban,
    /// a 9.61, b 0.16, eta 1.0 / 20 dB.
    Urban,
    /// a 12.08, b 0.11, eta 1.6 / 23 dB.
    DenseUrban,
    /// a 27.23, b 0.08, eta 2.3 / 34 dB.
    HighRise,
}

impl Propagation {
    /// (a, b, eta_LoS dB, eta_NLoS dB).
    pub fn parameters(self) -> (f64, f64, f64, f64) {
        match self {
            Propagation::Suburban => (4.88, 0.43, 0.1, 21.0),
            Propagation::Urban => (9.61, 0.16, 1.0, 20.0),
            Propagation::DenseUrban => (12.08, 0.11, 1.6, 23.0),
            Propagation::HighRise => (27.23, 0.08, 2.3, 34.0),
        }
    }
}

/// A uniform distribution over [min, max].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct UniformRange {
    /// Lower bound.
    pub min: f64,
    /// Upper bound (>= min).
    pub max: f64,
}

impl<'de> Deserialize<'de> for UniformRange {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Raw {
            min: f64,
            max: f64,
        }
        let r = Raw::deserialize(d)?;
        if !(r.min.is_finite() && r.max.is_finite() && r.min > 0.0 && r.min <= r.max) {
            return Err(serde::de::Error::custom(format!(
                "needs finite 0 < min <= max, got min {} and max {}",
                r.min, r.max
            )));
        }
        Ok(UniformRange {
            min: r.min,
            max: r.max,
        })
    }
}

/// The UAV-MEC environment's configuration (env-model.md section 1). `Default` is the preset
/// `paper`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// The environment: `uav-mec` (default) or `pendulum`.
    pub kind: EnvKind,
    /// Pendulum only: 1 objective (Gymnasium's reward) or 2 (swing-up cost, torque energy).
    pub pendulum_objectives: usize,
    /// The base configuration the other fields override.
    pub preset: Preset,
    /// Area width and height x_max, y_max (m).
    #[serde(deserialize_with = "validate::positive_pair")]
    pub area_m: [f64; 2],
    /// Flight altitude H (m).
    #[serde(deserialize_with = "validate::positive")]
    pub altitude_m: f64,
    /// Maximum speed v_max (m/s).
    #[serde(deserialize_with = "validate::positive")]
    pub max_speed_mps: f64,
    /// Slot length tau (s).
    #[serde(deserialize_with = "validate::positive")]
    pub slot_s: f64,
    /// Slots per episode T.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub slots: usize,
    /// Number of ground devices N.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub gds: usize,
    /// Half-aperture angle from nadir theta_max (rad); coverage radius is H tan(theta_max).
    #[serde(deserialize_with = "validate::positive")]
    pub max_elevation_off_nadir_rad: f64,
    /// Uplink bandwidth B (Hz).
    #[serde(deserialize_with = "validate::positive")]
    pub bandwidth_hz: f64,
    /// Carrier frequency f (Hz).
    #[serde(deserialize_with = "validate::positive")]
    pub carrier_hz: f64,
    /// Propagation environment for the LoS model's defaults.
    pub propagation: Propagation,
    /// LoS model parameter a (from `propagation` if absent).
    pub los_a: Option<f64>,
    /// LoS model parameter b (from `propagation` if absent).
    pub los_b: Option<f64>,
    /// Excess path loss in LoS (dB; from `propagation` if absent).
    pub eta_los_db: Option<f64>,
    /// Excess path loss in NLoS (dB; from `propagation` if absent).
    pub eta_nlos_db: Option<f64>,
    /// GD transmit power P_tran (W).
    #[serde(deserialize_with = "validate::positive")]
    pub tx_power_w: f64,
    /// Total noise power sigma^2 over the band (dBm).
    #[serde(deserialize_with = "validate::finite")]
    pub noise_power_dbm: f64,
    /// UAV receive power P_RX (W).
    #[serde(deserialize_with = "validate::non_negative")]
    pub rx_power_w: f64,
    /// Effective switched capacitance kappa of the UAV's CPU.
    #[serde(deserialize_with = "validate::non_negative")]
    pub kappa: f64,
    /// UAV CPU frequency f_U (cycles/s).
    #[serde(deserialize_with = "validate::positive")]
    pub cpu_hz: f64,
    /// Task size O (bits), uniform.
    pub task_bits: UniformRange,
    /// Computing density mu (cycles/bit), uniform.
    pub cycles_per_bit: UniformRange,
    /// Probability that a GD generates a task in a slot, p.
    #[serde(deserialize_with = "validate::probability")]
    pub arrival_prob: f64,
    /// Air density rho (kg/m^3).
    #[serde(deserialize_with = "validate::non_negative")]
    pub air_density: f64,
    /// Rotor disc area A (m^2).
    #[serde(deserialize_with = "validate::non_negative")]
    pub rotor_area_m2: f64,
    /// Rotor solidity s.
    #[serde(deserialize_with = "validate::non_negative")]
    pub solidity: f64,
    /// Fuselage drag ratio d0.
    #[serde(deserialize_with = "validate::non_negative")]
    pub drag_ratio: f64,
    /// Blade profile power in hover P1 (W).
    #[serde(deserialize_with = "validate::non_negative")]
    pub blade_power_w: f64,
    /// Induced power in hover P2 (W).
    #[serde(deserialize_with = "validate::non_negative")]
    pub induced_power_w: f64,
    /// Rotor blade tip speed v_tip (m/s).
    #[serde(deserialize_with = "validate::positive")]
    pub tip_speed_mps: f64,
    /// Mean rotor induced velocity in hover v0 (m/s).
    #[serde(deserialize_with = "validate::positive")]
    pub hover_induced_velocity_mps: f64,
    /// Penalty W for a move that leaves the area, in scaled reward units, added to each component.
    #[serde(deserialize_with = "validate::non_negative")]
    pub penalty: f64,
    /// Delay scale D_ref of the reward (task-s).
    #[serde(deserialize_with = "validate::positive")]
    pub delay_scale: f64,
    /// Energy scale E_ref of the reward (J).
    #[serde(deserialize_with = "validate::positive")]
    pub energy_scale: f64,
    /// Run the UAV queue empty after the horizon (compute only) for exact per-task delays.
    pub drain: bool,
    /// Append each GD's position relative to the UAV to the observation.
    pub observe_gd_positions: bool,
    /// Speed of light c (m/s).
    #[serde(deserialize_with = "validate::positive")]
    pub speed_of_light_mps: f64,
    /// How the action's first components move the UAV (from `preset` if absent).
    pub action: Option<ActionMode>,
    /// How `action: gd-speed` ranks the GDs a1 picks from (`oldest` if absent). Only written
    /// out (and resolved) under `gd-speed`, so that the other actions' configurations, and the
    /// cell hashes made from them, stay as they were.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gd_rank: Option<GdRank>,
    /// When `action: gd-speed`'s a1 (or `gd-score`'s scores) picks a new GD (`on-arrival` if
    /// absent). Written out only under `gd-speed` and `gd-score`, as `gd_rank`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gd_pick: Option<GdPick>,
    /// What a move that would leave the area does (from `preset` if absent).
    pub boundary: Option<BoundaryMode>,
    /// How the action's alpha picks the GDs that upload (from `preset` if absent).
    pub alpha: Option<AlphaMode>,
    /// The shortest move an action flies (from `preset` if absent).
    pub min_speed: Option<MinSpeed>,
    /// Extra and rescaled observation features (each from `preset` if absent).
    pub observation: ObservationOptions,
    /// An uneven load in place of `arrival_prob` for every GD ([`Uneven`]; from `preset` if
    /// absent, and then none but under `preset: uneven`). Written out only when in force, so
    /// that the uniform load's configurations and cell hashes stay as they were.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub load: Option<Uneven>,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            kind: EnvKind::UavMec,
            pendulum_objectives: 1,
            preset: Preset::Paper,
            area_m: [1000.0, 1000.0],
            altitude_m: 100.0,
            max_speed_mps: 30.0,
            slot_s: 1.0,
            slots: 300,
            gds: 10,
            max_elevation_off_nadir_rad: std::f64::consts::FRAC_PI_4,
            bandwidth_hz: 10e6,
            carrier_hz: 2e9,
            propagation: Propagation::Suburban,
            los_a: None,
            los_b: None,
            eta_los_db: None,
            eta_nlos_db: None,
            tx_power_w: 0.1,
            noise_power_dbm: -100.0,
            rx_power_w: 0.1,
            kappa: 1e-28,
            cpu_hz: 3e9,
            task_bits: UniformRange { min: 1e6, max: 5e6 },
            cycles_per_bit: UniformRange {
                min: 100.0,
                max: 200.0,
            },
            arrival_prob: 0.5,
            air_density: 1.225,
            rotor_area_m2: 0.503,
            solidity: 0.05,
            drag_ratio: 0.6,
            blade_power_w: 79.8563,
            induced_power_w: 88.6279,
            tip_speed_mps: 120.0,
            hover_induced_velocity_mps: 4.03,
            penalty: 10.0,
            delay_scale: 500.0,
            energy_scale: 200.0,
            drain: false,
            observe_gd_positions: false,
            speed_of_light_mps: 3e8,
            action: None,
            gd_rank: None,
            gd_pick: None,
            boundary: None,
            alpha: None,
            min_speed: None,
            observation: ObservationOptions::default(),
            load: None,
        }
    }
}

impl EnvConfig {
    /// The configuration with the LoS parameters filled in from `propagation`.
    pub fn resolved(&self) -> EnvConfig {
        let (a, b, el, en) = self.propagation.parameters();
        let mut c = self.clone();
        c.los_a.get_or_insert(a);
        c.los_b.get_or_insert(b);
        c.eta_los_db.get_or_insert(el);
        c.eta_nlos_db.get_or_insert(en);
        c.action = Some(self.action_mode());
        let gd = self.action_mode() == ActionMode::GdSpeed;
        c.gd_rank = gd.then(|| self.gd_rank_mode());
        c.gd_pick = self.action_mode().picks_gd().then(|| self.gd_pick_mode());
        c.boundary = Some(self.boundary_mode());
        c.alpha = Some(self.alpha_mode());
        c.min_speed = Some(self.min_speed_mode());
        c.observation = ObservationOptions {
            gd_positions: Some(self.observes_gd_positions()),
            nearest_gd: Some(self.observes_nearest_gd()),
            bits_scale_bits: Some(self.bits_scale_bits()),
            bits: Some(self.bits_feature()),
            gd_set: self.observes_gd_set().then_some(true),
        };
        c.load = self.load_mode();
        c
    }

    /// Checks the constraints that span several fields, and the size and physical limits
    /// ([`MAX_GDS`], [`MAX_SLOTS`], [`MAX_ALTITUDE_M`], [`MAX_AREA_SIDE_M`],
    /// [`MAX_SLOT_S`]). The message names the field.
    pub fn check(&self) -> Result<(), (String, String)> {
        check_limits(self)?;
        if self.action_mode() == ActionMode::GdScore && self.gd_rank.is_some() {
            return Err((
                "gd_rank".into(),
                "has no meaning under `action: gd-score` (the scores a_1..a_N pick the GD, \
                 highest first): leave it out, or use `action: gd-speed`"
                    .into(),
            ));
        }
        if let Some(l) = self.load_mode() {
            if l.hot > self.gds {
                return Err((
                    "load.hot".into(),
                    format!(
                        "{} hot GDs are more than the {} GDs (`gds`)",
                        l.hot, self.gds
                    ),
                ));
            }
            for (k, p) in [
                ("load.hot_prob", l.hot_prob),
                ("load.cold_prob", l.cold_prob),
            ] {
                if !(0.0..=1.0).contains(&p) {
                    return Err((
                        k.into(),
                        format!("must be a probability in [0, 1], got {p}"),
                    ));
                }
            }
        }
        if self.action_mode() == ActionMode::GdSpeed
            && self.gd_rank_mode() == GdRank::Tour
            && self.gds > crate::geometry::MAX_TOUR_GDS
        {
            return Err((
                "gds".into(),
                format!(
                    "{} GDs are over `gd_rank: tour`'s limit of {} GDs (time: the tour's 2-opt, \
                     about n^3 work, runs at every reset)",
                    self.gds,
                    crate::geometry::MAX_TOUR_GDS
                ),
            ));
        }
        if !(1..=2).contains(&self.pendulum_objectives) {
            return Err((
                "pendulum_objectives".into(),
                format!("must be 1 or 2, got {}", self.pendulum_objectives),
            ));
        }
        if self.max_elevation_off_nadir_rad >= std::f64::consts::FRAC_PI_2 {
            return Err((
                "max_elevation_off_nadir_rad".into(),
                format!(
                    "must be below pi/2, got {}",
                    self.max_elevation_off_nadir_rad
                ),
            ));
        }
        if self.observe_gd_positions && self.observation.gd_positions == Some(false) {
            return Err((
                "observation.gd_positions".into(),
                "is false while observe_gd_positions is true: give one of them".into(),
            ));
        }
        for (k, v) in [
            ("los_a", self.los_a),
            ("los_b", self.los_b),
            ("eta_los_db", self.eta_los_db),
            ("eta_nlos_db", self.eta_nlos_db),
        ] {
            if let Some(x) = v {
                if !x.is_finite() || (k.starts_with("los") && x <= 0.0) {
                    return Err((k.into(), format!("must be a finite number > 0, got {x}")));
                }
            }
        }
        Ok(())
    }

    /// Number of objectives of the environment.
    pub fn num_objectives(&self) -> usize {
        match self.kind {
            EnvKind::UavMec => 2,
            EnvKind::Pendulum => self.pendulum_objectives,
        }
    }

    /// Number of observation values: 5 + 2N, plus 2N with the GD positions
    /// (`observe_gd_positions` or `observation.gd_positions`), plus 4 with
    /// `observation.nearest_gd`, plus 6N with `observation.gd_set` (the last 6N values).
    pub fn obs_dim(&self) -> usize {
        5 + if self.observes_gd_positions() { 4 } else { 2 } * self.gds
            + if self.observes_nearest_gd() { 4 } else { 0 }
            + if self.observes_gd_set() {
                crate::env::GD_SET_ROW * self.gds
            } else {
                0
            }
    }

    /// Number of action values: N + 2 under `action: gd-score` (a score per GD, the speed,
    /// alpha), else 3 (1 for `kind: pendulum`).
    pub fn act_dim(&self) -> usize {
        match self.kind {
            EnvKind::Pendulum => 1,
            EnvKind::UavMec if self.action_mode() == ActionMode::GdScore => self.gds + 2,
            EnvKind::UavMec => 3,
        }
    }
}

/// How the action's first two components (a1, a2) move the UAV.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActionMode {
    /// The paper's: heading theta = pi (a1 + 1), distance d_max (a2 + 1) / 2. The zero action
    /// flies d_max / 2 due west.
    #[default]
    Polar,
    /// A displacement: d_max (a1, a2), scaled back onto the unit disc when |(a1, a2)| > 1. The
    /// zero action hovers.
    Velocity,
    /// a1 picks the GD to fly to among those with work outside the coverage disc, ranked by
    /// `gd_rank`; a2 the speed in [v_min, v_max], v_min the floor of `min_speed`; the UAV flies
    /// straight at the GD and stops over it (module `gd_action`, env-model.md section 4).
    GdSpeed,
    /// N + 2 components: a_1..a_N one score per GD, the target the candidate (as `gd-speed`'s)
    /// with the highest score (NaN reads as -infinity, ties by the lowest GD index, scores not
    /// clipped); a_{N+1} the speed and a_{N+2} alpha, as `gd-speed`'s a2 and a3; the move as
    /// `gd-speed`'s (module `gd_action`, env-model.md section 4).
    GdScore,
}

impl ActionMode {
    /// True for the actions that fly to a picked GD (`gd-speed`, `gd-score`), which `gd_pick`
    /// applies to.
    pub fn picks_gd(self) -> bool {
        matches!(self, ActionMode::GdSpeed | ActionMode::GdScore)
    }
}

/// What happens to a move that would leave the area.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundaryMode {
    /// The paper's: the UAV hovers (v = 0) and the slot costs the penalty W on each component.
    #[default]
    HoverPenalty,
    /// The move stops where it meets the border; the speed is the distance actually flown, and
    /// the penalty is W x (cut distance / requested distance).
    Clip,
}

/// How the action's alpha = (a3 + 1) / 2 picks the GDs that upload in a slot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlphaMode {
    /// The paper's: k = min(|E_t|, round(alpha N)) eligible GDs, oldest head task first.
    #[default]
    Fraction,
    /// The nearest eligible GD uploads alone (as the greedy baselines serve); a3 is ignored.
    SingleNearest,
}

/// The shortest move an action (not direct control) flies in a slot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MinSpeed {
    /// The paper's: any distance in [0, d_max], so an action may hover (P(0) = 168.5 W).
    #[default]
    Zero,
    /// A move shorter than v_e tau is stretched to v_e tau along its heading, v_e the
    /// max-endurance speed argmin P(v) (10.2 m/s, P = 126.0 W with the paper's constants); the
    /// zero move of `velocity` keeps the previous slot's heading (east in the first slot). The
    /// UAV never flies slower than v_e: hovering costs 34% more power than the slowest-burning
    /// flight, and flying back and forth over a GD stays inside its 100 m coverage disc.
    Endurance,
}

/// How the buffered bits of a GD enter the observation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BitsFeature {
    /// The paper's: min(bits / scale, 1).
    #[default]
    Clip,
    /// ln(1 + bits / scale), unbounded, so it never saturates.
    Log,
}

/// Observation features beyond env-model.md's "Observation". A field left out takes the
/// preset's value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationOptions {
    /// Append each GD's position relative to the UAV (2N values), as `observe_gd_positions`.
    pub gd_positions: Option<bool>,
    /// Append 4 values for the nearest GD with a buffered task: dx / x_max, dy / y_max, 1 (one
    /// exists), 1 if inside the coverage disc; all 0 when no GD has work.
    pub nearest_gd: Option<bool>,
    /// The scale of the buffered-bits feature (bits; the paper's 20 Mbit).
    #[serde(deserialize_with = "positive_opt")]
    pub bits_scale_bits: Option<f64>,
    /// `clip` (the paper's) or `log`.
    pub bits: Option<BitsFeature>,
    /// Append one row of 6 values per GD, in GD order, as the last 6N values of the observation
    /// (after everything else): (x_i - x) / x_max, (y_i - y) / y_max, the head task's age
    /// feature, the buffered-bits feature (both as in the base observation), 1 if GD i lies
    /// in the coverage disc (else 0), and 1 if GD i is the current target of `gd-speed` or
    /// `gd-score` (the last slot's, which `on-arrival` keeps while it is a candidate; else 0).
    /// False when absent; written out only when true.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gd_set: Option<bool>,
}

/// An optional finite number > 0: absent or `null` (as a results folder's
/// `suite.resolved.yaml` writes a method's own `env:` field left out) is `None`.
fn positive_opt<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    /// [`validate::positive`] on the value, when there is one.
    struct Positive(f64);
    impl<'de> Deserialize<'de> for Positive {
        fn deserialize<D2: serde::Deserializer<'de>>(d: D2) -> Result<Self, D2::Error> {
            validate::positive(d).map(Positive)
        }
    }
    Ok(Option::<Positive>::deserialize(d)?.map(|p| p.0))
}

/// The departures from the paper a preset sets when the suite leaves them out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Departures {
    /// See [`EnvConfig::action`].
    pub action: ActionMode,
    /// See [`EnvConfig::boundary`].
    pub boundary: BoundaryMode,
    /// See [`EnvConfig::alpha`].
    pub alpha: AlphaMode,
    /// See [`EnvConfig::min_speed`].
    pub min_speed: MinSpeed,
    /// See [`ObservationOptions::gd_positions`].
    pub gd_positions: bool,
    /// See [`ObservationOptions::nearest_gd`].
    pub nearest_gd: bool,
    /// See [`ObservationOptions::bits_scale_bits`].
    pub bits_scale_bits: f64,
    /// See [`ObservationOptions::bits`].
    pub bits: BitsFeature,
    /// See [`EnvConfig::load`].
    pub load: Option<Uneven>,
}

impl Departures {
    /// The preset's values: none for `paper`; for `learnable` the departures of
    /// docs/design.md, "Why the learners stall on UAV-MEC (measured)"; `learnable-gd` is
    /// `learnable` with `action: gd-speed`; `uneven` is `learnable` with [`Uneven::PRESET`].
    pub fn of(preset: Preset) -> Departures {
        match preset {
            Preset::Paper => Departures {
                action: ActionMode::Polar,
                boundary: BoundaryMode::HoverPenalty,
                alpha: AlphaMode::Fraction,
                min_speed: MinSpeed::Zero,
                gd_positions: false,
                nearest_gd: false,
                bits_scale_bits: 20e6,
                bits: BitsFeature::Clip,
                load: None,
            },
            Preset::Learnable => Departures {
                action: ActionMode::Velocity,
                boundary: BoundaryMode::Clip,
                alpha: AlphaMode::Fraction,
                min_speed: MinSpeed::Endurance,
                gd_positions: true,
                nearest_gd: true,
                bits_scale_bits: 5e6,
                bits: BitsFeature::Log,
                load: None,
            },
            Preset::LearnableGd => Departures {
                action: ActionMode::GdSpeed,
                ..Departures::of(Preset::Learnable)
            },
            Preset::Uneven => Departures {
                load: Some(Uneven::PRESET),
                ..Departures::of(Preset::Learnable)
            },
        }
    }
}

impl EnvConfig {
    /// The departures of this configuration's preset ([`Departures::of`]).
    pub fn departures(&self) -> Departures {
        Departures::of(self.preset)
    }

    /// The action parameterisation in force (`action`, else the preset's).
    pub fn action_mode(&self) -> ActionMode {
        self.action.unwrap_or(self.departures().action)
    }

    /// The rank of `action: gd-speed` in force (`gd_rank`, else `oldest`).
    pub fn gd_rank_mode(&self) -> GdRank {
        self.gd_rank.unwrap_or_default()
    }

    /// When `action: gd-speed` picks a new GD (`gd_pick`, else `on-arrival`).
    pub fn gd_pick_mode(&self) -> GdPick {
        self.gd_pick.unwrap_or_default()
    }

    /// The boundary rule in force (`boundary`, else the preset's).
    pub fn boundary_mode(&self) -> BoundaryMode {
        self.boundary.unwrap_or(self.departures().boundary)
    }

    /// The alpha mapping in force (`alpha`, else the preset's).
    pub fn alpha_mode(&self) -> AlphaMode {
        self.alpha.unwrap_or(self.departures().alpha)
    }

    /// The shortest move in force (`min_speed`, else the preset's).
    pub fn min_speed_mode(&self) -> MinSpeed {
        self.min_speed.unwrap_or(self.departures().min_speed)
    }

    /// True when the observation carries the GD positions (`observe_gd_positions`, or
    /// `observation.gd_positions`, else the preset's).
    pub fn observes_gd_positions(&self) -> bool {
        self.observe_gd_positions
            || self
                .observation
                .gd_positions
                .unwrap_or(self.departures().gd_positions)
    }

    /// True when the observation carries the nearest GD with work.
    pub fn observes_nearest_gd(&self) -> bool {
        let o = &self.observation;
        o.nearest_gd.unwrap_or(self.departures().nearest_gd)
    }

    /// The scale of the buffered-bits feature (bits).
    pub fn bits_scale_bits(&self) -> f64 {
        let o = &self.observation;
        o.bits_scale_bits
            .unwrap_or(self.departures().bits_scale_bits)
    }

    /// How the buffered bits are scaled.
    pub fn bits_feature(&self) -> BitsFeature {
        self.observation.bits.unwrap_or(self.departures().bits)
    }

    /// True when the observation ends with the 6N values of `observation.gd_set`.
    pub fn observes_gd_set(&self) -> bool {
        self.observation.gd_set.unwrap_or(false)
    }

    /// The uneven load in force (`load`, else the preset's; `None`: the paper's uniform
    /// `arrival_prob`).
    pub fn load_mode(&self) -> Option<Uneven> {
        self.load.or(self.departures().load)
    }
}

#[cfg(test)]
mod departure_tests {
    use super::*;

    fn parse(text: &str) -> Result<EnvConfig, serde_yaml::Error> {
        serde_yaml::from_str(text)
    }

    #[test]
    fn paper_preset_has_no_departure() {
        let c = EnvConfig::default().resolved();
        assert_eq!(c.action, Some(ActionMode::Polar));
        assert_eq!(c.boundary, Some(BoundaryMode::HoverPenalty));
        assert_eq!(c.alpha, Some(AlphaMode::Fraction));
        assert_eq!(c.observation.gd_positions, Some(false));
        assert_eq!(c.observation.nearest_gd, Some(false));
        assert_eq!(c.observation.bits_scale_bits, Some(20e6));
        assert_eq!(c.observation.bits, Some(BitsFeature::Clip));
        assert_eq!(c.min_speed, Some(MinSpeed::Zero));
        assert_eq!(c.obs_dim(), 5 + 2 * 10);
    }

    #[test]
    fn learnable_preset_and_an_override() {
        let c = parse("preset: learnable").expect("parses").resolved();
        assert_eq!(c.action, Some(ActionMode::Velocity));
        assert_eq!(c.boundary, Some(BoundaryMode::Clip));
        assert_eq!(c.alpha, Some(AlphaMode::Fraction));
        assert_eq!(c.min_speed, Some(MinSpeed::Endurance));
        assert_eq!(c.obs_dim(), 5 + 4 * 10 + 4);
        // The paper's constants are kept.
        assert_eq!(c.area_m, [1000.0, 1000.0]);
        assert_eq!(c.penalty, 10.0);
        // A field given in the suite wins over the preset; the others keep the preset's.
        let c = parse(
            "preset: learnable\naction: polar\nobservation: {bits: clip, gd_positions: false}",
        )
        .expect("parses");
        assert_eq!(c.action_mode(), ActionMode::Polar);
        assert_eq!(c.boundary_mode(), BoundaryMode::Clip);
        assert_eq!(c.bits_feature(), BitsFeature::Clip);
        assert_eq!(c.bits_scale_bits(), 5e6);
        assert!(!c.observes_gd_positions() && c.observes_nearest_gd());
        assert_eq!(c.obs_dim(), 5 + 2 * 10 + 4);
        // Resolving twice changes nothing (suite.resolved.yaml runs again as a suite).
        let r = c.resolved();
        let again: EnvConfig = parse(&serde_yaml::to_string(&r).expect("yaml")).expect("parses");
        assert_eq!(again.resolved(), r);
        // The paper preset with one departure.
        let c = parse("boundary: clip").expect("parses");
        assert_eq!(c.boundary_mode(), BoundaryMode::Clip);
        assert_eq!(c.action_mode(), ActionMode::Polar);
    }

    #[test]
    fn learnable_gd_is_learnable_with_the_gd_speed_action() {
        let c = parse("preset: learnable-gd").expect("parses").resolved();
        assert_eq!(c.action, Some(ActionMode::GdSpeed));
        assert_eq!(c.gd_rank, Some(GdRank::Oldest));
        assert_eq!(c.gd_pick, Some(GdPick::OnArrival));
        // Everything else is `learnable`'s.
        let l = parse("preset: learnable").expect("parses").resolved();
        let as_learnable = EnvConfig {
            preset: Preset::Learnable,
            action: l.action,
            gd_rank: None,
            gd_pick: None,
            ..c.clone()
        };
        assert_eq!(as_learnable, l);
        let c = parse(
            "preset: learnable-gd
gd_rank: nearest",
        )
        .expect("parses");
        assert_eq!(c.resolved().gd_rank, Some(GdRank::Nearest));
        let c = parse("preset: learnable-gd\ngd_rank: tour").expect("parses");
        assert_eq!(c.resolved().gd_rank, Some(GdRank::Tour));
        assert!(c.check().is_ok());
        // The tour's 2-opt runs at every reset: at most MAX_TOUR_GDS (2000) GDs under it.
        let big = parse("preset: learnable-gd\ngd_rank: tour\ngds: 2001").expect("parses");
        let (key, why) = big.check().expect_err("over the tour's limit");
        assert_eq!(key, "gds");
        assert!(why.contains("2001 GDs") && why.contains("2000"), "{why}");
        let ok = parse("preset: learnable-gd\ngd_rank: oldest\ngds: 2001").expect("parses");
        assert!(ok.check().is_ok());
        assert!(parse("gd_rank: farthest").is_err());
        let c = parse("preset: learnable-gd\ngd_pick: every-slot").expect("parses");
        assert_eq!(c.resolved().gd_pick, Some(GdPick::EverySlot));
        assert!(parse("gd_pick: sometimes").is_err());
        // The rank is written out only under `gd-speed`: the other actions' resolved
        // configurations (and the cell hashes made from them) are as they were.
        for text in [
            "preset: paper",
            "preset: learnable",
            "gd_rank: nearest\ngd_pick: every-slot",
        ] {
            let r = parse(text).expect("parses").resolved();
            assert_eq!((r.gd_rank, r.gd_pick), (None, None), "{text}");
            let yaml = serde_yaml::to_string(&r).expect("yaml");
            assert!(
                !yaml.contains("gd_rank") && !yaml.contains("gd_pick"),
                "{text}"
            );
        }
        // Resolving twice changes nothing.
        let r = parse("action: gd-speed").expect("parses").resolved();
        let again: EnvConfig = parse(&serde_yaml::to_string(&r).expect("yaml")).expect("parses");
        assert_eq!(again.resolved(), r);
    }

    #[test]
    fn departures_are_validated() {
        assert!(parse("action: cartesian").is_err());
        assert!(parse("min_speed: hover").is_err());
        assert_eq!(
            parse("preset: learnable\nmin_speed: zero")
                .expect("parses")
                .min_speed_mode(),
            MinSpeed::Zero
        );
        assert!(parse("observation: {nearest: true}").is_err());
        assert!(parse("observation: {bits_scale_bits: 0}").is_err());
        // `null`, as suite.resolved.yaml writes a method's field left out, is absent.
        assert_eq!(
            parse("observation: {bits_scale_bits: null}")
                .expect("parses")
                .observation
                .bits_scale_bits,
            None
        );
        assert!(parse("observation: {bits_scale_bits: -5.0e6}").is_err());
        assert!(parse("preset: learnabel").is_err());
        let c = parse("observe_gd_positions: true\nobservation: {gd_positions: false}")
            .expect("parses");
        assert_eq!(
            c.check().map_err(|e| e.0),
            Err("observation.gd_positions".to_string())
        );
        // `observe_gd_positions` works as before.
        let c = parse("observe_gd_positions: true").expect("parses");
        assert!(c.check().is_ok() && c.observes_gd_positions());
        assert_eq!(c.obs_dim(), 5 + 4 * 10);
    }
}
