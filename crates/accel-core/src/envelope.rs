//! Segment envelopes and capsules: the pruning shapes for swept and curved queries, and
//! the exact distances that decide them (computed in double precision).
//!
//! A segment `a → b` with a radius bound `r` covers every point within `r` of the
//! segment: a capsule. Its envelope, `Aabb3::from_segment(a, b).expand(r)`, is the box
//! around the capsule — cheap to test, and a superset. Boxes kept by the capsule test are a
//! subset of those kept by the envelope and a superset of those whose contents really come
//! within `r`.

use crate::{Aabb3, Triangle};
use glam::{DVec3, Vec3};

/// The points within `radius` of the segment `a → b`.
///
/// ```
/// use accel_core::{Aabb3, Capsule, Vec3};
/// let c = Capsule::new(Vec3::ZERO, Vec3::new(10.0, 0.0, 0.0), 1.0);
/// let near = Aabb3::new(Vec3::new(4.0, 1.5, -1.0), Vec3::new(5.0, 2.0, 1.0));
/// let corner = Aabb3::new(Vec3::new(10.8, 0.8, 0.0), Vec3::new(12.0, 2.0, 1.0));
/// assert!(!c.overlaps_aabb(&near)); // 1.5 away
/// assert!(c.envelope().overlaps(&corner)); // inside the envelope's corner …
/// assert!(!c.overlaps_aabb(&corner)); // … but √(0.8² + 0.8²) > 1 from the segment
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// Start of the segment.
    pub a: Vec3,
    /// End of the segment.
    pub b: Vec3,
    /// Radius (finite, `>= 0` for a usable capsule).
    pub radius: f32,
}

/// Relative slack on node tests, far above f64 rounding, so a node is never pruned when
/// one of its children would pass the exact test.
const NODE_SLACK: f64 = 1e-9;

impl Capsule {
    /// A capsule around `a → b`; `a == b` gives a sphere.
    #[inline]
    pub const fn new(a: Vec3, b: Vec3, radius: f32) -> Self {
        Self { a, b, radius }
    }

    /// True when queries with it can return anything: finite end points and a finite
    /// radius `>= 0`. Every query returns nothing for any other capsule.
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.a.is_finite() && self.b.is_finite() && self.radius.is_finite() && self.radius >= 0.0
    }

    /// The box around the capsule: `Aabb3::from_segment(a, b).expand(radius)`.
    #[inline]
    pub fn envelope(&self) -> Aabb3 {
        Aabb3::from_segment(self.a, self.b).expand(self.radius)
    }

    #[inline]
    fn radius_squared(&self) -> f64 {
        let r = self.radius as f64;
        r * r
    }

    /// True when some point of `b` lies within the radius of the segment (exact in f64).
    #[inline]
    pub fn overlaps_aabb(&self, b: &Aabb3) -> bool {
        self.is_valid() && segment_box_distance_squared(self.a, self.b, b) <= self.radius_squared()
    }

    /// [`Self::overlaps_aabb`] with a sliver of slack, for BVH nodes: never false when a
    /// box inside `b` passes the exact test.
    #[inline]
    pub(crate) fn may_overlap_node(&self, b: &Aabb3) -> bool {
        self.is_valid()
            && segment_box_distance_squared(self.a, self.b, b)
                <= self.radius_squared() * (1.0 + NODE_SLACK) + f64::MIN_POSITIVE
    }

    /// True when some point of `t` lies within the radius of the segment (exact in f64).
    #[inline]
    pub fn touches_triangle(&self, t: &Triangle) -> bool {
        self.is_valid() && segment_triangle_distance_squared(self.a, self.b, t) <= self.radius_squared()
    }
}

