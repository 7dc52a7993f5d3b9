//! Axis-aligned bounding boxes.

use glam::Vec3;

/// An axis-aligned box `[min, max]`, closed on both ends.
///
/// The empty box has `min = +∞` and `max = -∞`, so that [`Aabb3::union`] with it is the
/// identity and every containment or overlap test against it is false. A box whose
/// coordinates are NaN is treated like an empty box by every test (all comparisons with NaN
/// are false), and [`Aabb3::is_valid`] tells it apart from a usable box.
///
/// ```
/// use accel_core::{Aabb3, Vec3};
/// let b = Aabb3::from_points(&[Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0)]);
/// assert!(b.contains_point(Vec3::new(0.5, 1.0, 3.0)));
/// assert_eq!(b.surface_area(), 2.0 * (1.0 * 2.0 + 2.0 * 3.0 + 3.0 * 1.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Aabb3 {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Default for Aabb3 {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb3 {
    /// The empty box: contains nothing, overlaps nothing, identity of [`Aabb3::union`].
    pub const EMPTY: Self = Self { min: Vec3::INFINITY, max: Vec3::NEG_INFINITY };

    /// A box from its two corners, taken as given (no reordering).
    #[inline]
    pub const fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The box around the eight corners of this box carried by `m`: it holds the image
    /// of every point of this box (each corner is transformed exactly as
    /// `m.transform_point3` does, so nothing rounds out of it). Empty stays empty.
    ///
    /// ```
    /// use accel_core::{Aabb3, Affine3A, Vec3};
    /// let unit = Aabb3::new(Vec3::ZERO, Vec3::ONE);
    /// let turned = unit.transformed(&Affine3A::from_rotation_z(std::f32::consts::FRAC_PI_4));
    /// assert!((turned.extent().x - 2f32.sqrt()).abs() < 1e-6);
    /// assert!(Aabb3::EMPTY.transformed(&Affine3A::IDENTITY).is_empty());
    /// ```
    pub fn transformed(&self, m: &glam::Affine3A) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        (0..8).fold(Self::EMPTY, |acc, k| {
            let corner = Vec3::new(
                if k & 1 == 0 { self.min.x } else { self.max.x },
                if k & 2 == 0 { self.min.y } else { self.max.y },
                if k & 4 == 0 { self.min.z } else { self.max.z },
            );
            acc.grow(m.transform_point3(corner))
        })
    }

    /// The smallest box holding every point; empty for no points.
    pub fn from_points(points: &[Vec3]) -> Self {
        points.iter().fold(Self::EMPTY, |b, &p| b.grow(p))
    }

    /// The box spanned by a segment's two end points, in either order.
    ///
    /// `Aabb3::from_segment(a, b).expand(r)` bounds every point within `r` of the segment.
    #[inline]
    pub fn from_segment(a: Vec3, b: Vec3) -> Self {
        Self { min: a.min(b), max: a.max(b) }
    }

    /// This box grown by `r` on every side (shrunk for negative `r`).
    #[inline]
    pub fn expand(self, r: f32) -> Self {
        Self { min: self.min - Vec3::splat(r), max: self.max + Vec3::splat(r) }
    }

    /// This box grown to hold `p`.
    #[inline]
    pub fn grow(self, p: Vec3) -> Self {
        Self { min: self.min.min(p), max: self.max.max(p) }
    }

    /// The smallest box holding both boxes.
    #[inline]
    pub fn union(self, other: Self) -> Self {
        Self { min: self.min.min(other.min), max: self.max.max(other.max) }
    }

    /// The overlap of both boxes; empty (some `min > max`) when they are disjoint.
    #[inline]
    pub fn intersection(self, other: Self) -> Self {
        Self { min: self.min.max(other.min), max: self.max.min(other.max) }
    }

    /// True when no point lies in the box (some `min > max`, or NaN coordinates).
    #[inline]
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y && self.min.z <= self.max.z)
    }

    /// True for a non-empty box whose coordinates are all finite: the boxes a BVH accepts.
    #[inline]
    pub fn is_valid(&self) -> bool {
        // Masks, not `&&`: no branch per coordinate (a scene's one-instance ray shortcut
        // asks this of every ray).
        (self.min.cmple(self.max) & self.min.is_finite_mask() & self.max.is_finite_mask()).all()
    }

    /// `max - min`, or zero for an empty box.
    #[inline]
    pub fn extent(&self) -> Vec3 {
        if self.is_empty() { Vec3::ZERO } else { self.max - self.min }
    }

    /// Centre point `(min + max) / 2`.
    #[inline]
    pub fn centroid(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Surface area; zero for an empty box.
    #[inline]
    pub fn surface_area(&self) -> f32 {
        2.0 * self.half_area()
    }

    /// Half the surface area (`xy + yz + zx`): what SAH comparisons need; zero for an empty box.
    #[inline]
    pub fn half_area(&self) -> f32 {
        let e = self.extent();
        e.x * e.y + e.y * e.z + e.z * e.x
    }

    /// Index (0, 1, 2) of the longest side; the lowest index wins ties.
    #[inline]
    pub fn largest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// True when `p` lies in the box, boundary included.
    #[inline]
    pub fn contains_point(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// True when `other` lies entirely inside this box, boundary included.
    #[inline]
    pub fn contains_aabb(&self, other: &Self) -> bool {
        other.min.cmpge(self.min).all() && other.max.cmple(self.max).all()
    }

    /// True when the boxes share at least one point (touching faces count).
    #[inline]
    pub fn overlaps(&self, other: &Self) -> bool {
        self.min.cmple(other.max).all() && other.min.cmple(self.max).all()
    }

    /// True when this box and `other` placed by `self_from_other` (a box of another space,
    /// carried into this one) share a point, touching included: the exact test of a box
    /// against a parallelepiped, by separating axes (the three axes, the placed box's three
    /// face normals, and the nine crossings of their edges), in f64. Invalid boxes, and a
    /// transform that is not finite, overlap nothing; the transform should be invertible (a flattening one is tested as
    /// the flat shape it makes, up to the axes above).
    ///
    /// ```
    /// use accel_core::{Aabb3, Affine3A, Vec3};
    /// let unit = Aabb3::new(Vec3::ZERO, Vec3::ONE);
    /// // Turned 45° about z and moved so that only its corner could reach the unit box: the
    /// // boxes' bounds overlap, the boxes do not.
    /// let m = Affine3A::from_translation(Vec3::new(1.6, 0.5, 0.0)) * Affine3A::from_rotation_z(std::f32::consts::FRAC_PI_4);
    /// assert!(unit.overlaps(&unit.transformed(&m)));
    /// assert!(!unit.overlaps_placed(&unit, &m));
    /// let nearer = Affine3A::from_translation(Vec3::new(1.4, 0.5, 0.0)) * Affine3A::from_rotation_z(std::f32::consts::FRAC_PI_4);
    /// assert!(unit.overlaps_placed(&unit, &nearer));
    /// ```
    pub fn overlaps_placed(&self, other: &Self, self_from_other: &glam::Affine3A) -> bool {
        use glam::DVec3;
        // A NaN in the transform would make every projection NaN and no axis separate.
        if !self.is_valid() || !other.is_valid() || !self_from_other.is_finite() {
            return false;
        }
        let m = self_from_other.matrix3;
        let axes = [m.x_axis, m.y_axis, m.z_axis].map(|a| DVec3::from(glam::Vec3::from(a)));
        let shift = DVec3::from(glam::Vec3::from(self_from_other.translation));
        // The extent of a box along `n`, corner by corner (not centre ± half extent, which
        // loses a small gap beside a huge box), with `w[j]` the length along `n` of the box's
        // axis `j` and `offset` where its origin projects.
        let extent = |b: &Self, w: [f64; 3], offset: f64| {
            let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
            (0..3).fold((offset, offset), |(l, h), j| {
                let (p, q) = (w[j] * lo[j], w[j] * hi[j]);
                (l + p.min(q), h + p.max(q))
            })
        };
        let apart = |n: DVec3| {
            let (lo_a, hi_a) = extent(self, [n.x, n.y, n.z], 0.0);
            let (lo_b, hi_b) = extent(other, axes.map(|a| a.dot(n)), shift.dot(n));
            hi_a < lo_b || hi_b < lo_a
        };
        let world = [DVec3::X, DVec3::Y, DVec3::Z];
        if world.iter().any(|&n| apart(n)) {
            return false;
        }
        if (0..3).any(|j| apart(axes[(j + 1) % 3].cross(axes[(j + 2) % 3]))) {
            return false;
        }
        !world.iter().any(|&w| axes.iter().any(|&a| apart(w.cross(a))))
    }

    /// Squared distance from `p` to the nearest point of the box; zero inside.
    #[inline]
    pub fn distance_squared_to_point(&self, p: Vec3) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        d.length_squared()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_is_identity_and_contains_nothing() {
        let b = Aabb3::new(Vec3::ONE, Vec3::splat(2.0));
        assert_eq!(Aabb3::EMPTY.union(b), b);
        assert!(Aabb3::EMPTY.is_empty());
        assert!(!Aabb3::EMPTY.contains_point(Vec3::ZERO));
        assert!(!Aabb3::EMPTY.overlaps(&b));
        assert!(!b.overlaps(&Aabb3::EMPTY));
        assert_eq!(Aabb3::EMPTY.surface_area(), 0.0);
        assert_eq!(Aabb3::from_points(&[]), Aabb3::EMPTY);
    }

    #[test]
    fn nan_box_is_not_valid_and_overlaps_nothing() {
        let n = Aabb3::new(Vec3::splat(f32::NAN), Vec3::ONE);
        assert!(n.is_empty());
        assert!(!n.is_valid());
        assert!(!n.contains_point(Vec3::ZERO));
        assert!(!n.overlaps(&Aabb3::new(Vec3::splat(-10.0), Vec3::splat(10.0))));
        let inf = Aabb3::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 1.0, 1.0));
        assert!(!inf.is_valid());
    }

    #[test]
    fn touching_boxes_overlap_and_boundary_points_are_inside() {
        let a = Aabb3::new(Vec3::ZERO, Vec3::ONE);
        let b = Aabb3::new(Vec3::new(1.0, 0.0, 0.0), Vec3::new(2.0, 1.0, 1.0));
        assert!(a.overlaps(&b));
        assert!(a.contains_point(Vec3::new(1.0, 1.0, 0.0)));
        assert!(!a.contains_point(Vec3::new(1.0, 1.0, -1e-7)));
        let c = Aabb3::new(Vec3::new(1.0 + 1e-6, 0.0, 0.0), Vec3::new(2.0, 1.0, 1.0));
        assert!(!a.overlaps(&c));
    }

    #[test]
    fn segment_expand_and_areas() {
        let s = Aabb3::from_segment(Vec3::new(1.0, -1.0, 3.0), Vec3::new(-1.0, 2.0, 3.0));
        assert_eq!(s.min, Vec3::new(-1.0, -1.0, 3.0));
        assert_eq!(s.max, Vec3::new(1.0, 2.0, 3.0));
        let e = s.expand(0.5);
        assert_eq!(e.min, Vec3::new(-1.5, -1.5, 2.5));
        assert_eq!(e.extent(), Vec3::new(3.0, 4.0, 1.0));
        assert_eq!(e.half_area(), 12.0 + 4.0 + 3.0);
        assert_eq!(e.centroid(), Vec3::new(0.0, 0.5, 3.0));
        assert_eq!(e.largest_axis(), 1);
        assert_eq!(e.distance_squared_to_point(Vec3::new(0.0, 0.0, 5.5)), 4.0);
    }
}
