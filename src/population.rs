//! Population, task selection and Pareto analysis for the evolutionary multi-objective
//! framework (EMODRL, after PGMORL, Xu et al., ICML 2020, and the paper's Algorithms 2-3).
//!
//! Everything here is a pure function of its inputs (k-means draws only from a generator
//! seeded by its `seed` argument). Objectives are **costs** (minimised): a point is a vector
//! of length m (usually 2: f1 = total task delay, f2 = UAV energy). Weight vectors are
//! non-negative and sum to 1.
//!
//! * [`even_weights`]: the N_p evenly spread weight vectors of the population.
//! * [`select_for_weight`]: task selection (Algorithm 3, "TaskUpdate").
//! * [`PerformanceBuffer`]: PGMORL's performance-buffer population update.
//! * [`normalise`], [`kmeans`], [`interpolate`], [`balanced`]: Pareto-front analysis.
//! * [`Archive`]: an external Pareto archive (non-dominated set).
//!
//! # Malformed input
//! The analysis functions never panic on their input. They expect a *well-formed* point set,
//! every point of one length m >= 1 with finite coordinates ([`validate_points`] checks this
//! and says what is wrong as a [`PopulationError`]); on other input each documents what it does
//! (typically: a point of the wrong length or with NaN takes no part). Where a constructor or
//! an update can reject its input, it returns a [`PopulationError`]
//! ([`PerformanceBuffer::new`], [`Archive::insert`]).

use mecbench_sdk::SimRng;
use rand::{Rng, SeedableRng};
use std::cmp::Ordering;
use std::f64::consts::FRAC_PI_2;
use thiserror::Error;

/// Malformed input to a population function.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum PopulationError {
    /// A point (or reference point) has no objectives at all.
    #[error("objective vectors must have at least one objective")]
    EmptyObjectives,
    /// A point's length differs from the others'.
    #[error("point {index} has {found} objectives, expected {expected}")]
    DimensionMismatch {
        /// The index of the offending point (for [`Archive::insert`], the archive's length).
        index: usize,
        /// The length expected (that of the first point or of the archive's members).
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// A point has a NaN or infinite objective where only finite values are meaningful.
    #[error("point {index} has a non-finite objective")]
    NonFinite {
        /// The index of the offending point in its set.
        index: usize,
    },
    /// An objective vector offered to the [`Archive`] contains NaN.
    #[error("objective vector contains NaN")]
    NotANumber,
    /// A performance buffer needs at least one bin of at least one member.
    #[error(
        "a performance buffer needs bins >= 1 and size >= 1 (got bins = {bins}, size = {size})"
    )]
    InvalidBuffer {
        /// The number of bins given.
        bins: usize,
        /// The bin size given.
        size: usize,
    },
    /// The reference point of a performance buffer has a non-finite coordinate.
    #[error("the reference point {0:?} must be finite")]
    InvalidReference(Vec<f64>),
}

/// Checks that a point set is well formed: every point of the first point's length m >= 1,
/// every coordinate finite. Returns m (0 for an empty set).
///
/// # Errors
/// [`PopulationError::EmptyObjectives`] if the first point is empty,
/// [`PopulationError::DimensionMismatch`] for the first point of another length and
/// [`PopulationError::NonFinite`] for the first point with a NaN or infinite coordinate.
pub fn validate_points(points: &[Vec<f64>]) -> Result<usize, PopulationError> {
    let Some(first) = points.first() else {
        return Ok(0);
    };
    let m = first.len();
    if m == 0 {
        return Err(PopulationError::EmptyObjectives);
    }
    for (index, p) in points.iter().enumerate() {
        if p.len() != m {
            return Err(PopulationError::DimensionMismatch {
                index,
                expected: m,
                found: p.len(),
            });
        }
        if !p.iter().all(|v| v.is_finite()) {
            return Err(PopulationError::NonFinite { index });
        }
    }
    Ok(m)
}

/// Minimisation dominance: `a` is no worse than `b` everywhere and strictly better somewhere.
fn dominates(a: &[f64], b: &[f64]) -> bool {
    let mut strictly = false;
    for (x, y) in a.iter().zip(b) {
        if x > y {
            return false;
        }
        if x < y {
            strictly = true;
        }
    }
    strictly
}

/// Squared Euclidean distance.
fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Lexicographic comparison of two points (`total_cmp`, so NaN-safe).
fn lex_cmp(a: &[f64], b: &[f64]) -> Ordering {
    for (x, y) in a.iter().zip(b) {
        match x.total_cmp(y) {
            Ordering::Equal => {}
            o => return o,
        }
    }
    a.len().cmp(&b.len())
}

// ---------------------------------------------------------------------------------------------
// 1. Weights
// ---------------------------------------------------------------------------------------------

/// The N_p = `n` weight vectors of the population, evenly spread over the (m-1)-simplex.
///
/// * `n == 0` or `m == 0`: no weights.
/// * `n == 1`: the single centre weight `(1/m, ..., 1/m)` (for m = 2, `(0.5, 0.5)`).
/// * `m == 1`: `n` copies of `[1.0]` (there is only one weight).
/// * `m == 2`: `w_i = (i/(n-1), 1 - i/(n-1))` for `i = 0..n`, so `w_0 = (0, 1)` and
///   `w_{n-1} = (1, 0)`.
/// * `m > 2`: a simplex lattice (Das and Dennis): the points `a / H` where `a` runs over the
///   vectors of m non-negative integers summing to `H`, in lexicographic order of `a`. `H` is the
///   smallest number of divisions with at least `n` lattice points (`C(H+m-1, m-1) >= n`). When
///   the lattice has exactly `n` points all are returned; otherwise `n` of them are chosen by
///   greedy farthest-point sampling: first the simplex corners `e_1, ..., e_m` (the first `n` of
///   them if `n < m`), then repeatedly the lattice point farthest (Euclidean) from those chosen,
///   ties to the first in lattice order. The result is returned in lattice order.
///
/// Every vector sums to 1 up to rounding.
pub fn even_weights(n: usize, m: usize) -> Vec<Vec<f64>> {
    if n == 0 || m == 0 {
        return Vec::new();
    }
    if n == 1 {
        return vec![vec![1.0 / m as f64; m]];
    }
    if m == 1 {
        return vec![vec![1.0]; n];
    }
    if m == 2 {
        let d = (n - 1) as f64;
        return (0..n)
            .map(|i| {
                let t = i as f64 / d;
                vec![t, 1.0 - t]
            })
            .collect();
    }
    // m > 2: the smallest lattice with at least n points.
    let mut h = 1usize;
    while lattice_size(h, m) < n as u128 {
        h += 1;
    }
    let lattice = simplex_lattice(h, m);
    let chosen: Vec<usize> = if lattice.len() == n {
        (0..lattice.len()).collect()
    } else {
        farthest_point_subset(&lattice, h, n)
    };
    let hf = h as f64;
    chosen
        .into_iter()
        .map(|i| lattice[i].iter().map(|&a| a as f64 / hf).collect())
        .collect()
}

