//! The map's 2-D geometry on nalgebra: positions of the UAV and the GDs ([`Position`]), moves
//! and distances.
//!
//! The arithmetic is the simulator's own, written once here: a distance is
//! [`f64::hypot`] of the difference (nalgebra's `norm()` is `sqrt(x^2 + y^2)`, which rounds
//! differently and would change every result in the last digits), and a move adds
//! `(d cos theta, d sin theta)` component by component. A [`Position`] indexes as `p[0]`, `p[1]`
//! (or `p.x`, `p.y`) and serialises as `[x, y]`.

use nalgebra::{Point2, Vector2};

/// A point of the map (m): x east, y north.
pub type Position = Point2<f64>;

/// A displacement on the map (m).
pub type Offset = Vector2<f64>;

/// The position `[x, y]` (m).
pub fn pos(x: f64, y: f64) -> Position {
    Position::new(x, y)
}

/// The horizontal distance from `a` to `b` (m): `hypot` of `b - a`.
pub fn distance(a: &Position, b: &Position) -> f64 {
    let d = b - a;
    d.x.hypot(d.y)
}

/// The heading from `a` towards `b` (rad; 0 = +x, counter-clockwise): `atan2` of `b - a`.
pub fn heading(a: &Position, b: &Position) -> f64 {
    let d = b - a;
    d.y.atan2(d.x)
}

/// The point reached from `from` by flying `distance_m` along `heading_rad`.
pub fn advance(from: &Position, heading_rad: f64, distance_m: f64) -> Position {
    from + Offset::new(
        distance_m * heading_rad.cos(),
        distance_m * heading_rad.sin(),
    )
}

/// True when `p` lies in the area [0, width] x [0, height] (borders included).
pub fn inside(area_m: [f64; 2], p: &Position) -> bool {
    (0.0..=area_m[0]).contains(&p.x) && (0.0..=area_m[1]).contains(&p.y)
}

/// The most GDs a tour is built through. Its 2-opt makes passes of n^2 / 2 exchanges until
/// none shortens it, about n^3 work in all: 2000 GDs take well under a second per episode, 10000
/// took 55 s.
pub const MAX_TOUR_GDS: usize = 2000;

/// The length of the closed tour visiting `points` in the order `order` and back to the first
/// (m).
pub fn tour_length(points: &[Position], order: &[usize]) -> f64 {
    let n = order.len();
    (0..n)
        .map(|k| distance(&points[order[k]], &points[order[(k + 1) % n]]))
        .sum()
}

/// A closed tour through `points`, as the order in which they are visited: starts at the point
/// nearest `start`, built by nearest neighbour, then improved by 2-opt (first improvement)
/// until no exchange of two edges shortens it by more than 1e-9 m. The first entry stays the
/// point nearest `start`. Empty for no points.
pub fn closed_tour(points: &[Position], start: Position) -> Vec<usize> {
    let n = points.len();
    if n == 0 {
        return Vec::new();
    }
    // Nearest neighbour; ties by index.
    let nearest_to = |p: Position, free: &[bool]| {
        (0..n)
            .filter(|&i| free[i])
            .min_by(|&a, &b| distance(&p, &points[a]).total_cmp(&distance(&p, &points[b])))
    };
    let mut free = vec![true; n];
    let mut order = Vec::with_capacity(n);
    let mut at = start;
    while let Some(i) = nearest_to(at, &free) {
        free[i] = false;
        order.push(i);
        at = points[i];
    }
    // 2-opt: replace edges (a, b) and (c, d) by (a, c) and (b, d) by reversing b..=c.
    let d = |o: &[usize], i: usize, j: usize| distance(&points[o[i]], &points[o[j]]);
    let mut improved = true;
    while improved {
        improved = false;
        for i in 0..n.saturating_sub(2) {
            for j in i + 2..n {
                let jn = (j + 1) % n;
                if jn == i {
                    continue; // the two edges share a point
                }
                let o = &order;
                let delta = d(o, i, j) + d(o, i + 1, jn) - d(o, i, i + 1) - d(o, j, jn);
                if delta < -1e-9 {
                    order[i + 1..=j].reverse();
                    improved = true;
                }
            }
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_worked() {
        let a = pos(100.0, 200.0);
        let b = pos(130.0, 240.0);
        // A 3-4-5 triangle scaled by 10.
        assert_eq!(distance(&a, &b), 50.0);
        assert_eq!(heading(&a, &b), 40f64.atan2(30.0));
        let c = advance(&a, heading(&a, &b), 50.0);
        assert!((c.x - 130.0).abs() < 1e-12 && (c.y - 240.0).abs() < 1e-12);
        assert_eq!(advance(&a, 0.0, 0.0), a);
        assert!(inside([1000.0, 1000.0], &pos(0.0, 1000.0)));
        assert!(!inside([1000.0, 1000.0], &pos(-1e-9, 500.0)));
        assert!(!inside([1000.0, 1000.0], &pos(500.0, 1000.000001)));
    }

    #[test]
    fn same_bits_as_the_plain_arithmetic() {
        // The arithmetic the simulator used before positions were nalgebra points.
        let mut x = 0.123_456_789_f64;
        for _ in 0..1000 {
            x = (x * 3.9 * (1.0 - x)).fract();
            let (px, py, qx, qy) = (x * 1000.0, (1.0 - x) * 777.0, x * x * 500.0, x * 13.0);
            let a = pos(px, py);
            let b = pos(qx, qy);
            assert_eq!(
                distance(&a, &b).to_bits(),
                (qx - px).hypot(qy - py).to_bits()
            );
            let (th, d) = (x * 6.0, x * 30.0);
            let c = advance(&a, th, d);
            assert_eq!(c.x.to_bits(), (px + d * th.cos()).to_bits());
            assert_eq!(c.y.to_bits(), (py + d * th.sin()).to_bits());
        }
    }

    #[test]
    fn serialises_as_a_pair() {
        let p = pos(1.5, -2.0);
        assert_eq!(
            serde_yaml::to_string(&p).expect("yaml").trim(),
            "- 1.5\n- -2.0"
        );
        let back: Position = serde_yaml::from_str("[1.5, -2.0]").expect("parse");
        assert_eq!(back, p);
    }
}
