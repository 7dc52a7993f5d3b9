//! Scenes: triangle meshes (one BLAS each, built once) placed by instances, with a TLAS
//! over the instances' world bounds, answering world-space ray queries.

use crate::blas::Hit;
use crate::blas::segment_ray;
#[cfg(target_arch = "x86_64")]
use crate::bvh::{Avx, AvxRayTest};
use crate::bvh::{
    BuildError, BuildParams, Bvh, LaneTest, NoStats, OverlapWalker, QueryStats, TraversalStats, WideBvh,
    WideRayTest,
};
use crate::triangle::{Intersector, Triangle};
use crate::update::{UpdateAction, UpdatePolicy, UpdateReport};
use crate::{Aabb3, Capsule, EntityTlas, Ray, TriangleBlas};
use glam::{Affine3A, Vec3};
use std::sync::Arc;

/// Index of a mesh in a [`Scene`], in the order meshes were added.
pub type MeshId = u32;
/// Index of an instance in a [`Scene`], in the order instances were added.
pub type InstanceId = u32;

/// One placement of a mesh in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// The mesh it places.
    pub mesh: MeshId,
    /// Object space to world space.
    pub world_from_object: Affine3A,
    /// World space to object space: the cached inverse of `world_from_object`.
    pub object_from_world: Affine3A,
    /// The mesh's bounds carried into world space (the box around its eight transformed
    /// corners); empty when the transform is not finite or not invertible, so that such
    /// an instance is left out of the TLAS and never hit.
    pub world_bounds: Aabb3,
}

impl Instance {
    /// The world ray `ray` in this instance's object space. The direction is transformed
    /// but not renormalised, so `t` means the same point in both spaces and hits of
    /// different instances compare directly.
    #[inline]
    pub fn object_ray(&self, ray: &Ray) -> Ray {
        Ray::with_range(
            self.object_from_world.transform_point3(ray.origin),
            self.object_from_world.transform_vector3(ray.direction),
            ray.t_min,
            ray.t_max,
        )
    }
}

/// The closest hit of a world ray in a scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneHit {
    /// Ray parameter (world and object space agree, see [`Instance::object_ray`]).
    pub t: f32,
    /// Barycentric weight of the triangle's `v1`.
    pub u: f32,
    /// Barycentric weight of the triangle's `v2`.
    pub v: f32,
    /// The instance hit.
    pub instance: InstanceId,
    /// The triangle hit, by its index in its mesh.
    pub triangle: u32,
}

/// The first hit along a polyline path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathHit {
    /// Index of the segment hit (segment `i` runs from point `i` to point `i + 1`).
    pub segment: u32,
    /// Distance from the start of that segment.
    pub t: f32,
    /// Distance along the whole path: the earlier segments' lengths plus `t`.
    pub distance: f32,
    /// The instance hit.
    pub instance: InstanceId,
    /// The triangle hit, by its index in its mesh.
    pub triangle: u32,
    /// Barycentric weight of the triangle's `v1`.
    pub u: f32,
    /// Barycentric weight of the triangle's `v2`.
    pub v: f32,
}

/// Counters of path queries, with the prune audit: how many instances each stage kept.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PathStats {
    /// Segments examined (up to and including the one hit).
    pub segments: u64,
    /// Instances whose world box overlapped a segment's envelope.
    pub envelope_candidates: u64,
    /// Of those, instances whose box lies within the radius of the segment (capsule).
    pub capsule_candidates: u64,
    /// Of those, instances whose triangles the segment really hit.
    pub exact_hits: u64,
    /// TLAS traversal work.
    pub tlas: QueryStats,
    /// BLAS traversal work (`primitive_tests` are triangle tests).
    pub blas: QueryStats,
}

impl PathStats {
    /// Adds another query's counts to these.
    pub fn accumulate(&mut self, o: &PathStats) {
        self.segments += o.segments;
        self.envelope_candidates += o.envelope_candidates;
        self.capsule_candidates += o.capsule_candidates;
        self.exact_hits += o.exact_hits;
        self.tlas.accumulate(&o.tlas);
        self.blas.accumulate(&o.blas);
    }
}