/// `C(h + m - 1, m - 1)`, saturating.
fn lattice_size(h: usize, m: usize) -> u128 {
    let k = (m - 1) as u128;
    let top = (h + m - 1) as u128;
    let mut c: u128 = 1;
    for i in 0..k {
        // c * (top - i) / (i + 1) is exact at every step.
        c = match c.checked_mul(top - i) {
            Some(v) => v / (i + 1),
            None => return u128::MAX,
        };
    }
    c
}

/// All vectors of `m` non-negative integers summing to `h`, in lexicographic order.
fn simplex_lattice(h: usize, m: usize) -> Vec<Vec<usize>> {
    fn rec(rest: usize, left: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if left == 1 {
            cur.push(rest);
            out.push(cur.clone());
            cur.pop();
            return;
        }
        for a in 0..=rest {
            cur.push(a);
            rec(rest - a, left - 1, cur, out);
            cur.pop();
        }
    }
    let mut out = Vec::new();
    rec(h, m, &mut Vec::with_capacity(m), &mut out);
    out
}

/// Greedy farthest-point sampling of `n` lattice points, starting from the simplex corners.
/// Returns indices into `lattice`, sorted.
fn farthest_point_subset(lattice: &[Vec<usize>], h: usize, n: usize) -> Vec<usize> {
    let m = lattice.first().map_or(0, Vec::len);
    let d2 = |a: &[usize], b: &[usize]| -> u128 {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| {
                let d = x.abs_diff(y) as u128;
                d * d
            })
            .sum()
    };
    let mut chosen = vec![false; lattice.len()];
    let mut order = Vec::with_capacity(n);
    // Corners e_j (a_j = h) in the order j = 0..m.
    for j in 0..m {
        if order.len() == n {
            break;
        }
        if let Some(i) = lattice.iter().position(|a| a[j] == h) {
            chosen[i] = true;
            order.push(i);
        }
    }
    let mut mind: Vec<u128> = lattice
        .iter()
        .map(|a| {
            order
                .iter()
                .map(|&c| d2(a, &lattice[c]))
                .min()
                .unwrap_or(u128::MAX)
        })
        .collect();
    while order.len() < n {
        let mut best: Option<usize> = None;
        for i in 0..lattice.len() {
            if chosen[i] {
                continue;
            }
            if best.is_none_or(|b| mind[i] > mind[b]) {
                best = Some(i);
            }
        }
        let Some(b) = best else { break };
        chosen[b] = true;
        order.push(b);
        for i in 0..lattice.len() {
            mind[i] = mind[i].min(d2(&lattice[i], &lattice[b]));
        }
    }
    order.sort_unstable();
    order
}

// ---------------------------------------------------------------------------------------------
// 2. Task selection
// ---------------------------------------------------------------------------------------------

/// Task selection (the paper's Algorithm 3, "TaskUpdate"): the index of the population member
/// with the lowest weighted cost `w . F` for the weight `w`, ties to the lowest index.
///
/// `objectives[i]` is member i's cost vector. A member whose vector differs in length from `w`,
/// or whose weighted cost is NaN (a NaN objective, or `0 * inf`), is never selected. Returns
/// `None` when no member qualifies (in particular for an empty population). `w` is not checked:
/// any vector works as a linear scalarisation, a weight vector is what is meant.
pub fn select_for_weight(objectives: &[Vec<f64>], w: &[f64]) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, f) in objectives.iter().enumerate() {
        if f.len() != w.len() {
            continue;
        }
        let cost: f64 = w.iter().zip(f).map(|(a, b)| a * b).sum();
        if cost.is_nan() {
            continue;
        }
        if best.is_none_or(|(_, c)| cost < c) {
            best = Some((i, cost));
        }
    }
    best.map(|(i, _)| i)
}

// ---------------------------------------------------------------------------------------------
// 3. Performance buffer
// ---------------------------------------------------------------------------------------------

/// PGMORL's performance buffer, used as the population update: the candidates are binned by
/// their direction in objective space and each bin keeps its best members, which keeps the
/// population both good and spread along the front.
///
/// A cost vector `F` is mapped to the maximisation vector `z = reference - F`; `reference`
/// should be finite and worse than every sensible policy in every objective (a nadir estimate).
/// The fields are public; [`PerformanceBuffer::new`] checks them. [`PerformanceBuffer::select`]
/// reads a `bins` or `size` of 0 as 1.
#[derive(Clone, Debug, PartialEq)]
pub struct PerformanceBuffer {
    /// The number of direction bins.
    pub bins: usize,
    /// The most members a bin keeps.
    pub size: usize,
    /// The reference point, in cost space; its length is the number of objectives m.
    pub reference: Vec<f64>,
}

impl PerformanceBuffer {
    /// A buffer of `bins` bins of at most `size` members each, with the given reference point.
    ///
    /// # Errors
    /// [`PopulationError::InvalidBuffer`] if `bins` or `size` is 0,
    /// [`PopulationError::EmptyObjectives`] if `reference` is empty and
    /// [`PopulationError::InvalidReference`] if it is not finite.
    pub fn new(bins: usize, size: usize, reference: Vec<f64>) -> Result<Self, PopulationError> {
        if bins == 0 || size == 0 {
            return Err(PopulationError::InvalidBuffer { bins, size });
        }
        if reference.is_empty() {
            return Err(PopulationError::EmptyObjectives);
        }
        if !reference.iter().all(|v| v.is_finite()) {
            return Err(PopulationError::InvalidReference(reference));
        }
        Ok(Self {
            bins,
            size,
            reference,
        })
    }

    /// The `bins` unit reference directions for m > 2 (see [`PerformanceBuffer::select`]).
    fn directions(bins: usize, m: usize) -> Vec<Vec<f64>> {
        even_weights(bins, m)
            .into_iter()
            .map(|d| {
                let n = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                d.into_iter().map(|v| v / n).collect()
            })
            .collect()
    }

    /// The bin of a maximisation vector `z` (all entries > 0) among `bins` bins; `directions`
    /// are the unit reference directions (used for m > 2 only).
    fn bin_of(bins: usize, z: &[f64], directions: &[Vec<f64>]) -> usize {
        match z.len() {
            0 | 1 => 0,
            2 => {
                let angle = z[1].atan2(z[0]);
                let b = (angle / FRAC_PI_2 * bins as f64).floor();
                if b >= 1.0 {
                    (b as usize).min(bins - 1)
                } else {
                    0
                }
            }
            _ => {
                let mut best = (0usize, f64::NEG_INFINITY);
                for (i, d) in directions.iter().enumerate() {
                    let cos: f64 = z.iter().zip(d).map(|(a, b)| a * b).sum();
                    if cos > best.1 {
                        best = (i, cos);
                    }
                }
                best.0
            }
        }
    }

