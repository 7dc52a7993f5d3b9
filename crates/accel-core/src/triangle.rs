//! Triangles and the two ray–triangle tests: Möller–Trumbore and watertight.

use crate::{Aabb3, Ray};
use glam::{DVec3, Vec3};

/// A triangle by its three corners.
#[derive(Clone, Copy, Debug, PartialEq, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Triangle {
    /// First corner; barycentric `u = v = 0` there.
    pub v0: Vec3,
    /// Second corner (`u = 1`).
    pub v1: Vec3,
    /// Third corner (`v = 1`).
    pub v2: Vec3,
}

/// Where a ray meets a triangle: the hit point is `ray.at(t)`, and also
/// `(1 - u - v)·v0 + u·v1 + v·v2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Barycentric weight of `v1`.
    pub u: f32,
    /// Barycentric weight of `v2`.
    pub v: f32,
}

/// Which ray–triangle test a BLAS uses. The default is [`Intersector::Watertight`]: no ray
/// slips between the triangles of a closed mesh, for a small part of a ray walk's time
/// (docs/PERFORMANCE.md, "The watertight test").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
pub enum Intersector {
    /// Möller–Trumbore 1997: no precomputation per ray; a ray through a shared edge or
    /// vertex can miss both triangles because of rounding.
    MollerTrumbore,
    /// Woop, Benthin, Wald 2013: edge functions evaluated in a ray-aligned shear frame, with
    /// a double-precision retry on exact zeros, so a ray through a shared edge or vertex of a
    /// closed mesh always hits at least one of the triangles. The default.
    #[default]
    Watertight,
}

impl Triangle {
    /// The largest coordinate magnitude the triangle tests support: 2^36 (about 6.9e10).
    /// Both tests multiply three coordinate differences, which overflow `f32` for
    /// coordinates near 1e13 (a triangle there is never hit); up to this bound every
    /// product stays finite with room to spare, for ray origins up to four times as far
    /// out. Triangles with a corner beyond it are not [usable](Self::is_usable): BLASes
    /// leave them out and count them as excluded, like non-finite ones.
    pub const MAX_COORDINATE: f32 = 68_719_476_736.0;

    /// A triangle from its corners.
    #[inline]
    pub const fn new(v0: Vec3, v1: Vec3, v2: Vec3) -> Self {
        Self { v0, v1, v2 }
    }

    /// The triangles of an indexed mesh (triangle `i` has corners
    /// `vertices[indices[i][k]]`); an index past `vertices` is an error, not a panic.
    ///
    /// ```
    /// use accel_core::{Triangle, Vec3};
    /// let quad = [Vec3::ZERO, Vec3::X, Vec3::ONE, Vec3::Y];
    /// assert_eq!(Triangle::from_indexed(&quad, &[[0, 1, 2], [0, 2, 3]])?.len(), 2);
    /// assert!(Triangle::from_indexed(&quad, &[[0, 1, 4]]).is_err());
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn from_indexed(vertices: &[Vec3], indices: &[[u32; 3]]) -> Result<Vec<Triangle>, crate::BuildError> {
        indices
            .iter()
            .enumerate()
            .map(|(triangle, idx)| {
                let corner = |k: usize| {
                    vertices.get(idx[k] as usize).copied().ok_or(crate::BuildError::IndexOutOfRange {
                        triangle,
                        index: idx[k],
                        vertex_count: vertices.len(),
                    })
                };
                Ok(Triangle::new(corner(0)?, corner(1)?, corner(2)?))
            })
            .collect()
    }

    /// The triangle with each corner carried by `m`.
    #[inline]
    pub fn transformed(&self, m: &glam::Affine3A) -> Self {
        Self::new(m.transform_point3(self.v0), m.transform_point3(self.v1), m.transform_point3(self.v2))
    }

    /// Bounding box of the three corners.
    #[inline]
    pub fn bounds(&self) -> Aabb3 {
        Aabb3::new(self.v0.min(self.v1).min(self.v2), self.v0.max(self.v1).max(self.v2))
    }

