//! `mecbench-copies [ROUNDS] [SLOTS]`: the Rust side of `bench_step.py`, without Python. Times,
//! alternating round by round, the slot of one simulator (`slot_step/fcfs/10`: the paper's
//! constants, 10 GDs, FCFS, map seed 1, a cycle of 256 random actions, a reset at the episode
//! end) and 1, 16, 256 and 1024 copies stepped in turn as the vector environment steps them
//! (clones of one simulator, each asking for the next copy's state before its step, then its
//! observation into its row of one buffer), and prints each
//! figure's median in ns of CPU time per slot per copy and its ratio to the single slot.
//!
//! `mecbench-copies run COPIES SLOTS [observe]`: steps COPIES copies SLOTS slots each and
//! prints nothing but a checksum: the fixed workload a cache simulator (valgrind's cachegrind)
//! counts, per slot by the difference of two lengths.
//!
//! `mecbench-copies hash`: one line per configuration of a fixed set (presets, options and
//! schedulers that take every path of the slot), a hash of the IEEE-754 bits of every slot's
//! outcome and observation and every episode's statistics over random-action episodes on a
//! few maps, clones included: two builds of the simulator that print the same lines compute
//! the same numbers.

use mecbench_sdk::rand::{Rng, SeedableRng};
use mecbench_sdk::{EnvConfig, Scheduler, SimRng, UavMecEnv};
use std::hint::black_box;
use std::sync::Arc;

/// The timings' cycle of 256 random actions (seed 7), as `cargo bench --bench slot`'s.
fn actions() -> Vec<[f64; 3]> {
    let mut rng = SimRng::seed_from_u64(7);
    (0..256)
        .map(|_| [(); 3].map(|_| rng.random_range(-1.0..1.0)))
        .collect()
}

/// The copies: the paper's constants with 10 GDs, map seed 1, FCFS; copy k on episode k + 1.
fn copies(n: usize) -> Vec<UavMecEnv> {
    let _ = mecbench_schedulers::Fcfs {};
    let sched: Arc<dyn Scheduler> = Arc::new(mecbench_schedulers::Fcfs {});
    let cfg = EnvConfig {
        gds: 10,
        ..EnvConfig::default()
    };
    // Clones of one simulator, as the vector environment makes them: they share its
    // configuration and map.
    let first = UavMecEnv::new(&cfg, 1, sched);
    let mut envs: Vec<UavMecEnv> = vec![first; n];
    for (k, e) in envs.iter_mut().enumerate() {
        e.reset(k as u64 + 1);
    }
    envs
}

/// Steps every copy `slots` times in turn (the next episode where one ended), each followed by
/// its observation when `observe`; the seconds per slot per copy and a checksum of the rewards.
fn run(envs: &mut [UavMecEnv], slots: u64, observe: bool, acts: &[[f64; 3]]) -> (f64, f64) {
    let pf = prefetch();
    let od = envs[0].obs_dim();
    let mut obs = vec![0f32; od * envs.len()];
    let mut episode = envs.len() as u64;
    let (mut i, mut sum) = (0usize, 0.0);
    let t = cpu_time();
    for _ in 0..slots {
        for k in 0..envs.len() {
            if pf {
                if let Some(next) = envs.get(k + 1) {
                    next.prefetch();
                }
            }
            let e = &mut envs[k];
            if e.is_done() {
                episode += 1;
                e.reset(episode);
            }
            i = (i + 1) & 255;
            let out = black_box(e.step(acts[i]).expect("step"));
            sum += out.reward[0];
            if observe {
                e.observe(&mut obs[k * od..(k + 1) * od]);
            }
        }
    }
    let s = (cpu_time() - t) / (slots * envs.len() as u64) as f64;
    black_box(&obs);
    (s, sum)
}

