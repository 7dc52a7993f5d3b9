//! # accel-core
//!
//! Exact, allocation-free bounding volume hierarchies for renderers, physics steps and
//! tools: "what does this ray hit first?", "which entities contain this point?", "what
//! might this box touch?".
//!
//! - [`Bvh`]: one generic BVH over boxes — 32-byte nodes in one flat array, leaf
//!   primitive references in a second, built by an object-[median
//!   split](BuildStrategy::Median), by [binned SAH](BuildStrategy::BinnedSah) or, over
//!   triangles, with [spatial splits](BuildStrategy::Spatial).
//! - [`EntityTlas`]: entity boxes; [`DynamicTlas`]: entity boxes that come, go and move
//!   one at a time, with stable [`EntityHandle`]s and no rebuild; [`TriangleBlas`]: one mesh's triangles, with
//!   a [watertight](Intersector::Watertight) ray test (the default) or Möller–Trumbore; [`Scene`]:
//!   meshes (one BLAS each, built once) placed by instances under a TLAS.
//! - [`reference`](mod@reference): a brute-force twin of each structure, with the same
//!   names, and [`Bvh::validate`] for the structural invariants.
//! - [`TraversalStats`]: opt-in per-query counters (free when off, via [`NoStats`]) and
//!   [`Bvh::stats`] for structure figures (SAH cost, depth, leaf sizes, bytes).
//!
//! ## One query API
//!
//! Five kinds of question, asked of every structure the same way:
//!
//! - **Rays** ([`Ray`]; a segment is [`Ray::from_segment`]): `closest_hit(&ray)` and
//!   `any_hit(&ray)` (the first hit found: the occlusion query) return an `Option` of the
//!   structure's hit — [`Hit`] on a mesh, [`SceneHit`] (instance + [`Hit`]) in a scene.
//! - **Shapes** ([`Shape`]: a point [`Vec3`], an [`Aabb3`], a [`Capsule`], or one of
//!   yours): which primitives touch it, in three forms — `query(shape, &mut out)` writes
//!   ids into your slice and returns a [`QueryResult`] (count, truncated); `for_each(shape,
//!   f)` calls back; `iter(shape)` iterates, walking as you pull.
//! - **Nearest**: `closest_point(p, max_distance)` — the point of a surface nearest to
//!   `p` ([`ClosestPoint`]; [`SceneClosestPoint`] in a scene, exact in world space under
//!   any affine placement) — and, over entity boxes, `nearest(p, max_distance, &mut out)`,
//!   the k nearest ([`Nearest`]), k being `out`'s length.
//! - **Batches**: `closest_hit_batch(&rays, &mut hits)` and `any_hit_batch` on
//!   [`TriangleBlas`] and [`Scene`] — all cores with the `parallel` feature, each answer
//!   its single query's.
//! - **Pairs**: `for_each_pair` — the entities whose boxes overlap, each pair once (a
//!   broadphase) — and `for_each_pair_between` a second TLAS placed by a transform;
//!   [`TriangleBlas::for_each_intersecting_pair`] — the triangles of two meshes that
//!   intersect (exactly); in a scene, [`Scene::for_each_instance_pair`] and
//!   [`Scene::for_each_intersecting_pair`] (world triangles of different instances).
//!
//! Every method but the batches has a `_with_stats` twin taking one more argument, the
//! sink that counts the walk: a [`TraversalStats`] ([`QueryStats`], [`NodeRecorder`]) for one-level
//! structures, a [`SceneTraversalStats`] ([`SceneStats`] of two sinks) for a scene.
//!
//! | structure | `closest_hit` `any_hit` | `query` `for_each` `iter` | nearest | reports | twin |
//! |---|---|---|---|---|---|
//! | [`EntityTlas`] | — | point, box, capsule, any [`Shape`] | `nearest` (k boxes) | entity ids (`u32`) | [`reference::EntityTlas`] |
//! | [`DynamicTlas`] (insert, remove, move one entity at a time) | — | point, box, capsule, any [`Shape`] | — | [`EntityHandle`]s (stable) | [`reference::DynamicTlas`] |
//! | [`TriangleBlas`] | [`Hit`] | point, box, capsule, any [`Shape`] (exact triangle tests) | `closest_point` | triangle ids (`u32`) | [`reference::TriangleBlas`] |
//! | [`Scene`] | [`SceneHit`]; curved rays: [`Scene::trace_path`] → [`PathHit`] | point, box, capsule, any [`Shape`] (triangles in world space) | `closest_point` (world space) | [`SceneTriangle`] | [`reference::Scene`] |
//! | [`Bvh`] (boxes of primitives you keep) | [`PrimitiveHit`], by your primitive test | your node test: [`Bvh::for_each_leaf`] | — | primitive ids (`u32`) | [`reference::Bvh`] |
//!
//! A [`Bvh`] on its own (over boxes you keep, for primitives of your own) answers rays
//! with your primitive test — [`Bvh::closest_hit`] and [`Bvh::any_hit`] walk front to
//! back and shrink the ray to each hit you report ([`PrimitiveHit`]; twin
//! [`reference::Bvh`]) — and offers the walk the structures are built on,
//! [`Bvh::for_each_leaf`], with your node test and leaf callback, stats last as
//! everywhere.
//!
//! No query allocates: results go into caller slices, callbacks or iterators, and
//! traversal stacks are fixed arrays sized by [`MAX_DEPTH`], which no build can exceed.
//! Build debug binaries with `[profile.dev.package.accel-core] opt-level = 3`: unoptimised,
//! traversal runs many times slower.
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
//! let hit = blas.closest_hit(&ray).expect("the ray points down at the terrain");
//! let brute = reference::TriangleBlas::new(&triangles, blas.intersector()).closest_hit(&ray).unwrap();
//! assert_eq!(hit.triangle, brute.triangle);
//! assert_eq!(hit.t, brute.t);
//! # Ok::<(), accel_core::BuildError>(())
//! ```

