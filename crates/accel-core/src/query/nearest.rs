//! Nearest-point queries: the point of a surface nearest to a query point, and the entity
//! boxes nearest to it, by a depth-first walk that takes the nearer child first and
//! prunes every node farther than the best found so far.

use crate::bvh::{Bvh, MAX_DEPTH, NoStats, TraversalStats};
use crate::{Aabb3, EntityTlas, TriangleBlas};
use glam::Vec3;

/// The point of a mesh nearest to a query point: from
/// [`TriangleBlas::closest_point`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    /// The nearest point of the surface.
    pub point: Vec3,
    /// Its distance from the query point (computed in f64, rounded once).
    pub distance: f32,
    /// The triangle it lies on, by its index in the mesh as given to the build.
    pub triangle: u32,
    /// Barycentric weight of the triangle's `v1` at the point.
    pub u: f32,
    /// Barycentric weight of the triangle's `v2` at the point.
    pub v: f32,
}

/// An entity near a query point: from [`EntityTlas::nearest`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Nearest {
    /// The entity's id.
    pub id: u32,
    /// Distance from the query point to the entity's box (0 inside it).
    pub distance: f32,
}

/// Entries a nearest walk's stack needs: one pending sibling per level plus the two
/// children just pushed.
const STACK_SIZE: usize = MAX_DEPTH as usize + 2;

/// Squared distance from `p` to the box `b` in f64 (0 inside; infinite for an empty or
/// NaN box, never NaN for a finite `p`): a lower bound of the distance to anything
/// inside it.
#[inline]
pub(crate) fn box_distance_squared(b: &Aabb3, p: Vec3) -> f64 {
    if !(b.min.cmple(b.max).all()) {
        return f64::INFINITY;
    }
    let (p, lo, hi) = (p.as_dvec3(), b.min.as_dvec3(), b.max.as_dvec3());
    let d = (lo - p).max(p - hi).max(glam::DVec3::ZERO);
    d.length_squared()
}

/// The walk behind every nearest query: nodes in order of `node_distance` (squared),
/// nearer child first, skipping every node whose distance exceeds `*best` (a squared
/// distance the leaves lower as they find nearer primitives). `slot` gets each slot of
/// each reached leaf, with `best` (its test is counted here). Allocates nothing: a fixed
/// stack sized by [`MAX_DEPTH`].
#[inline]
pub(crate) fn nearest_walk<S: TraversalStats>(
    bvh: &Bvh,
    node_distance: impl Fn(&Aabb3) -> f64,
    best: &mut f64,
    stats: &mut S,
    mut slot: impl FnMut(usize, &mut f64, &mut S),
) {
    let nodes = bvh.nodes();
    let Some(root) = nodes.first() else { return };
    let mut stack = [(0u32, 0f64); STACK_SIZE];
    stats.node();
    let d = node_distance(&root.bounds());
    if d > *best {
        return;
    }
    stack[0] = (0, d);
    let mut len = 1;
    while len > 0 {
        len -= 1;
        let (index, d) = stack[len];
        if d > *best {
            continue;
        }
        let node = &nodes[index as usize];
        if S::RECORDS_NODES {
            stats.entered(index);
        }
        if node.is_leaf() {
            stats.leaf();
            for s in node.leaf_range() {
                stats.primitive_test();
                slot(s, best, stats);
            }
            continue;
        }
        let (l, r) = (node.left as u32, node.right as u32);
        stats.node();
        stats.node();
        let (dl, dr) =
            (node_distance(&nodes[l as usize].bounds()), node_distance(&nodes[r as usize].bounds()));
        // Farther first onto the stack, so the nearer child is walked first and lowers
        // `best` before the farther one is looked at. The builder's depth bound keeps
        // `len + 2 <= STACK_SIZE`.
        let (near, far) = if dl <= dr { ((l, dl), (r, dr)) } else { ((r, dr), (l, dl)) };
        if far.1 <= *best {
            stack[len] = far;
            len += 1;
        }
        if near.1 <= *best {
            stack[len] = near;
            len += 1;
        }
    }
}

/// The squared search radius for `max_distance`, or `None` when nothing can be found
/// (NaN or negative).
#[inline]
pub(crate) fn search_radius_squared(p: Vec3, max_distance: f32) -> Option<f64> {
    (p.is_finite() && max_distance >= 0.0).then(|| {
        let r = max_distance as f64;
        r * r
    })
}

