//! The two-level ray walk: world rays through the TLAS into each reached instance's BLAS.

use super::{Scene, SceneHit, SceneTraversalStats};
use crate::Ray;
#[cfg(target_arch = "x86_64")]
use crate::bvh::{Avx, AvxRayTest};
use crate::bvh::{LaneTest, TraversalStats, WideRayTest};

impl Scene {
    /// The closest hit of a world ray with `ray.t_min <= t < ray.t_max`, or `None`. An
    /// invalid ray (see [`Ray::is_valid`]) hits nothing.
    #[inline]
    pub fn closest_hit(&self, ray: &Ray) -> Option<SceneHit> {
        self.closest_hit_with_stats(ray, &mut super::NoSceneStats::default())
    }

    /// [`Self::closest_hit`], counting both levels' walks into `stats` (see
    /// [`SceneStats`](crate::SceneStats)).
    #[inline]
    pub fn closest_hit_with_stats<S: SceneTraversalStats>(
        &self,
        ray: &Ray,
        stats: &mut S,
    ) -> Option<SceneHit> {
        let (tlas, blas) = stats.levels();
        self.walk_instances::<false, _, _>(ray, tlas, blas)
    }

    /// Some hit of a world ray with `ray.t_min <= t < ray.t_max` — the first the walk
    /// finds, not the closest — or `None`: the occlusion query, which stops at the first
    /// hit.
    #[inline]
    pub fn any_hit(&self, ray: &Ray) -> Option<SceneHit> {
        self.any_hit_with_stats(ray, &mut super::NoSceneStats::default())
    }

    /// [`Self::any_hit`], counting both levels' walks into `stats`.
    #[inline]
    pub fn any_hit_with_stats<S: SceneTraversalStats>(&self, ray: &Ray, stats: &mut S) -> Option<SceneHit> {
        let (tlas, blas) = stats.levels();
        self.walk_instances::<true, _, _>(ray, tlas, blas)
    }

    /// The two-level ray walk: TLAS front to back, each instance's box tested exactly, the
    /// ray carried into the instances it reaches. `ANY` stops at the first hit; otherwise
    /// every hit shrinks `t_max` and the closest is kept. With AVX (x86-64, detected at run
    /// time) the TLAS's nodes are tested eight lanes at a time, as the BLAS walks are.
    #[allow(unsafe_code)]
    #[inline]
    fn walk_instances<const ANY: bool, T: TraversalStats, B: TraversalStats>(
        &self,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        if !ray.is_valid() {
            return None;
        }
        // A plain query meeting one BLAS only walks it without the TLAS above; walks that
        // count or record walk the whole structure they describe.
        let lone = if T::COUNTS || B::COUNTS { None } else { self.lone_target(self.ray_view(false)) };
        if let Some(target) = lone {
            let blas = target.blas();
            let hit = match target.object_ray(ray) {
                // The world ray as it is: checked above.
                None => blas.hit_of_valid::<ANY, B>(ray, blas_stats),
                Some(local) if ANY => blas.any_hit_with_stats(&local, blas_stats),
                Some(local) => blas.closest_hit_with_stats(&local, blas_stats),
            };
            return hit.map(|hit| target.scene_hit(hit));
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(avx) = Avx::detect() {
            // SAFETY: `avx` proves that this CPU runs the AVX instructions the walk is
            // compiled with.
            return unsafe { self.walk_instances_avx::<ANY, T, B>(avx, ray, tlas_stats, blas_stats) };
        }
        self.walk_instances_portable::<ANY, T, B>(ray, tlas_stats, blas_stats)
    }

    /// [`Self::walk_instances_with`] on the portable lane test, in a function of its own:
    /// inlined, its frame (the walk's fixed stack) would be set up by every call of
    /// `walk_instances`, the one-BLAS shortcut's included.
    #[inline(never)]
    fn walk_instances_portable<const ANY: bool, T: TraversalStats, B: TraversalStats>(
        &self,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        self.walk_instances_with::<ANY, T, B, WideRayTest>((), ray, tlas_stats, blas_stats)
    }

    /// [`Self::walk_instances`] compiled with AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn walk_instances_avx<const ANY: bool, T: TraversalStats, B: TraversalStats>(
        &self,
        avx: Avx,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        self.walk_instances_with::<ANY, T, B, AvxRayTest>(avx, ray, tlas_stats, blas_stats)
    }

    /// The two-level walk with TLAS lane test `L`.
    #[inline(always)]
    fn walk_instances_with<const ANY: bool, T: TraversalStats, B: TraversalStats, L: LaneTest>(
        &self,
        proof: L::Proof,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        let mut best: Option<SceneHit> = None;
        let view = self.ray_view(T::RECORDS_NODES || B::RECORDS_NODES);
        let (tlas, tlas_wide) = self.ray_tlas(view);
        let ids = tlas.bvh().indices();
        tlas_wide.traverse_ray::<ANY, T, L>(
            tlas.bvh(),
            ray,
            proof,
            #[inline(always)]
            |packets, count, t_max, tlas_stats| {
                // A lane of one instance holds its box (a file's view is checked to): the
                // lane's test was the instance's, and the BLAS walk is exact whatever a
                // box test says. Lanes of several test each instance's box.
                let tested = count == 1;
                for slot in tlas_wide.leaf_slots(packets.start, count as usize) {
                    let target = self.ray_target(view, ids[slot]);
                    tlas_stats.primitive_test();
                    if !tested && ray.intersect_aabb(target.world_bounds(), *t_max).is_none() {
                        continue;
                    }
                    tlas_stats.candidate();
                    let mut local = target.local_ray(ray);
                    local.t_max = *t_max;
                    if let Some(id) = target.instance() {
                        blas_stats.instance(id);
                    }
                    let hit = if ANY {
                        target.blas().any_hit_with_stats(&local, blas_stats)
                    } else {
                        target.blas().closest_hit_with_stats(&local, blas_stats)
                    };
                    if let Some(hit) = hit {
                        best = Some(target.scene_hit(hit));
                        if ANY {
                            return true;
                        }
                        *t_max = hit.t;
                    }
                }
                false
            },
            tlas_stats,
        );
        best
    }
}
