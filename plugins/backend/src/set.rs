//! A permutation-equivariant set policy over any [`ActorCritics`] backend: one shared network
//! scores every GD from its own row of features, so renaming the GDs renames the scores.
//!
//! The observation's last `gds x row` values are one row of `row` features per GD, in GD order
//! (the contract of `observation.gd_set` in docs/env-model.md section 4), and its first `head`
//! values are global (the UAV's position, the time, the queue). [`SetLayout::expand`] turns each
//! observation into `gds` network rows, row i being
//!
//! `[ GD i's row | the head | the mean over GDs of the rows | the max over GDs of the rows ]`,
//!
//! and the inner backend's actor gives `1 + extra` outputs per network row, its critic `m`:
//! - GD i's score is output 0 of row i (the action's a_1..a_N);
//! - each of the `extra` global actions (the speed, the upload share) is the mean over the rows
//!   of outputs 1..; each value the mean over the rows of the critic's.
//!
//! The pooled columns and the means over rows are sums taken in sorted order, so they are
//! exactly invariant (not only to rounding) under a renaming of the GDs: each network row is
//! then the same input at another place, and on a backend whose rows are computed each on its
//! own (the CPU kernels) the scores permute bit for bit. The global actions and the values
//! come from pooled features through the network's layers, a DeepSets readout (Zaheer et al.,
//! 2017) that sees every GD's row with the global ones; docs/design.md, "A policy over the set
//! of GDs", gives the reasons for this readout over a separate network.
//!
//! The log-std: the inner actor has `1 + extra` (one for every score, one per global action),
//! so the Gaussian over the action is itself equivariant; the outer log-std repeats the score's
//! `gds` times, and the gradient of the outer ones sums back onto it.

use crate::{AcDims, AcGrads, AcOutputs, ActorCritics, AdamStep};

/// Why an observation and an action cannot hold a [`SetLayout`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetLayoutError {
    /// The action has no room for a score before its `extra` global values.
    NoScores {
        /// The action's length.
        ad: usize,
        /// The global actions after the scores.
        extra: usize,
    },
    /// The observation is too short to end in `gds` rows of `row` after `head` values.
    NoRows {
        /// The observation's length.
        od: usize,
        /// The GDs the action scores.
        gds: usize,
        /// Values per row.
        row: usize,
        /// The leading global values.
        head: usize,
    },
}

impl std::fmt::Display for SetLayoutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            SetLayoutError::NoScores { ad, extra } => write!(
                f,
                "an action of {ad} values holds no GD score (it needs N scores then {extra} more)"
            ),
            SetLayoutError::NoRows { od, gds, row, head } => write!(
                f,
                "an observation of {od} values cannot end in {gds} GD rows of {row} after {head} \
                 global values (it needs observation.gd_set: true with action: gd-score)"
            ),
        }
    }
}

impl std::error::Error for SetLayoutError {}

/// Where the GD rows and the global features lie in an observation, and how many actions
/// follow the scores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SetLayout {
    /// N, the GDs (the rows at the observation's end, the scores at the action's start).
    pub gds: usize,
    /// Features per GD row.
    pub row: usize,
    /// The observation's leading global values read by every network row.
    pub head: usize,
    /// Actions after the N scores (the speed and the upload share: 2).
    pub extra: usize,
    /// The observation's length.
    pub od: usize,
}

impl SetLayout {
    /// The layout of an observation of `od` values and an action of `ad` = N + `extra` values,
    /// with rows of `row` features at the end and `head` global values at the start; the error
    /// says why they cannot hold it.
    pub fn new(
        od: usize,
        ad: usize,
        row: usize,
        head: usize,
        extra: usize,
    ) -> Result<SetLayout, SetLayoutError> {
        if ad <= extra {
            return Err(SetLayoutError::NoScores { ad, extra });
        }
        let gds = ad - extra;
        if row == 0 || od < head + gds * row {
            return Err(SetLayoutError::NoRows { od, gds, row, head });
        }
        Ok(SetLayout {
            gds,
            row,
            head,
            extra,
            od,
        })
    }

    /// The network's input per row: the GD's row, the head, the rows' mean and max.
    pub fn input(&self) -> usize {
        self.row * 3 + self.head
    }

    /// The inner actor's outputs per row: the score and the global actions.
    pub fn outputs(&self) -> usize {
        1 + self.extra
    }

