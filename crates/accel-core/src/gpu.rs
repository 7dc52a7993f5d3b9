//! A built scene flattened for GPU compute shaders: four arrays of 16-byte aligned,
//! little-endian records that a shader walks as a two-level BVH, with the hits reported
//! in the scene's own ids. The layout is documented field by field in the repository's
//! `docs/FORMAT.md` ("GPU layout"); `accel-viewer` holds a WGSL traversal that reads it.
//! That traversal tests triangles with Möller–Trumbore: against a scene built with the
//! default watertight test, it may decide a ray through a shared edge apart from the CPU.
//!
//! **Node format: two children per node, each child's box in the parent** (the layout of
//! Aila and Laine's GPU traversal, 2009), 64 bytes: one load brings both boxes a step
//! tests, and a leaf is a child entry (its first primitive and count), never a node of
//! its own. Against the CPU's 8-wide nodes: a GPU thread walks one ray, and eight boxes
//! a step would be tested one after the other in its lanes' place, so the wide node's
//! advantage (eight boxes in one SIMD test) is lost while its 256 bytes a step are not;
//! binary nodes are also what a shader can walk in a few dozen lines with a small stack.

use crate::bvh::{Bvh, NodeKind};
use crate::scene::{InstanceId, Scene};
use crate::{Aabb3, TriangleBlas};
use bytemuck::{Pod, Zeroable};
use glam::Affine3A;

/// A node: the boxes of its two children and what each is. A child with `count == 0` is
/// the node at `index`; one with `count > 0` is a leaf of `count` primitives from `index`
/// (instances in the TLAS, triangles in a BLAS). A child with the empty box (+∞ mins, −∞
/// maxes) is no child: every ray misses it.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct GpuNode {
    /// The first child's box, lower corner.
    pub left_min: [f32; 3],
    /// The first child: a node index, or its first primitive.
    pub left_index: u32,
    /// The first child's box, upper corner.
    pub left_max: [f32; 3],
    /// The second child: a node index, or its first primitive.
    pub right_index: u32,
    /// The second child's box, lower corner.
    pub right_min: [f32; 3],
    /// The first child's primitive count (0: a node).
    pub left_count: u32,
    /// The second child's box, upper corner.
    pub right_max: [f32; 3],
    /// The second child's primitive count (0: a node).
    pub right_count: u32,
}

/// A triangle: three corners, and in the fourth lanes the ids a hit reports.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct GpuTriangle {
    /// The first corner (`u = v = 0`).
    pub v0: [f32; 3],
    /// The triangle's id in its mesh (the input order, as [`crate::Hit::triangle`]).
    pub triangle: u32,
    /// The second corner (`u = 1`).
    pub v1: [f32; 3],
    /// The instance a hit on it belongs to, for a triangle of the merged BLAS (baked
    /// instances); [`GpuScene::OWN_INSTANCE`] for a mesh's triangle, which reports the
    /// instance the walk came through.
    pub instance: u32,
    /// The third corner (`v = 1`).
    pub v2: [f32; 3],
    /// Zero.
    pub reserved: u32,
}

/// What a TLAS leaf entry stands for: a BLAS placed in the world.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C)]
pub struct GpuInstance {
    /// World to object space, row by row: `object = rows · (world, 1)` (the identity for
    /// the merged BLAS, whose triangles are in world space).
    pub object_from_world: [[f32; 4]; 3],
    /// The BLAS's root, an index into [`GpuScene::blas_nodes`].
    pub root: u32,
    /// The instance id a hit reports ([`GpuScene::OWN_INSTANCE`] for the merged BLAS,
    /// whose triangles carry their own).
    pub instance: u32,
    /// Zeros.
    pub reserved: [u32; 2],
}

