//! The loss heads of the learners, each one function of a sample with its forward and its
//! gradient, in `f32` with their order of operations fixed in code (so that every
//! backend that calls them computes the same numbers from the same network outputs). libtorch's
//! autograd is their oracle (the learners' tests compare whole updates with it).
//!
//! | head | used by | forward | gradient |
//! |---|---|---|---|
//! | [`Gaussian::log_density`] | PPO, REINFORCE | log pi(a \| s) without its constant | [`Gaussian::log_density_grad`] |
//! | [`Gaussian::masked_log_density`] | PPO's `log_density: decided` | the same over the marked components | [`Gaussian::masked_log_density_grad`] |
//! | [`clipped_surrogate`] | PPO | min(rho A, clip(rho) A) | d/d log pi of its batch mean, negated |
//! | [`Gaussian::entropy_grad`] | PPO | entropy bonus | d/d log sigma |
//! | [`squared_error`] | PPO's value loss, TDL's regressions | sum of (y - t)^2 | y - t |
//! | [`Squashed::sample`] | SAC | tanh(mu + sigma eps) and its log-density | [`Squashed::grad`] |
//! | [`twin_min`], [`bellman_target`] | SAC, TD3 | r + gamma (1 - done) (min_w Q' - alpha log pi') | (a target) |
//! | [`twin_regression`] | SAC, TD3 | 0.5 (L1 + L2) of the twin critics | d/d Q_k |
//! | [`temperature_loss`] | SAC | -mean(log alpha (log pi + H)) | d/d log alpha |
//! | [`sac_actor_loss`] | SAC | mean(alpha log pi - min(w . Q1, w . Q2)) | d/d Q_k |
//! | [`td3_actor_loss`] | TD3 | -mean(w . Q1) | d/d Q1 |
//! | [`smoothed_target_action`], [`noisy_action`] | TD3 | clip(tanh(y) + noise) | (no gradient) |
//! | [`tanh_backward`] | TD3 | a = tanh(y) | d/dy from d/da |
//!
//! The off-policy heads squash with the caller's `tanh` (the learners pass the kernels'
//! rational tanh, so that every backend squashes with the same bits).

/// A diagonal Gaussian policy's state-independent spread: sigma = exp(log sigma) and the sum
/// of the log-stds.
#[derive(Clone, Debug, PartialEq)]
pub struct Gaussian {
    /// Standard deviation per action dimension.
    pub sigma: Vec<f32>,
    /// sum_j log sigma_j.
    pub log_std_sum: f32,
}

impl Gaussian {
    /// From the log-stds.
    pub fn new(log_std: &[f32]) -> Gaussian {
        Gaussian {
            sigma: log_std.iter().map(|l| l.exp()).collect(),
            log_std_sum: log_std.iter().sum(),
        }
    }

    /// log pi(a | s) less its constant -d/2 ln(2 pi): -1/2 sum_j z_j^2 - sum_j log sigma_j with
    /// z_j = (a_j - mu_j) / sigma_j, the sum over j in order; writes each z_j into `z` (for the
    /// gradient).
    pub fn log_density(&self, a: &[f32], mu: &[f32], z: &mut [f32]) -> f32 {
        let mut q = 0f32;
        for j in 0..a.len() {
            z[j] = (a[j] - mu[j]) / self.sigma[j];
            q += z[j] * z[j];
        }
        q * -0.5 - self.log_std_sum
    }

    /// The log-density of the components that `mask` marks (1; 0 leaves one out):
    /// sum over j with mask_j = 1 of -1/2 z_j^2 - log sigma_j (`log_std`), in order, the
    /// density of the marked sub-vector; the left-out z_j are written as 0. With every
    /// component marked it is [`Gaussian::log_density`] up to the order of its sums.
    pub fn masked_log_density(
        &self,
        a: &[f32],
        mu: &[f32],
        (mask, log_std): (&[f32], &[f32]),
        z: &mut [f32],
    ) -> f32 {
        let (mut q, mut ls) = (0f32, 0f32);
        for j in 0..a.len() {
            if mask[j] == 0.0 {
                z[j] = 0.0;
                continue;
            }
            z[j] = (a[j] - mu[j]) / self.sigma[j];
            q += z[j] * z[j];
            ls += log_std[j];
        }
        q * -0.5 - ls
    }