impl TriangleBlas {
    /// The point of the mesh nearest to `p` within `max_distance` (inclusive; pass
    /// `f32::INFINITY` for no limit), or `None` when no triangle comes that close (or `p`
    /// is not finite, or `max_distance` is NaN or negative). Distances are exact in f64;
    /// of triangles at exactly the same distance, one of them. Allocates nothing.
    ///
    /// ```
    /// use accel_core::{BuildParams, TriangleBlas, Vec3};
    /// let vertices = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
    /// let blas = TriangleBlas::from_indexed(&vertices, &[[0, 1, 2], [0, 2, 3]], &BuildParams::sah())?;
    /// let near = blas.closest_point(Vec3::new(0.25, 0.75, 2.0), f32::INFINITY).unwrap();
    /// assert_eq!((near.point, near.distance, near.triangle), (Vec3::new(0.25, 0.75, 0.0), 2.0, 1));
    /// assert!(blas.closest_point(Vec3::new(0.25, 0.75, 2.0), 1.5).is_none());
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn closest_point(&self, p: Vec3, max_distance: f32) -> Option<ClosestPoint> {
        self.closest_point_with_stats(p, max_distance, &mut NoStats)
    }

    /// [`Self::closest_point`], counting the walk into `stats` (`primitive_tests` are
    /// triangle distance tests, `candidates` the times a nearer point was found).
    pub fn closest_point_with_stats<S: TraversalStats>(
        &self,
        p: Vec3,
        max_distance: f32,
        stats: &mut S,
    ) -> Option<ClosestPoint> {
        let mut best = search_radius_squared(p, max_distance)?;
        let mut found: Option<(usize, crate::TrianglePoint)> = None;
        self.nearest_in_packets(p, None, &mut best, stats, |slot, near, best, stats| {
            if near.distance_squared <= *best
                && found.is_none_or(|(_, f)| near.distance_squared < f.distance_squared)
            {
                stats.candidate();
                *best = near.distance_squared;
                found = Some((slot, near));
            }
        });
        found.map(|(slot, near)| ClosestPoint {
            point: near.point,
            distance: near.distance_squared.sqrt() as f32,
            triangle: self.bvh().indices()[slot],
            u: near.u,
            v: near.v,
        })
    }
}

impl EntityTlas {
    /// The entities nearest to `p` within `max_distance` (inclusive), nearest first,
    /// written to `out`: as many as `out` holds (the k of k-nearest), fewer when fewer
    /// come that close. Returns how many were written. A box's distance is 0 for a point
    /// inside it; entities at equal distances come in id order. Allocates nothing.
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, EntityTlas, Nearest, Vec3};
    /// let boxes: Vec<Aabb3> = (0..10).map(|i| Aabb3::new(Vec3::splat(3.0 * i as f32), Vec3::splat(3.0 * i as f32 + 1.0))).collect();
    /// let tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
    /// let mut out = [Nearest::default(); 2];
    /// let n = tlas.nearest(Vec3::splat(6.5), f32::INFINITY, &mut out);
    /// assert_eq!((n, out[0].id, out[0].distance, out[1].id), (2, 2, 0.0, 1));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn nearest(&self, p: Vec3, max_distance: f32, out: &mut [Nearest]) -> usize {
        self.nearest_with_stats(p, max_distance, out, &mut NoStats)
    }

    /// [`Self::nearest`], counting the walk into `stats`.
    pub fn nearest_with_stats<S: TraversalStats>(
        &self,
        p: Vec3,
        max_distance: f32,
        out: &mut [Nearest],
        stats: &mut S,
    ) -> usize {
        let Some(limit) = search_radius_squared(p, max_distance) else { return 0 };
        if out.is_empty() {
            return 0;
        }
        // `out[..count]` holds the best so far, ascending by (distance, id). Once it is
        // full, `best` is just above the k-th distance squared: anything farther rounds to
        // a larger distance and could not enter.
        let mut count = 0usize;
        let mut best = limit;
        let k = out.len();
        nearest_walk(
            self.bvh(),
            |b| box_distance_squared(b, p),
            &mut best,
            stats,
            |slot, best, stats| {
                let d2 = box_distance_squared(self.slot_box(slot), p);
                if d2 > *best {
                    return;
                }
                let id = self.bvh().indices()[slot];
                let entry = Nearest { id, distance: d2.sqrt() as f32 };
                let key = |n: &Nearest| (n.distance, n.id);
                // Insertion into the sorted prefix; a full prefix drops its last.
                let at = out[..count].partition_point(|n| key(n) < key(&entry));
                if at >= k {
                    return;
                }
                stats.candidate();
                let end = count.min(k - 1);
                out.copy_within(at..end, at + 1);
                out[at] = entry;
                count = (count + 1).min(k);
                if count == k {
                    let last = out[k - 1].distance as f64;
                    *best = best.min(last * last * (1.0 + 1e-6) + f64::MIN_POSITIVE);
                }
            },
        );
        count
    }
}
