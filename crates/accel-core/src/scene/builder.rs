//! Collecting meshes and instances into a scene.

use super::baked::{BakeScratch, Placements, RayView};
use super::{Instance, InstanceId, MeshId, Scene};
use crate::bvh::{BuildError, BuildParams, WideBvh};
use crate::triangle::{Intersector, Triangle};
use crate::{Aabb3, EntityTlas, TriangleBlas};
use glam::{Affine3A, Vec3};
use std::sync::Arc;

/// Collects meshes and instances, then builds a [`Scene`].
///
/// Each mesh's BLAS is built exactly once, when the mesh is added, however many instances
/// use it; [`Scene::blas_builds`] reports the count.
///
/// ```
/// use accel_core::{Affine3A, BuildParams, InstanceId, Ray, SceneBuilder, Vec3};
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
/// let hit = scene.closest_hit(&Ray::new(Vec3::new(6.5, 0.5, 3.0), -Vec3::Z)).unwrap();
/// assert_eq!((hit.instance, hit.hit.t), (InstanceId(3), 3.0));
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Debug)]
pub struct SceneBuilder {
    params: BuildParams,
    tlas_params: BuildParams,
    intersector: Intersector,
    bake: bool,
    meshes: Vec<Arc<TriangleBlas>>,
    instances: Vec<Instance>,
}

impl SceneBuilder {
    /// A builder whose BLASes use `params`, and its TLAS the same with leaves of one
    /// instance ([`BuildParams::for_instances`]: a TLAS asked for
    /// [spatial splits](crate::BuildStrategy::Spatial), which need triangles, gets binned
    /// SAH with the same bins).
    pub fn new(params: BuildParams) -> Self {
        Self {
            params,
            tlas_params: params.for_instances(),
            intersector: Intersector::default(),
            bake: true,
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

    /// Whether the instances of meshes placed once (and cheap copies of those placed several
    /// times, see [`Scene::baked_instances`]) are merged into one
    /// BLAS for the ray queries (yes by default; see [`Scene::baked_instances`]). An
    /// update that moves a baked instance, or refits its mesh, builds the merged BLAS once
    /// more without it (it stays instanced from then on); [`Scene::set_instances`] merges
    /// afresh. Pass `false` for a scene whose objects all move, to skip the merge.
    pub fn with_baking(mut self, bake: bool) -> Self {
        self.bake = bake;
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
        // No wrap: 2^32 meshes would need 2^32 BLASes of some hundred bytes each in memory.
        let id = MeshId(self.meshes.len() as u32);
        self.meshes.push(blas);
        id
    }

    /// Places mesh `mesh` with `world_from_object`; returns the instance id.
    pub fn add_instance(
        &mut self,
        mesh: MeshId,
        world_from_object: Affine3A,
    ) -> Result<InstanceId, BuildError> {
        let blas = self.meshes.get(mesh.index()).ok_or(BuildError::UnknownMesh(mesh))?;
        let id = u32::try_from(self.instances.len())
            .map_err(|_| BuildError::TooManyPrimitives(self.instances.len()))?;
        self.instances.push(Instance::new(mesh, world_from_object, blas.bounds()));
        Ok(InstanceId(id))
    }

    /// Builds the TLAS over the instances.
    pub fn build(self) -> Result<Scene, BuildError> {
        let bounds: Vec<Aabb3> = self.instances.iter().map(|i| i.world_bounds).collect();
        let tlas = EntityTlas::build(&bounds, &self.tlas_params)?;
        let tlas_wide = WideBvh::from_bvh(tlas.bvh());
        let moved = vec![false; self.instances.len()];
        let mut bake_scratch = BakeScratch::default();
        let rays = if self.bake {
            let placed = Placements { meshes: &self.meshes, instances: &self.instances, moved: &moved };
            RayView::build(&placed, &mut bake_scratch, &self.params, &self.tlas_params)?
        } else {
            None
        };
        Ok(Scene {
            blas_builds: self.meshes.len(),
            meshes: self.meshes,
            instances: self.instances,
            tlas,
            tlas_wide,
            bounds,
            rays,
            bake: self.bake,
            moved,
            blas_params: self.params,
            bake_scratch,
        })
    }
}