mod aabb;
mod blas;
mod bvh;
mod dynamic;
mod envelope;
mod file;
pub mod generate;
mod gpu;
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
mod triangle_pair;
mod update;

pub use aabb::Aabb3;
pub use blas::{Hit, TriangleBlas};
pub use bvh::{
    BuildError, BuildParams, BuildStrategy, Bvh, BvhNode, BvhStats, MAX_DEPTH, MAX_PRIMITIVES, NoStats,
    NodeKind, NodeRecorder, NodeVisit, PrimitiveHit, QueryStats, SPATIAL_EXTRA_REFERENCES,
    SPATIAL_MAX_COPIES, SPATIAL_MIN_OVERLAP, TraversalStats, ValidationError,
};
pub use dynamic::{DynamicError, DynamicQueryIter, DynamicTlas, EntityHandle, Rotations};
pub use envelope::{Capsule, segment_box_distance_squared, segment_triangle_distance_squared};
pub use file::{FORMAT_VERSION, FileError, FileKind};
pub use glam::{Affine3A, Mat3, Mat4, Quat, Vec3};
pub use gpu::{GpuInstance, GpuNode, GpuScene, GpuTriangle};
pub use query::{ClosestPoint, Nearest, QueryIter, QueryResult, Shape};
pub use ray::Ray;
pub use scene::{
    Instance, InstanceId, MeshId, PathHit, PathStats, Scene, SceneBuilder, SceneClosestPoint, SceneHit,
    SceneQueryIter, SceneStats, SceneTraversalStats, SceneTriangle,
};
pub use tlas::EntityTlas;
pub use triangle::{Intersector, Triangle, TriangleHit, TrianglePoint, WatertightRay};
pub use update::{UpdateAction, UpdateError, UpdatePolicy, UpdateReport};
