//! Scenes: triangle meshes (one BLAS each, built once) placed by instances, with a TLAS
//! over the instances' world bounds, answering world-space queries.

mod baked;
mod builder;
mod hit;
mod ids;
mod nearest;
mod packet;
mod pairs;
mod path;
mod ray;
mod shape;
mod stats;
mod stored;

pub use builder::SceneBuilder;
pub use hit::{PathHit, SceneHit, SceneTriangle};
pub use ids::{Instance, InstanceId, MeshId};
pub use nearest::SceneClosestPoint;
pub use shape::SceneQueryIter;
pub(crate) use stats::NoSceneStats;
pub use stats::{PathStats, SceneStats, SceneTraversalStats};

use crate::bvh::{BuildParams, WideBvh};
use crate::query::shape_queries;
use crate::triangle::Triangle;
use crate::update::{UpdateAction, UpdateError, UpdatePolicy, UpdateReport};
use crate::{Aabb3, EntityTlas, TriangleBlas};
use baked::{BakeScratch, Placements, RayView};
use glam::Affine3A;
use std::sync::Arc;

/// Meshes (BLASes) placed by instances under a TLAS: the world a renderer or a physics
/// step asks about.
///
/// Rays: [`Self::closest_hit`] and [`Self::any_hit`] (world rays, carried into each
/// instance's object space; the meshes placed once, and cheap copies of those placed
/// several times, are merged into one BLAS in world space, see [`Self::baked_instances`]), their batches, and [`Self::trace_path`] for
/// curved rays. Shapes: every
/// [`Shape`](crate::Shape) in the three forms ([`Self::query`], [`Self::for_each`],
/// [`Self::iter`]), answered with the world's triangles as [`SceneTriangle`]s — exact
/// tests on each triangle carried into world space. Each has a `_with_stats` twin that
/// takes a [`SceneTraversalStats`] (the two levels counted apart).
///
/// ```
/// use accel_core::{Aabb3, Affine3A, BuildParams, InstanceId, SceneBuilder, SceneTriangle, Vec3};
/// let mut builder = SceneBuilder::new(BuildParams::sah());
/// let quad = builder.add_mesh(
///     &[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
///     &[[0, 1, 2], [0, 2, 3]],
/// )?;
/// for i in 0..4 {
///     builder.add_instance(quad, Affine3A::from_translation(Vec3::new(2.0 * i as f32, 0.0, 0.0)))?;
/// }
/// let scene = builder.build()?;
/// // Which triangles of the world does this box touch? Instance 2's lower-right one.
/// let probe = Aabb3::new(Vec3::new(4.9, 0.0, -0.1), Vec3::new(5.0, 0.05, 0.1));
/// let found: Vec<SceneTriangle> = scene.iter(probe).collect();
/// assert_eq!(found, [SceneTriangle { instance: InstanceId(2), triangle: 0 }]);
/// # Ok::<(), accel_core::BuildError>(())
/// ```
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
    /// What the ray walks read when meshes are baked (see [`Self::baked_instances`]);
    /// `None`: they walk `tlas` over the instances.
    rays: Option<RayView>,
    /// Whether the scene bakes (the builder's [`SceneBuilder::with_baking`]).
    bake: bool,
    /// By instance: moved by an update since placed, and so never baked again (see
    /// [`Self::update_instances`]).
    moved: Vec<bool>,
    /// What a merged BLAS is built with.
    blas_params: BuildParams,
    /// The bake decision's working arrays, kept for the next update.
    bake_scratch: BakeScratch,
}

impl Scene {
    shape_queries! {
        id: SceneTriangle,
        stats: SceneTraversalStats,
        no_stats: NoSceneStats::default(),
        iter: SceneQueryIter<'_, Q>,
        iter_with_stats: SceneQueryIter<'_, Q, S>,
        what: "triangles of the world",
    }