    /// The boxes of the triangle's parts inside `within` below and above the plane
    /// `axis = at` (boundaries on both sides): what a spatial split keeps of it on each
    /// side. An empty box where no part lies. Conservative: every point of the triangle in
    /// `within` lies in the box of each side it is on, though an edge's crossing of the
    /// plane is computed in f32 (each crossing is widened by its rounding bound).
    pub(crate) fn split_bounds(&self, within: &Aabb3, axis: usize, at: f32) -> (Aabb3, Aabb3) {
        let corners = [self.v0, self.v1, self.v2];
        let (mut below, mut above) = (Aabb3::EMPTY, Aabb3::EMPTY);
        for (i, &a) in corners.iter().enumerate() {
            let b = corners[(i + 1) % 3];
            if a[axis] <= at {
                below = below.grow(a);
            }
            if a[axis] >= at {
                above = above.grow(a);
            }
            if (a[axis] < at && b[axis] > at) || (a[axis] > at && b[axis] < at) {
                let t = (at - a[axis]) / (b[axis] - a[axis]);
                let mut p = a + (b - a) * t;
                p[axis] = at;
                // A few ulps of the coordinates bound the error of `t` and of the lerp.
                let mut slack = a.abs().max(b.abs()) * (8.0 * f32::EPSILON);
                slack[axis] = 0.0;
                for q in [p - slack, p + slack] {
                    below = below.grow(q);
                    above = above.grow(q);
                }
            }
        }
        (below.intersection(*within), above.intersection(*within))
    }

    /// Whether every point of the triangle lies in one of `boxes` (boundaries count), up to
    /// slivers thinner than 2⁻⁴⁰ of its largest coordinate along a box's face (the f64
    /// clipping's rounding, far below any f32 step): how a load checks that a triangle cut
    /// by spatial splits is whole in its leaves. Subtracts the boxes one by one from the
    /// parts still uncovered (convex polygons, clipped in f64); `None` when that takes more
    /// than `max_parts` parts at once or more polygon clips than `clips_left` allows (which
    /// it lowers): a file cut too finely to check.
    pub(crate) fn is_covered_by(
        &self,
        boxes: &[Aabb3],
        max_parts: usize,
        clips_left: &mut usize,
    ) -> Option<bool> {
        let corners = [self.v0, self.v1, self.v2].map(|v| v.as_dvec3());
        let scale = corners.iter().fold(0.0f64, |m, c| m.max(c.abs().max_element()));
        let sliver = scale * (1.0 / 1_099_511_627_776.0);
        let mut uncovered: Vec<Vec<DVec3>> = vec![corners.to_vec()];
        for b in boxes {
            let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
            let mut outside = Vec::new();
            for part in uncovered {
                // Twelve clips a part: both faces of three axes, each side of each.
                *clips_left = clips_left.checked_sub(12)?;
                let mut rest = part;
                for axis in 0..3 {
                    // The parts beyond each face, kept when thicker than a sliver.
                    for (face, below) in [(lo[axis], true), (hi[axis], false)] {
                        let beyond = clip_polygon(&rest, axis, face, below);
                        let depth = beyond.iter().fold(0.0f64, |m, p| m.max((p[axis] - face).abs()));
                        if beyond.len() >= 3 && depth > sliver {
                            outside.push(beyond);
                        }
                        rest = clip_polygon(&rest, axis, face, !below);
                    }
                }
            }
            if outside.len() > max_parts {
                return None;
            }
            uncovered = outside;
        }
        Some(uncovered.is_empty())
    }

    /// Mean of the three corners.
    #[inline]
    pub fn centroid(&self) -> Vec3 {
        (self.v0 + self.v1 + self.v2) * (1.0 / 3.0)
    }

    /// Area (zero for degenerate triangles).
    #[inline]
    pub fn area(&self) -> f32 {
        0.5 * (self.v1 - self.v0).cross(self.v2 - self.v0).length()
    }

