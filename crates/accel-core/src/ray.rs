//! Rays and the ray–box slab test.

use crate::Aabb3;
use glam::Vec3;

/// Relative widening of a box's exit distance that covers the rounding of the slab test
/// itself: `2·γ(3)` with `γ(n) = n·ε / (1 - n·ε)` (Ize 2013, "Robust BVH ray traversal").
/// With it no ray slips between two boxes that share a face, which the watertight triangle
/// test relies on.
pub(crate) const EXIT_WIDENING: f32 = 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// What an exit plane's inverse direction is scaled by: `1 + EXIT_WIDENING` (three ulps
/// above 1). Scaling the inverse once per ray, instead of every box's exit distance, takes
/// three operations off each box test; the extra rounding of the scaled inverse is one
/// `ε` more than the three the bound covers, and `2·γ(3)` leaves room for it (the computed
/// exit is at least the exact one times `(1 + 6ε)(1 - ε)^4 > 1`).
pub(crate) const EXIT_SCALE: f32 = 1.0 + EXIT_WIDENING;

/// A ray `origin + t · direction` for `t` in the half-open range `t_min <= t < t_max`,
/// with `t_min >= 0`.
///
/// A range that starts behind the origin is not supported (the box tests widen exit
/// distances in the direction of travel only): such a ray is not
/// [valid](Self::is_valid) and no query hits it. To look behind a point, move the origin
/// back along the direction instead. Origins should lie within
/// ±[`Triangle::MAX_COORDINATE`](crate::Triangle::MAX_COORDINATE) · 4 for the triangle
/// tests' products to stay finite.
///
/// The direction is used as given, not normalised, so `t` is measured in multiples of its
/// length; instancing relies on that (a ray carried into object space keeps its `t`).
/// The direction is fixed at construction, with its inverse cached for the slab test, so
/// the two can never disagree; a zero component (`0.0` or `-0.0`) gives an infinite
/// inverse of the matching sign, which the slab test handles exactly.
///
/// ```
/// use accel_core::{Aabb3, Ray, Vec3};
/// let ray = Ray::new(Vec3::new(0.5, 0.5, -1.0), Vec3::Z);
/// let unit = Aabb3::new(Vec3::ZERO, Vec3::ONE);
/// assert_eq!(ray.intersect_aabb(&unit, ray.t_max), Some(1.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Direction (any non-zero length); read it with [`Ray::direction`].
    direction: Vec3,
    /// Component-wise `1 / direction`, set with it.
    pub(crate) inv_direction: Vec3,
    /// Smallest accepted `t` (inclusive).
    pub t_min: f32,
    /// Largest accepted `t` (exclusive).
    pub t_max: f32,
}

impl Ray {
    /// A ray over `0 <= t < +∞`.
    #[inline]
    pub fn new(origin: Vec3, direction: Vec3) -> Self {
        Self::with_range(origin, direction, 0.0, f32::INFINITY)
    }

    /// A ray over `t_min <= t < t_max`.
    #[inline]
    pub fn with_range(origin: Vec3, direction: Vec3, t_min: f32, t_max: f32) -> Self {
        Self { origin, direction, inv_direction: direction.recip(), t_min, t_max }
    }

    /// The ray that covers the segment `a → b` exactly: unit direction, `t` from 0 to
    /// `|b - a|` inclusive, so a hit's `t` is its distance from `a`. `None` for a
    /// zero-length or non-finite segment.
    ///
    /// ```
    /// use accel_core::{Ray, Vec3};
    /// let ray = Ray::from_segment(Vec3::ZERO, Vec3::new(0.0, 0.0, 2.0)).unwrap();
    /// assert_eq!(ray.direction(), Vec3::Z);
    /// assert!(ray.t_max > 2.0 && ray.t_max.next_down() == 2.0);
    /// assert!(Ray::from_segment(Vec3::ONE, Vec3::ONE).is_none());
    /// ```
    pub fn from_segment(a: Vec3, b: Vec3) -> Option<Ray> {
        let length = (b - a).length();
        (length > 0.0 && length.is_finite())
            .then(|| Ray::with_range(a, (b - a) / length, 0.0, length.next_up()))
    }

