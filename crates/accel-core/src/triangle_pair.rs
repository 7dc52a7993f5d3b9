//! Whether two triangles intersect: the exact test behind the triangle pairs of two
//! meshes (collision and overlap checks).

use crate::Triangle;
use glam::DVec3;

impl Triangle {
    /// True when the two triangles share a point (touching — a shared corner, an edge
    /// lying on the other triangle — counts), by separating axes in f64: the two normals,
    /// the nine crossings of an edge of each, and the six in-plane edge normals that settle
    /// coplanar pairs. Triangles that are not [usable](Triangle::is_usable) (NaN, infinite,
    /// zero area) intersect nothing, as rays never hit them.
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
        if !self.is_usable() || !other.is_usable() {
            return false;
        }
        let a = [self.v0, self.v1, self.v2].map(|v| v.as_dvec3());
        let b = [other.v0, other.v1, other.v2].map(|v| v.as_dvec3());
        // Relative to one corner, so that large coordinates lose no precision in the
        // projections.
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
        if apart(na) || apart(nb) {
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
}