    /// The population update: the indices of the candidates the buffer keeps, sorted.
    ///
    /// Each cost vector `F` is mapped to `z = reference - F`.
    ///
    /// * Only candidates with every `z_j > 0` (strictly better than the reference in every
    ///   objective) take part; the others are dropped, unless that leaves none, in which case
    ///   the single candidate with the largest `sum(z)` is kept (ties to the lowest index), so
    ///   the population never dies out.
    /// * A candidate whose length differs from the reference's or that has a NaN objective is
    ///   always dropped (also from that fallback); the result is empty only when no candidate
    ///   is of the right length and free of NaN.
    /// * The candidates taking part are binned by direction and each bin keeps its `size`
    ///   members with the largest Euclidean norm `|z|`, ties to the lowest index. The result is
    ///   the union over the bins.
    ///
    /// Bins, with m the reference's length:
    /// * m = 2: the angle `atan2(z2, z1)` in `(0, pi/2)` is split into `bins` equal bins,
    ///   `floor(angle / (pi/2) * bins)`, clamped to `bins - 1`.
    /// * m > 2: the bins are `bins` reference directions, [`even_weights`]`(bins, m)` scaled to
    ///   unit length; `z` goes to the direction with the smallest angle to it (the largest
    ///   cosine), ties to the lowest bin.
    /// * m = 1: a single bin (there is one direction only).
    pub fn select(&self, candidates: &[Vec<f64>]) -> Vec<usize> {
        let bins = self.bins.max(1);
        let size = self.size.max(1);
        let m = self.reference.len();
        let zs: Vec<Option<Vec<f64>>> = candidates
            .iter()
            .map(|f| {
                if f.len() != m || f.iter().any(|v| v.is_nan()) {
                    return None;
                }
                let z: Vec<f64> = self.reference.iter().zip(f).map(|(r, x)| r - x).collect();
                (!z.iter().any(|v| v.is_nan())).then_some(z)
            })
            .collect();
        let valid: Vec<usize> = (0..zs.len())
            .filter(|&i| zs[i].as_ref().is_some_and(|z| z.iter().all(|&v| v > 0.0)))
            .collect();
        if valid.is_empty() {
            let mut best: Option<(usize, f64)> = None;
            for (i, z) in zs.iter().enumerate() {
                let Some(z) = z else { continue };
                let s: f64 = z.iter().sum();
                // NaN sums (inf - inf) lose to everything.
                if best.is_none_or(|(_, b)| s > b || b.is_nan() && !s.is_nan()) {
                    best = Some((i, s));
                }
            }
            return best.map(|(i, _)| vec![i]).unwrap_or_default();
        }
        let directions = if m > 2 {
            Self::directions(bins, m)
        } else {
            Vec::new()
        };
        let mut per_bin: Vec<Vec<(usize, f64)>> = vec![Vec::new(); bins];
        for &i in &valid {
            let Some(z) = &zs[i] else { continue };
            let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
            per_bin[Self::bin_of(bins, z, &directions)].push((i, norm));
        }
        let mut kept = Vec::new();
        for mut bin in per_bin {
            // Largest norm first, ties to the lowest index.
            bin.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            kept.extend(bin.into_iter().take(size).map(|(i, _)| i));
        }
        kept.sort_unstable();
        kept
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Pareto analysis
// ---------------------------------------------------------------------------------------------

/// Min-max normalisation of each objective to `[0, 1]` over the set: `(x - min) / (max - min)`;
/// an objective that is constant over the set maps to 0.
///
/// The output has the shape of the input. Objective j's range is taken over the finite values
/// of the points that have a j-th objective; outside a well-formed set, `+inf` maps to 1,
/// `-inf` to 0 and NaN stays NaN.
pub fn normalise(points: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let m = points.iter().map(Vec::len).max().unwrap_or(0);
    let mut lo = vec![f64::INFINITY; m];
    let mut hi = vec![f64::NEG_INFINITY; m];
    for p in points {
        for (j, &v) in p.iter().enumerate() {
            if v.is_finite() {
                lo[j] = lo[j].min(v);
                hi[j] = hi[j].max(v);
            }
        }
    }
    points
        .iter()
        .map(|p| {
            p.iter()
                .enumerate()
                .map(|(j, &v)| {
                    if v.is_nan() {
                        f64::NAN
                    } else if v == f64::INFINITY {
                        1.0
                    } else if v == f64::NEG_INFINITY {
                        0.0
                    } else if hi[j] > lo[j] {
                        ((v - lo[j]) / (hi[j] - lo[j])).clamp(0.0, 1.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect()
}

/// The result of [`kmeans`].
#[derive(Clone, Debug, PartialEq)]
pub struct KMeans {
    /// The cluster of each point, in `0..centroids.len()`; every cluster has a member.
    pub assignments: Vec<usize>,
    /// The centroid (mean of its members) of each cluster, in canonical order: sorted by the
    /// first coordinate, then the next ones, ties to the cluster holding the lowest point index.
    pub centroids: Vec<Vec<f64>>,
}

/// Deterministic k-means clustering of a point set (normalise first with [`normalise`] when
/// the objectives have different scales).
///
/// * `k` is clamped to `[1, number of distinct points]` (exact equality), so every cluster is
///   non-empty; an empty set gives an empty result.
/// * Seeding is k-means++ drawn from [`SimRng`] (xoshiro256++) `seed_from_u64(seed)`: the first
///   centroid is a uniformly drawn point, each further one a point drawn with probability
///   proportional to its squared distance to the nearest chosen centroid.
/// * Then Lloyd iterations (assign each point to its nearest centroid, ties to the lowest
///   cluster; move each centroid to its members' mean) until no assignment changes or `iters`
///   iterations have run. A cluster left empty takes the point farthest from its own centroid
///   among the points of clusters with two or more members. The returned centroids are the
///   means of the returned assignments.
/// * Finally the clusters are relabelled in canonical order (see [`KMeans::centroids`]), so
///   the labels do not depend on the order in which the seeding drew the centroids.
///
/// On a set that is not well formed (see [`validate_points`]) every point is read with the
/// first point's length m, a missing or non-finite coordinate read as 0.
pub fn kmeans(points: &[Vec<f64>], k: usize, seed: u64, iters: usize) -> KMeans {
    let n = points.len();
    if n == 0 {
        return KMeans {
            assignments: Vec::new(),
            centroids: Vec::new(),
        };
    }
    let m = points[0].len();
    let points: Vec<Vec<f64>> = points
        .iter()
        .map(|p| {
            (0..m)
                .map(|j| p.get(j).copied().filter(|v| v.is_finite()).unwrap_or(0.0))
                .collect()
        })
        .collect();
    let distinct = (0..n)
        .filter(|&i| !points[..i].iter().any(|q| *q == points[i]))
        .count();
    let k = k.clamp(1, distinct);

    // k-means++ seeding.
    let mut rng = SimRng::seed_from_u64(seed);
    let mut centroids: Vec<Vec<f64>> = Vec::with_capacity(k);
    centroids.push(points[rng.random_range(0..n)].clone());
    let mut d2: Vec<f64> = points.iter().map(|p| dist2(p, &centroids[0])).collect();
    while centroids.len() < k {
        let total: f64 = d2.iter().sum();
        let r = rng.random::<f64>() * total;
        // The last point of positive weight, should rounding never carry `acc` past `r`.
        let mut pick = d2.iter().rposition(|&d| d > 0.0).unwrap_or(0);
        let mut acc = 0.0;
        for (i, &d) in d2.iter().enumerate() {
            if d > 0.0 {
                acc += d;
                if acc > r {
                    pick = i;
                    break;
                }
            }
        }
        let c = points[pick].clone();
        for (di, p) in d2.iter_mut().zip(&points) {
            *di = di.min(dist2(p, &c));
        }
        centroids.push(c);
    }

    // Lloyd iterations.
    let mut assignments = nearest(&points, &centroids);
    for _ in 0..iters {
        let cents = update(&points, &mut assignments, &centroids, m);
        let next = nearest(&points, &cents);
        centroids = cents;
        if next == assignments {
            break;
        }
        assignments = next;
    }
    let cents = update(&points, &mut assignments, &centroids, m);

    // Canonical relabelling.
    let mut first_member = vec![usize::MAX; k];
    for (i, &a) in assignments.iter().enumerate() {
        first_member[a] = first_member[a].min(i);
    }
    let mut order: Vec<usize> = (0..k).collect();
    order.sort_by(|&a, &b| {
        lex_cmp(&cents[a], &cents[b]).then(first_member[a].cmp(&first_member[b]))
    });
    let mut relabel = vec![0usize; k];
    for (new, &old) in order.iter().enumerate() {
        relabel[old] = new;
    }
    KMeans {
        assignments: assignments.iter().map(|&a| relabel[a]).collect(),
        centroids: order.iter().map(|&c| cents[c].clone()).collect(),
    }
}

/// The nearest centroid of each point, ties to the lowest cluster.
fn nearest(points: &[Vec<f64>], centroids: &[Vec<f64>]) -> Vec<usize> {
    points
        .iter()
        .map(|p| {
            let mut best = (0usize, f64::INFINITY);
            for (c, q) in centroids.iter().enumerate() {
                let d = dist2(p, q);
                if d < best.1 {
                    best = (c, d);
                }
            }
            best.0
        })
        .collect()
}

/// The centroid step: the members' means, after giving each empty cluster a point (see
/// [`repair_empty`]).
fn update(
    points: &[Vec<f64>],
    assignments: &mut [usize],
    prev: &[Vec<f64>],
    m: usize,
) -> Vec<Vec<f64>> {
    let mut cents = means(points, assignments, prev, m);
    if repair_empty(points, assignments, &mut cents) {
        cents = means(points, assignments, &cents, m);
    }
    cents
}

/// The mean of each cluster's members; an empty cluster keeps its previous centroid.
fn means(points: &[Vec<f64>], assignments: &[usize], prev: &[Vec<f64>], m: usize) -> Vec<Vec<f64>> {
    let k = prev.len();
    let mut sums = vec![vec![0.0; m]; k];
    let mut counts = vec![0usize; k];
    for (p, &a) in points.iter().zip(assignments) {
        counts[a] += 1;
        for (s, v) in sums[a].iter_mut().zip(p) {
            *s += v;
        }
    }
    sums.into_iter()
        .zip(counts)
        .zip(prev)
        .map(|((s, c), old)| {
            if c == 0 {
                old.clone()
            } else {
                s.into_iter().map(|v| v / c as f64).collect()
            }
        })
        .collect()
}

/// Gives each empty cluster the point farthest from its own centroid among the points of
/// clusters with two or more members (ties to the lowest index). Returns whether anything moved.
fn repair_empty(
    points: &[Vec<f64>],
    assignments: &mut [usize],
    centroids: &mut [Vec<f64>],
) -> bool {
    let k = centroids.len();
    let mut counts = vec![0usize; k];
    for &a in assignments.iter() {
        counts[a] += 1;
    }
    let mut moved = false;
    for c in 0..k {
        if counts[c] > 0 {
            continue;
        }
        let mut best: Option<(usize, f64)> = None;
        for (i, p) in points.iter().enumerate() {
            let a = assignments[i];
            if counts[a] < 2 {
                continue;
            }
            let d = dist2(p, &centroids[a]);
            if best.is_none_or(|(_, b)| d > b) {
                best = Some((i, d));
            }
        }
        let Some((i, _)) = best else { break };
        counts[assignments[i]] -= 1;
        assignments[i] = c;
        counts[c] = 1;
        centroids[c] = points[i].clone();
        moved = true;
    }
    moved
}

/// A dense polyline through each cluster of a front.
///
/// Cluster labels run over `0..=max(assignments)`; polyline `c` is built from the points with
/// `assignments[i] == c`, sorted by f1 (the first objective; ties keep index order). Each pair
/// of consecutive points is joined by `per_segment` evenly spaced points including both
/// endpoints, the shared endpoint of two segments appearing once, so a cluster of `s >= 1`
/// members gives `(s - 1) * (per_segment - 1) + 1` points and a single-member cluster gives
/// that point. A label with no members gives an empty polyline.
///
/// A `per_segment` below 2 is read as 2 (the members themselves). Only the first
/// `n = min(points.len(), assignments.len())` pairs are used, and a point whose label is `n`
/// or more (no clustering of n points has such a label) is ignored; between points of different lengths
/// the interpolated points have the shorter length, and a point without objectives sorts last.
pub fn interpolate(
    points: &[Vec<f64>],
    assignments: &[usize],
    per_segment: usize,
) -> Vec<Vec<Vec<f64>>> {
    let per_segment = per_segment.max(2);
    let n = points.len().min(assignments.len());
    // A label of n or more cannot name one of n clusters: such points are ignored.
    let Some(&max) = assignments[..n].iter().filter(|&&a| a < n).max() else {
        return Vec::new();
    };
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); max + 1];
    for (i, &a) in assignments[..n].iter().enumerate() {
        if a < n {
            members[a].push(i);
        }
    }
    let f1 = |i: usize| points[i].first().copied().unwrap_or(f64::NAN);
    let steps = (per_segment - 1) as f64;
    members
        .into_iter()
        .map(|mut idx| {
            idx.sort_by(|&a, &b| f1(a).total_cmp(&f1(b)));
            let mut line: Vec<Vec<f64>> = Vec::new();
            if let Some(&first) = idx.first() {
                line.push(points[first].clone());
            }
            for pair in idx.windows(2) {
                let (a, b) = (&points[pair[0]], &points[pair[1]]);
                for j in 1..per_segment {
                    if j + 1 == per_segment {
                        line.push(b.clone());
                    } else {
                        let t = j as f64 / steps;
                        line.push(a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect());
                    }
                }
            }
            line
        })
        .collect()
}

/// The balanced solution of a front: the index of the point nearest (Euclidean) to the ideal
/// point `(0, ..., 0)` after normalising each objective to `[0, 1]` over the set (see
/// [`normalise`]), ties to the lowest index. `None` for an empty set.
///
/// A point whose length differs from the first point's, or with a NaN objective, is never
/// chosen (`None` if no point qualifies).
pub fn balanced(points: &[Vec<f64>]) -> Option<usize> {
    let m = points.first()?.len();
    let norm = normalise(points);
    let mut best: Option<(usize, f64)> = None;
    for (i, p) in norm.iter().enumerate() {
        if p.len() != m {
            continue;
        }
        let d: f64 = p.iter().map(|v| v * v).sum();
        if d.is_nan() {
            continue;
        }
        if best.is_none_or(|(_, b)| d < b) {
            best = Some((i, d));
        }
    }
    best.map(|(i, _)| i)
}

// ---------------------------------------------------------------------------------------------
// 5. External Pareto archive
// ---------------------------------------------------------------------------------------------

/// An external Pareto archive: a set of mutually non-dominated cost vectors (minimisation),
/// each with an item (a policy, its id, ...). Members keep their insertion order.
#[derive(Clone, Debug, PartialEq)]
pub struct Archive<T> {
    members: Vec<(Vec<f64>, T)>,
}

impl<T> Default for Archive<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T> Archive<T> {
    /// An empty archive.
    pub fn new() -> Self {
        Self {
            members: Vec::new(),
        }
    }

    /// Offers a point: it is rejected (returns `Ok(false)`) if a member dominates it or equals
    /// it; otherwise the members it dominates are removed and it is appended (`Ok(true)`).
    /// Infinite objectives are allowed (compared as usual); NaN is not.
    ///
    /// # Errors
    /// [`PopulationError::NotANumber`] if an objective is NaN,
    /// [`PopulationError::EmptyObjectives`] if the vector is empty and
    /// [`PopulationError::DimensionMismatch`] if its length differs from the members'
    /// (`index` is then the archive's length). The archive is unchanged on error.
    pub fn insert(&mut self, objectives: Vec<f64>, item: T) -> Result<bool, PopulationError> {
        if objectives.is_empty() {
            return Err(PopulationError::EmptyObjectives);
        }
        if objectives.iter().any(|v| v.is_nan()) {
            return Err(PopulationError::NotANumber);
        }
        if let Some((first, _)) = self.members.first() {
            if first.len() != objectives.len() {
                return Err(PopulationError::DimensionMismatch {
                    index: self.members.len(),
                    expected: first.len(),
                    found: objectives.len(),
                });
            }
        }
        if self
            .members
            .iter()
            .any(|(f, _)| *f == objectives || dominates(f, &objectives))
        {
            return Ok(false);
        }
        self.members.retain(|(f, _)| !dominates(&objectives, f));
        self.members.push((objectives, item));
        Ok(true)
    }

    /// The members, `(objectives, item)`, in insertion order.
    pub fn members(&self) -> &[(Vec<f64>, T)] {
        &self.members
    }

    /// The number of members.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// Whether the archive is empty.
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// The members, consuming the archive.
    pub fn into_members(self) -> Vec<(Vec<f64>, T)> {
        self.members
    }
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    fn close_all(a: &[Vec<f64>], b: &[Vec<f64>]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(x, y))
    }

    // --- validation ---

    #[test]
    fn validate_points_reports_what_is_wrong() {
        assert_eq!(validate_points(&[]), Ok(0));
        assert_eq!(validate_points(&[vec![1.0, 2.0], vec![3.0, 4.0]]), Ok(2));
        assert_eq!(
            validate_points(&[vec![]]),
            Err(PopulationError::EmptyObjectives)
        );
        assert_eq!(
            validate_points(&[vec![1.0, 2.0], vec![3.0]]),
            Err(PopulationError::DimensionMismatch {
                index: 1,
                expected: 2,
                found: 1
            })
        );
        assert_eq!(
            validate_points(&[vec![1.0, 2.0], vec![3.0, f64::INFINITY]]),
            Err(PopulationError::NonFinite { index: 1 })
        );
    }

    // --- 1. weights ---

    #[test]
    fn even_weights_two_objectives() {
        let w = even_weights(5, 2);
        let want = vec![
            vec![0.0, 1.0],
            vec![0.25, 0.75],
            vec![0.5, 0.5],
            vec![0.75, 0.25],
            vec![1.0, 0.0],
        ];
        assert!(close_all(&w, &want), "{w:?}");
        assert_eq!(even_weights(1, 2), vec![vec![0.5, 0.5]]);
        assert_eq!(even_weights(2, 2), vec![vec![0.0, 1.0], vec![1.0, 0.0]]);
        assert!(even_weights(0, 2).is_empty());
        assert!(even_weights(3, 0).is_empty());
        assert_eq!(even_weights(3, 1), vec![vec![1.0]; 3]);
    }

    #[test]
    fn even_weights_simplex_lattice() {
        // H = 2, m = 3: exactly 6 lattice points, in lexicographic order.
        let w = even_weights(6, 3);
        let want = vec![
            vec![0.0, 0.0, 1.0],
            vec![0.0, 0.5, 0.5],
            vec![0.0, 1.0, 0.0],
            vec![0.5, 0.0, 0.5],
            vec![0.5, 0.5, 0.0],
            vec![1.0, 0.0, 0.0],
        ];
        assert!(close_all(&w, &want), "{w:?}");
        // n = 4: the H = 2 lattice (6 points); the 3 corners, then the point farthest from
        // them: all midpoints tie (squared lattice distance 2), the first in lattice order wins.
        let w = even_weights(4, 3);
        let want = vec![
            vec![0.0, 0.0, 1.0],
            vec![0.0, 0.5, 0.5],
            vec![0.0, 1.0, 0.0],
            vec![1.0, 0.0, 0.0],
        ];
        assert!(close_all(&w, &want), "{w:?}");
        // n = 7 > 6: H = 3 (10 points); after the corners the centre (1,1,1)/3 is farthest.
        let w = even_weights(7, 3);
        assert_eq!(w.len(), 7);
        assert!(w.iter().any(|v| close(v, &[1.0 / 3.0; 3])), "{w:?}");
        assert_eq!(even_weights(1, 4), vec![vec![0.25; 4]]);
        for n in 1..30 {
            for m in 3..6 {
                let w = even_weights(n, m);
                assert_eq!(w.len(), n);
                for v in &w {
                    assert_eq!(v.len(), m);
                    assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                    assert!(v.iter().all(|&x| x >= 0.0));
                }
                for i in 0..w.len() {
                    for j in 0..i {
                        assert!(!close(&w[i], &w[j]), "n {n} m {m}: duplicate weight");
                    }
                }
            }
        }
    }

    // --- 2. task selection ---

    #[test]
    fn select_for_weight_picks_lowest_weighted_cost() {
        let pop = vec![
            vec![1.0, 9.0], // w=(1,0): 1   w=(0,1): 9   w=(.5,.5): 5
            vec![4.0, 4.0], //          4            4             4
            vec![9.0, 1.0], //          9            1             5
            vec![3.0, 5.0], //          3            5             4 (ties with 1, later)
        ];
        assert_eq!(select_for_weight(&pop, &[1.0, 0.0]), Some(0));
        assert_eq!(select_for_weight(&pop, &[0.0, 1.0]), Some(2));
        assert_eq!(select_for_weight(&pop, &[0.5, 0.5]), Some(1));
        // w = (.75, .25): 3.0, 4.0, 7.0, 3.5 -> 0.
        assert_eq!(select_for_weight(&pop, &[0.75, 0.25]), Some(0));
        // w = (.25, .75): 7.0, 4.0, 3.0, 4.5 -> 2.
        assert_eq!(select_for_weight(&pop, &[0.25, 0.75]), Some(2));
        assert_eq!(select_for_weight(&[], &[0.5, 0.5]), None);
    }

    #[test]
    fn select_for_weight_skips_malformed_members() {
        let pop = vec![
            vec![0.0],                // wrong length
            vec![f64::NAN, 0.0],      // NaN cost
            vec![f64::INFINITY, 0.0], // 0 * inf = NaN under w = (0, 1)
            vec![5.0, 5.0],
        ];
        assert_eq!(select_for_weight(&pop, &[0.0, 1.0]), Some(3));
        // Under w = (.5, .5) the infinite member costs inf: still 3.
        assert_eq!(select_for_weight(&pop, &[0.5, 0.5]), Some(3));
        assert_eq!(select_for_weight(&pop[..3], &[0.0, 1.0]), None);
        assert_eq!(select_for_weight(&pop, &[1.0 / 3.0; 3]), None);
    }

    // --- 3. performance buffer ---

    #[test]
    fn buffer_hand_worked_three_bins_of_one() {
        // Reference (10, 10); the bins split the angle at 30 and 60 degrees.
        let buf = PerformanceBuffer::new(3, 1, vec![10.0, 10.0]).unwrap();
        let cands = vec![
            vec![2.0, 8.0],  // 0: z=(8,2)  14.0 deg, bin 0, |z|=8.25 -> kept
            vec![4.0, 9.0],  // 1: z=(6,1)   9.5 deg, bin 0, |z|=6.08
            vec![5.0, 5.0],  // 2: z=(5,5)  45 deg,   bin 1, |z|=7.07 -> kept
            vec![6.0, 6.0],  // 3: z=(4,4)  45 deg,   bin 1, |z|=5.66
            vec![8.0, 1.0],  // 4: z=(2,9)  77.5 deg, bin 2, |z|=9.22 -> kept
            vec![11.0, 2.0], // 5: z=(-1,8) not all positive: dropped
            vec![5.0, 5.0],  // 6: same as 2, ties on norm: the lower index 2 wins
            vec![10.0, 0.0], // 7: z=(0,10), z1 = 0: dropped
        ];
        assert_eq!(buf.select(&cands), vec![0, 2, 4]);
        // With size 2 the runners-up join: bin 0 {0, 1}, bin 1 {2, 6}, bin 2 {4}.
        let buf2 = PerformanceBuffer { size: 2, ..buf };
        assert_eq!(buf2.select(&cands), vec![0, 1, 2, 4, 6]);
    }

    #[test]
    fn buffer_boundary_and_fallback() {
        let buf = PerformanceBuffer::new(2, 1, vec![1.0, 1.0]).unwrap();
        // No candidate beats the reference everywhere: keep the best by sum(z).
        // z = (-1, .5), (.5, -2), (-.5, .8): sums -0.5, -1.5, 0.3 -> 2.
        let cands = vec![vec![2.0, 0.5], vec![0.5, 3.0], vec![1.5, 0.2]];
        assert_eq!(buf.select(&cands), vec![2]);
        assert_eq!(buf.select(&[]), Vec::<usize>::new());
        // Exactly 45 degrees with 2 bins: floor(0.5 * 2) = 1, the upper bin.
        // 0: z=(.5,.5) 45 deg, bin 1, |z|=.707; 1: z=(.1,.8) 82.9 deg, bin 1, |z|=.806.
        let cands = vec![vec![0.5, 0.5], vec![0.9, 0.2]];
        assert_eq!(buf.select(&cands), vec![1]);
        // Malformed candidates are always dropped, also from the fallback.
        let cands = vec![
            vec![0.5],
            vec![f64::NAN, 0.5],
            vec![3.0, 3.0],
            vec![0.5, 0.5],
        ];
        assert_eq!(buf.select(&cands), vec![3]);
        assert_eq!(buf.select(&cands[..3]), vec![2]);
        assert_eq!(buf.select(&cands[..2]), Vec::<usize>::new());
        // bins = 0 and size = 0 in a literal read as 1.
        let lit = PerformanceBuffer {
            bins: 0,
            size: 0,
            reference: vec![1.0, 1.0],
        };
        assert_eq!(lit.select(&[vec![0.5, 0.5], vec![0.2, 0.2]]), vec![1]);
    }

    #[test]
    fn buffer_m1_and_m3() {
        // m = 1: one bin, the `size` largest z = 10 - f.
        let buf = PerformanceBuffer::new(5, 2, vec![10.0]).unwrap();
        assert_eq!(
            buf.select(&[vec![3.0], vec![1.0], vec![2.0], vec![12.0]]),
            vec![1, 2]
        );
        // m = 3, 3 bins: directions are the corners e1, e2, e3 (even_weights(3, 3)).
        let buf = PerformanceBuffer::new(3, 1, vec![1.0, 1.0, 1.0]).unwrap();
        let cands = vec![
            vec![0.1, 0.9, 0.9], // z=(.9,.1,.1) -> e1, |z|^2=.83
            vec![0.2, 0.9, 0.9], // z=(.8,.1,.1) -> e1, smaller
            vec![0.9, 0.9, 0.3], // z=(.1,.1,.7) -> e3
            vec![0.9, 0.5, 0.9], // z=(.1,.5,.1) -> e2
        ];
        assert_eq!(buf.select(&cands), vec![0, 2, 3]);
    }

    #[test]
    fn buffer_respects_bin_sizes() {
        let mut rng = SimRng::seed_from_u64(7);
        for (m, bins, size) in [(2, 4, 2), (2, 7, 3), (3, 5, 2), (4, 6, 1)] {
            let buf = PerformanceBuffer::new(bins, size, vec![1.0; m]).unwrap();
            let cands: Vec<Vec<f64>> = (0..200)
                .map(|_| (0..m).map(|_| rng.random::<f64>() * 1.2).collect())
                .collect();
            let kept = buf.select(&cands);
            assert!(kept.windows(2).all(|w| w[0] < w[1]), "sorted, unique");
            let dirs = PerformanceBuffer::directions(bins, m);
            let z = |i: usize| -> Vec<f64> { cands[i].iter().map(|f| 1.0 - f).collect() };
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let mut per_bin = vec![Vec::new(); bins];
            for i in 0..cands.len() {
                let zi = z(i);
                if zi.iter().all(|&v| v > 0.0) {
                    per_bin[PerformanceBuffer::bin_of(bins, &zi, &dirs)].push(i);
                }
            }
            for members in &per_bin {
                let in_kept: Vec<usize> = members
                    .iter()
                    .copied()
                    .filter(|i| kept.contains(i))
                    .collect();
                assert!(in_kept.len() <= size);
                assert_eq!(in_kept.len(), members.len().min(size));
                // The kept ones have the largest norms of their bin.
                let min_kept = in_kept
                    .iter()
                    .map(|&i| norm(&z(i)))
                    .fold(f64::INFINITY, f64::min);
                for &i in members {
                    if !in_kept.contains(&i) {
                        assert!(norm(&z(i)) <= min_kept);
                    }
                }
            }
            assert!(per_bin.iter().filter(|b| !b.is_empty()).count() > 1);
            assert!(kept.len() <= bins * size);
            assert!(kept.iter().all(|&i| z(i).iter().all(|&v| v > 0.0)));
        }
    }

    #[test]
    fn buffer_new_rejects_bad_settings() {
        assert_eq!(
            PerformanceBuffer::new(0, 1, vec![1.0, 1.0]),
            Err(PopulationError::InvalidBuffer { bins: 0, size: 1 })
        );
        assert_eq!(
            PerformanceBuffer::new(1, 0, vec![1.0, 1.0]),
            Err(PopulationError::InvalidBuffer { bins: 1, size: 0 })
        );
        assert_eq!(
            PerformanceBuffer::new(1, 1, vec![]),
            Err(PopulationError::EmptyObjectives)
        );
        assert!(matches!(
            PerformanceBuffer::new(1, 1, vec![f64::INFINITY, 1.0]),
            Err(PopulationError::InvalidReference(_))
        ));
    }

    // --- 4. Pareto analysis ---

    #[test]
    fn normalise_min_max() {
        let pts = vec![
            vec![1.0, 5.0, 2.0],
            vec![3.0, 5.0, 4.0],
            vec![2.0, 5.0, 8.0],
        ];
        let want = vec![
            vec![0.0, 0.0, 0.0],
            vec![1.0, 0.0, 1.0 / 3.0],
            vec![0.5, 0.0, 1.0],
        ];
        let n = normalise(&pts);
        assert!(close_all(&n, &want), "{n:?}");
        assert!(normalise(&[]).is_empty());
        // Outside a well-formed set: ranges over finite values, inf -> 1, -inf -> 0, NaN stays.
        let n = normalise(&[
            vec![0.0, f64::INFINITY],
            vec![2.0, 1.0],
            vec![1.0],
            vec![f64::NAN, f64::NEG_INFINITY],
        ]);
        assert_eq!(n[0], vec![0.0, 1.0]);
        assert_eq!(n[1], vec![1.0, 0.0]); // the only finite f2 is constant: 0
        assert_eq!(n[2], vec![0.5]);
        assert!(n[3][0].is_nan());
        assert_eq!(n[3][1], 0.0);
    }

    fn three_clusters() -> (Vec<Vec<f64>>, Vec<usize>) {
        // A front with three tight, well-separated groups, interleaved in index order.
        let pts = vec![
            vec![0.52, 0.49], // middle
            vec![0.10, 0.90], // left
            vec![0.90, 0.11], // right
            vec![0.11, 0.88],
            vec![0.49, 0.51],
            vec![0.92, 0.09],
            vec![0.09, 0.91],
            vec![0.50, 0.50],
            vec![0.91, 0.10],
        ];
        let want = vec![1, 0, 2, 0, 1, 2, 0, 1, 2];
        (pts, want)
    }

    #[test]
    fn kmeans_finds_three_separated_clusters_for_any_seed() {
        let (pts, want) = three_clusters();
        let mean = |idx: &[usize]| -> Vec<f64> {
            (0..2)
                .map(|j| idx.iter().map(|&i| pts[i][j]).sum::<f64>() / idx.len() as f64)
                .collect()
        };
        let want_c = vec![mean(&[1, 3, 6]), mean(&[0, 4, 7]), mean(&[2, 5, 8])];
        for seed in 0..50 {
            let km = kmeans(&pts, 3, seed, 100);
            assert_eq!(km.assignments, want, "seed {seed}");
            assert!(close_all(&km.centroids, &want_c), "seed {seed}");
        }
        assert_eq!(kmeans(&pts, 2, 3, 100), kmeans(&pts, 2, 3, 100));
        // k = 1 (and k = 0, clamped to 1): one cluster at the mean.
        for k in [0, 1] {
            let km = kmeans(&pts, k, 0, 10);
            assert_eq!(km.assignments, vec![0; 9]);
            assert!(close_all(
                &km.centroids,
                &[mean(&(0..9).collect::<Vec<_>>())]
            ));
        }
    }

    #[test]
    fn kmeans_k_larger_than_points() {
        let pts = vec![
            vec![0.0, 1.0],
            vec![1.0, 0.0],
            vec![0.0, 1.0],
            vec![0.5, 0.5],
        ];
        // 3 distinct points: k = 10 is clamped to 3, each distinct point its own cluster.
        for seed in 0..20 {
            let km = kmeans(&pts, 10, seed, 50);
            assert_eq!(
                km.centroids,
                vec![vec![0.0, 1.0], vec![0.5, 0.5], vec![1.0, 0.0]]
            );
            assert_eq!(km.assignments, vec![0, 2, 0, 1]);
        }
        let one = kmeans(&[vec![0.3, 0.3]], 5, 1, 10);
        assert_eq!(one.assignments, vec![0]);
        assert_eq!(one.centroids, vec![vec![0.3, 0.3]]);
        let empty = kmeans(&[], 3, 1, 10);
        assert!(empty.assignments.is_empty() && empty.centroids.is_empty());
        // Malformed points are read with the first point's length, bad coordinates as 0.
        let km = kmeans(
            &[vec![1.0, 1.0], vec![f64::NAN], vec![0.0, 0.0, 9.0]],
            5,
            0,
            10,
        );
        assert_eq!(km.centroids, vec![vec![0.0, 0.0], vec![1.0, 1.0]]);
        assert_eq!(km.assignments, vec![1, 0, 0]);
    }

    #[test]
    fn kmeans_every_cluster_non_empty() {
        let mut rng = SimRng::seed_from_u64(11);
        for trial in 0..20u64 {
            let pts: Vec<Vec<f64>> = (0..30)
                .map(|_| vec![rng.random::<f64>(), rng.random::<f64>()])
                .collect();
            for k in 1..8 {
                for iters in [0, 1, 3, 100] {
                    let km = kmeans(&pts, k, trial, iters);
                    assert_eq!(km.centroids.len(), k);
                    for c in 0..k {
                        assert!(km.assignments.contains(&c));
                    }
                    assert!(km.centroids.windows(2).all(|w| w[0][0] <= w[1][0]));
                }
            }
        }
    }

    #[test]
    fn interpolate_hand_worked() {
        // Cluster 0: three points out of f1 order; cluster 1: a single point.
        let pts = vec![
            vec![1.0, 0.0],
            vec![5.0, 5.0],
            vec![0.0, 1.0],
            vec![0.5, 0.4],
        ];
        let asg = vec![0, 1, 0, 0];
        let lines = interpolate(&pts, &asg, 3);
        assert_eq!(lines.len(), 2);
        // Sorted by f1: (0,1), (.5,.4), (1,0); 3 points per segment, the joint (.5,.4) once.
        let want = vec![
            vec![0.0, 1.0],
            vec![0.25, 0.7],
            vec![0.5, 0.4],
            vec![0.75, 0.2],
            vec![1.0, 0.0],
        ];
        assert!(close_all(&lines[0], &want), "{:?}", lines[0]);
        assert_eq!(lines[1], vec![vec![5.0, 5.0]]);
        // per_segment = 2 (and below, read as 2): the sorted members.
        let members = vec![vec![0.0, 1.0], vec![0.5, 0.4], vec![1.0, 0.0]];
        assert_eq!(interpolate(&pts, &asg, 2)[0], members);
        assert_eq!(interpolate(&pts, &asg, 0)[0], members);
        // Length (s-1)(p-1)+1 = 2*4+1.
        assert_eq!(interpolate(&pts, &asg, 5)[0].len(), 9);
        // A label without members gives an empty polyline.
        let lines = interpolate(&pts, &[0, 2, 0, 0], 2);
        assert_eq!(lines.len(), 3);
        assert!(lines[1].is_empty());
        assert!(interpolate(&[], &[], 3).is_empty());
        // Only the first min(len) pairs are used.
        assert_eq!(
            interpolate(&pts, &[0, 0], 2),
            vec![vec![vec![1.0, 0.0], vec![5.0, 5.0]]]
        );
    }

    #[test]
    fn balanced_hand_worked() {
        // f1 in [0, 4], f2 in [0, 100]: normalised (0,1), (.5,.4), (.75,.1), (1,0);
        // squared distances 1, .41, .5725, 1 -> index 1.
        let pts = vec![
            vec![0.0, 100.0],
            vec![2.0, 40.0],
            vec![3.0, 10.0],
            vec![4.0, 0.0],
        ];
        assert_eq!(balanced(&pts), Some(1));
        // (0,1), (1/3,1/3), (1,0) -> the middle one.
        let pts = vec![vec![1.0, 10.0], vec![4.0, 4.0], vec![10.0, 1.0]];
        assert_eq!(balanced(&pts), Some(1));
        // Ties go to the lowest index.
        assert_eq!(balanced(&[vec![0.0, 1.0], vec![1.0, 0.0]]), Some(0));
        assert_eq!(balanced(&[]), None);
        // NaN and wrong-length points are never chosen.
        assert_eq!(
            balanced(&[vec![f64::NAN, 0.0], vec![0.0], vec![1.0, 1.0]]),
            Some(2)
        );
        assert_eq!(balanced(&[vec![f64::NAN, 1.0]]), None);
    }

    // --- 5. archive ---

    #[test]
    fn archive_basic() {
        let mut a = Archive::new();
        assert!(a.is_empty());
        assert_eq!(a.insert(vec![2.0, 2.0], "a"), Ok(true));
        assert_eq!(a.insert(vec![2.0, 2.0], "dup"), Ok(false)); // equal
        assert_eq!(a.insert(vec![3.0, 2.0], "dominated"), Ok(false));
        assert_eq!(a.insert(vec![1.0, 3.0], "b"), Ok(true));
        assert_eq!(a.insert(vec![3.0, 1.0], "c"), Ok(true));
        assert_eq!(a.len(), 3);
        // Dominates a and b, not c.
        assert_eq!(a.insert(vec![1.0, 2.0], "d"), Ok(true));
        let items: Vec<&str> = a.members().iter().map(|(_, t)| *t).collect();
        assert_eq!(items, vec!["c", "d"]);
        assert_eq!(
            a.insert(vec![f64::NAN, 0.0], "nan"),
            Err(PopulationError::NotANumber)
        );
        assert_eq!(
            a.insert(vec![0.0], "short"),
            Err(PopulationError::DimensionMismatch {
                index: 2,
                expected: 2,
                found: 1
            })
        );
        assert_eq!(
            a.insert(vec![], "empty"),
            Err(PopulationError::EmptyObjectives)
        );
        assert_eq!(a.len(), 2);
        // Infinity is allowed.
        assert_eq!(a.insert(vec![0.0, f64::INFINITY], "inf"), Ok(true));
        assert_eq!(a.into_members().len(), 3);
    }

    #[test]
    fn archive_matches_brute_force_filter() {
        let mut rng = SimRng::seed_from_u64(2024);
        for m in [2usize, 3] {
            for _ in 0..10 {
                // Coarse grid values, so that equal points and ties occur.
                let pts: Vec<Vec<f64>> = (0..150)
                    .map(|_| {
                        (0..m)
                            .map(|_| f64::from(rng.random_range(0..12u32)))
                            .collect()
                    })
                    .collect();
                let mut a = Archive::default();
                for (i, p) in pts.iter().enumerate() {
                    a.insert(p.clone(), i).unwrap();
                }
                for (x, _) in a.members() {
                    for (y, _) in a.members() {
                        assert!(!dominates(x, y));
                    }
                }
                // Brute force: the non-dominated points, the first of equal ones.
                let want: Vec<usize> = (0..pts.len())
                    .filter(|&i| {
                        !pts.iter().any(|q| dominates(q, &pts[i]))
                            && !pts[..i].iter().any(|q| *q == pts[i])
                    })
                    .collect();
                let mut got: Vec<usize> = a.members().iter().map(|&(_, i)| i).collect();
                got.sort_unstable();
                assert_eq!(got, want);
                for (f, i) in a.members() {
                    assert_eq!(*f, pts[*i]);
                }
            }
        }
    }
}
