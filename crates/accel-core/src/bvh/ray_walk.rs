//! Rays against primitives of the caller's own (spheres, boxes, curves…): the binary tree
//! walked front to back, the caller's test shrinking the reach as it reports hits, so
//! custom primitives get the pruning triangles get.

use super::stack::FixedStack;
use super::{Bvh, MAX_DEPTH, NoStats, TraversalStats};
use crate::Ray;

/// Pending nodes of a ray walk: one far child per level on the way down.
const STACK_SIZE: usize = MAX_DEPTH as usize + 2;

/// A ray's hit on a primitive of yours: what [`Bvh::closest_hit`] and [`Bvh::any_hit`]
/// return.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrimitiveHit<H = ()> {
    /// The primitive's index in the boxes the tree was built over.
    pub id: u32,
    /// Ray parameter of the hit.
    pub t: f32,
    /// What your test returned with the hit (a normal, a surface point, `()`).
    pub data: H,
}

impl Bvh {
    /// The closest hit of `ray` on primitives of your own, which the tree knows only by
    /// their boxes: `test(id, ray)` intersects primitive `id` with `ray` and returns the hit
    /// parameter and whatever you want back with it, or `None`.
    ///
    /// The walk enters the nearer child first and skips every box beyond the closest hit
    /// so far; the `ray` handed to `test` has its `t_max` lowered to that hit, so a test
    /// that honours the ray's range prunes too. A returned `t` outside `t_min <= t <
    /// t_max` is ignored (so the closest hit is kept even if `test` does not check); of
    /// hits at exactly the same `t`, one of them. Primitives with invalid boxes are never
    /// tested; an invalid ray (see [`Ray::is_valid`]) hits nothing. A hit must lie in its
    /// primitive's box (the walk never enters a box the ray misses), so make the boxes
    /// cover what your test can hit, rounding included. No allocation.
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, Bvh, Ray, Vec3};
    /// // Spheres of radius 0.25 along the x axis.
    /// let centres: Vec<Vec3> = (0..100).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
    /// let r = 0.25;
    /// let boxes: Vec<Aabb3> = centres.iter().map(|&c| Aabb3::new(c - r, c + r)).collect();
    /// let bvh = Bvh::build(&boxes, &BuildParams::sah())?;
    /// let sphere = |id: u32, ray: &Ray| {
    ///     // |o + t·d − c|² = r², d of unit length: the nearer root.
    ///     let oc = ray.origin - centres[id as usize];
    ///     let b = oc.dot(ray.direction());
    ///     let disc = b * b - (oc.length_squared() - r * r);
    ///     (disc >= 0.0).then(|| -b - disc.sqrt()).filter(|&t| t >= ray.t_min)
    /// };
    /// let ray = Ray::new(Vec3::new(-10.0, 0.0, 0.0), Vec3::X);
    /// let hit = bvh.closest_hit(&ray, |id, ray| sphere(id, ray).map(|t| (t, ()))).unwrap();
    /// assert_eq!(hit.id, 0);
    /// assert!((hit.t - 9.75).abs() < 1e-5);
    /// // From the other side, the last sphere is the first met.
    /// let back = Ray::new(Vec3::new(200.0, 0.0, 0.0), -Vec3::X);
    /// assert_eq!(bvh.closest_hit(&back, |id, ray| sphere(id, ray).map(|t| (t, ()))).unwrap().id, 99);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn closest_hit<H>(
        &self,
        ray: &Ray,
        test: impl FnMut(u32, &Ray) -> Option<(f32, H)>,
    ) -> Option<PrimitiveHit<H>> {
        self.closest_hit_with_stats(ray, test, &mut NoStats)
    }

    /// [`Self::closest_hit`], counting the walk into `stats` (one node per box tested, one
    /// primitive test per call of `test`, one candidate per hit kept).
    #[inline]
    pub fn closest_hit_with_stats<H, S: TraversalStats>(
        &self,
        ray: &Ray,
        test: impl FnMut(u32, &Ray) -> Option<(f32, H)>,
        stats: &mut S,
    ) -> Option<PrimitiveHit<H>> {
        self.cast::<false, H, S>(ray, test, stats)
    }

    /// Some hit of `ray` within its range — the first the walk finds, nearer boxes first,
    /// not necessarily the closest — or `None`: the occlusion query on primitives of your
    /// own, which stops at the first hit. `test` is as for [`Self::closest_hit`].
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, Bvh, Ray, Vec3};
    /// let boxes = [Aabb3::new(Vec3::splat(-1.0), Vec3::splat(1.0))];
    /// let bvh = Bvh::build(&boxes, &BuildParams::median())?;
    /// // The primitive is its box: the entry distance is the hit.
    /// let as_box = |id: u32, ray: &Ray| ray.intersect_aabb(&boxes[id as usize], ray.t_max).map(|t| (t, ()));
    /// let shadow = Ray::with_range(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z, 0.0, 3.0);
    /// assert!(bvh.any_hit(&shadow, as_box).is_none()); // the box starts at t = 4
    /// let longer = Ray::new(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z);
    /// assert_eq!(bvh.any_hit(&longer, as_box).map(|h| h.t), Some(4.0));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn any_hit<H>(
        &self,
        ray: &Ray,
        test: impl FnMut(u32, &Ray) -> Option<(f32, H)>,
    ) -> Option<PrimitiveHit<H>> {
        self.any_hit_with_stats(ray, test, &mut NoStats)
    }

    /// [`Self::any_hit`], counting the walk into `stats`.
    #[inline]
    pub fn any_hit_with_stats<H, S: TraversalStats>(
        &self,
        ray: &Ray,
        test: impl FnMut(u32, &Ray) -> Option<(f32, H)>,
        stats: &mut S,
    ) -> Option<PrimitiveHit<H>> {
        self.cast::<true, H, S>(ray, test, stats)
    }

    /// The walk behind both: with `ANY`, it returns at the first hit.
    #[inline(always)]
    fn cast<const ANY: bool, H, S: TraversalStats>(
        &self,
        ray: &Ray,
        mut test: impl FnMut(u32, &Ray) -> Option<(f32, H)>,
        stats: &mut S,
    ) -> Option<PrimitiveHit<H>> {
        if !ray.is_valid() {
            return None;
        }
        // The caller's view of the ray: `t_max` follows the closest hit.
        let mut reach = *ray;
        let mut found: Option<PrimitiveHit<H>> = None;
        stats.node();
        ray.intersect_aabb(&self.root().bounds(), ray.t_max)?;
        // (node, entry distance); the root was entered at once.
        let mut stack: FixedStack<(u32, f32), STACK_SIZE> = FixedStack::new();
        let mut current = 0u32;
        loop {
            let node = &self.nodes[current as usize];
            if S::RECORDS_NODES {
                stats.entered(current);
            }
            if node.is_leaf() {
                stats.leaf();
                for slot in node.leaf_range() {
                    stats.primitive_test();
                    let id = self.indices[slot];
                    let Some((t, data)) = test(id, &reach) else { continue };
                    if !(t >= reach.t_min && t < reach.t_max) {
                        continue;
                    }
                    stats.candidate();
                    reach.t_max = t;
                    found = Some(PrimitiveHit { id, t, data });
                    if ANY {
                        return found;
                    }
                }
            } else {
                let (l, r) = (node.left as u32, node.right as u32);
                stats.node();
                stats.node();
                let tl = ray.intersect_aabb(&self.nodes[l as usize].bounds(), reach.t_max);
                let tr = ray.intersect_aabb(&self.nodes[r as usize].bounds(), reach.t_max);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let ((near, _), far) = if b < a { ((r, b), (l, a)) } else { ((l, a), (r, b)) };
                        // The depth bound keeps the stack within its size.
                        stack.push(far);
                        current = near;
                        continue;
                    }
                    (Some(_), None) => {
                        current = l;
                        continue;
                    }
                    (None, Some(_)) => {
                        current = r;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the next node still within reach.
            loop {
                let Some((next, t_entry)) = stack.pop() else { return found };
                if t_entry <= reach.t_max {
                    current = next;
                    break;
                }
            }
        }
    }
}