    /// The action's length, N + extra.
    pub fn actions(&self) -> usize {
        self.gds + self.extra
    }

    /// The inner networks' dimensions for `m` objectives.
    pub fn inner_dims(&self, m: usize) -> AcDims {
        AcDims {
            od: self.input(),
            ad: self.outputs(),
            m,
        }
    }

    /// The network rows (`rows x gds` of [`SetLayout::input`] values, observation by
    /// observation, GD by GD) of `rows` observations `x`, into `out`.
    pub fn expand(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        let (n, f, h, w) = (self.gds, self.row, self.head, self.input());
        out.clear();
        out.resize(rows * n * w, 0.0);
        let start = self.od - n * f;
        let mut col = vec![0f32; n];
        let mut pooled = vec![0f32; 2 * f];
        for r in 0..rows {
            let obs = &x[r * self.od..(r + 1) * self.od];
            let gd = &obs[start..];
            for k in 0..f {
                for (i, c) in col.iter_mut().enumerate() {
                    *c = gd[i * f + k];
                }
                pooled[k] = sorted_mean(&mut col);
                pooled[f + k] = col[n - 1];
            }
            for i in 0..n {
                let o = &mut out[(r * n + i) * w..(r * n + i + 1) * w];
                o[..f].copy_from_slice(&gd[i * f..(i + 1) * f]);
                o[f..f + h].copy_from_slice(&obs[..h]);
                o[f + h..].copy_from_slice(&pooled);
            }
        }
    }

    /// The action means (`rows x actions`) from the inner actor's outputs on the expanded rows.
    pub fn means(&self, inner: &[f32], rows: usize) -> Vec<f32> {
        let (n, k) = (self.gds, self.outputs());
        let mut out = Vec::with_capacity(rows * self.actions());
        let mut col = vec![0f32; n];
        for r in 0..rows {
            let block = &inner[r * n * k..(r + 1) * n * k];
            out.extend((0..n).map(|i| block[i * k]));
            for e in 1..k {
                for (i, c) in col.iter_mut().enumerate() {
                    *c = block[i * k + e];
                }
                out.push(sorted_mean(&mut col));
            }
        }
        out
    }

    /// The values (`rows x m`) from the inner critic's outputs on the expanded rows.
    pub fn values(&self, inner: &[f32], rows: usize, m: usize) -> Vec<f32> {
        let n = self.gds;
        let mut out = Vec::with_capacity(rows * m);
        let mut col = vec![0f32; n];
        for r in 0..rows {
            let block = &inner[r * n * m..(r + 1) * n * m];
            for k in 0..m {
                for (i, c) in col.iter_mut().enumerate() {
                    *c = block[i * m + k];
                }
                out.push(sorted_mean(&mut col));
            }
        }
        out
    }

    /// d loss / d the inner actor's outputs from d loss / d the action means: a score's
    /// gradient goes to its row's output 0, a global action's spreads evenly (1 / N) over the
    /// rows' outputs it is the mean of.
    pub fn mean_grads(&self, dmean: &[f32], rows: usize) -> Vec<f32> {
        let (n, k, a) = (self.gds, self.outputs(), self.actions());
        let inv = 1.0 / n as f32;
        let mut out = vec![0f32; rows * n * k];
        for r in 0..rows {
            let d = &dmean[r * a..(r + 1) * a];
            for i in 0..n {
                let o = &mut out[(r * n + i) * k..(r * n + i + 1) * k];
                o[0] = d[i];
                for e in 1..k {
                    o[e] = d[n + e - 1] * inv;
                }
            }
        }
        out
    }

    /// d loss / d the inner critic's outputs from d loss / d the values (each spread evenly).
    pub fn value_grads(&self, dvalue: &[f32], rows: usize, m: usize) -> Vec<f32> {
        let n = self.gds;
        let inv = 1.0 / n as f32;
        let mut out = Vec::with_capacity(rows * n * m);
        for r in 0..rows {
            for _ in 0..n {
                out.extend(dvalue[r * m..(r + 1) * m].iter().map(|d| d * inv));
            }
        }
        out
    }

    /// The action's log-stds from the inner actor's (`outputs()` values): the score's one
    /// repeated N times, then the global actions'.
    pub fn log_std(&self, inner: &[f32]) -> Vec<f32> {
        let mut out = vec![inner[0]; self.gds];
        out.extend_from_slice(&inner[1..]);
        out
    }

