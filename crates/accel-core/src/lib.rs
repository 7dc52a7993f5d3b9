//! # accel-core
//!
//! Exact, allocation-free bounding volume hierarchies for renderers, physics steps and
//! tools: "what does this ray hit first?", "which entities contain this point?", "what
//! might this box touch?".
//!
//! - [`Bvh`]: one generic BVH over boxes — 32-byte nodes in one flat array, leaf
//!   primitive references in a second, built by an object-[median
//!   split](BuildStrategy::Median) or by [binned SAH](BuildStrategy::BinnedSah).
//! - [`EntityTlas`]: point-containment and box-overlap queries over entity boxes.
//! - [`TriangleBlas`]: closest-hit and any-hit ray queries and box queries over a mesh,
//!   with Möller–Trumbore or a [watertight](Intersector::Watertight) triangle test.
//! - [`reference`](mod@reference): brute-force twins of every query, and [`Bvh::validate`] for the
//!   structural invariants.
//! - [`Scene`]: meshes (one BLAS each, built once) placed by instances under a TLAS, for
//!   world-space closest-hit and any-hit rays.
//! - [`TraversalStats`]: opt-in per-query counters (free when off, via [`NoStats`]) and
//!   [`Bvh::stats`] for structure figures (SAH cost, depth, leaf sizes, bytes).
//!
//! No query allocates: results go into caller slices ([`QueryResult`] tells whether the
//! slice was too small), callbacks or iterators, and traversal stacks are fixed arrays
//! sized by [`MAX_DEPTH`], which no build can exceed.
//!
//! ```
//! use accel_core::{reference, BuildParams, Ray, Triangle, TriangleBlas, Vec3};
//!
//! // A small height field: 32 × 32 quads, two triangles each.
//! let mut triangles = Vec::new();
//! let h = |x: f32, z: f32| (x * 0.3).sin() * (z * 0.2).cos();
//! for i in 0..32 {
//!     for j in 0..32 {
//!         let (x, z) = (i as f32, j as f32);
//!         let p = |dx: f32, dz: f32| Vec3::new(x + dx, h(x + dx, z + dz), z + dz);
//!         triangles.push(Triangle::new(p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)));
//!         triangles.push(Triangle::new(p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)));
//!     }
//! }
//! let blas = TriangleBlas::from_triangles(&triangles, &BuildParams::sah())?;
//! let stats = blas.bvh().stats();
//! assert!(stats.max_depth <= accel_core::MAX_DEPTH);
//!
//! let ray = Ray::new(Vec3::new(10.3, 5.0, 7.7), Vec3::new(0.1, -1.0, 0.05));
//! let hit = blas.intersect(&ray).expect("the ray points down at the terrain");
//! let brute = reference::closest_hit(&triangles, &ray, blas.intersector()).unwrap();
//! assert_eq!(hit.triangle, brute.triangle);
//! assert_eq!(hit.t, brute.t);
//! # Ok::<(), accel_core::BuildError>(())
//! ```

mod aabb;
mod blas;
mod bvh;
mod envelope;
pub mod generate;
mod packet;
#[cfg(target_arch = "x86_64")]
mod packet_avx;
mod parallel;
mod query;
mod ray;
pub mod reference;
mod scene;
mod tlas;
mod triangle;
mod update;

pub use aabb::Aabb3;
pub use blas::{Hit, TriangleBlas, segment_ray, triangles_from_indexed, usable_bounds};
pub use bvh::{
    BuildError, BuildParams, BuildStrategy, Bvh, BvhNode, BvhStats, MAX_DEPTH, MAX_PRIMITIVES, NoStats,
    NodeKind, NodeRecorder, NodeVisit, OverlapIter, PrimitiveBoxes, QueryStats, RAY_LEAF_GATHER,
    TraversalStats, ValidationError,
};
pub use envelope::{Capsule, segment_box_distance_squared, segment_triangle_distance_squared};
pub use glam::{Affine3A, Mat3, Mat4, Quat, Vec3};
pub use query::QueryResult;
pub use ray::Ray;
pub use scene::{
    Instance, InstanceId, MeshId, PathHit, PathStats, Scene, SceneBuilder, SceneHit, SceneStats,
    transform_bounds,
};
pub use tlas::EntityTlas;
pub use triangle::{Intersector, Triangle, TriangleHit, WatertightRay};
pub use update::{UpdateAction, UpdatePolicy, UpdateReport};
