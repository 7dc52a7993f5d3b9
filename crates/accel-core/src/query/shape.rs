//! The shapes a structure can be asked about: which entity boxes, or which triangles,
//! touch this point, this box, this capsule?

use crate::{Aabb3, Capsule, Triangle};
use glam::{DVec3, Vec3};

/// A region that [`EntityTlas`](crate::EntityTlas), [`TriangleBlas`](crate::TriangleBlas)
/// and [`Scene`](crate::Scene) can be asked about, in every form (slice, callback,
/// iterator). A point ([`Vec3`]), a box ([`Aabb3`]) and a [`Capsule`] are shapes; so is
/// any type of yours that answers these three questions (a view frustum, a sphere, a
/// cone), and then every structure answers it too.
///
/// The contract a walk relies on: [`Self::may_touch`] is true for every box that holds
/// anything [`Self::touches_box`] or [`Self::touches_triangle`] is true for. It may be
/// true more often (it prunes, it does not decide); if it is ever false wrongly, results
/// go missing.
///
/// ```
/// use accel_core::{Aabb3, BuildParams, EntityTlas, Shape, Triangle, Vec3};
///
/// /// The half space `x >= at`.
/// struct RightOf { at: f32 }
/// impl Shape for RightOf {
///     fn may_touch(&self, node: &Aabb3) -> bool { node.max.x >= self.at }
///     fn touches_box(&self, b: &Aabb3) -> bool { b.max.x >= self.at }
///     fn touches_triangle(&self, t: &Triangle) -> bool { t.bounds().max.x >= self.at }
/// }
///
/// let boxes: Vec<Aabb3> =
///     (0..10).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5))).collect();
/// let tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
/// let mut ids: Vec<u32> = tlas.iter(RightOf { at: 7.2 }).collect();
/// ids.sort();
/// assert_eq!(ids, [7, 8, 9]);
/// # Ok::<(), accel_core::BuildError>(())
/// ```
pub trait Shape {
    /// False when the shape can touch nothing (NaN coordinates, a negative radius): the
    /// query then returns nothing without walking. Checked once per query.
    #[inline]
    fn is_valid(&self) -> bool {
        true
    }
    /// Whether something inside the box `node` may touch the shape: the test that decides
    /// whether a walk goes into a node. Conservative (see the trait's contract).
    fn may_touch(&self, node: &Aabb3) -> bool;
    /// Whether the shape touches the box `b` (boundaries count): what decides which
    /// entities an [`EntityTlas`](crate::EntityTlas) reports.
    fn touches_box(&self, b: &Aabb3) -> bool;
    /// Whether the shape touches the triangle `t` (boundaries count): what decides which
    /// triangles a [`TriangleBlas`](crate::TriangleBlas) or a [`Scene`](crate::Scene)
    /// reports.
    fn touches_triangle(&self, t: &Triangle) -> bool;
}

/// A point: boxes that contain it, triangles it lies on (distance 0 in f64; a point
/// rarely lies exactly on a slanted triangle, so point queries are mostly for boxes).
impl Shape for Vec3 {
    #[inline]
    fn is_valid(&self) -> bool {
        !self.is_nan()
    }
    #[inline]
    fn may_touch(&self, node: &Aabb3) -> bool {
        node.contains_point(*self)
    }
    #[inline]
    fn touches_box(&self, b: &Aabb3) -> bool {
        b.contains_point(*self)
    }
    #[inline]
    fn touches_triangle(&self, t: &Triangle) -> bool {
        t.bounds().contains_point(*self) && t.distance_squared_to_point(*self) == 0.0
    }
}

/// A box: boxes that overlap it, triangles that cross it (the exact separating-axis
/// test, not the triangle's bounds).
impl Shape for Aabb3 {
    #[inline]
    fn is_valid(&self) -> bool {
        !self.min.is_nan() && !self.max.is_nan()
    }
    #[inline]
    fn may_touch(&self, node: &Aabb3) -> bool {
        node.overlaps(self)
    }
    #[inline]
    fn touches_box(&self, b: &Aabb3) -> bool {
        b.overlaps(self)
    }
    #[inline]
    fn touches_triangle(&self, t: &Triangle) -> bool {
        t.bounds().overlaps(self) && triangle_crosses_box(t, self)
    }
}

/// A capsule: boxes and triangles that come within its radius of its segment (exact
/// distances in f64), the swept-sphere query. Its [envelope](Capsule::envelope), a box,
/// is the cheaper and looser query.
impl Shape for Capsule {
    #[inline]
    fn is_valid(&self) -> bool {
        Capsule::is_valid(self)
    }
    #[inline]
    fn may_touch(&self, node: &Aabb3) -> bool {
        node.overlaps(&self.envelope()) && self.may_overlap_node(node)
    }
    #[inline]
    fn touches_box(&self, b: &Aabb3) -> bool {
        self.overlaps_aabb(b)
    }
    #[inline]
    fn touches_triangle(&self, t: &Triangle) -> bool {
        // The envelope first, as for the boxes of the walk: a leaf holds up to 8
        // triangles, most of them out of reach, and the exact distance costs far more.
        t.bounds().overlaps(&self.envelope()) && Capsule::touches_triangle(self, t)
    }
}