    /// The gradient of `dlogp` times [`Gaussian::masked_log_density`] (its `z`, its `mask`):
    /// d/d mu_j = dlogp z_j / sigma_j (0 where left out, since z_j is), written into `dmu`;
    /// d/d log sigma_j = dlogp (z_j^2 - 1) where marked, added to `dlog_std`.
    pub fn masked_log_density_grad(
        &self,
        dlogp: f32,
        z: &[f32],
        mask: &[f32],
        dmu: &mut [f32],
        dlog_std: &mut [f32],
    ) {
        for j in 0..z.len() {
            dmu[j] = dlogp * z[j] / self.sigma[j];
            if mask[j] != 0.0 {
                dlog_std[j] += dlogp * (z[j] * z[j] - 1.0);
            }
        }
    }

    /// The gradient of `dlogp` times [`Gaussian::log_density`] (its `z`): d/d mu_j =
    /// dlogp z_j / sigma_j, written into `dmu`; d/d log sigma_j = dlogp (z_j^2 - 1), added to
    /// `dlog_std` (a batch sums its rows' terms).
    pub fn log_density_grad(&self, dlogp: f32, z: &[f32], dmu: &mut [f32], dlog_std: &mut [f32]) {
        for j in 0..z.len() {
            dmu[j] = dlogp * z[j] / self.sigma[j];
            dlog_std[j] += dlogp * (z[j] * z[j] - 1.0);
        }
    }

    /// The gradient of the loss term `-coef` H, H = sum_j log sigma_j + d/2 (1 + ln 2 pi) the
    /// Gaussian's entropy: -coef for each log sigma_j, added to `dlog_std`.
    pub fn entropy_grad(coef: f32, dlog_std: &mut [f32]) {
        for d in dlog_std {
            *d -= coef;
        }
    }
}

/// PPO's clipped surrogate of one sample, from its log-density under the policy being trained
/// (`logp`) and under the one that collected it (`old_logp`), and its advantage `adv`: the term
/// min(rho A, clip(rho, lo, hi) A), rho = exp(logp - old_logp), and the derivative with respect
/// to `logp` of the loss -(1/b) sum of the terms over a batch of `b` rows (`inv_b` = 1/b):
/// -A rho / b where the unclipped term is the smaller one or rho lies in [lo, hi] (there the two
/// are equal), else 0.
pub fn clipped_surrogate(
    logp: f32,
    old_logp: f32,
    adv: f32,
    lo: f32,
    hi: f32,
    inv_b: f32,
) -> (f32, f32) {
    let ratio = (logp - old_logp).exp();
    let (s1, s2) = (ratio * adv, ratio.clamp(lo, hi) * adv);
    let inside = (lo..=hi).contains(&ratio);
    let dr = if inside || s1 < s2 { -adv * inv_b } else { 0.0 };
    (s1.min(s2), dr * ratio)
}

/// The squared error of a row of outputs `y` against its targets `t`: adds each (y_j - t_j)^2 to
/// `sum` in order, and writes y_j - t_j (half the gradient of the sum) times `scale` into `d`.
pub fn squared_error(y: &[f32], t: &[f32], scale: f32, d: &mut [f32], sum: &mut f32) {
    for j in 0..y.len() {
        let e = y[j] - t[j];
        *sum += e * e;
        d[j] = e * scale;
    }
}

/// w . q of one row of `m` values.
pub fn weighted(q: &[f32], w: &[f32]) -> f32 {
    q.iter().zip(w).map(|(a, b)| a * b).sum()
}

/// Per row of the twins' outputs `q0`, `q1` (`rows x m`), the twin whose weighted value
/// w . Q is smaller (the first on ties), its whole row, into `out` (cleared first).
pub fn twin_min(q0: &[f32], q1: &[f32], w: &[f32], out: &mut Vec<f32>) {
    let m = w.len();
    out.clear();
    for r in 0..q0.len() / m {
        let rs = r * m..(r + 1) * m;
        let pick = if weighted(&q0[rs.clone()], w) <= weighted(&q1[rs.clone()], w) {
            q0
        } else {
            q1
        };
        out.extend_from_slice(&pick[rs]);
    }
}