/// Squared distance between the segment `a → b` and the box `b` (0 when they touch),
/// exactly minimised in f64: along the segment the squared distance is a piecewise
/// quadratic whose pieces change where the segment crosses a slab plane. Infinite for an
/// empty or NaN box.
pub fn segment_box_distance_squared(a: Vec3, b: Vec3, bx: &Aabb3) -> f64 {
    if bx.is_empty() {
        return f64::INFINITY;
    }
    let (a, d) = (a.as_dvec3(), (b - a).as_dvec3());
    let (lo, hi) = (bx.min.as_dvec3(), bx.max.as_dvec3());
    if segment_crosses_box(a, d, lo, hi) {
        // Exactly 0, not the rounding residue of a minimisation at the boundary.
        return 0.0;
    }
    let gap = |t: f64| {
        let p = a + d * t;
        (lo - p).max(p - hi).max(DVec3::ZERO).length_squared()
    };
    // Breakpoints: 0, 1 and every slab-plane crossing inside (0, 1); at most 8.
    let mut cuts = [0.0f64; 8];
    let mut n = 0;
    let mut push = |t: f64| {
        if t > 0.0 && t < 1.0 {
            cuts[n] = t;
            n += 1;
        }
    };
    for k in 0..3 {
        if d[k] != 0.0 {
            push((lo[k] - a[k]) / d[k]);
            push((hi[k] - a[k]) / d[k]);
        }
    }
    cuts[n] = 0.0;
    cuts[n + 1] = 1.0;
    let cuts = &mut cuts[..n + 2];
    cuts.sort_unstable_by(f64::total_cmp);
    let mut best = gap(0.0).min(gap(1.0));
    for w in cuts.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let mid = a + d * (0.5 * (t0 + t1));
        // On this piece each axis is below, inside or above its slab throughout:
        // f(t) = Σ (c + s·t)² over the axes outside; minimise that quadratic.
        let (mut qa, mut qb) = (0.0, 0.0);
        for k in 0..3 {
            let (c, s) = if mid[k] < lo[k] {
                (lo[k] - a[k], -d[k])
            } else if mid[k] > hi[k] {
                (a[k] - hi[k], d[k])
            } else {
                continue;
            };
            qa += s * s;
            qb += c * s;
        }
        if qa > 0.0 {
            best = best.min(gap((-qb / qa).clamp(t0, t1)));
        }
    }
    best
}