/// Shapes borrowed as shapes, so a query can take `&shape` as well as `shape`.
impl<Q: Shape + ?Sized> Shape for &Q {
    #[inline]
    fn is_valid(&self) -> bool {
        (**self).is_valid()
    }
    #[inline]
    fn may_touch(&self, node: &Aabb3) -> bool {
        (**self).may_touch(node)
    }
    #[inline]
    fn touches_box(&self, b: &Aabb3) -> bool {
        (**self).touches_box(b)
    }
    #[inline]
    fn touches_triangle(&self, t: &Triangle) -> bool {
        (**self).touches_triangle(t)
    }
}

/// The separating-axis test of a triangle against a box whose bounds it already overlaps
/// (so the box's three face normals are settled): the triangle's normal and the nine
/// cross products of its edges with the box axes. Evaluated in f64 around the box centre,
/// where the differences of f32 corners are exact; touching counts as crossing.
fn triangle_crosses_box(t: &Triangle, b: &Aabb3) -> bool {
    let centre = (b.min.as_dvec3() + b.max.as_dvec3()) * 0.5;
    let half = (b.max.as_dvec3() - b.min.as_dvec3()) * 0.5;
    let v = [t.v0.as_dvec3() - centre, t.v1.as_dvec3() - centre, t.v2.as_dvec3() - centre];
    let edges = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // Separated along `axis` when the triangle's projection misses the box's.
    let separated = |axis: DVec3| {
        let p = [axis.dot(v[0]), axis.dot(v[1]), axis.dot(v[2])];
        let radius = half.dot(axis.abs());
        p[0].min(p[1]).min(p[2]) > radius || p[0].max(p[1]).max(p[2]) < -radius
    };
    if separated(edges[0].cross(edges[1])) {
        return false;
    }
    for edge in edges {
        for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
            if separated(edge.cross(axis)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Aabb3 {
        Aabb3::new(Vec3::ZERO, Vec3::ONE)
    }

    #[test]
    fn a_triangle_across_a_box_corner_is_told_from_one_only_its_bounds_reach() {
        // Triangles in the planes x + y + z = s, whose bounds all overlap the box: they
        // reach the box's far corner (1, 1, 1) only when s <= 3.
        let cut = Triangle::new(Vec3::new(1.5, 0.5, 0.5), Vec3::new(0.5, 1.5, 0.5), Vec3::new(0.5, 0.5, 1.5));
        assert!(unit().touches_triangle(&cut));
        let past =
            Triangle::new(Vec3::new(3.5, 0.0, 0.0), Vec3::new(0.0, 3.5, 0.0), Vec3::new(0.0, 0.0, 3.5));
        assert!(past.bounds().overlaps(&unit()));
        assert!(!unit().touches_triangle(&past), "x + y + z = 3.5 passes the corner (sum 3)");
        let through =
            Triangle::new(Vec3::new(3.0, 0.0, 0.0), Vec3::new(0.0, 3.0, 0.0), Vec3::new(0.0, 0.0, 3.0));
        assert!(unit().touches_triangle(&through), "x + y + z = 3 touches the corner");
    }

    /// The triangle clipped to the box `[lo, hi]` (Sutherland–Hodgman over the six face
    /// planes, in f64): empty exactly when they do not meet. An independent oracle.
    fn clipped(t: &Triangle, lo: DVec3, hi: DVec3) -> Vec<DVec3> {
        let mut poly = vec![t.v0.as_dvec3(), t.v1.as_dvec3(), t.v2.as_dvec3()];
        for axis in 0..3 {
            for (bound, keep_below) in [(lo[axis], false), (hi[axis], true)] {
                let inside = |p: &DVec3| if keep_below { p[axis] <= bound } else { p[axis] >= bound };
                let mut next = Vec::new();
                for i in 0..poly.len() {
                    let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                    if inside(&a) {
                        next.push(a);
                    }
                    if inside(&a) != inside(&b) {
                        let s = (bound - a[axis]) / (b[axis] - a[axis]);
                        next.push(a + (b - a) * s);
                    }
                }
                poly = next;
            }
        }
        poly
    }

    #[test]
    fn the_separating_axis_test_agrees_with_clipping_the_triangle_to_the_box() {
        let mut rng = crate::generate::SplitMix64::new(11);
        let space = Aabb3::new(Vec3::splat(-2.0), Vec3::splat(3.0));
        let (mut crossing, mut bounds_only) = (0, 0);
        for _ in 0..20_000 {
            let t = Triangle::new(rng.point_in(&space), rng.point_in(&space), rng.point_in(&space));
            let b = unit();
            let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
            let margin = DVec3::splat(1e-7);
            let surely_in = !clipped(&t, lo + margin, hi - margin).is_empty();
            let surely_out = clipped(&t, lo - margin, hi + margin).is_empty();
            let sat = b.touches_triangle(&t);
            assert!(sat || !surely_in, "{t:?} crosses the box");
            assert!(!sat || !surely_out, "{t:?} misses the box");
            crossing += usize::from(sat);
            bounds_only += usize::from(!sat && t.bounds().overlaps(&b));
        }
        // Both kinds are common in this sample, so both directions were tested.
        assert!(crossing > 1000 && bounds_only > 1000, "{crossing} crossing, {bounds_only} bounds only");
    }

    #[test]
    fn points_touch_boxes_and_the_triangles_they_lie_on() {
        let t = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y);
        assert!(Vec3::new(0.25, 0.25, 0.0).touches_triangle(&t));
        assert!(!Vec3::new(0.25, 0.25, 0.001).touches_triangle(&t));
        assert!(Vec3::ONE.touches_box(&unit()));
        assert!(!Vec3::NAN.is_valid());
    }
}