/// The Bellman target per objective, in place over the next state's value `y` (`rows x m`):
/// y <- r + (1 - done) (y - alpha log pi') gamma, the entropy term (`entropy`: alpha and each
/// row's log pi') for SAC, none for TD3.
pub fn bellman_target(
    y: &mut [f32],
    rew: &[f32],
    done: &[f32],
    entropy: Option<(f32, &[f32])>,
    gamma: f32,
    m: usize,
) {
    for r in 0..done.len() {
        let not_done = 1.0 - done[r];
        for k in 0..m {
            let i = r * m + k;
            let next_q = match entropy {
                Some((alpha, logp)) => y[i] - alpha * logp[r],
                None => y[i],
            };
            y[i] = rew[i] + not_done * next_q * gamma;
        }
    }
}

/// The twin critics' regression onto `y` (`rows x m`): the loss 0.5 (L1 + L2), L_k the batch
/// mean of the squared error summed over objectives (in `f64`), and d loss / d Q_k =
/// (Q_k - y) / rows into `dq[k]`.
pub fn twin_regression(q: [&[f32]; 2], y: &[f32], rows: usize, dq: &mut [Vec<f32>; 2]) -> f64 {
    let scale = 1.0 / rows as f32;
    let mut loss = 0f64;
    for k in 0..2 {
        dq[k].clear();
        let mut l = 0f64;
        for (qv, yv) in q[k].iter().zip(y) {
            let e = qv - yv;
            l += f64::from(e * e);
            dq[k].push(e * scale);
        }
        loss += 0.5 * l / rows as f64;
    }
    loss
}

/// SAC's temperature loss -mean(log alpha (log pi + H)) over the rows' log-densities `logp`
/// with the target entropy H, and its gradient in log alpha, -mean(log pi + H).
pub fn temperature_loss(log_alpha: f32, logp: &[f32], target_entropy: f64) -> (f64, f32) {
    let mean_lp: f64 = logp
        .iter()
        .map(|&l| f64::from(l) + target_entropy)
        .sum::<f64>()
        / logp.len() as f64;
    (-f64::from(log_alpha) * mean_lp, -mean_lp as f32)
}

/// SAC's actor loss mean(alpha log pi - min(w . Q1, w . Q2)) on the frozen twins' outputs
/// `q` (`rows x m`) at the policy's actions, and d loss / d Q_k into `dq[k]`: -w / rows for
/// the twin that gave the minimum (the first on ties), 0 for the other.
pub fn sac_actor_loss(
    q: [&[f32]; 2],
    w: &[f32],
    logp: &[f32],
    alpha: f32,
    dq: &mut [Vec<f32>; 2],
) -> f64 {
    let (m, rows) = (w.len(), logp.len());
    let scale = 1.0 / rows as f32;
    for d in dq.iter_mut() {
        d.clear();
        d.resize(rows * m, 0.0);
    }
    let mut loss = 0f64;
    for r in 0..rows {
        let rs = r * m..(r + 1) * m;
        let (v1, v2) = (weighted(&q[0][rs.clone()], w), weighted(&q[1][rs], w));
        let k = if v1 <= v2 { 0 } else { 1 };
        loss += f64::from(alpha * logp[r] - v1.min(v2));
        for (j, wj) in w.iter().enumerate() {
            dq[k][r * m + j] = -wj * scale;
        }
    }
    loss / rows as f64
}

/// TD3's actor loss -mean(w . Q1) on the frozen first twin's outputs `q` (`rows x m`) at the
/// policy's actions, and d loss / d Q1 = -w / rows into `dq`.
pub fn td3_actor_loss(q: &[f32], w: &[f32], rows: usize, dq: &mut Vec<f32>) -> f64 {
    let m = w.len();
    let scale = 1.0 / rows as f32;
    dq.clear();
    let mut loss = 0f64;
    for r in 0..rows {
        loss -= f64::from(weighted(&q[r * m..(r + 1) * m], w));
        dq.extend(w.iter().map(|wj| -wj * scale));
    }
    loss / rows as f64
}

/// TD3's target policy smoothing: clip(tanh(y) + clip(std noise, -clip, clip), -1, 1) of the
/// target actor's outputs `y` and standard normal `noise`, into `out` (cleared first).
pub fn smoothed_target_action(
    y: &[f32],
    noise: &[f32],
    std: f32,
    clip: f32,
    tanh: fn(f32) -> f32,
    out: &mut Vec<f32>,
) {
    out.clear();
    out.extend(
        y.iter()
            .zip(noise)
            .map(|(&v, &e)| (tanh(v) + (e * std).clamp(-clip, clip)).clamp(-1.0, 1.0)),
    );
}

