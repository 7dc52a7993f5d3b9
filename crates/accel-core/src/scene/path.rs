//! Curved rays: the first hit along a polyline, each segment pruned by its capsule.

use super::{InstanceId, PathHit, PathStats, Scene, SceneHit};
use crate::bvh::OverlapWalker;
use crate::{Aabb3, Capsule, Ray};
use glam::Vec3;

impl Scene {
    /// The first hit along the polyline `points[0] → points[1] → …` (a curved ray
    /// approximated by segments), where `radius` bounds how far the true path strays from
    /// the polyline. Each segment is pruned by the TLAS — its envelope, then the capsule
    /// test on each instance box — before exact BLAS tests along the segment itself; the
    /// first segment with a hit gives its closest hit. Fewer than two points, or an
    /// invalid radius, hit nothing. Allocates nothing.
    pub fn trace_path(&self, points: &[Vec3], radius: f32) -> Option<PathHit> {
        self.trace_path_with_stats(points, radius, &mut PathStats::default())
    }

    /// [`Self::trace_path`], counting the work and the prune audit into `stats`.
    pub fn trace_path_with_stats(
        &self,
        points: &[Vec3],
        radius: f32,
        stats: &mut PathStats,
    ) -> Option<PathHit> {
        let mut travelled = 0.0f32;
        for (i, pair) in points.windows(2).enumerate() {
            let (a, b) = (pair[0], pair[1]);
            let capsule = Capsule::new(a, b, radius);
            if !capsule.is_valid() {
                return None;
            }
            stats.segments += 1;
            if let Some(ray) = Ray::from_segment(a, b) {
                if let Some(hit) = self.segment_hit(&capsule, &ray, stats) {
                    return Some(PathHit { segment: i as u32, distance: travelled + hit.hit.t, hit });
                }
                travelled += (b - a).length();
            }
        }
        None
    }

    /// The closest hit of one segment's `ray` among the instances its capsule keeps.
    fn segment_hit(&self, capsule: &Capsule, ray: &Ray, stats: &mut PathStats) -> Option<SceneHit> {
        let envelope = capsule.envelope();
        let mut walker = OverlapWalker::new();
        let mut best: Option<SceneHit> = None;
        let ids = self.tlas.bvh().indices();
        let PathStats { envelope_candidates, capsule_candidates, exact_hits, tlas, blas, .. } = stats;
        while let Some(slot) = walker.next_slot(
            self.tlas.bvh(),
            &mut |b: &Aabb3| b.overlaps(&envelope),
            &mut |slot| self.instances[ids[slot] as usize].world_bounds.overlaps(&envelope),
            tlas,
        ) {
            *envelope_candidates += 1;
            let id = InstanceId(ids[slot]);
            let instance = &self.instances[id.index()];
            if !capsule.overlaps_aabb(&instance.world_bounds) {
                continue;
            }
            *capsule_candidates += 1;
            let mut local = instance.object_ray(ray);
            local.t_max = best.map_or(ray.t_max, |h| h.hit.t);
            if let Some(hit) = self.meshes[instance.mesh.index()].closest_hit_with_stats(&local, blas) {
                *exact_hits += 1;
                best = Some(SceneHit { instance: id, mesh: instance.mesh, hit });
            }
        }
        best
    }
}