/// Counters of a scene query, the two levels apart.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneStats {
    /// TLAS traversal: nodes visited, leaves, instance tests (`primitive_tests`) and
    /// instances whose BLAS was entered (`candidates`).
    pub tlas: QueryStats,
    /// BLAS traversals summed over the instances entered; `primitive_tests` are triangle
    /// tests.
    pub blas: QueryStats,
}

impl SceneStats {
    /// Adds another query's counts to these.
    pub fn accumulate(&mut self, other: &SceneStats) {
        self.tlas.accumulate(&other.tlas);
        self.blas.accumulate(&other.blas);
    }

    /// Nodes visited at both levels.
    pub fn nodes_visited(&self) -> u64 {
        self.tlas.nodes_visited + self.blas.nodes_visited
    }

    /// Leaves visited at both levels.
    pub fn leaves_visited(&self) -> u64 {
        self.tlas.leaves_visited + self.blas.leaves_visited
    }
}

/// Collects meshes and instances, then builds a [`Scene`].
///
/// Each mesh's BLAS is built exactly once, when the mesh is added, however many instances
/// use it; [`Scene::blas_builds`] reports the count.
///
/// ```
/// use accel_core::{BuildParams, Ray, SceneBuilder, Vec3};
/// use glam::Affine3A;
/// let mut builder = SceneBuilder::new(BuildParams::sah());
/// let quad = builder.add_mesh(
///     &[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
///     &[[0, 1, 2], [0, 2, 3]],
/// )?;
/// for i in 0..10 {
///     builder.add_instance(quad, Affine3A::from_translation(Vec3::new(2.0 * i as f32, 0.0, 0.0)))?;
/// }
/// let scene = builder.build()?;
/// assert_eq!(scene.blas_builds(), 1);
/// let hit = scene.intersect(&Ray::new(Vec3::new(6.5, 0.5, 3.0), -Vec3::Z)).unwrap();
/// assert_eq!((hit.instance, hit.t), (3, 3.0));
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Debug)]
pub struct SceneBuilder {
    params: BuildParams,
    tlas_params: BuildParams,
    intersector: Intersector,
    meshes: Vec<Arc<TriangleBlas>>,
    instances: Vec<Instance>,
}

impl SceneBuilder {
    /// A builder whose BLASes and TLAS use `params`.
    pub fn new(params: BuildParams) -> Self {
        Self {
            params,
            tlas_params: params,
            intersector: Intersector::default(),
            meshes: Vec::new(),
            instances: Vec::new(),
        }
    }

    /// Uses other parameters for the TLAS than for the BLASes.
    pub fn with_tlas_params(mut self, params: BuildParams) -> Self {
        self.tlas_params = params;
        self
    }

    /// The ray–triangle test of meshes added from now on.
    pub fn with_intersector(mut self, intersector: Intersector) -> Self {
        self.intersector = intersector;
        self
    }

    /// Adds an indexed mesh and builds its BLAS (once); returns its id.
    pub fn add_mesh(&mut self, vertices: &[Vec3], indices: &[[u32; 3]]) -> Result<MeshId, BuildError> {
        let blas =
            TriangleBlas::from_indexed(vertices, indices, &self.params)?.with_intersector(self.intersector);
        Ok(self.add_blas(Arc::new(blas)))
    }

    /// Adds a triangle soup and builds its BLAS (once); returns its id.
    pub fn add_triangles(&mut self, triangles: &[Triangle]) -> Result<MeshId, BuildError> {
        let blas = TriangleBlas::from_triangles(triangles, &self.params)?.with_intersector(self.intersector);
        Ok(self.add_blas(Arc::new(blas)))
    }

    /// Adds an already built BLAS (shared, not copied); returns its id.
    pub fn add_blas(&mut self, blas: Arc<TriangleBlas>) -> MeshId {
        self.meshes.push(blas);
        (self.meshes.len() - 1) as MeshId
    }

    /// Places mesh `mesh` with `world_from_object`; returns the instance id.
    pub fn add_instance(
        &mut self,
        mesh: MeshId,
        world_from_object: Affine3A,
    ) -> Result<InstanceId, BuildError> {
        let blas = self.meshes.get(mesh as usize).ok_or(BuildError::UnknownMesh(mesh))?;
        self.instances.push(make_instance(mesh, world_from_object, blas.bounds()));
        Ok((self.instances.len() - 1) as InstanceId)
    }