/// A built [`Scene`] in the GPU layout: a TLAS whose leaves name [`GpuInstance`]s, and
/// every BLAS's nodes and triangles in one array each (the meshes' BLASes and the merged
/// BLAS of the baked instances, see [`Scene::baked_instances`]). Walking it as
/// the scene's rays walk gives the scene's hits: the same instance and triangle ids.
///
/// ```
/// use accel_core::{Affine3A, BuildParams, GpuScene, SceneBuilder, Vec3};
/// // Unbaked, so that the two instances share the quad's BLAS (baked, the copies of so
/// // small a mesh would go to the merged BLAS: one instance record, six triangles).
/// let mut builder = SceneBuilder::new(BuildParams::sah()).with_baking(false);
/// let quad = builder.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y], &[[0, 1, 2], [0, 2, 3]])?;
/// builder.add_instance(quad, Affine3A::IDENTITY)?;
/// builder.add_instance(quad, Affine3A::from_translation(Vec3::X * 2.0))?;
/// let gpu = GpuScene::new(&builder.build()?);
/// assert_eq!((gpu.instances.len(), gpu.triangles.len()), (2, 2));
/// // The arrays go to the GPU as they are: `bytemuck::cast_slice(&gpu.blas_nodes)`.
/// assert_eq!(std::mem::size_of_val(&gpu.blas_nodes[0]), 64);
/// # Ok::<(), accel_core::BuildError>(())
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GpuScene {
    /// The TLAS; node 0 is the root. Its leaves index [`Self::instances`].
    pub tlas_nodes: Vec<GpuNode>,
    /// The TLAS's entries in leaf order.
    pub instances: Vec<GpuInstance>,
    /// Every BLAS's nodes, one BLAS after the other; each [`GpuInstance::root`] starts one.
    /// Leaves index [`Self::triangles`].
    pub blas_nodes: Vec<GpuNode>,
    /// Every BLAS's triangles, each BLAS's in its leaf order.
    pub triangles: Vec<GpuTriangle>,
}

/// The empty box as a child: no ray reaches it.
const NO_CHILD: ([f32; 3], [f32; 3]) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);

impl GpuScene {
    /// In [`GpuTriangle::instance`] and [`GpuInstance::instance`]: the id is given by the
    /// other of the two.
    pub const OWN_INSTANCE: u32 = u32::MAX;

    /// Flattens `scene`'s ray structures: the TLAS its rays walk, and the BLASes it leads
    /// to (each mesh's once, however many instances place it).
    pub fn new(scene: &Scene) -> Self {
        let mut gpu = Self::default();
        let mut roots = Vec::with_capacity(scene.meshes().len());
        for mesh in scene.meshes() {
            roots.push(gpu.push_blas(mesh, |_| (Self::OWN_INSTANCE, None)));
        }
        let merged_root = scene.merged_ray_blas().map(|(blas, locate)| {
            gpu.push_blas(blas, |t| {
                let (instance, triangle) = locate(t);
                (instance.0, Some(triangle))
            })
        });
        let (tlas, entity) = scene.ray_entities();
        gpu.tlas_nodes = nodes_of(tlas.bvh(), 0);
        gpu.instances = tlas
            .bvh()
            .indices()
            .iter()
            .map(|&e| match entity(e) {
                Some(id) => {
                    let instance = &scene.instances()[id.index()];
                    GpuInstance {
                        object_from_world: rows(&instance.object_from_world),
                        root: roots[instance.mesh.index()],
                        instance: id.0,
                        reserved: [0; 2],
                    }
                }
                None => GpuInstance {
                    object_from_world: rows(&Affine3A::IDENTITY),
                    root: merged_root.unwrap_or(0),
                    instance: Self::OWN_INSTANCE,
                    reserved: [0; 2],
                },
            })
            .collect();
        gpu
    }

    /// Appends `blas`'s nodes and triangles; `ids(t)` gives the instance and the mesh
    /// triangle a hit on its triangle `t` reports (`None`: `t` itself). Returns its root.
    fn push_blas(&mut self, blas: &TriangleBlas, ids: impl Fn(u32) -> (u32, Option<u32>)) -> u32 {
        let root = self.blas_nodes.len() as u32;
        let first = self.triangles.len() as u32;
        self.blas_nodes.extend(nodes_of(blas.bvh(), first).into_iter().map(|mut n| {
            for (index, count) in [(&mut n.left_index, n.left_count), (&mut n.right_index, n.right_count)] {
                if count == 0 {
                    *index += root;
                }
            }
            n
        }));
        // The tree's padding slots (between leaves, see `Bvh::align_leaves`) get no GPU
        // triangle: `nodes_of` counts its leaves' slots without them.
        for (slot, &id) in blas.bvh().indices().iter().enumerate().filter(|(_, id)| **id != Bvh::PADDING) {
            let t = blas.slot_triangle(slot);
            let (instance, triangle) = ids(id);
            self.triangles.push(GpuTriangle {
                v0: t.v0.into(),
                triangle: triangle.unwrap_or(id),
                v1: t.v1.into(),
                instance,
                v2: t.v2.into(),
                reserved: 0,
            });
        }
        root
    }