    /// The direction, as given to the constructor.
    #[inline]
    pub fn direction(&self) -> Vec3 {
        self.direction
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.direction * t
    }

    /// True when a query with this ray can return anything: finite origin, finite non-zero
    /// direction, and a range that is not NaN with `0 <= t_min < t_max`. Queries return
    /// no hit for any other ray.
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.origin.is_finite()
            && self.direction.is_finite()
            && self.direction != Vec3::ZERO
            && self.t_min >= 0.0
            && self.t_min < self.t_max
    }

    /// Slab test: the parameter at which the ray enters `aabb` (clamped to `t_min`), or
    /// `None` when it misses the box within `t_min..=t_max`.
    ///
    /// Boundaries count as inside: a ray that starts inside, starts on a face, or runs
    /// along a face (a zero direction component with the origin on that face's plane) hits.
    /// The exit distance is widened by a few ulps so that rounding never loses a hit.
    #[inline]
    pub fn intersect_aabb(&self, aabb: &Aabb3, t_max: f32) -> Option<f32> {
        let (near, far) = self.slab_interval(aabb);
        let t_near = near.max(self.t_min);
        let t_far = far.min(t_max);
        (t_near <= t_far).then_some(t_near)
    }

    /// The raw slab interval `(entry, exit)` over all `t`, with the exit widened by the
    /// rounding bound. `entry > exit` means a miss; NaN never appears in the result for a
    /// valid ray.
    #[inline]
    pub(crate) fn slab_interval(&self, aabb: &Aabb3) -> (f32, f32) {
        // Sign-selected planes (Williams et al. 2005): with an infinite inverse, `0 · ∞`
        // gives NaN only when the origin lies exactly on that plane, and `f32::max`/`min`
        // ignore NaN, so such an axis does not constrain the interval: touching counts.
        let mut near = f32::NEG_INFINITY;
        let mut far = f32::INFINITY;
        for axis in 0..3 {
            let inv = self.inv_direction[axis];
            let o = self.origin[axis];
            let (lo, hi) = if inv.is_sign_negative() {
                (aabb.max[axis], aabb.min[axis])
            } else {
                (aabb.min[axis], aabb.max[axis])
            };
            near = near.max((lo - o) * inv);
            // Widened by scaling the inverse: a positive exit grows, an infinite one stays
            // infinite, and a negative one (a box behind the origin: `hi - o` has its sign
            // exactly) is a miss whatever its size.
            far = far.min((hi - o) * (inv * EXIT_SCALE));
        }
        (near, far)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exit scale is the rounding bound, rounded up to whole ulps of 1 (three), and a
    /// computed exit never falls short of the exact one: a box whose exit plane is at an
    /// exactly known distance is still hit there, over many directions.
    #[test]
    fn the_exit_scale_widens_by_three_ulps_and_covers_the_rounding() {
        assert_eq!(EXIT_SCALE.to_bits(), 1f32.to_bits() + 3);
        let mut rng = crate::generate::SplitMix64::new(21);
        for _ in 0..100_000 {
            let d = Vec3::new(rng.range(0.01, 3.0), rng.range(-3.0, 3.0), rng.range(-3.0, 3.0));
            let ray = Ray::new(Vec3::ZERO, d);
            // The exit plane x = d.x · t for t = 1 and 8 (exact: d.x times a power of two).
            for t in [1.0f32, 8.0] {
                let x = d.x * t;
                let slab = Aabb3::new(Vec3::new(x * 0.5, -1e9, -1e9), Vec3::new(x, 1e9, 1e9));
                let (_, far) = ray.slab_interval(&slab);
                assert!(far >= t, "{d:?}: exit {far} before {t}");
            }
        }
    }

    fn unit() -> Aabb3 {
        Aabb3::new(Vec3::ZERO, Vec3::ONE)
    }

    #[test]
    fn zero_and_negative_zero_direction_components() {
        for dir in [Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, -0.0, -0.0), Vec3::new(-1.0, 0.0, -0.0)] {
            let origin = Vec3::new(if dir.x > 0.0 { -1.0 } else { 2.0 }, 0.5, 0.5);
            let ray = Ray::new(origin, dir);
            assert_eq!(ray.intersect_aabb(&unit(), f32::INFINITY), Some(1.0), "{dir:?}");
            // Outside the slab of a zero component: a miss whatever the sign of zero.
            let off = Ray::new(origin + Vec3::new(0.0, 1.5, 0.0), dir);
            assert_eq!(off.intersect_aabb(&unit(), f32::INFINITY), None, "{dir:?}");
        }
    }

    #[test]
    fn ray_along_a_face_or_edge_touches() {
        // Origin on the plane y = 0 (a face), direction parallel to it.
        for y in [0.0, 1.0] {
            for dy in [0.0, -0.0] {
                let ray = Ray::new(Vec3::new(-1.0, y, 0.5), Vec3::new(1.0, dy, 0.0));
                assert_eq!(ray.intersect_aabb(&unit(), f32::INFINITY), Some(1.0));
            }
        }
        // Along an edge: two zero components, both on planes.
        let ray = Ray::new(Vec3::new(0.0, 1.0, -3.0), Vec3::new(0.0, -0.0, 2.0));
        assert_eq!(ray.intersect_aabb(&unit(), f32::INFINITY), Some(1.5));
    }

    #[test]
    fn starting_inside_or_on_a_face() {
        let inside = Ray::new(Vec3::splat(0.5), Vec3::new(0.3, -0.2, 0.9));
        assert_eq!(inside.intersect_aabb(&unit(), f32::INFINITY), Some(0.0));
        let on_face = Ray::new(Vec3::new(0.0, 0.5, 0.5), Vec3::new(-1.0, 0.0, 0.0));
        assert_eq!(on_face.intersect_aabb(&unit(), f32::INFINITY), Some(0.0));
        let pointing_away = Ray::new(Vec3::new(-0.1, 0.5, 0.5), Vec3::new(-1.0, 0.0, 0.0));
        assert_eq!(pointing_away.intersect_aabb(&unit(), f32::INFINITY), None);
    }

    #[test]
    fn range_limits_and_degenerate_boxes() {
        let ray = Ray::new(Vec3::new(0.5, 0.5, -1.0), Vec3::Z);
        assert_eq!(ray.intersect_aabb(&unit(), 0.5), None);
        assert_eq!(ray.intersect_aabb(&unit(), 1.0), Some(1.0));
        let flat = Aabb3::new(Vec3::new(0.0, 0.0, 2.0), Vec3::new(1.0, 1.0, 2.0));
        assert_eq!(ray.intersect_aabb(&flat, f32::INFINITY), Some(3.0));
        assert_eq!(ray.intersect_aabb(&Aabb3::EMPTY, f32::INFINITY), None);
        let ranged = Ray::with_range(ray.origin, ray.direction(), 1.5, 10.0);
        assert_eq!(ranged.intersect_aabb(&unit(), f32::INFINITY), Some(1.5));
    }

    #[test]
    fn validity() {
        assert!(Ray::new(Vec3::ZERO, Vec3::X).is_valid());
        assert!(!Ray::new(Vec3::ZERO, Vec3::ZERO).is_valid());
        assert!(!Ray::new(Vec3::splat(f32::NAN), Vec3::X).is_valid());
        assert!(!Ray::with_range(Vec3::ZERO, Vec3::X, f32::NAN, 1.0).is_valid());
        assert!(!Ray::with_range(Vec3::ZERO, Vec3::X, 2.0, 1.0).is_valid());
        // A range from behind the origin is refused, not half-answered: boxes flat along
        // the ray once missed every hit at a negative t.
        assert!(!Ray::with_range(Vec3::ZERO, Vec3::X, -1.0, 1.0).is_valid());
        assert!(Ray::with_range(Vec3::ZERO, Vec3::X, -0.0, 1.0).is_valid());
    }
}