    /// Moves the instances (instance `i` now has `world_from_object[i]`) and updates the
    /// TLAS as `policy` says; the BLASes are untouched. Allocates only when it rebuilds.
    ///
    /// The count must stay the same ([`UpdateError::CountMismatch`] otherwise): a
    /// transform alone cannot say which mesh a new instance places. Instances that come
    /// and go: [`Self::set_instances`].
    ///
    /// An instance whose transform changes leaves the merged BLAS of
    /// [`Self::baked_instances`] for good: the first update that moves baked instances
    /// builds that BLAS once more without them, later ones only follow the TLAS.
    pub fn update_instances(
        &mut self,
        world_from_object: &[Affine3A],
        policy: UpdatePolicy,
    ) -> Result<UpdateReport, UpdateError> {
        policy.check()?;
        if world_from_object.len() != self.instances.len() {
            return Err(UpdateError::CountMismatch {
                given: world_from_object.len(),
                built: self.instances.len(),
            });
        }
        for ((instance, &m), moved) in self.instances.iter_mut().zip(world_from_object).zip(&mut self.moved) {
            *moved |= instance.world_from_object.to_cols_array() != m.to_cols_array();
            *instance = Instance::new(instance.mesh, m, self.meshes[instance.mesh.index()].bounds());
        }
        self.update_tlas_and_rays(policy, false)
    }

