//! The point of a scene's world nearest to a query point, exact under any affine
//! placement.

use super::{InstanceId, Scene, SceneTraversalStats};
use crate::query::{box_distance_squared, nearest_walk, search_radius_squared};
use crate::{ClosestPoint, TraversalStats, TrianglePoint};
use glam::Vec3;

/// The point of a scene's world nearest to a query point: the instance, and the
/// [`ClosestPoint`] on its mesh (in world space: point and distance are the world's,
/// `triangle` and the barycentrics name where on the mesh it lies).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneClosestPoint {
    /// The instance the point lies on.
    pub instance: InstanceId,
    /// The point, its distance, its triangle and barycentrics.
    pub closest: ClosestPoint,
}

impl Scene {
    /// The point of the world nearest to `p` within `max_distance` (inclusive; pass
    /// `f32::INFINITY` for no limit), or `None`. Distances are measured in world space,
    /// exactly (in f64) whatever the placements — rotated, mirrored or scaled unevenly,
    /// where object-space distances would not be the world's: each instance's BLAS is
    /// walked with its node boxes carried into the world for the prune, and each triangle
    /// is carried into the world before its distance is taken. Allocates nothing.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, InstanceId, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let quad = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y], &[[0, 1, 2], [0, 2, 3]])?;
    /// // Stretched ten times along x, then moved up: object-space distances are not the world's.
    /// builder.add_instance(quad, Affine3A::from_translation(Vec3::Z) * Affine3A::from_scale(Vec3::new(10.0, 1.0, 1.0)))?;
    /// let scene = builder.build()?;
    /// let near = scene.closest_point(Vec3::new(12.0, 0.5, 1.0), f32::INFINITY).unwrap();
    /// assert_eq!((near.instance, near.closest.point, near.closest.distance), (InstanceId(0), Vec3::new(10.0, 0.5, 1.0), 2.0));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn closest_point(&self, p: Vec3, max_distance: f32) -> Option<SceneClosestPoint> {
        self.closest_point_with_stats(p, max_distance, &mut super::NoSceneStats::default())
    }

    /// [`Self::closest_point`], counting both levels' walks into `stats`.
    pub fn closest_point_with_stats<S: SceneTraversalStats>(
        &self,
        p: Vec3,
        max_distance: f32,
        stats: &mut S,
    ) -> Option<SceneClosestPoint> {
        let mut best = search_radius_squared(p, max_distance)?;
        let (tlas_stats, blas_stats) = stats.levels();
        let ids = self.tlas.bvh().indices();
        let mut found: Option<(InstanceId, u32, TrianglePoint)> = None;
        nearest_walk(
            self.tlas.bvh(),
            |b| box_distance_squared(b, p),
            &mut best,
            tlas_stats,
            |slot, best, tlas_stats| {
                let id = InstanceId(ids[slot]);
                let instance = &self.instances[id.index()];
                if box_distance_squared(&instance.world_bounds, p) > *best {
                    return;
                }
                tlas_stats.candidate();
                let m = &instance.world_from_object;
                let mesh = &self.meshes[instance.mesh.index()];
                blas_stats.instance(id);
                mesh.nearest_in_packets(p, Some(m), best, blas_stats, |tri_slot, near, best, blas_stats| {
                    let nearer = found.is_none_or(|(_, _, f)| near.distance_squared < f.distance_squared);
                    if near.distance_squared <= *best && nearer {
                        blas_stats.candidate();
                        *best = near.distance_squared;
                        found = Some((id, mesh.bvh().indices()[tri_slot], near));
                    }
                });
            },
        );
        found.map(|(instance, triangle, near)| SceneClosestPoint {
            instance,
            closest: ClosestPoint {
                point: near.point,
                distance: near.distance_squared.sqrt() as f32,
                triangle,
                u: near.u,
                v: near.v,
            },
        })
    }
}