/// TD3's exploration: clip(tanh(y) + std noise, -1, 1), into `out`.
pub fn noisy_action(y: &[f32], noise: &[f32], std: f32, tanh: fn(f32) -> f32, out: &mut [f32]) {
    for (i, o) in out[..y.len()].iter_mut().enumerate() {
        *o = (tanh(y[i]) + noise[i] * std).clamp(-1.0, 1.0);
    }
}

/// The gradient at `y` of a loss with gradient `ga` at a = tanh(y): ga (1 - a^2), into `dy`.
pub fn tanh_backward(ga: &[f32], a: &[f32], dy: &mut Vec<f32>) {
    dy.clear();
    dy.extend(ga.iter().zip(a).map(|(g, a)| g * (1.0 - a * a)));
}

/// SAC's squashed Gaussian on a batch: a = tanh(u), u = mu + sigma eps, from the actor's
/// outputs (each row `[mu | raw log-std]`, the log-std clamped to [-20, 2]) and standard
/// normal `eps`, with the log-density log N(u; mu, sigma) - sum log(1 - tanh(u)^2), the
/// correction written stably as 2 (log 2 - u - softplus(-2 u)); and what its gradient needs.
#[derive(Clone, Debug, Default)]
pub struct Squashed {
    /// Actions, `rows x ad`.
    pub a: Vec<f32>,
    /// Log-densities, one per row.
    pub logp: Vec<f32>,
    /// sigma, `rows x ad`.
    sigma: Vec<f32>,
    /// z = (u - mu) / sigma, `rows x ad`.
    z: Vec<f32>,
    /// Whether the raw log-std was inside the clamp.
    inside: Vec<bool>,
}

impl Squashed {
    /// The sample and its log-density from the actor's outputs `y` (`rows x 2 ad`) and the
    /// noise `eps` (`rows x ad`).
    pub fn sample(y: &[f32], eps: &[f32], ad: usize, rows: usize, tanh: fn(f32) -> f32) -> Self {
        let mut s = Squashed::default();
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        for r in 0..rows {
            let mut lp = 0f32;
            for j in 0..ad {
                let mu = y[r * 2 * ad + j];
                let raw = y[r * 2 * ad + ad + j];
                let ls = raw.clamp(-20.0, 2.0);
                let sigma = ls.exp();
                let u = mu + sigma * eps[r * ad + j];
                let z = (u - mu) / sigma;
                let x = -2.0 * u;
                let softplus = if x > 20.0 { x } else { x.exp().ln_1p() };
                let corr = 2.0 * (std::f32::consts::LN_2 - u - softplus);
                lp += -0.5 * z * z - ls - half_log_2pi as f32 - corr;
                s.a.push(tanh(u));
                s.sigma.push(sigma);
                s.z.push(z);
                s.inside.push((-20.0..=2.0).contains(&raw));
            }
            s.logp.push(lp);
        }
        s
    }

