//! `action: gd-speed` (env-model.md section 4): a1 picks the GD to fly to, a2 the speed.
//!
//! The velocity action makes a Gaussian policy find, from positions, what the greedy tour does
//! by construction: visit every GD in turn at a chosen speed. This action gives the policy that
//! structure. In a slot:
//! - the candidates are the GDs with buffered work that lie outside the coverage disc at the
//!   slot's start (one inside it uploads this slot without a move, by the alpha rule);
//! - they are ranked by [`GdRank`]: `oldest` (the oldest head task first, ties by distance, then
//!   index), `nearest` (the nearest first, ties by index) or `tour` (the closed tour's order,
//!   cyclically from the last target); a1 in [-1, 1] picks rank
//!   `j = min(floor((a1 + 1) / 2 * K), K - 1)` of the K candidates, so a1 = -1 is the first;
//! - when it picks, by [`GdPick`]: `on-arrival` (the default) keeps the GD picked last while it
//!   is still a candidate, so a1 matters only in the slot after the target entered the
//!   coverage disc (or at the start); `every-slot` picks anew in every slot;
//! - a2 sets the speed `v = v_min + (a2 + 1) / 2 * (v_max - v_min)`, with `v_min` the shortest
//!   move's speed of `min_speed` (the max-endurance speed v_e under `endurance`, 0 under
//!   `zero`), so no chosen speed burns more power than v_e does;
//! - the UAV flies straight at the target, `min(v tau, distance)`: it stops over the target and
//!   never overshoots it (that stop is the one move slower than `v_min`; with the paper's
//!   constants it never happens, as a candidate lies more than the 100 m coverage radius away
//!   and a slot flies at most 30 m);
//! - with no candidate (no GD outside the coverage disc has work) the UAV flies, at the chosen
//!   speed, to the centre of the area and stops there.
//!
//! The move then goes through the boundary rule as any other (a straight line between two
//! points of the area never leaves it, so it is never cut).
//!
//! `action: gd-score` is the same action with another target rule ([`by_score`]): its N + 2
//! components are one score per GD, then the speed and alpha (gd-speed's a2 and a3). The target
//! is the candidate with the highest score (NaN reads as -infinity, ties by the lowest GD
//! index; the scores are compared as given, not clipped to [-1, 1], since clipping would only
//! add ties), picked when [`GdPick`] says, as under gd-speed; the candidates, the speed, the
//! move and the centre fallback are gd-speed's, by the same code.

use crate::geometry::Position;
use serde::{Deserialize, Serialize};

/// How `action: gd-speed` orders the candidate GDs that a1 picks from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GdRank {
    /// The oldest head task first (ties by horizontal distance, then GD index): a constant a1 =
    /// -1 serves GDs round-robin, the one left alone longest first.
    #[default]
    Oldest,
    /// The nearest GD first (ties by GD index): a constant a1 = -1 flies to the nearest GD with
    /// work, greedy nearest neighbour.
    Nearest,
    /// The order of the closed tour through every GD (the `tour` trajectory's: nearest
    /// neighbour from the UAV's start position, then 2-opt; built at each reset), counted
    /// cyclically from the last target (from the tour's first GD before any): the last target
    /// first while it is still a candidate, then the GDs after it. A constant a1 = -1 flies the
    /// tour's visiting order, passing over a GD without work or inside the coverage disc.
    Tour,
}

/// When `action: gd-speed`'s a1 picks a new target GD.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GdPick {
    /// Only when there is no target yet or the last one is no longer a candidate (it entered
    /// the coverage disc): the UAV flies to a GD and on, as the tour does, whatever a1 does on
    /// the way.
    #[default]
    OnArrival,
    /// In every slot, so the target may change before the UAV gets there.
    EverySlot,
}

/// The target of this slot: `current` when `pick` is `on-arrival` and `current` is among
/// `cands`, else [`pick`]'s. `tour_pos[i]` is GD i's place in the closed tour (used by
/// [`GdRank::Tour`] only; may be empty otherwise).
pub(super) fn target(
    cands: &mut [Candidate],
    current: Option<usize>,
    mode: GdPick,
    rank: GdRank,
    a1: f64,
    tour_pos: &[usize],
) -> Option<usize> {
    target_with(cands, current, mode, |c| {
        pick(c, rank, a1, Tour::after(tour_pos, current))
    })
}

/// The target of this slot under `gd_pick` `mode`: `current` when `mode` is `on-arrival` and
/// `current` is among `cands`, else `choose(cands)`. The rule both GD actions share.
pub(super) fn target_with(
    cands: &mut [Candidate],
    current: Option<usize>,
    mode: GdPick,
    choose: impl FnOnce(&mut [Candidate]) -> Option<usize>,
) -> Option<usize> {
    match current {
        Some(i) if mode == GdPick::OnArrival && cands.iter().any(|c| c.2 == i) => Some(i),
        _ => choose(cands),
    }
}