    /// Replaces the instances with `placements` (instance `i` places mesh
    /// `placements[i].0` with `placements[i].1`), as many as they are: instances that come
    /// and go, or change mesh. The TLAS follows as `policy` says when the count is the
    /// same, and is built again when it changes (the report says
    /// [`UpdateAction::Resized`]); the BLASes are untouched and shared. Refused, changing
    /// nothing, when a placement names a mesh the scene does not have.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, Ray, SceneBuilder, UpdateAction, UpdatePolicy, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// let quad = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y], &[[0, 1, 2], [0, 2, 3]])?;
    /// builder.add_instance(quad, Affine3A::IDENTITY)?;
    /// let mut scene = builder.build()?;
    /// // A second quad appears two units along x.
    /// let placements = [(quad, Affine3A::IDENTITY), (quad, Affine3A::from_translation(Vec3::X * 2.0))];
    /// let report = scene.set_instances(&placements, UpdatePolicy::Refit)?;
    /// assert_eq!(report.action, UpdateAction::Resized);
    /// let hit = scene.closest_hit(&Ray::new(Vec3::new(2.5, 0.5, 1.0), -Vec3::Z)).unwrap();
    /// assert_eq!(hit.instance.index(), 1);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn set_instances(
        &mut self,
        placements: &[(MeshId, Affine3A)],
        policy: UpdatePolicy,
    ) -> Result<UpdateReport, UpdateError> {
        policy.check()?;
        if let Some(&(mesh, _)) = placements.iter().find(|(mesh, _)| mesh.index() >= self.meshes.len()) {
            return Err(UpdateError::UnknownMesh(mesh));
        }
        let placed = placements
            .iter()
            .map(|&(mesh, m)| Instance::new(mesh, m, self.meshes[mesh.index()].bounds()))
            .collect();
        let (instances, bounds) = (std::mem::replace(&mut self.instances, placed), self.bounds.clone());
        // New placements: none has moved yet.
        let moved = std::mem::replace(&mut self.moved, vec![false; self.instances.len()]);
        self.bounds.resize(self.instances.len(), Aabb3::EMPTY);
        let report = self.update_tlas_and_rays(policy, false);
        if report.is_err() {
            // The TLAS is as it was (a failed build changes nothing): so are the instances.
            (self.instances, self.bounds, self.moved) = (instances, bounds, moved);
        }
        report
    }

    /// Refits mesh `mesh` to moved triangles (see [`TriangleBlas::refit`]), then updates
    /// the world bounds of the instances that use it and the TLAS as `policy` says. A BLAS
    /// still shared with another scene is copied first (copy on write).
    pub fn refit_mesh(
        &mut self,
        mesh: MeshId,
        triangles: &[Triangle],
        policy: UpdatePolicy,
    ) -> Result<UpdateReport, UpdateError> {
        policy.check()?;
        let blas = self.meshes.get_mut(mesh.index()).ok_or(UpdateError::UnknownMesh(mesh))?;
        Arc::make_mut(blas).refit(triangles)?;
        let object_bounds = blas.bounds();
        let mut rebaked = false;
        for (k, instance) in self.instances.iter_mut().enumerate().filter(|(_, i)| i.mesh == mesh) {
            *instance = Instance::new(mesh, instance.world_from_object, object_bounds);
            rebaked |= self.rays.as_ref().is_some_and(|r| r.bakes(InstanceId(k as u32)));
            // A mesh refitted once is likely refitted again: it is kept instanced.
            self.moved[k] = true;
        }
        self.update_tlas_and_rays(policy, rebaked)
    }

    /// [`Self::update_tlas`], then the ray view: kept while the same instances stay
    /// baked and `rebaked` (a baked mesh's triangles moved) is false, else made again.
    /// Should that fail, the rays walk the instances (still every answer right).
    fn update_tlas_and_rays(
        &mut self,
        policy: UpdatePolicy,
        rebaked: bool,
    ) -> Result<UpdateReport, UpdateError> {
        let report = self.update_tlas(policy)?;
        let view = self.rays.take();
        if self.bake {
            let tlas_params = *self.tlas.bvh().params();
            let placed = Placements { meshes: &self.meshes, instances: &self.instances, moved: &self.moved };
            let scratch = &mut self.bake_scratch;
            self.rays =
                RayView::follow(view, &placed, scratch, &self.blas_params, &tlas_params, policy, rebaked)?;
        }
        Ok(report)
    }

    fn update_tlas(&mut self, policy: UpdatePolicy) -> Result<UpdateReport, UpdateError> {
        for (b, instance) in self.bounds.iter_mut().zip(&self.instances) {
            *b = instance.world_bounds;
        }
        let report = self.tlas.update(&self.bounds, policy)?;
        match report.action {
            UpdateAction::Refitted => {
                let tlas = &self.tlas;
                self.tlas_wide.refit(|slot| *tlas.slot_box(slot))
            }
            UpdateAction::Rebuilt | UpdateAction::Resized => {
                self.tlas_wide = WideBvh::from_bvh(self.tlas.bvh())
            }
        }
        Ok(report)
    }

    /// The meshes' BLASes, indexed by [`MeshId::index`].
    pub fn meshes(&self) -> &[Arc<TriangleBlas>] {
        &self.meshes
    }

    /// The BLAS of mesh `id`, if the scene has it.
    pub fn mesh(&self, id: MeshId) -> Option<&TriangleBlas> {
        self.meshes.get(id.index()).map(|m| &**m)
    }

    /// The instances, indexed by [`InstanceId::index`].
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// Instance `id`, if the scene has it.
    pub fn instance(&self, id: InstanceId) -> Option<&Instance> {
        self.instances.get(id.index())
    }

    /// A triangle of the world as it lies there: triangle `which.triangle` (input order)
    /// of the mesh instance `which.instance` places, carried by its transform — what a
    /// [`SceneHit`] ([`SceneHit::scene_triangle`]) or a shape query names. `None` for an
    /// instance or triangle the scene does not have (or a triangle the build left out).
    ///
    /// Its [`Triangle::normal`] is the hit's geometric normal in the world, by the world
    /// triangle's winding (a mirroring instance flips it, as it flips the winding).
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, Ray, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// // One triangle in the z = 0 plane, facing +z, placed twice: as is, and turned to face +x.
    /// let mesh = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::Y], &[[0, 1, 2]])?;
    /// builder.add_instance(mesh, Affine3A::IDENTITY);
    /// builder.add_instance(mesh, Affine3A::from_translation(Vec3::new(5.0, 0.0, 0.0)) * Affine3A::from_rotation_y(1.5707964));
    /// let scene = builder.build()?;
    /// let hit = scene.closest_hit(&Ray::new(Vec3::new(9.0, 0.2, -0.2), -Vec3::X)).unwrap();
    /// assert_eq!((hit.instance.index(), hit.mesh, hit.hit.triangle), (1, mesh, 0));
    /// let world = scene.triangle(hit.scene_triangle()).unwrap();
    /// assert!(world.normal().normalize().abs_diff_eq(Vec3::X, 1e-6));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn triangle(&self, which: SceneTriangle) -> Option<Triangle> {
        let instance = self.instances.get(which.instance.index())?;
        let mesh = self.meshes.get(instance.mesh.index())?;
        Some(mesh.triangle(which.triangle)?.transformed(&instance.world_from_object))
    }

    /// The TLAS over the instances' world bounds (entity ids are instance ids).
    pub fn tlas(&self) -> &EntityTlas {
        &self.tlas
    }

    /// BLAS builds it took to make this scene: one per mesh, never one per instance (the
    /// merged BLAS of [`Self::baked_instances`] is not counted).
    pub fn blas_builds(&self) -> usize {
        self.blas_builds
    }

    /// Instances whose triangles the ray queries read from one merged BLAS, carried into
    /// the world: those of a mesh no other instance places (an OBJ's objects, a glTF's
    /// nodes of meshes used once), and those of a mesh placed several times while the
    /// copies stay cheap (an assembly's wheels: the meshes whose copies add fewest
    /// triangles first, all the copies beyond each mesh's first adding up to at most the
    /// meshes' own triangles), not moved by an update since placed — unless the meshes
    /// placed once come to one instance placed with the identity, whose own BLAS is
    /// already in the world, and the copies hold fewer than a quarter of its triangles:
    /// then none. A ray then walks one tree where it walked the TLAS and a BLAS per
    /// object whose box it crossed, and is never carried into an object space to reach a
    /// baked mesh. Hits
    /// name the instance, mesh and input triangle as before; placed with the identity
    /// transform, a hit has the same bits, otherwise it is the hit on the world triangle
    /// [`Self::triangle`] gives (within rounding of the object-space hit). 0 when nothing
    /// is baked, or with [`SceneBuilder::with_baking`]`(false)`.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, Ray, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// for x in 0..3 {
    ///     let corner = Vec3::new(x as f32, 0.0, 0.0);
    ///     let mesh = builder.add_mesh(&[corner, corner + Vec3::X, corner + Vec3::Y], &[[0, 1, 2]])?;
    ///     builder.add_instance(mesh, Affine3A::IDENTITY)?;
    /// }
    /// let scene = builder.build()?;
    /// assert_eq!(scene.baked_instances(), 3);
    /// let hit = scene.closest_hit(&Ray::new(Vec3::new(2.2, 0.1, 1.0), -Vec3::Z)).unwrap();
    /// assert_eq!((hit.instance.index(), hit.mesh.index(), hit.hit.triangle), (2, 2, 0));
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn baked_instances(&self) -> usize {
        self.rays.as_ref().map_or(0, |r| r.merged.instance_count())
    }

    /// Whether the ray queries read instance `id`'s triangles from the merged BLAS of
    /// [`Self::baked_instances`], in world space (so that a brute-force twin answers them
    /// bit for bit only when it tests them there too:
    /// [`reference::Scene::with_baked`](crate::reference::Scene::with_baked)).
    pub fn is_baked(&self, id: InstanceId) -> bool {
        self.rays.as_ref().is_some_and(|r| r.bakes(id))
    }

    /// Bytes held by the merged BLAS of [`Self::baked_instances`] (0 without one): memory
    /// on top of the meshes' own BLASes.
    pub fn merged_bytes(&self) -> usize {
        self.rays.as_ref().map_or(0, |r| r.merged.blas.bytes())
    }

    /// Triangles the merged BLAS of [`Self::baked_instances`] holds (0 without one): its
    /// instances' triangles that are usable in world space, each once.
    ///
    /// ```
    /// use accel_core::{Affine3A, BuildParams, SceneBuilder, Vec3};
    /// let mut builder = SceneBuilder::new(BuildParams::sah());
    /// for x in 0..3 {
    ///     let corner = Vec3::new(x as f32, 0.0, 0.0);
    ///     let mesh = builder.add_mesh(&[corner, corner + Vec3::X, corner + Vec3::Y], &[[0, 1, 2]])?;
    ///     builder.add_instance(mesh, Affine3A::IDENTITY)?;
    /// }
    /// let scene = builder.build()?;
    /// assert_eq!(scene.merged_triangles(), 3);
    /// # Ok::<(), accel_core::BuildError>(())
    /// ```
    pub fn merged_triangles(&self) -> usize {
        self.rays.as_ref().map_or(0, |r| r.merged.blas.bvh().primitive_count())
    }

    /// World bounds of all instances.
    pub fn bounds(&self) -> Aabb3 {
        self.tlas.bvh().bounds()
    }

    /// Triangles in the world: each instance counts its mesh's triangles.
    pub fn instanced_triangle_count(&self) -> usize {
        self.instances.iter().map(|i| self.meshes[i.mesh.index()].triangle_count()).sum()
    }
}