    /// The gradient at the actor's outputs (`rows x 2 ad`, into `dy`) of a loss with gradient
    /// `ga` at the actions and `gl` at every log-density, by the chain rule through
    /// u = mu + sigma eps, z = (u - mu) / sigma and the correction (d/du of
    /// -log(1 - tanh(u)^2) is 2 tanh(u)); zero at a clamped log-std.
    pub fn grad(
        &self,
        ga: &[f32],
        gl: f32,
        eps: &[f32],
        ad: usize,
        rows: usize,
        dy: &mut Vec<f32>,
    ) {
        dy.clear();
        dy.resize(rows * 2 * ad, 0.0);
        for r in 0..rows {
            for j in 0..ad {
                let i = r * ad + j;
                let (a, sigma, z) = (self.a[i], self.sigma[i], self.z[i]);
                let gz = -gl * z;
                let gu = ga[i] * (1.0 - a * a) + gl * 2.0 * a + gz / sigma;
                let gmu = gu - gz / sigma;
                let gls = gu * sigma * eps[i] - gz * z - gl;
                dy[r * 2 * ad + j] = gmu;
                dy[r * 2 * ad + ad + j] = if self.inside[i] { gls } else { 0.0 };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_density_and_its_gradient_by_hand() {
        // sigma = (e^0, e^ln 2) = (1, 2); a - mu = (1, -2): z = (1, -1), q = 2,
        // log pi = -1 - ln 2.
        let g = Gaussian::new(&[0.0, 2f32.ln()]);
        let mut z = [0f32; 2];
        let lp = g.log_density(&[1.5, -1.0], &[0.5, 1.0], &mut z);
        assert_eq!(z, [1.0, -1.0]);
        assert!((lp - (-1.0 - 2f32.ln())).abs() < 1e-6, "{lp}");
        // d/d mu_j = dlogp z_j / sigma_j = (2, -1) for dlogp = 2; d/d log sigma_j =
        // 2 (z_j^2 - 1) = 0, added to 0.5.
        let (mut dmu, mut dls) = ([0f32; 2], [0.5f32; 2]);
        g.log_density_grad(2.0, &z, &mut dmu, &mut dls);
        assert_eq!(dmu, [2.0, -1.0]);
        assert_eq!(dls, [0.5, 0.5]);
        Gaussian::entropy_grad(0.25, &mut dls);
        assert_eq!(dls, [0.25, 0.25]);
    }

    #[test]
    fn the_masked_log_density_is_the_marked_sub_vectors() {
        // Components 0 and 2 marked of three: the density and gradient of the 2-vector
        // (a_0, a_2) under (sigma_0, sigma_2), and nothing for component 1.
        let ls = [0.0f32, -0.5, 2f32.ln()];
        let (a, mu, mask) = ([1.5f32, 9.0, -1.0], [0.5f32, 0.0, 1.0], [1.0f32, 0.0, 1.0]);
        let g = Gaussian::new(&ls);
        let mut z = [7f32; 3];
        let lp = g.masked_log_density(&a, &mu, (&mask, &ls), &mut z);
        // z = (1, -, -1): -1/2 (1 + 1) - (0 + ln 2), as the by-hand case above.
        assert_eq!(z, [1.0, 0.0, -1.0]);
        assert!((lp - (-1.0 - 2f32.ln())).abs() < 1e-6, "{lp}");
        let sub = Gaussian::new(&[ls[0], ls[2]]);
        let mut zs = [0f32; 2];
        assert_eq!(lp, sub.log_density(&[a[0], a[2]], &[mu[0], mu[2]], &mut zs));
        let (mut dmu, mut dls) = ([5f32; 3], [0.5f32; 3]);
        g.masked_log_density_grad(2.0, &z, &mask, &mut dmu, &mut dls);
        assert_eq!(dmu, [2.0, 0.0, -1.0]);
        assert_eq!(dls, [0.5, 0.5, 0.5]);
        // Off the mean by (2, -, 0): z = (2, -, 0), d/d log sigma = dlogp (z^2 - 1) = (3, -, -1)
        // for dlogp = 1, and the left-out component's stays.
        let mut dls = [0f32; 3];
        g.masked_log_density(&[2.5, 9.0, 1.0], &mu, (&mask, &ls), &mut z);
        g.masked_log_density_grad(1.0, &z, &mask, &mut dmu, &mut dls);
        assert_eq!(dls, [3.0, 0.0, -1.0]);
        // Every component marked: the unmasked density.
        let all = [1.0f32; 3];
        let mut z2 = [0f32; 3];
        let full = g.log_density(&a, &mu, &mut z2);
        let masked = g.masked_log_density(&a, &mu, (&all, &ls), &mut z);
        assert!((full - masked).abs() < 1e-6, "{full} vs {masked}");
    }

    #[test]
    fn the_log_density_gradient_is_its_derivative() {
        // Central differences of log_density against the hand gradient, at a point where every
        // term is nonzero.
        let (a, mu, ls) = ([0.3f32, -0.7], [0.1f32, 0.2], [-0.4f32, 0.3]);
        let f = |mu: &[f32], ls: &[f32]| {
            let mut z = [0f32; 2];
            Gaussian::new(ls).log_density(&a, mu, &mut z) as f64
        };
        let g = Gaussian::new(&ls);
        let mut z = [0f32; 2];
        g.log_density(&a, &mu, &mut z);
        let (mut dmu, mut dls) = ([0f32; 2], [0f32; 2]);
        g.log_density_grad(1.0, &z, &mut dmu, &mut dls);
        let h = 1e-3f32;
        for j in 0..2 {
            let (mut p, mut q) = (mu, mu);
            p[j] += h;
            q[j] -= h;
            let num = (f(&p, &ls) - f(&q, &ls)) / (2.0 * h as f64);
            assert!(
                (num - dmu[j] as f64).abs() < 1e-3,
                "mu {j}: {num} vs {}",
                dmu[j]
            );
            let (mut p, mut q) = (ls, ls);
            p[j] += h;
            q[j] -= h;
            let num = (f(&mu, &p) - f(&mu, &q)) / (2.0 * h as f64);
            assert!(
                (num - dls[j] as f64).abs() < 1e-3,
                "ls {j}: {num} vs {}",
                dls[j]
            );
        }
    }

    #[test]
    fn clipped_surrogate_by_hand() {
        // eps = 0.2, b = 2 (inv_b 0.5). Inside the range: rho = 1, A = 1: term 1, d = -A rho / b.
        let (lo, hi) = (0.8, 1.2);
        let (t, d) = clipped_surrogate(0.0, 0.0, 1.0, lo, hi, 0.5);
        assert_eq!((t, d), (1.0, -0.5));
        // rho = e^0.5 = 1.6487 above the range, A = 1: the clipped term 1.2 is the smaller,
        // no gradient.
        let (t, d) = clipped_surrogate(0.5, 0.0, 1.0, lo, hi, 0.5);
        assert!((t - 1.2).abs() < 1e-6 && d == 0.0, "{t} {d}");
        // The same rho with A = -1: the unclipped -1.6487 is the smaller, gradient -A rho / b.
        let (t, d) = clipped_surrogate(0.5, 0.0, -1.0, lo, hi, 0.5);
        let rho = 0.5f32.exp();
        assert!(
            (t + rho).abs() < 1e-6 && (d - rho * 0.5).abs() < 1e-6,
            "{t} {d}"
        );
    }

    #[test]
    fn squared_error_by_hand() {
        let (mut d, mut sum) = ([0f32; 2], 1.0f32);
        squared_error(&[3.0, -1.0], &[1.0, 1.0], 0.5, &mut d, &mut sum);
        assert_eq!(sum, 1.0 + 4.0 + 4.0);
        assert_eq!(d, [1.0, -1.0]);
    }

    #[test]
    fn off_policy_targets_by_hand() {
        // w = (0.25, 0.75). Row 0: Q1 = (4, 0) -> 1, Q2 = (0, 4) -> 3: Q1. Row 1: Q1 = (0, 2)
        // -> 1.5, Q2 = (2, 0) -> 0.5: Q2.
        let w = [0.25f32, 0.75];
        let mut y = Vec::new();
        twin_min(&[4.0, 0.0, 0.0, 2.0], &[0.0, 4.0, 2.0, 0.0], &w, &mut y);
        assert_eq!(y, [4.0, 0.0, 2.0, 0.0]);
        // r = [[1, 2], [3, 4]], done = [0, 1], gamma = 0.5: [[1 + 2, 2 + 0], [3, 4]]; with
        // alpha 1 and log pi' = (2, 9): (4 - 2, 0 - 2) halved and added to row 0.
        let (rew, done) = ([1.0f32, 2.0, 3.0, 4.0], [0.0f32, 1.0]);
        let mut t = y.clone();
        bellman_target(&mut t, &rew, &done, None, 0.5, 2);
        assert_eq!(t, [3.0, 2.0, 3.0, 4.0]);
        let mut t = y.clone();
        bellman_target(&mut t, &rew, &done, Some((1.0, &[2.0, 9.0])), 0.5, 2);
        assert_eq!(t, [2.0, 1.0, 3.0, 4.0]);
    }

    #[test]
    fn off_policy_losses_by_hand() {
        // y = 0: Q1 = [[1, 2]] -> 5, Q2 = [[0, 1]] -> 1; loss 0.5 (5 + 1) = 3, dq = Q / 1.
        let mut dq = [Vec::new(), Vec::new()];
        let l = twin_regression([&[1.0, 2.0], &[0.0, 1.0]], &[0.0, 0.0], 1, &mut dq);
        assert_eq!((l, dq.clone()), (3.0, [vec![1.0, 2.0], vec![0.0, 1.0]]));
        // log alpha 0.5, log pi = (1, 3), H = -1: mean(log pi + H) = 1.
        assert_eq!(temperature_loss(0.5, &[1.0, 3.0], -1.0), (-0.5, -1.0));
        // Two rows, w = (0.5, 0.5): row 0 twin 1 smaller (1 < 2), row 1 twin 0 (tie: first).
        let w = [0.5f32, 0.5];
        let l = sac_actor_loss(
            [&[2.0, 2.0, 1.0, 1.0], &[1.0, 1.0, 1.0, 1.0]],
            &w,
            &[1.0, 2.0],
            0.5,
            &mut dq,
        );
        assert_eq!(l, ((0.5 - 1.0) + (1.0 - 1.0)) / 2.0);
        assert_eq!(dq[0], [0.0, 0.0, -0.25, -0.25]);
        assert_eq!(dq[1], [-0.25, -0.25, 0.0, 0.0]);
        let mut d = Vec::new();
        assert_eq!(td3_actor_loss(&[2.0, 2.0, 1.0, 1.0], &w, 2, &mut d), -1.5);
        assert_eq!(d, [-0.25; 4]);
        // Smoothing: tanh = identity here; noise 0.5 x 2 = 1 clipped to 0.5, the sum to [-1, 1].
        let mut a = Vec::new();
        smoothed_target_action(&[0.8, -0.25], &[2.0, -0.5], 0.5, 0.5, |x| x, &mut a);
        assert_eq!(a, [1.0, -0.5]);
        let mut out = [0f32; 2];
        noisy_action(&[0.5, -0.5], &[1.0, -2.0], 0.25, |x| x, &mut out);
        assert_eq!(out, [0.75, -1.0]);
        tanh_backward(&[2.0, 1.0], &[0.5, 0.0], &mut d);
        assert_eq!(d, [1.5, 1.0]);
    }

    #[test]
    fn squashed_gaussian_by_hand_and_its_gradient_is_its_derivative() {
        // mu = 0, log sigma = 0, eps = 0.5: u = 0.5, log pi = -0.125 - 0.5 ln(2 pi) +
        // 2 ln cosh(0.5).
        let s = Squashed::sample(&[0.0, 0.0], &[0.5], 1, 1, f32::tanh);
        let want = -0.125 - 0.5 * (2.0 * std::f64::consts::PI).ln() + 2.0 * 0.5f64.cosh().ln();
        assert!((f64::from(s.logp[0]) - want).abs() < 1e-5, "{:?}", s.logp);
        assert!((s.a[0] - 0.5f32.tanh()).abs() < 1e-7);
        // The loss sum(ga . a) + gl sum(log pi) over two rows of two dimensions, by central
        // differences in every actor output against the hand gradient (one raw log-std past
        // the clamp: no gradient there).
        let y = [0.3f32, -0.4, 0.2, -0.5, -0.6, 0.1, 2.5, -0.3];
        let eps = [0.7f32, -1.1, 0.4, 0.9];
        let (ga, gl) = ([0.5f32, -0.25, 1.0, 0.75], 0.3f32);
        let loss = |y: &[f32]| {
            let s = Squashed::sample(y, &eps, 2, 2, f32::tanh);
            let a: f64 = s.a.iter().zip(&ga).map(|(a, g)| f64::from(a * g)).sum();
            a + f64::from(gl) * s.logp.iter().map(|&l| f64::from(l)).sum::<f64>()
        };
        let mut dy = Vec::new();
        Squashed::sample(&y, &eps, 2, 2, f32::tanh).grad(&ga, gl, &eps, 2, 2, &mut dy);
        assert_eq!(dy[6], 0.0);
        let h = 1e-3f32;
        for i in 0..8 {
            let (mut p, mut q) = (y, y);
            p[i] += h;
            q[i] -= h;
            let num = (loss(&p) - loss(&q)) / (2.0 * f64::from(h));
            assert!(
                (num - f64::from(dy[i])).abs() < 2e-3,
                "{i}: {num} vs {}",
                dy[i]
            );
        }
    }
}