    /// The inner log-stds' gradient from the action's: the N scores' summed in GD order.
    pub fn log_std_grad(&self, outer: &[f32]) -> Vec<f32> {
        let mut out = vec![outer[..self.gds].iter().sum::<f32>()];
        out.extend_from_slice(&outer[self.gds..]);
        out
    }
}

/// The mean of `v`, summed in ascending order (so any permutation of `v` gives the same bits);
/// leaves `v` sorted (NaN last).
fn sorted_mean(v: &mut [f32]) -> f32 {
    v.sort_unstable_by(|a, b| a.total_cmp(b));
    v.iter().sum::<f32>() / v.len() as f32
}

/// [`ActorCritics`] over the set policy: the action's means and the values of the observations
/// (see the [module documentation](self)) from `inner`, a population on any backend whose
/// networks have [`SetLayout::inner_dims`]. Each agent's rows are expanded to `gds` network
/// rows each, the inner step runs on those, and its gradient-norm clip sees the whole
/// network's gradient, as any other agent's.
#[derive(Debug)]
pub struct SetActorCritics<B> {
    /// The backend's population.
    pub inner: B,
    /// Where the GD rows lie.
    pub layout: SetLayout,
    /// Each agent's expanded rows of the last forward.
    rows: Vec<Vec<f32>>,
}

impl<B: ActorCritics> SetActorCritics<B> {
    /// The set policy over `inner` (its dimensions must be `layout.inner_dims(m)`).
    ///
    /// # Panics
    ///
    /// If `inner`'s dimensions are not the layout's.
    pub fn new(inner: B, layout: SetLayout) -> Self {
        let d = inner.dims();
        assert_eq!(
            d,
            layout.inner_dims(d.m),
            "SetActorCritics: inner networks of {d:?} for a layout of {layout:?}"
        );
        SetActorCritics {
            inner,
            layout,
            rows: Vec::new(),
        }
    }

    /// The backend back.
    pub fn into_inner(self) -> B {
        self.inner
    }

    /// Each agent's expanded rows into `self.rows`.
    fn expand(&mut self, x: &[&[f32]], rows: usize) {
        self.rows.resize_with(x.len(), Vec::new);
        for (o, x) in self.rows.iter_mut().zip(x) {
            self.layout.expand(x, rows, o);
        }
    }

    /// The outer outputs of the inner ones.
    fn outer(&self, o: AcOutputs, rows: usize) -> AcOutputs {
        let m = self.inner.dims().m;
        AcOutputs {
            means: o.means.iter().map(|y| self.layout.means(y, rows)).collect(),
            values: o
                .values
                .iter()
                .map(|y| self.layout.values(y, rows, m))
                .collect(),
        }
    }
}

impl<B: ActorCritics> ActorCritics for SetActorCritics<B> {
    fn agents(&self) -> usize {
        self.inner.agents()
    }

    fn dims(&self) -> AcDims {
        AcDims {
            od: self.layout.od,
            ad: self.layout.actions(),
            m: self.inner.dims().m,
        }
    }

    fn evaluate(&mut self, x: &[&[f32]], rows: usize, actor: bool, critic: bool) -> AcOutputs {
        self.expand(x, rows);
        let ex: Vec<&[f32]> = self.rows.iter().map(Vec::as_slice).collect();
        let o = self
            .inner
            .evaluate(&ex, rows * self.layout.gds, actor, critic);
        self.outer(o, rows)
    }

    fn forward(&mut self, x: &[&[f32]], rows: usize, critic: bool) -> AcOutputs {
        self.expand(x, rows);
        let ex: Vec<&[f32]> = self.rows.iter().map(Vec::as_slice).collect();
        let o = self.inner.forward(&ex, rows * self.layout.gds, critic);
        self.outer(o, rows)
    }

    fn log_std(&self) -> Option<Vec<Vec<f32>>> {
        self.inner
            .log_std()
            .map(|ls| ls.iter().map(|l| self.layout.log_std(l)).collect())
    }