    /// True when the triangle cannot be hit reliably in f32: a repeated corner, collinear
    /// corners, or a sliver whose height (over its longest edge) is within 16 ulps of its
    /// coordinates' magnitude, computed in double precision. For such shapes the computed
    /// plane is rounding noise, and ray tests report hits far off the triangle; BLASes
    /// leave them out (counted as excluded), so they are never hit and never returned.
    pub fn is_degenerate(&self) -> bool {
        let corner = |v: Vec3| [[v.x], [v.y], [v.z]];
        let [degenerate] = degenerate_lanes(&[corner(self.v0), corner(self.v1), corner(self.v2)]);
        degenerate
    }

    /// True when the triangle takes part in BLAS builds and queries: finite corners within
    /// ±[`MAX_COORDINATE`](Self::MAX_COORDINATE), and not
    /// [degenerate](Self::is_degenerate).
    #[inline]
    pub fn is_usable(&self) -> bool {
        self.is_in_range() && !self.is_degenerate()
    }

    /// True when every corner is finite and within ±[`MAX_COORDINATE`](Self::MAX_COORDINATE):
    /// the triangle tests can compute with it (it may still be degenerate).
    #[inline]
    pub fn is_in_range(&self) -> bool {
        // Corner by corner: a box's min and max pass over a NaN coordinate. Written so that
        // NaN fails.
        [self.v0, self.v1, self.v2]
            .iter()
            .all(|v| v.is_finite() && v.abs().max_element() <= Self::MAX_COORDINATE)
    }

    /// Geometric normal `(v1 - v0) × (v2 - v0)`, not normalised.
    #[inline]
    pub fn normal(&self) -> Vec3 {
        (self.v1 - self.v0).cross(self.v2 - self.v0)
    }

    /// Möller–Trumbore intersection for `ray.t_min <= t < t_max`; both faces hit.
    ///
    /// ```
    /// use accel_core::{Ray, Triangle, Vec3};
    /// let tri = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y);
    /// let hit = tri.intersect(&Ray::new(Vec3::new(0.25, 0.5, 2.0), -Vec3::Z), f32::INFINITY);
    /// let hit = hit.unwrap();
    /// assert_eq!((hit.t, hit.u, hit.v), (2.0, 0.25, 0.5));
    /// ```
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<TriangleHit> {
        let e1 = self.v1 - self.v0;
        let e2 = self.v2 - self.v0;
        let p = ray.direction().cross(e2);
        let det = e1.dot(p);
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let inv_det = 1.0 / det;
        let s = ray.origin - self.v0;
        let u = s.dot(p) * inv_det;
        // Written as negated conjunctions so NaN is rejected too.
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(e1);
        let v = ray.direction().dot(q) * inv_det;
        if !(v >= 0.0 && u + v <= 1.0) {
            return None;
        }
        let t = e2.dot(q) * inv_det;
        (t >= ray.t_min && t < t_max).then_some(TriangleHit { t, u, v })
    }

    /// Watertight intersection for `ray.t_min <= t < t_max`, using the ray's precomputed
    /// shear frame (see [`WatertightRay`]); both faces hit.
    #[inline]
    pub fn intersect_watertight(&self, ray: &WatertightRay, t_max: f32) -> Option<TriangleHit> {
        let [kx, ky, kz] = ray.axes;
        let a = self.v0 - ray.origin;
        let b = self.v1 - ray.origin;
        let c = self.v2 - ray.origin;
        let ax = a[kx] - ray.shear.x * a[kz];
        let ay = a[ky] - ray.shear.y * a[kz];
        let bx = b[kx] - ray.shear.x * b[kz];
        let by = b[ky] - ray.shear.y * b[kz];
        let cx = c[kx] - ray.shear.x * c[kz];
        let cy = c[ky] - ray.shear.y * c[kz];
        let mut eu = cx * by - cy * bx;
        let mut ev = ax * cy - ay * cx;
        let mut ew = bx * ay - by * ax;
        if eu == 0.0 || ev == 0.0 || ew == 0.0 {
            // An exact zero may be a rounding artefact: decide the edge in double precision,
            // where the products of f32 values are exact.
            let (ax, ay, bx, by, cx, cy) = (ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64);
            eu = (cx * by - cy * bx) as f32;
            ev = (ax * cy - ay * cx) as f32;
            ew = (bx * ay - by * ax) as f32;
        }
        let any_negative = eu < 0.0 || ev < 0.0 || ew < 0.0;
        let any_positive = eu > 0.0 || ev > 0.0 || ew > 0.0;
        if any_negative && any_positive {
            return None;
        }
        let det = eu + ev + ew;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let az = ray.shear.z * a[kz];
        let bz = ray.shear.z * b[kz];
        let cz = ray.shear.z * c[kz];
        let inv_det = 1.0 / det;
        let t = (eu * az + ev * bz + ew * cz) * inv_det;
        (t >= ray.t_min && t < t_max).then_some(TriangleHit { t, u: ev * inv_det, v: ew * inv_det })
    }

