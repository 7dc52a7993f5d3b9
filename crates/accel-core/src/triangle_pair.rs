//! Whether two triangles intersect: the exact test behind the triangle pairs of two
//! meshes (collision and overlap checks).

use crate::Triangle;
use glam::{Affine3A, DVec3};

impl Triangle {
    /// True when the two triangles share a point (touching — a shared corner, an edge
    /// lying on the other triangle — counts), by separating axes: the three world axes on
    /// the boxes in f32 (so that triangles whose boxes are apart are apart here too), then
    /// in f64 the two normals, the nine crossings of an edge of each, and the six in-plane
    /// edge normals that settle coplanar pairs. Triangles that are not [usable](Triangle::is_usable) (NaN,
    /// infinite, zero area) intersect nothing, as rays never hit them.
    ///
    /// ```
    /// use accel_core::{Triangle, Vec3};
    /// let floor = Triangle::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(0.0, 0.0, 1.0));
    /// // A triangle standing through the floor, and the same lifted clear of it.
    /// let post = Triangle::new(Vec3::new(0.0, -0.5, 0.0), Vec3::new(0.2, 0.5, 0.0), Vec3::new(-0.2, 0.5, 0.0));
    /// assert!(floor.intersects_triangle(&post));
    /// let lifted = Triangle::new(post.v0 + Vec3::Y, post.v1 + Vec3::Y, post.v2 + Vec3::Y);
    /// assert!(!floor.intersects_triangle(&lifted));
    /// ```
    pub fn intersects_triangle(&self, other: &Triangle) -> bool {
        self.is_usable() && other.is_usable() && meet(self, other)
    }

    /// [`Self::intersects_triangle`] with `other` given in another space, placed in this
    /// one by `self_from_other`: whether each triangle is usable is judged in its own
    /// space (as each mesh's BLAS judged it), so the answer does not depend on which of
    /// the two is moved. A transform that is not finite places nothing.
    ///
    /// ```
    /// use accel_core::{Affine3A, Triangle, Vec3};
    /// let t = Triangle::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(0.0, 0.0, 1.0));
    /// // The same triangle stood upright through itself, and moved away.
    /// assert!(t.intersects_placed(&t, &Affine3A::from_rotation_x(1.2)));
    /// assert!(!t.intersects_placed(&t, &Affine3A::from_translation(Vec3::Y * 0.5)));
    /// ```
    pub fn intersects_placed(&self, other: &Triangle, self_from_other: &Affine3A) -> bool {
        if !(self.is_usable() && other.is_usable() && self_from_other.is_finite()) {
            return false;
        }
        if *self_from_other == Affine3A::IDENTITY {
            return meet(self, other);
        }
        self.meets(&other.transformed(self_from_other))
    }

    /// The test of two triangles already in one space whose usability was judged where
    /// they came from: both finite and of non-zero area (a singular placement flattens a
    /// triangle to nothing), then the separating axes.
    #[inline]
    pub(crate) fn meets(&self, placed: &Triangle) -> bool {
        let solid = |t: &Triangle| t.bounds().is_valid() && normal_f64(t) != DVec3::ZERO;
        solid(self) && solid(placed) && meet(self, placed)
    }
}

/// `(v1 - v0) × (v2 - v0)` in f64.
fn normal_f64(t: &Triangle) -> DVec3 {
    let (a, b, c) = (t.v0.as_dvec3(), t.v1.as_dvec3(), t.v2.as_dvec3());
    (b - a).cross(c - a)
}

/// The separating-axis test of two finite triangles of non-zero area.
fn meet(first: &Triangle, second: &Triangle) -> bool {
    // The world axes on the boxes as they are, in f32: exact, and the very test a walk
    // makes of two leaves' triangle boxes, so that a pair whose boxes are apart is apart
    // here too. (Done after the shift below, a tiny coordinate beside a large one rounds
    // away, and boxes 2.5e-31 apart would touch.)
    if !first.bounds().overlaps(&second.bounds()) {
        return false;
    }
    let a = [first.v0, first.v1, first.v2].map(|v| v.as_dvec3());
    let b = [second.v0, second.v1, second.v2].map(|v| v.as_dvec3());
    // Relative to one corner, so that large coordinates beside small differences lose
    // little precision in the projections (a difference of two f32 values is exact in
    // f64 unless their exponents lie far apart).
    let origin = a[0];
    let a = a.map(|v| v - origin);
    let b = b.map(|v| v - origin);
    let edges = |t: &[DVec3; 3]| [t[1] - t[0], t[2] - t[1], t[0] - t[2]];
    let (ea, eb) = (edges(&a), edges(&b));
    let (na, nb) = (ea[0].cross(-ea[2]), eb[0].cross(-eb[2]));
    let apart = |axis: DVec3| {
        let project = |t: &[DVec3; 3]| {
            let p = t.map(|v| v.dot(axis));
            (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]))
        };
        let ((lo_a, hi_a), (lo_b, hi_b)) = (project(&a), project(&b));
        hi_a < lo_b || hi_b < lo_a
    };
    if [na, nb].into_iter().any(apart) {
        return false;
    }
    for x in ea {
        for y in eb {
            if apart(x.cross(y)) {
                return false;
            }
        }
    }
    // Needed only when the planes are parallel (every crossing above lies in the
    // normal's direction then), harmless otherwise.
    !ea.iter().chain(&eb).any(|&e| apart(na.cross(e)))
}