    /// Bytes of all four arrays.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.tlas_nodes.as_slice())
            + std::mem::size_of_val(self.instances.as_slice())
            + std::mem::size_of_val(self.blas_nodes.as_slice())
            + std::mem::size_of_val(self.triangles.as_slice())
    }
}

/// `m` as three rows of four.
fn rows(m: &Affine3A) -> [[f32; 4]; 3] {
    let c = m.to_cols_array_2d();
    std::array::from_fn(|r| [c[0][r], c[1][r], c[2][r], c[3][r]])
}

/// `bvh`'s inner nodes as GPU nodes (a root that is a leaf becomes a node with one
/// child), leaves indexing primitives from `first_primitive`. Node indices are the
/// array's own (the caller offsets them).
fn nodes_of(bvh: &Bvh, first_primitive: u32) -> Vec<GpuNode> {
    let nodes = bvh.nodes();
    // Per slot, the primitives before it: a leaf's first GPU primitive, padding slots
    // (which get none) left out.
    let mut held_before = Vec::with_capacity(bvh.indices().len() + 1);
    held_before.push(0u32);
    for &id in bvh.indices() {
        held_before.push(held_before[held_before.len() - 1] + u32::from(id != Bvh::PADDING));
    }
    // The GPU index of each binary inner node: the inner nodes in order.
    let mut gpu_index = vec![0u32; nodes.len()];
    let mut inner = 0u32;
    for (i, n) in nodes.iter().enumerate() {
        if !n.is_leaf() {
            gpu_index[i] = inner;
            inner += 1;
        }
    }
    let child = |c: u32| -> ([f32; 3], [f32; 3], u32, u32) {
        let n = &nodes[c as usize];
        match n.kind() {
            NodeKind::Leaf(range) => {
                (n.min.into(), n.max.into(), first_primitive + held_before[range.start], range.len() as u32)
            }
            NodeKind::Inner { .. } => (n.min.into(), n.max.into(), gpu_index[c as usize], 0),
        }
    };
    let node = |l: ([f32; 3], [f32; 3], u32, u32), r: ([f32; 3], [f32; 3], u32, u32)| GpuNode {
        left_min: l.0,
        left_index: l.2,
        left_max: l.1,
        right_index: r.2,
        right_min: r.0,
        left_count: l.3,
        right_max: r.1,
        right_count: r.3,
    };
    let none = (NO_CHILD.0, NO_CHILD.1, 0, 0);
    match nodes.first().map(|n| n.kind()) {
        None => vec![node(none, none)],
        Some(NodeKind::Leaf(range)) => {
            let only = if range.is_empty() || !Aabb3::new(nodes[0].min, nodes[0].max).is_valid() {
                none
            } else {
                child(0)
            };
            vec![node(only, none)]
        }
        Some(NodeKind::Inner { .. }) => nodes
            .iter()
            .filter_map(|n| match n.kind() {
                NodeKind::Inner { left, right } => Some(node(child(left), child(right))),
                NodeKind::Leaf(_) => None,
            })
            .collect(),
    }
}

impl Scene {
    /// The merged BLAS the rays walk, if any, with the map from its triangle ids to the
    /// user's instance and mesh triangle.
    fn merged_ray_blas(&self) -> Option<(&TriangleBlas, impl Fn(u32) -> (InstanceId, u32) + '_)> {
        self.ray_view(false).map(|v| (&v.merged.blas, move |t| v.merged.locate(t)))
    }

    /// The TLAS the rays walk, and what each of its entities is: an instance, or `None`
    /// for the merged BLAS.
    fn ray_entities(&self) -> (&crate::EntityTlas, impl Fn(u32) -> Option<InstanceId> + '_) {
        let view = self.ray_view(false);
        let (tlas, _) = self.ray_tlas(view);
        (tlas, move |e| self.ray_target(view, e).instance())
    }
}