    /// The test chosen by `intersector`, for callers that hold a plain [`Ray`].
    #[inline]
    pub fn intersect_with(&self, intersector: Intersector, ray: &Ray, t_max: f32) -> Option<TriangleHit> {
        match intersector {
            Intersector::MollerTrumbore => self.intersect(ray, t_max),
            Intersector::Watertight => self.intersect_watertight(&WatertightRay::new(ray), t_max),
        }
    }

    /// Squared distance from `p` to the nearest point of the triangle, in double precision.
    pub fn distance_squared_to_point(&self, p: Vec3) -> f64 {
        self.closest_point(p).distance_squared
    }

    /// The point of the triangle nearest to `p`, with its barycentrics and squared
    /// distance, computed in double precision (Ericson's region test; a degenerate
    /// triangle answers with the nearest point of its edges).
    ///
    /// ```
    /// use accel_core::{Triangle, Vec3};
    /// let t = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y);
    /// let near = t.closest_point(Vec3::new(0.25, 0.5, 2.0));
    /// assert_eq!((near.point, near.u, near.v, near.distance_squared), (Vec3::new(0.25, 0.5, 0.0), 0.25, 0.5, 4.0));
    /// ```
    pub fn closest_point(&self, p: Vec3) -> TrianglePoint {
        let (a, b, c, q) = (self.v0.as_dvec3(), self.v1.as_dvec3(), self.v2.as_dvec3(), p.as_dvec3());
        let (point, u, v) = closest_point_on_triangle(q, a, b, c);
        TrianglePoint {
            point: point.as_vec3(),
            u: u as f32,
            v: v as f32,
            distance_squared: (point - q).length_squared(),
        }
    }
}

/// The point of a triangle nearest to a query point: from [`Triangle::closest_point`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrianglePoint {
    /// The nearest point, `(1 - u - v)·v0 + u·v1 + v·v2`.
    pub point: Vec3,
    /// Barycentric weight of `v1`.
    pub u: f32,
    /// Barycentric weight of `v2`.
    pub v: f32,
    /// Squared distance from the query point, in double precision.
    pub distance_squared: f64,
}

/// The part of a convex polygon with `p[axis] <= at` (`below`) or `>= at`
/// (Sutherland–Hodgman): a convex polygon again, or fewer than three points when nothing
/// of it lies there.
fn clip_polygon(polygon: &[DVec3], axis: usize, at: f64, below: bool) -> Vec<DVec3> {
    let inside = |p: &DVec3| if below { p[axis] <= at } else { p[axis] >= at };
    let mut out = Vec::with_capacity(polygon.len() + 1);
    for (i, a) in polygon.iter().enumerate() {
        let b = polygon[(i + 1) % polygon.len()];
        if inside(a) {
            out.push(*a);
        }
        if inside(a) != inside(&b) {
            let t = (at - a[axis]) / (b[axis] - a[axis]);
            let mut crossing = *a + (b - *a) * t;
            crossing[axis] = at;
            out.push(crossing);
        }
    }
    out
}