/// True when `a + t·d`, `t` in `[0, 1]`, meets the box `[lo, hi]` (slab test in f64).
fn segment_crosses_box(a: DVec3, d: DVec3, lo: DVec3, hi: DVec3) -> bool {
    let (mut near, mut far) = (0.0f64, 1.0f64);
    for k in 0..3 {
        if d[k] == 0.0 {
            if a[k] < lo[k] || a[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (t1, t2) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
        near = near.max(t1.min(t2));
        far = far.min(t1.max(t2));
    }
    near <= far
}

/// Squared distance between the segments `p1 → q1` and `p2 → q2` (Ericson, Real-Time
/// Collision Detection, 5.1.9), in f64.
fn segment_segment_distance_squared(p1: DVec3, q1: DVec3, p2: DVec3, q2: DVec3) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let (s, t) = if a == 0.0 && e == 0.0 {
        (0.0, 0.0)
    } else if a == 0.0 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e == 0.0 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > 0.0 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (p1 + d1 * s - (p2 + d2 * t)).length_squared()
}

/// True when the segment `a → b` crosses the triangle (Möller–Trumbore in f64, both faces,
/// `t` in `[0, 1]`).
fn segment_crosses_triangle(a: DVec3, b: DVec3, v0: DVec3, v1: DVec3, v2: DVec3) -> bool {
    let d = b - a;
    let (e1, e2) = (v1 - v0, v2 - v0);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return false;
    }
    let inv = 1.0 / det;
    let s = a - v0;
    let u = s.dot(p) * inv;
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    let t = e2.dot(q) * inv;
    (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && (0.0..=1.0).contains(&t)
}

/// Squared distance between the segment `a → b` and the triangle (0 when they touch), in
/// f64: zero if the segment crosses it, else the least of the end points' distances to the
/// triangle and the segment's distances to the three edges.
pub fn segment_triangle_distance_squared(a: Vec3, b: Vec3, t: &Triangle) -> f64 {
    let (ad, bd) = (a.as_dvec3(), b.as_dvec3());
    let (v0, v1, v2) = (t.v0.as_dvec3(), t.v1.as_dvec3(), t.v2.as_dvec3());
    if segment_crosses_triangle(ad, bd, v0, v1, v2) {
        return 0.0;
    }
    let edges = [(v0, v1), (v1, v2), (v2, v0)];
    edges
        .iter()
        .map(|&(p, q)| segment_segment_distance_squared(ad, bd, p, q))
        .fold(t.distance_squared_to_point(a).min(t.distance_squared_to_point(b)), f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_box_distances() {
        let unit = Aabb3::new(Vec3::ZERO, Vec3::ONE);
        // Through the box.
        assert_eq!(segment_box_distance_squared(Vec3::splat(-1.0), Vec3::splat(2.0), &unit), 0.0);
        // Parallel above a face.
        assert_eq!(
            segment_box_distance_squared(Vec3::new(-5.0, 3.0, 0.5), Vec3::new(5.0, 3.0, 0.5), &unit),
            4.0
        );
        // Passing a corner diagonally: closest at the corner (1, 1, ·) from the line x + y = 3.
        let d = segment_box_distance_squared(Vec3::new(3.0, 0.0, 0.5), Vec3::new(0.0, 3.0, 0.5), &unit);
        assert!((d - 0.5).abs() < 1e-12, "{d}");
        // A point (degenerate segment).
        assert_eq!(
            segment_box_distance_squared(Vec3::new(2.0, 0.5, 0.5), Vec3::new(2.0, 0.5, 0.5), &unit),
            1.0
        );
        assert_eq!(segment_box_distance_squared(Vec3::ZERO, Vec3::ONE, &Aabb3::EMPTY), f64::INFINITY);
    }

    #[test]
    fn segment_box_distance_matches_dense_sampling() {
        let mut rng = crate::generate::SplitMix64::new(5);
        for _ in 0..2000 {
            let b = Aabb3::from_segment(
                Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0)),
                Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0)),
            );
            let p = Vec3::new(rng.range(-4.0, 4.0), rng.range(-4.0, 4.0), rng.range(-4.0, 4.0));
            let q = Vec3::new(rng.range(-4.0, 4.0), rng.range(-4.0, 4.0), rng.range(-4.0, 4.0));
            let exact = segment_box_distance_squared(p, q, &b);
            let sampled = (0..=2000)
                .map(|i| b.distance_squared_to_point(p.lerp(q, i as f32 / 2000.0)) as f64)
                .fold(f64::INFINITY, f64::min);
            assert!(exact <= sampled * (1.0 + 1e-6) + 1e-9, "exact {exact} above a sampled {sampled}");
            assert!(sampled - exact < 1e-3 * (1.0 + sampled), "exact {exact} far below sampled {sampled}");
        }
    }

    #[test]
    fn segment_triangle_distances() {
        let t = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y);
        assert_eq!(
            segment_triangle_distance_squared(Vec3::new(0.2, 0.2, -1.0), Vec3::new(0.2, 0.2, 1.0), &t),
            0.0
        );
        assert_eq!(
            segment_triangle_distance_squared(Vec3::new(0.2, 0.2, 2.0), Vec3::new(0.2, 0.2, 5.0), &t),
            4.0
        );
        // Parallel to the hypotenuse, outside it.
        let d = segment_triangle_distance_squared(Vec3::new(1.0, 1.0, 0.0), Vec3::new(2.0, 0.0, 0.0), &t);
        assert!((d - 0.5).abs() < 1e-12, "{d}");
        // Crossing an edge's line beyond the triangle, below it.
        let d =
            segment_triangle_distance_squared(Vec3::new(-1.0, -1.0, -1.0), Vec3::new(-1.0, 3.0, -1.0), &t);
        assert!((d - 2.0).abs() < 1e-12, "{d}");
    }

    #[test]
    fn invalid_capsules_touch_nothing() {
        let unit = Aabb3::new(Vec3::ZERO, Vec3::ONE);
        assert!(Capsule::new(Vec3::ZERO, Vec3::ONE, 0.0).overlaps_aabb(&unit));
        assert!(!Capsule::new(Vec3::ZERO, Vec3::ONE, -1.0).overlaps_aabb(&unit));
        assert!(!Capsule::new(Vec3::ZERO, Vec3::ONE, f32::NAN).overlaps_aabb(&unit));
        assert!(!Capsule::new(Vec3::NAN, Vec3::ONE, 1.0).overlaps_aabb(&unit));
    }
}