    /// Builds the TLAS over the instances.
    pub fn build(self) -> Result<Scene, BuildError> {
        let bounds: Vec<Aabb3> = self.instances.iter().map(|i| i.world_bounds).collect();
        let tlas = EntityTlas::build(&bounds, &self.tlas_params)?;
        let tlas_wide = WideBvh::from_bvh(tlas.bvh());
        Ok(Scene {
            blas_builds: self.meshes.len(),
            meshes: self.meshes,
            instances: self.instances,
            tlas,
            tlas_wide,
            bounds,
        })
    }
}

fn make_instance(mesh: MeshId, world_from_object: Affine3A, object_bounds: Aabb3) -> Instance {
    let invertible = world_from_object.is_finite() && world_from_object.matrix3.determinant() != 0.0;
    let object_from_world = if invertible { world_from_object.inverse() } else { Affine3A::ZERO };
    let world_bounds = if invertible && object_from_world.is_finite() && !object_bounds.is_empty() {
        transform_bounds(&world_from_object, &object_bounds)
    } else {
        Aabb3::EMPTY
    };
    Instance { mesh, world_from_object, object_from_world, world_bounds }
}

/// The box around the eight transformed corners of `b`.
pub fn transform_bounds(m: &Affine3A, b: &Aabb3) -> Aabb3 {
    (0..8).fold(Aabb3::EMPTY, |acc, k| {
        let corner = Vec3::new(
            if k & 1 == 0 { b.min.x } else { b.max.x },
            if k & 2 == 0 { b.min.y } else { b.max.y },
            if k & 4 == 0 { b.min.z } else { b.max.z },
        );
        acc.grow(m.transform_point3(corner))
    })
}

/// Meshes (BLASes) placed by instances under a TLAS.
#[derive(Clone, Debug)]
pub struct Scene {
    meshes: Vec<Arc<TriangleBlas>>,
    instances: Vec<Instance>,
    tlas: EntityTlas,
    /// The 8-wide view of the TLAS that scene rays walk (derived from `tlas`, kept in step
    /// by every update: refitted with a refit, collapsed again after a rebuild).
    tlas_wide: WideBvh,
    blas_builds: usize,
    /// The instances' world bounds, by instance id: what the TLAS is refitted to.
    bounds: Vec<Aabb3>,
}

impl Scene {
    /// Moves the instances (instance `i` now has `world_from_object[i]`) and updates the
    /// TLAS as `policy` says; the BLASes are untouched. Allocates only when it rebuilds.
    pub fn update_instances(
        &mut self,
        world_from_object: &[Affine3A],
        policy: UpdatePolicy,
    ) -> Result<UpdateReport, BuildError> {
        policy.check()?;
        if world_from_object.len() != self.instances.len() {
            return Err(BuildError::CountMismatch {
                given: world_from_object.len(),
                built: self.instances.len(),
            });
        }
        for (instance, &m) in self.instances.iter_mut().zip(world_from_object) {
            *instance = make_instance(instance.mesh, m, self.meshes[instance.mesh as usize].bounds());
        }
        self.update_tlas(policy)
    }