/// Closest point of triangle `abc` to `p` with its barycentric weights of `b` and `c`
/// (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, f64, f64) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, 0.0, 0.0);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, 1.0, 0.0);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let t = d1 / (d1 - d3);
        return (a + ab * t, t, 0.0);
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, 0.0, 1.0);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let t = d2 / (d2 - d6);
        return (a + ac * t, 0.0, t);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * t, 1.0 - t, t);
    }
    let denom = va + vb + vc;
    if denom == 0.0 {
        // Degenerate (collinear) triangle: the nearest of its three edges, each point with
        // its weights of `b` and `c`.
        let (s_ab, s_bc, s_ca) =
            (segment_parameter(p, a, b), segment_parameter(p, b, c), segment_parameter(p, c, a));
        let candidates = [
            (a + (b - a) * s_ab, s_ab, 0.0),
            (b + (c - b) * s_bc, 1.0 - s_bc, s_bc),
            (c + (a - c) * s_ca, 0.0, 1.0 - s_ca),
        ];
        return candidates.into_iter().fold((a, 0.0, 0.0), |best, q| {
            if (q.0 - p).length_squared() < (best.0 - p).length_squared() { q } else { best }
        });
    }
    let v = vb / denom;
    let w = vc / denom;
    (a + ab * v + ac * w, v, w)
}

/// Where on the segment `a → b` (0 at `a`, 1 at `b`) the point nearest `p` lies.
fn segment_parameter(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if len2 == 0.0 {
        return 0.0;
    }
    ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
}

/// A ray prepared for [`Triangle::intersect_watertight`]: the axis permutation that makes
/// the largest direction component `z`, and the shear that maps the direction onto `+z`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WatertightRay {
    /// Ray origin.
    pub origin: Vec3,
    /// `[kx, ky, kz]`: `kz` is the axis of the largest |direction| component.
    pub axes: [usize; 3],
    /// `(dx/dz, dy/dz, 1/dz)` in the permuted frame.
    pub shear: Vec3,
    /// Smallest accepted `t` (inclusive).
    pub t_min: f32,
}

impl WatertightRay {
    /// Precomputes the shear frame of `ray`.
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let d = ray.direction();
        let abs = d.abs();
        // The frames by `kz`, and by the sign of `d[kz]`: looking down -z, `kx` and `ky`
        // swap, which keeps the winding of the edge functions. Read from tables rather
        // than computed, since this runs once a ray.
        const FRAMES: [[[usize; 3]; 2]; 3] =
            [[[1, 2, 0], [2, 1, 0]], [[2, 0, 1], [0, 2, 1]], [[0, 1, 2], [1, 0, 2]]];
        // `kz`: x where it is the largest (ties to the lower axis), else y where it beats
        // z, else z; computed without branches, which random rays would mispredict.
        let x_largest = usize::from((abs.x >= abs.y) & (abs.x >= abs.z));
        let y_over_z = usize::from(abs.y >= abs.z);
        let kz = (1 - x_largest) * (2 - y_over_z);
        let d = d.to_array();
        let dz = d[kz];
        let axes = FRAMES[kz][usize::from(dz < 0.0)];
        let [kx, ky, _] = axes;
        Self {
            origin: ray.origin,
            axes,
            shear: Vec3::new(d[kx] / dz, d[ky] / dz, 1.0 / dz),
            t_min: ray.t_min,
        }
    }
}