    /// The step on the rows of the last [`ActorCritics::forward`] (`x` must be its input).
    fn step(&mut self, _x: &[&[f32]], rows: usize, grads: &AcGrads<'_>, step: &AdamStep<'_>) {
        let l = self.layout;
        let m = self.inner.dims().m;
        let dmean: Vec<Vec<f32>> = grads.dmean.iter().map(|d| l.mean_grads(d, rows)).collect();
        let dvalue: Option<Vec<Vec<f32>>> = grads
            .dvalue
            .map(|dv| dv.iter().map(|d| l.value_grads(d, rows, m)).collect());
        let dls: Option<Vec<Vec<f32>>> = grads
            .dlog_std
            .map(|d| d.iter().map(|d| l.log_std_grad(d)).collect());
        let inner = AcGrads {
            dmean: &dmean,
            dvalue: dvalue.as_deref(),
            dlog_std: dls.as_deref(),
        };
        let ex: Vec<&[f32]> = self.rows.iter().map(Vec::as_slice).collect();
        self.inner.step(&ex, rows * l.gds, &inner, step);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two GDs of rows (2 features) after a head of 1: od = 1 + 4 = 5, plus 1 more leading value.
    fn layout() -> SetLayout {
        SetLayout::new(6, 4, 2, 1, 2).expect("fits")
    }

    #[test]
    fn layout_checks_its_dimensions() {
        let l = layout();
        assert_eq!((l.gds, l.input(), l.outputs(), l.actions()), (2, 7, 3, 4));
        assert!(SetLayout::new(6, 2, 2, 1, 2).is_err());
        assert!(SetLayout::new(4, 4, 2, 1, 2).is_err());
    }

    #[test]
    fn expand_by_hand() {
        // obs = [h, pad, a0, b0, a1, b1]: head h = 9, GD 0 (1, 4), GD 1 (3, 2).
        let x = [9.0, 7.0, 1.0, 4.0, 3.0, 2.0];
        let mut out = Vec::new();
        layout().expand(&x, 1, &mut out);
        // Row i: [own 2 | head | mean (2, 3) | max (3, 4)].
        assert_eq!(
            out,
            vec![1.0, 4.0, 9.0, 2.0, 3.0, 3.0, 4.0, 3.0, 2.0, 9.0, 2.0, 3.0, 3.0, 4.0]
        );
    }

    #[test]
    fn readout_and_its_gradients_by_hand() {
        let l = layout();
        // Inner outputs of 2 rows (GDs) x 3: scores 0.5, -1; speed 1, 3 -> 2; share 0, 4 -> 2.
        let inner = [0.5, 1.0, 0.0, -1.0, 3.0, 4.0];
        assert_eq!(l.means(&inner, 1), vec![0.5, -1.0, 2.0, 2.0]);
        assert_eq!(l.values(&[1.0, 6.0, 3.0, 2.0], 1, 2), vec![2.0, 4.0]);
        // d/d(scores 1, 2; speed 4; share 6): rows get (1, 2, 3), (2, 2, 3).
        assert_eq!(
            l.mean_grads(&[1.0, 2.0, 4.0, 6.0], 1),
            vec![1.0, 2.0, 3.0, 2.0, 2.0, 3.0]
        );
        assert_eq!(l.value_grads(&[2.0, 4.0], 1, 2), vec![1.0, 2.0, 1.0, 2.0]);
        assert_eq!(l.log_std(&[0.1, 0.2, 0.3]), vec![0.1, 0.1, 0.2, 0.3]);
        assert_eq!(l.log_std_grad(&[1.0, 2.0, 5.0, 7.0]), vec![3.0, 5.0, 7.0]);
    }

    #[test]
    fn pooling_is_exactly_permutation_invariant() {
        // Five GDs whose values sum differently in different orders (0.1 + 0.2 + 0.3 ...).
        let l = SetLayout::new(5, 7, 1, 0, 2).expect("fits");
        let a = [0.1f32, 0.7, 1e-3, 0.2, 0.3];
        let perm = [3usize, 0, 4, 1, 2];
        let b: Vec<f32> = perm.iter().map(|&i| a[i]).collect();
        let (mut ea, mut eb) = (Vec::new(), Vec::new());
        l.expand(&a, 1, &mut ea);
        l.expand(&b, 1, &mut eb);
        // Row j of b is GD perm[j] of a: the same bits.
        for (j, &i) in perm.iter().enumerate() {
            assert_eq!(eb[j * 3..(j + 1) * 3], ea[i * 3..(i + 1) * 3]);
        }
    }
}