/// This thread's CPU time (s): the timings count the time the thread ran, not the time other
/// processes on a shared machine held its core.
fn cpu_time() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Whether each copy asks for the next one's state before its step, as the vector environment
/// does ([`UavMecEnv::prefetch`]); `MECBENCH_NO_PREFETCH` set turns it off, to measure it.
fn prefetch() -> bool {
    std::env::var_os("MECBENCH_NO_PREFETCH").is_none()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// FNV-1a over 64-bit words.
struct Hash(u64);

impl Hash {
    fn add(&mut self, x: u64) {
        for b in x.to_le_bytes() {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
        }
    }
    fn f(&mut self, x: f64) {
        self.add(x.to_bits());
    }
}

/// The configurations `hash` runs: (env YAML, scheduler tag).
const HASHED: &[(&str, &str)] = &[
    ("{}", "fcfs"),
    ("{}", "sa"),
    (
        "{gds: 10, slots: 60, area_m: [60, 60], cpu_hz: 1.0e9}",
        "sa",
    ),
    (
        "{gds: 10, slots: 60, area_m: [60, 60], cpu_hz: 1.0e9}",
        "fcfs",
    ),
    ("{preset: learnable, gds: 5}", "sjf"),
    ("{preset: learnable, gds: 20, drain: true}", "priority"),
    (
        "{gds: 7, arrival_prob: 1.0, area_m: [150, 150], drain: true}",
        "fcfs",
    ),
    (
        "{gds: 4, observation: {nearest_gd: true, bits: log, gd_positions: true}}",
        "fcfs",
    ),
    (
        "{gds: 6, action: velocity, boundary: clip, alpha: single-nearest, min_speed: endurance}",
        "sa",
    ),
    ("{gds: 50, slots: 100, area_m: [300, 300]}", "fcfs"),
];

/// The `hash` mode: see the crate's documentation.
fn hash_all() {
    let _ = mecbench_schedulers::Fcfs {};
    for (env, sched) in HASHED {
        let cfg: EnvConfig = serde_yaml::from_str(env).expect("config");
        let s: Box<dyn Scheduler> =
            serde_yaml::from_str(&format!("kind: {sched}")).expect("scheduler");
        let s: Arc<dyn Scheduler> = Arc::from(s);
        let mut h = Hash(0xcbf2_9ce4_8422_2325);
        let mut rng = SimRng::seed_from_u64(11);
        for map in 0..3u64 {
            let first = UavMecEnv::new(&cfg, map, s.clone());
            let mut obs = vec![0f32; first.obs_dim()];
            for episode in 0..4u64 {
                // Episodes on the first simulator and on clones of it, fresh and mid-episode.
                let mut e = if episode % 2 == 0 {
                    first.clone()
                } else {
                    UavMecEnv::new(&cfg, map, s.clone())
                };
                e.reset(episode + 100 * map);
                let mut slot = 0;
                while !e.is_done() {
                    let a = [(); 3].map(|_| rng.random_range(-1.3..1.3));
                    let out = e.step(a).expect("step");
                    for x in [out.reward[0], out.reward[1], out.delay_task_s, out.energy_j] {
                        h.f(x);
                    }
                    h.add(u64::from(out.penalised) + 2 * u64::from(out.done));
                    e.observe(&mut obs);
                    for x in &obs {
                        h.add(u64::from(x.to_bits()));
                    }
                    slot += 1;
                    if slot == 17 {
                        // A clone mid-episode carries on exactly as the original.
                        let mut c = e.clone();
                        let (x, y) = (c.step([0.1, 0.2, 0.3]), e.clone().step([0.1, 0.2, 0.3]));
                        let (x, y) = (x.expect("step"), y.expect("step"));
                        assert_eq!(x.reward[0].to_bits(), y.reward[0].to_bits());
                    }
                }
                let st = e.stats();
                for x in [
                    st.f1_task_s,
                    st.f2_j,
                    st.flight_j,
                    st.compute_j,
                    st.receive_j,
                    st.completed_delay_sum_s,
                    st.g2a_sum_s,
                    st.reward_sum[0],
                    st.reward_sum[1],
                ] {
                    h.f(x);
                }
                for n in [
                    st.generated,
                    st.uploaded,
                    st.completed,
                    st.unfinished,
                    st.penalised_slots,
                ] {
                    h.add(n);
                }
            }
        }
        println!("{:016x} {sched} {env}", h.0);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let acts = actions();
    if args.first().map(String::as_str) == Some("hash") {
        hash_all();
        return;
    }
    if args.first().map(String::as_str) == Some("run") {
        let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(256);
        let slots: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
        let observe = args.get(3).is_some_and(|s| s == "observe");
        let mut envs = copies(n);
        let (_, sum) = run(&mut envs, slots, observe, &acts);
        println!("{sum:e}");
        return;
    }
    let rounds: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(5);
    let total: u64 = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2_000_000);
    let figures: Vec<(String, usize, bool)> = vec![
        ("slot (1 copy, no observation)".into(), 1, false),
        ("1 copy + observe".into(), 1, true),
        ("16 copies + observe".into(), 16, true),
        ("256 copies, no observation".into(), 256, false),
        ("256 copies + observe".into(), 256, true),
        ("1024 copies + observe".into(), 1024, true),
    ];
    let mut envs: Vec<Vec<UavMecEnv>> = figures.iter().map(|f| copies(f.1)).collect();
    let mut times = vec![Vec::new(); figures.len()];
    for _ in 0..rounds {
        for (k, (_, n, observe)) in figures.iter().enumerate() {
            let (s, sum) = run(&mut envs[k], total / *n as u64, *observe, &acts);
            black_box(sum);
            times[k].push(s);
        }
    }
    let base = median(&mut times[0].clone());
    println!(
        "{rounds} rounds; the simulator's struct is {} bytes; {}",
        std::mem::size_of::<UavMecEnv>(),
        if prefetch() {
            "each copy prefetches the next"
        } else {
            "no prefetch (MECBENCH_NO_PREFETCH)"
        }
    );
    println!("| what | ns per slot per copy (median of {rounds}) | range | x slot |");
    println!("|---|---|---|---|");
    for (k, (name, _, _)) in figures.iter().enumerate() {
        let m = median(&mut times[k].clone());
        let (lo, hi) = times[k]
            .iter()
            .fold((f64::MAX, 0f64), |(a, b), &x| (a.min(x), b.max(x)));
        println!(
            "| {name} | {:.0} | {:.0}-{:.0} | {:.2} |",
            m * 1e9,
            lo * 1e9,
            hi * 1e9,
            m / base
        );
    }
}