/// The candidate of `action: gd-score`: the GD index of `cands` whose score `scores[i]` is the
/// highest, NaN read as -infinity, ties (and all NaN) by the lowest GD index; `None` for no
/// candidate. A GD index past `scores` reads as NaN.
pub(super) fn by_score(cands: &[(f64, f64, usize)], scores: &[f64]) -> Option<usize> {
    let key = |i: usize| match scores.get(i) {
        Some(s) if !s.is_nan() => *s,
        _ => f64::NEG_INFINITY,
    };
    let mut best: Option<(f64, usize)> = None;
    for &(_, _, i) in cands {
        let s = key(i);
        let better = match best {
            None => true,
            Some((bs, bi)) => s > bs || (s == bs && i < bi),
        };
        if better {
            best = Some((s, i));
        }
    }
    best.map(|(_, i)| i)
}

/// What [`GdRank::Tour`] ranks by: every GD's place in the closed tour and the place counted
/// from (the last target's, else 0).
#[derive(Clone, Copy, Debug)]
pub(super) struct Tour<'a> {
    /// `pos[i]`: GD i's index in the tour's visiting order.
    pos: &'a [usize],
    /// The place the count starts from.
    from: usize,
}

impl<'a> Tour<'a> {
    /// The ranking after the target `last` (from the tour's first GD when `None`).
    pub(super) fn after(pos: &'a [usize], last: Option<usize>) -> Self {
        let from = last.and_then(|i| pos.get(i).copied()).unwrap_or(0);
        Tour { pos, from }
    }

    /// GD i's rank key: its place after `from`, cyclically, in `0..n`.
    fn key(&self, i: usize) -> usize {
        let n = self.pos.len().max(1);
        (self.pos.get(i).copied().unwrap_or(0) + n - self.from % n) % n
    }
}

/// A candidate of [`pick`]: (its head task's generation time s, horizontal distance m, GD
/// index), the layout of the simulator's scratch list.
pub(super) type Candidate = (f64, f64, usize);

/// The GD index at rank `j(a1)` of `cands` under `rank` (module docs), or `None` for no
/// candidate; `tour` is read by [`GdRank::Tour`] only. Reorders `cands` (a partial selection,
/// O(K)).
pub(super) fn pick(cands: &mut [Candidate], rank: GdRank, a1: f64, tour: Tour) -> Option<usize> {
    let k = cands.len();
    if k == 0 {
        return None;
    }
    let a1 = if a1.is_nan() {
        0.0
    } else {
        a1.clamp(-1.0, 1.0)
    };
    let j = (((a1 + 1.0) / 2.0 * k as f64).floor() as usize).min(k - 1);
    let (_, &mut (_, _, i), _) = match rank {
        GdRank::Oldest => cands.select_nth_unstable_by(j, |x, y| {
            x.0.total_cmp(&y.0)
                .then(x.1.total_cmp(&y.1))
                .then(x.2.cmp(&y.2))
        }),
        GdRank::Nearest => {
            cands.select_nth_unstable_by(j, |x, y| x.1.total_cmp(&y.1).then(x.2.cmp(&y.2)))
        }
        GdRank::Tour => cands.select_nth_unstable_by_key(j, |c| (tour.key(c.2), c.2)),
    };
    Some(i)
}

/// The speed a2 in [-1, 1] asks for (m/s): `v_min + (a2 + 1) / 2 (v_max - v_min)`.
pub(super) fn speed(a2: f64, v_min: f64, v_max: f64) -> f64 {
    let a2 = if a2.is_nan() {
        0.0
    } else {
        a2.clamp(-1.0, 1.0)
    };
    v_min + (a2 + 1.0) / 2.0 * (v_max - v_min)
}