/// [`Triangle::is_degenerate`] of `N` triangles at once, `corners[k][axis][lane]` being
/// corner `k` of the triangle in `lane`: the one definition of the test, which a BLAS's
/// loader runs on a packet's four lanes together and [`Triangle::is_degenerate`] on one.
/// Written step by step across the lanes (every loop's body the same for each lane), so
/// that the compiler keeps the lanes side by side in SIMD registers.
#[inline]
pub(crate) fn degenerate_lanes<const N: usize>(corners: &[[[f32; N]; 3]; 3]) -> [bool; N] {
    // Larger of two; which one a NaN gives does not matter: a NaN corner makes the area
    // NaN, and the test below calls that degenerate.
    let larger = |a: f64, b: f64| if a > b { a } else { b };
    let mut v = [[[0.0f64; N]; 3]; 3];
    let mut magnitude = [0.0f64; N];
    for (wide, corner) in v.iter_mut().zip(corners) {
        for (wide, axis) in wide.iter_mut().zip(corner) {
            for l in 0..N {
                wide[l] = f64::from(axis[l]);
                magnitude[l] = larger(magnitude[l], wide[l].abs());
            }
        }
    }
    let (mut e1, mut e2, mut e3) = ([[0.0f64; N]; 3], [[0.0f64; N]; 3], [[0.0f64; N]; 3]);
    for a in 0..3 {
        for l in 0..N {
            e1[a][l] = v[1][a][l] - v[0][a][l];
            e2[a][l] = v[2][a][l] - v[0][a][l];
            e3[a][l] = v[2][a][l] - v[1][a][l];
        }
    }
    let scale = 16.0 * f32::EPSILON as f64;
    let mut degenerate = [false; N];
    for l in 0..N {
        let cx = e1[1][l] * e2[2][l] - e2[1][l] * e1[2][l];
        let cy = e1[2][l] * e2[0][l] - e2[2][l] * e1[0][l];
        let cz = e1[0][l] * e2[1][l] - e2[0][l] * e1[1][l];
        let area2 = cx * cx + cy * cy + cz * cz;
        let l1 = e1[0][l] * e1[0][l] + e1[1][l] * e1[1][l] + e1[2][l] * e1[2][l];
        let l2 = e2[0][l] * e2[0][l] + e2[1][l] * e2[1][l] + e2[2][l] * e2[2][l];
        let l3 = e3[0][l] * e3[0][l] + e3[1][l] * e3[1][l] + e3[2][l] * e3[2][l];
        let longest2 = larger(larger(l1, l2), l3);
        let min_height = scale * magnitude[l];
        // height = |e1 × e2| / longest edge; compared squared, with no division. NaN
        // anywhere leaves them unordered: degenerate.
        degenerate[l] =
            area2.partial_cmp(&(min_height * min_height * longest2)) != Some(std::cmp::Ordering::Greater);
    }
    degenerate
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Up to the supported bound, from origins four times as far out, both tests hit; near
    /// 1e13 their products overflow and the triangle is never hit, which is why such
    /// triangles are not usable (and so counted as excluded rather than silently missed).
    #[test]
    fn triangles_within_the_coordinate_range_are_hit_and_beyond_it_excluded() {
        let mut rng = crate::generate::SplitMix64::new(3);
        for scale in [1.0, 1e6, Triangle::MAX_COORDINATE] {
            for _ in 0..200 {
                let mut corner =
                    || Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * scale;
                let t = Triangle::new(corner(), corner(), corner());
                if t.is_degenerate() {
                    continue;
                }
                assert!(t.is_usable());
                let origin = -t.centroid().normalize_or(Vec3::X) * 4.0 * scale;
                let ray = Ray::new(origin, (t.centroid() - origin).normalize());
                for intersector in [Intersector::MollerTrumbore, Intersector::Watertight] {
                    let hit = t.intersect_with(intersector, &ray, f32::INFINITY);
                    assert!(
                        hit.is_some_and(|h| h.t.is_finite()),
                        "{intersector:?} missed {t:?} at scale {scale}"
                    );
                }
            }
        }
        let far =
            Triangle::new(Vec3::new(1e13, 0.0, 0.0), Vec3::new(0.0, 1e13, 0.0), Vec3::new(0.0, 0.0, 1e13));
        let at_centre = Ray::new(Vec3::ZERO, Vec3::ONE.normalize());
        assert_eq!(far.intersect(&at_centre, f32::INFINITY), None, "the products overflow");
        assert!(!far.is_usable() && !far.is_in_range() && !far.is_degenerate());
        let edge = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y * Triangle::MAX_COORDINATE);
        assert!(edge.is_in_range());
        assert!(!Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y * Triangle::MAX_COORDINATE * 1.01).is_in_range());
        assert!(!Triangle::new(Vec3::ZERO, Vec3::X, Vec3::NAN).is_in_range());
        // One NaN coordinate, in any corner: box min and max pass over it, the corners do not.
        for k in 0..3 {
            let mut c = [Vec3::new(0.5, 0.0, 0.0), Vec3::X, Vec3::Y];
            c[k].x = f32::NAN;
            assert!(!Triangle::new(c[0], c[1], c[2]).is_in_range(), "corner {k}");
        }
    }

    fn tri() -> Triangle {
        Triangle::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0))
    }

    #[test]
    fn both_tests_agree_on_a_simple_hit() {
        let ray = Ray::new(Vec3::new(0.2, 0.3, 1.0), Vec3::new(0.0, 0.0, -2.0));
        let m = tri().intersect(&ray, f32::INFINITY).unwrap();
        let w = tri().intersect_watertight(&WatertightRay::new(&ray), f32::INFINITY).unwrap();
        assert_eq!(m.t, 0.5);
        assert!((w.t - 0.5).abs() < 1e-6);
        assert!((m.u - 0.2).abs() < 1e-6 && (m.v - 0.3).abs() < 1e-6);
        assert!((w.u - 0.2).abs() < 1e-6 && (w.v - 0.3).abs() < 1e-6);
    }

    #[test]
    fn misses_outside_range_and_back_side_hits() {
        let ray = Ray::new(Vec3::new(0.2, 0.3, -1.0), Vec3::Z);
        assert!(tri().intersect(&ray, f32::INFINITY).is_some());
        assert!(tri().intersect(&ray, 1.0).is_none());
        assert!(tri().intersect(&Ray::new(Vec3::new(0.8, 0.8, 1.0), -Vec3::Z), f32::INFINITY).is_none());
        let behind = Ray::new(Vec3::new(0.2, 0.3, 1.0), Vec3::Z);
        assert!(tri().intersect(&behind, f32::INFINITY).is_none());
        assert!(tri().intersect_watertight(&WatertightRay::new(&behind), f32::INFINITY).is_none());
    }

    #[test]
    fn degenerate_and_parallel_never_hit() {
        let needle = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::X * 2.0);
        let ray = Ray::new(Vec3::new(0.5, 0.0, 1.0), -Vec3::Z);
        assert!(needle.intersect(&ray, f32::INFINITY).is_none());
        assert!(needle.intersect_watertight(&WatertightRay::new(&ray), f32::INFINITY).is_none());
        let parallel = Ray::new(Vec3::new(-1.0, 0.2, 0.0), Vec3::X);
        assert!(tri().intersect(&parallel, f32::INFINITY).is_none());
    }

    #[test]
    fn watertight_hits_a_shared_edge_from_both_sides() {
        // Two triangles sharing the diagonal of a square; the ray goes exactly through it.
        let a = Triangle::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0));
        let b = Triangle::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
        let ray = WatertightRay::new(&Ray::new(Vec3::new(0.3, 0.3, 5.0), -Vec3::Z));
        let hits = [a, b].iter().filter(|t| t.intersect_watertight(&ray, f32::INFINITY).is_some()).count();
        assert!(hits >= 1);
    }

    #[test]
    fn point_distance() {
        let t = tri();
        assert_eq!(t.distance_squared_to_point(Vec3::new(0.2, 0.2, 3.0)), 9.0);
        assert_eq!(t.distance_squared_to_point(Vec3::new(-1.0, 0.0, 0.0)), 1.0);
        assert!((t.distance_squared_to_point(Vec3::new(1.0, 1.0, 0.0)) - 0.5).abs() < 1e-12);
        let needle = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::X * 2.0);
        assert_eq!(needle.distance_squared_to_point(Vec3::new(1.5, 2.0, 0.0)), 4.0);
    }

    proptest::proptest! {
        /// Every point of the triangle inside `within` lies in the part's box of each side
        /// of the plane it is on, and neither box leaves `within` or crosses the plane:
        /// what makes a spatial split lose no part of a triangle.
        #[test]
        fn split_bounds_hold_every_point_of_each_side(
            corners in proptest::array::uniform9(-100.0f32..100.0),
            cut in proptest::array::uniform6(-120.0f32..120.0),
            axis in 0usize..3,
            at in -100.0f32..100.0,
            weights in proptest::collection::vec((0.0f32..1.0, 0.0f32..1.0), 64),
        ) {
            let c = corners;
            let t = Triangle::new(Vec3::new(c[0], c[1], c[2]), Vec3::new(c[3], c[4], c[5]), Vec3::new(c[6], c[7], c[8]));
            let within = Aabb3::new(
                Vec3::new(cut[0].min(cut[3]), cut[1].min(cut[4]), cut[2].min(cut[5])),
                Vec3::new(cut[0].max(cut[3]), cut[1].max(cut[4]), cut[2].max(cut[5])),
            )
            .union(Aabb3::new(t.v0, t.v0));
            let (below, above) = t.split_bounds(&within, axis, at);
            for side in [&below, &above] {
                proptest::prop_assert!(side.is_empty() || within.contains_aabb(side));
            }
            proptest::prop_assert!(below.is_empty() || below.max[axis] <= at);
            proptest::prop_assert!(above.is_empty() || above.min[axis] >= at);
            // The corners, the edges' crossings of the plane and points spread over the face.
            let mut points = vec![t.v0, t.v1, t.v2];
            for (a, b) in [(t.v0, t.v1), (t.v1, t.v2), (t.v2, t.v0)] {
                if (a[axis] - at) * (b[axis] - at) < 0.0 {
                    let f = f64::from(at - a[axis]) / f64::from(b[axis] - a[axis]);
                    let p = a.as_dvec3() + (b.as_dvec3() - a.as_dvec3()) * f;
                    points.push(p.as_vec3());
                }
            }
            for &(u, v) in &weights {
                let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
                points.push(t.v0 + (t.v1 - t.v0) * u + (t.v2 - t.v0) * v);
            }
            for p in points.into_iter().filter(|&p| within.contains_point(p)) {
                if p[axis] <= at {
                    proptest::prop_assert!(below.contains_point(p), "{p} below {at} on {axis}, outside {below:?}");
                }
                if p[axis] >= at {
                    proptest::prop_assert!(above.contains_point(p), "{p} above {at} on {axis}, outside {above:?}");
                }
            }
        }
    }

    /// A triangle cut by planes into parts is covered by the parts' boxes, and not once
    /// any part's box is left out or shrunk by more than a sliver; a single box holding it
    /// covers it.
    #[test]
    fn a_triangle_is_covered_by_its_parts_and_not_by_fewer() {
        let t = Triangle::new(Vec3::new(-3.0, 0.0, 0.0), Vec3::new(5.0, 1.0, 0.5), Vec3::new(0.0, 4.0, -1.0));
        let covered = |boxes: &[Aabb3], parts: usize| t.is_covered_by(boxes, parts, &mut 1_000_000);
        assert_eq!(covered(&[t.bounds()], 64), Some(true));
        assert_eq!(covered(&[], 64), Some(false));
        // Cut at x = 0 and, on the right, at y = 2.
        let (left, right) = t.split_bounds(&t.bounds(), 0, 0.0);
        let (low, high) = t.split_bounds(&right, 1, 2.0);
        assert_eq!(covered(&[left, low, high], 64), Some(true));
        assert_eq!(covered(&[high, left, low], 64), Some(true));
        assert_eq!(covered(&[left, low], 64), Some(false));
        let mut shrunk = low;
        shrunk.max.y -= 1e-3;
        assert_eq!(covered(&[left, shrunk, high], 64), Some(false));
        // Shrunk by a hundred-thousandth of the triangle's size, still refused.
        let mut barely = low;
        barely.min.y += 4e-5;
        assert_eq!(covered(&[left, barely, high], 64), Some(false));
        // Boxes that overlap one another cover as well as boxes that meet.
        let mut grown = left;
        grown.max.x += 1.0;
        assert_eq!(covered(&[grown, low, high], 64), Some(true));
        // Too many parts at once to check.
        let slices: Vec<Aabb3> = (0..40)
            .map(|i| {
                let x = -3.0 + 0.2 * i as f32;
                Aabb3::new(Vec3::new(x, -10.0, -10.0), Vec3::new(x + 0.1, 10.0, 10.0))
            })
            .collect();
        assert_eq!(covered(&slices, 4), None);
        // Or too many clips.
        assert_eq!(t.is_covered_by(&[left, low, high], 64, &mut 30), None);
    }
}