    /// Refits mesh `mesh` to moved triangles (see [`TriangleBlas::refit`]), then updates
    /// the world bounds of the instances that use it and the TLAS as `policy` says. A BLAS
    /// still shared with another scene is copied first (copy on write).
    pub fn refit_mesh(
        &mut self,
        mesh: MeshId,
        triangles: &[Triangle],
        policy: UpdatePolicy,
    ) -> Result<UpdateReport, BuildError> {
        policy.check()?;
        let blas = self.meshes.get_mut(mesh as usize).ok_or(BuildError::UnknownMesh(mesh))?;
        Arc::make_mut(blas).refit(triangles)?;
        let object_bounds = blas.bounds();
        for instance in self.instances.iter_mut().filter(|i| i.mesh == mesh) {
            *instance = make_instance(mesh, instance.world_from_object, object_bounds);
        }
        self.update_tlas(policy)
    }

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
            if let Some(ray) = segment_ray(a, b) {
                if let Some(hit) = self.segment_hit(&capsule, &ray, stats) {
                    return Some(PathHit {
                        segment: i as u32,
                        t: hit.t,
                        distance: travelled + hit.t,
                        instance: hit.instance,
                        triangle: hit.triangle,
                        u: hit.u,
                        v: hit.v,
                    });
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
        let ids = self.tlas_bvh().indices();
        let PathStats { envelope_candidates, capsule_candidates, exact_hits, tlas, blas, .. } = stats;
        while let Some(slot) = walker.next_slot(
            self.tlas_bvh(),
            &mut |b: &Aabb3| b.overlaps(&envelope),
            &mut |slot| self.instances[ids[slot] as usize].world_bounds.overlaps(&envelope),
            tlas,
        ) {
            *envelope_candidates += 1;
            let id = ids[slot];
            let instance = &self.instances[id as usize];
            if !capsule.overlaps_aabb(&instance.world_bounds) {
                continue;
            }
            *capsule_candidates += 1;
            let mut local = instance.object_ray(ray);
            local.t_max = best.map_or(ray.t_max, |h| h.t);
            if let Some(h) = self.meshes[instance.mesh as usize].intersect_with_stats(&local, blas) {
                *exact_hits += 1;
                best = Some(SceneHit { t: h.t, u: h.u, v: h.v, instance: id, triangle: h.triangle });
            }
        }
        best
    }

    fn update_tlas(&mut self, policy: UpdatePolicy) -> Result<UpdateReport, BuildError> {
        for (b, instance) in self.bounds.iter_mut().zip(&self.instances) {
            *b = instance.world_bounds;
        }
        let report = self.tlas.update(&self.bounds, policy)?;
        match report.action {
            UpdateAction::Refitted => self.tlas_wide.refit_from(self.tlas.bvh()),
            UpdateAction::Rebuilt => self.tlas_wide = WideBvh::from_bvh(self.tlas.bvh()),
        }
        Ok(report)
    }

    /// The meshes' BLASes, by [`MeshId`].
    pub fn meshes(&self) -> &[Arc<TriangleBlas>] {
        &self.meshes
    }

    /// The instances, by [`InstanceId`].
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// The TLAS over the instances' world bounds (entity ids are instance ids).
    pub fn tlas(&self) -> &EntityTlas {
        &self.tlas
    }

    /// BLAS builds it took to make this scene: one per mesh, never one per instance.
    pub fn blas_builds(&self) -> usize {
        self.blas_builds
    }

    /// World bounds of all instances.
    pub fn bounds(&self) -> Aabb3 {
        self.tlas.bvh().bounds()
    }

    /// Triangles in the world: each instance counts its mesh's triangles.
    pub fn instanced_triangle_count(&self) -> usize {
        self.instances.iter().map(|i| self.meshes[i.mesh as usize].triangle_count()).sum()
    }

    /// The closest hit of a world ray with `ray.t_min <= t < ray.t_max`.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<SceneHit> {
        self.closest(ray, &mut NoStats, &mut NoStats)
    }

    /// [`Self::intersect`], counting both levels' traversal into `stats`.
    #[inline]
    pub fn intersect_with_stats(&self, ray: &Ray, stats: &mut SceneStats) -> Option<SceneHit> {
        let SceneStats { tlas, blas } = stats;
        self.closest(ray, tlas, blas)
    }