/// The move (heading rad, distance m) from `from` straight toward `to` at `speed_mps` for
/// `slot_s`, stopping over `to`: distance `min(speed tau, |to - from|)`. Over the target already,
/// the move is 0 along `last_heading`.
pub(super) fn toward(
    from: &Position,
    to: &Position,
    speed_mps: f64,
    slot_s: f64,
    last_heading: f64,
) -> (f64, f64) {
    let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
    let gap = dx.hypot(dy);
    if gap == 0.0 {
        return (last_heading, 0.0);
    }
    (dy.atan2(dx), (speed_mps * slot_s).min(gap))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pos;

    /// No tour: the ranks that do not read one.
    const NO_TOUR: Tour<'static> = Tour { pos: &[], from: 0 };

    #[test]
    fn rank_by_a1() {
        // (head generated s, distance m, index): GD 4 oldest, GD 1 nearest.
        let base: Vec<Candidate> = vec![(3.0, 200.0, 0), (5.0, 120.0, 1), (1.0, 400.0, 4)];
        let at = |rank, a1| pick(&mut base.clone(), rank, a1, NO_TOUR);
        // K = 3: a1 = -1 -> j = 0; a1 = 0 -> floor(1.5) = 1; a1 = 1 -> floor(3) capped at 2.
        assert_eq!(at(GdRank::Oldest, -1.0), Some(4));
        assert_eq!(at(GdRank::Oldest, 0.0), Some(0));
        assert_eq!(at(GdRank::Oldest, 1.0), Some(1));
        assert_eq!(at(GdRank::Nearest, -1.0), Some(1));
        assert_eq!(at(GdRank::Nearest, 0.0), Some(0));
        assert_eq!(at(GdRank::Nearest, 1.0), Some(4));
        // j = floor((a1 + 1) / 2 K): a1 = -0.34 gives floor(0.99) = 0, a1 = -0.33 floor(1.005) = 1.
        assert_eq!(at(GdRank::Oldest, -0.34), Some(4));
        assert_eq!(at(GdRank::Oldest, -0.33), Some(0));
        // Out of range and NaN are clipped as the other components are (NaN reads 0).
        assert_eq!(at(GdRank::Oldest, -7.0), Some(4));
        assert_eq!(at(GdRank::Oldest, f64::NAN), Some(0));
        // Ties: equal ages go by distance, then index; equal distances by index.
        let mut tie = vec![(2.0, 300.0, 7), (2.0, 150.0, 9), (2.0, 150.0, 3)];
        assert_eq!(pick(&mut tie, GdRank::Oldest, -1.0, NO_TOUR), Some(3));
        assert_eq!(pick(&mut tie, GdRank::Oldest, 1.0, NO_TOUR), Some(7));
        assert_eq!(pick(&mut tie, GdRank::Nearest, 0.0, NO_TOUR), Some(9));
        assert_eq!(pick(&mut [], GdRank::Nearest, 0.0, NO_TOUR), None);
        // `on-arrival` keeps a target that is still a candidate, whatever a1 says.
        let t = |cur, mode, a1| target(&mut base.clone(), cur, mode, GdRank::Oldest, a1, &[]);
        assert_eq!(t(Some(1), GdPick::OnArrival, -1.0), Some(1));
        assert_eq!(t(Some(1), GdPick::EverySlot, -1.0), Some(4));
        // A target no longer among the candidates (here GD 2) is replaced by a1's pick.
        assert_eq!(t(Some(2), GdPick::OnArrival, -1.0), Some(4));
        assert_eq!(t(None, GdPick::OnArrival, 1.0), Some(1));
    }

    #[test]
    fn the_tour_rank_counts_on_from_the_last_target() {
        // Five GDs visited in the tour order 3, 0, 4, 1, 2: their places are pos[3] = 0,
        // pos[0] = 1, pos[4] = 2, pos[1] = 3, pos[2] = 4. Ages and distances are ignored.
        let pos = [1, 3, 4, 0, 2];
        let c = |i: usize| (i as f64, 100.0 * (5 - i) as f64, i);
        let at = |cands: &[usize], last, a1| {
            let mut v: Vec<Candidate> = cands.iter().map(|&i| c(i)).collect();
            pick(&mut v, GdRank::Tour, a1, Tour::after(&pos, last))
        };
        // After GD 0 (place 1): GD 4 (place 2, key 1), GD 1 (key 2), GD 2 (key 3); K = 3, so
        // a1 = -1, 0, 1 pick ranks 0, 1, 2.
        assert_eq!(at(&[1, 2, 4], Some(0), -1.0), Some(4));
        assert_eq!(at(&[1, 2, 4], Some(0), 0.0), Some(1));
        assert_eq!(at(&[1, 2, 4], Some(0), 1.0), Some(2));
        // The count wraps round: after GD 1 (place 3) come GD 2 (place 4) and GD 3 (place 0).
        assert_eq!(at(&[4, 3], Some(1), -1.0), Some(3));
        assert_eq!(at(&[4, 2], Some(1), -1.0), Some(2));
        // The last target, still a candidate, ranks first (what `every-slot` keeps).
        assert_eq!(at(&[1, 0, 4], Some(0), -1.0), Some(0));
        // Before any target the count starts at the tour's first GD (GD 3, place 0).
        assert_eq!(at(&[1, 2, 4], None, -1.0), Some(4));
        assert_eq!(at(&[1, 2, 3], None, -1.0), Some(3));
        // `on-arrival` keeps a target still among the candidates; once it is reached, a1 = -1
        // takes the next of the tour.
        let mut v: Vec<Candidate> = [1, 4].iter().map(|&i| c(i)).collect();
        let t = target(&mut v, Some(1), GdPick::OnArrival, GdRank::Tour, -1.0, &pos);
        assert_eq!(t, Some(1));
        let mut v: Vec<Candidate> = [1, 4].iter().map(|&i| c(i)).collect();
        let t = target(&mut v, Some(0), GdPick::OnArrival, GdRank::Tour, -1.0, &pos);
        assert_eq!(t, Some(4));
    }

    #[test]
    fn score_picks_the_argmax() {
        // Candidates GDs 4, 1, 7 (in any order); scores of GDs 0..8.
        let cands: Vec<Candidate> = vec![(3.0, 200.0, 4), (5.0, 120.0, 1), (1.0, 400.0, 7)];
        let mut s = [0.0; 8];
        s[4] = 0.2;
        s[1] = -0.5;
        s[7] = 0.9;
        // GD 0's score 5 is ignored: GD 0 is no candidate.
        s[0] = 5.0;
        assert_eq!(by_score(&cands, &s), Some(7));
        // Not clipped: 3 beats 2 (both would clip to 1).
        s[1] = 3.0;
        s[7] = 2.0;
        assert_eq!(by_score(&cands, &s), Some(1));
        // Ties go to the lowest GD index, whatever the candidates' order.
        s[4] = 3.0;
        assert_eq!(by_score(&cands, &s), Some(1));
        let rev: Vec<Candidate> = cands.iter().rev().copied().collect();
        assert_eq!(by_score(&rev, &s), Some(1));
        // NaN reads as -infinity: any number beats it, and all NaN is a tie (lowest index).
        let mut n = [f64::NAN; 8];
        assert_eq!(by_score(&cands, &n), Some(1));
        n[7] = -1e300;
        assert_eq!(by_score(&cands, &n), Some(7));
        n[4] = f64::NEG_INFINITY;
        assert_eq!(by_score(&cands, &n), Some(7));
        assert_eq!(by_score(&[], &n), None);
        // `on-arrival` keeps a target still among the candidates, whatever the scores say;
        // `every-slot` takes the argmax; a target no longer a candidate is replaced.
        let t = |cur, mode| target_with(&mut cands.clone(), cur, mode, |c| by_score(c, &s));
        assert_eq!(t(Some(7), GdPick::OnArrival), Some(7));
        assert_eq!(t(Some(7), GdPick::EverySlot), Some(1));
        assert_eq!(t(Some(2), GdPick::OnArrival), Some(1));
        assert_eq!(t(None, GdPick::OnArrival), Some(1));
    }

    #[test]
    fn speed_spans_v_min_to_v_max() {
        // v_e = 10.2125 m/s (the floor of `min_speed: endurance`), v_max 30.
        assert_eq!(speed(-1.0, 10.2125, 30.0), 10.2125);
        assert_eq!(speed(1.0, 10.2125, 30.0), 30.0);
        assert!((speed(0.0, 10.2125, 30.0) - 20.10625).abs() < 1e-12);
        assert_eq!(speed(-3.0, 0.0, 30.0), 0.0);
        assert_eq!(speed(f64::NAN, 0.0, 30.0), 15.0);
    }

    #[test]
    fn a_move_toward_the_target_stops_over_it() {
        // From (100, 100) toward (400, 500): a 300-400-500 triangle, heading atan2(4, 3).
        let (from, to) = (pos(100.0, 100.0), pos(400.0, 500.0));
        let (h, d) = toward(&from, &to, 20.0, 1.0, 0.0);
        assert!((h - 4f64.atan2(3.0)).abs() < 1e-15);
        assert_eq!(d, 20.0);
        // 25 m/s over tau = 2 s: 50 m, so the UAV lands at (130, 140).
        let (h, d) = toward(&from, &to, 25.0, 2.0, 0.0);
        let q = crate::geometry::advance(&from, h, d);
        assert!((q[0] - 130.0).abs() < 1e-9 && (q[1] - 140.0).abs() < 1e-9);
        // 12 m away at 30 m/s: the move is 12 m, ending over the target, not 18 m past it.
        let near = pos(400.0 - 7.2, 500.0 - 9.6);
        let (h, d) = toward(&near, &to, 30.0, 1.0, 0.0);
        assert!((d - 12.0).abs() < 1e-9);
        let q = crate::geometry::advance(&near, h, d);
        assert!((q[0] - 400.0).abs() < 1e-9 && (q[1] - 500.0).abs() < 1e-9);
        // Over the target: no move, the last heading kept.
        assert_eq!(toward(&to, &to, 30.0, 1.0, 1.25), (1.25, 0.0));
    }
}
