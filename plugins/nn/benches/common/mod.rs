//! Timing shared by the nn benches: this thread's CPU time, so that a figure holds while other
//! work shares the cores, and the best of 7 runs of about 0.1 s of it.

/// This thread's CPU time in seconds (`/proc/thread-self/schedstat`).
pub fn cpu() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .and_then(|x| x.parse::<f64>().ok())
        })
        .map_or(0.0, |ns| ns * 1e-9)
}

/// The best CPU seconds per call of `f`: calibrated to about 0.1 s a run, best of 7 runs.
pub fn best_s(mut f: impl FnMut()) -> f64 {
    let t0 = cpu();
    let mut calls = 0u64;
    while cpu() - t0 < 0.02 {
        f();
        calls += 1;
    }
    let per = (cpu() - t0) / calls as f64;
    let reps = ((0.1 / per) as u64).max(1);
    let mut best = f64::INFINITY;
    for _ in 0..7 {
        let t = cpu();
        for _ in 0..reps {
            f();
        }
        best = best.min((cpu() - t) / reps as f64);
    }
    best
}