    /// [`Self::intersect`] with any statistics sinks for the two levels — a
    /// [`crate::NodeRecorder`] for the BLAS level records which nodes of which instance the
    /// ray entered (the sink hears [`TraversalStats::instance`] before each BLAS walk).
    ///
    /// ```
    /// use accel_core::{BuildParams, NodeRecorder, Ray, SceneBuilder, Vec3};
    /// use glam::Affine3A;
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let quad = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)], &[[0, 1, 2]])?;
    /// builder.add_instance(quad, Affine3A::from_translation(Vec3::new(5.0, 0.0, 0.0)))?;
    /// let scene = builder.build()?;
    /// let (mut tlas, mut blas) = (NodeRecorder::default(), NodeRecorder::default());
    /// let ray = Ray::new(Vec3::new(5.6, 0.2, 1.0), -Vec3::Z);
    /// assert!(scene.intersect_observed(&ray, &mut tlas, &mut blas).is_some());
    /// assert_eq!(blas.visits.first().and_then(|v| v.instance), Some(0));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    #[inline]
    pub fn intersect_observed<T: TraversalStats, B: TraversalStats>(
        &self,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        self.closest(ray, tlas_stats, blas_stats)
    }

    /// True when anything is hit with `ray.t_min <= t < ray.t_max`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.any(ray, &mut NoStats, &mut NoStats).is_some()
    }

    /// [`Self::occluded`], counting both levels' traversal into `stats`.
    #[inline]
    pub fn occluded_with_stats(&self, ray: &Ray, stats: &mut SceneStats) -> bool {
        self.first_hit_with_stats(ray, stats).is_some()
    }

    /// The first hit found — any hit, not the closest — at the cost of [`Self::occluded`].
    #[inline]
    pub fn first_hit(&self, ray: &Ray) -> Option<SceneHit> {
        self.any(ray, &mut NoStats, &mut NoStats)
    }

    /// [`Self::first_hit`], counting both levels' traversal into `stats`.
    #[inline]
    pub fn first_hit_with_stats(&self, ray: &Ray, stats: &mut SceneStats) -> Option<SceneHit> {
        let SceneStats { tlas, blas } = stats;
        self.any(ray, tlas, blas)
    }

    #[inline]
    fn tlas_bvh(&self) -> &Bvh {
        self.tlas.bvh()
    }

    fn closest<T: TraversalStats, B: TraversalStats>(
        &self,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        self.walk_instances::<false, T, B>(ray, tlas_stats, blas_stats)
    }

    fn any<T: TraversalStats, B: TraversalStats>(
        &self,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        self.walk_instances::<true, T, B>(ray, tlas_stats, blas_stats)
    }

    /// The two-level ray walk: TLAS front to back, each instance's box tested exactly, the
    /// ray carried into the instances it reaches. `ANY` stops at the first hit; otherwise
    /// every hit shrinks `t_max` and the closest is kept. With AVX (x86-64, detected at run
    /// time) the TLAS's nodes are tested eight lanes at a time, as the BLAS walks are.
    #[allow(unsafe_code)]
    fn walk_instances<const ANY: bool, T: TraversalStats, B: TraversalStats>(
        &self,
        ray: &Ray,
        tlas_stats: &mut T,
        blas_stats: &mut B,
    ) -> Option<SceneHit> {
        if !ray.is_valid() {
            return None;
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(avx) = Avx::detect() {
            // SAFETY: `avx` proves that this CPU runs the AVX instructions the walk is
            // compiled with.
            return unsafe { self.walk_instances_avx::<ANY, T, B>(avx, ray, tlas_stats, blas_stats) };
        }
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
        let ids = self.tlas_bvh().indices();
        self.tlas_wide.traverse_ray::<ANY, T, L>(
            self.tlas_bvh(),
            ray,
            proof,
            |packets, _, t_max, tlas_stats| {
                for slot in self.tlas_wide.leaf_slots(packets) {
                    let id = ids[slot];
                    let instance = &self.instances[id as usize];
                    tlas_stats.primitive_test();
                    if ray.intersect_aabb(&instance.world_bounds, *t_max).is_none() {
                        continue;
                    }
                    tlas_stats.candidate();
                    let mut local = instance.object_ray(ray);
                    local.t_max = *t_max;
                    let mesh = &self.meshes[instance.mesh as usize];
                    blas_stats.instance(id);
                    let hit = if ANY {
                        mesh.first_hit_with_stats(&local, blas_stats)
                    } else {
                        mesh.intersect_with_stats(&local, blas_stats)
                    };
                    if let Some(h) = hit {
                        best = Some(SceneHit { t: h.t, u: h.u, v: h.v, instance: id, triangle: h.triangle });
                        if ANY {
                            return true;
                        }
                        *t_max = h.t;
                    }
                }
                false
            },
            tlas_stats,
        );
        best
    }
}

impl From<SceneHit> for Hit {
    fn from(h: SceneHit) -> Self {
        Hit { t: h.t, u: h.u, v: h.v, triangle: h.triangle }
    }
}
