//! Shared workloads for accel's criterion benchmarks: generated meshes, boxes and rays,
//! seeded so every run measures the same work.

#[cfg(feature = "embree")]
pub mod embree;

use accel_core::generate::{SplitMix64, random_boxes, terrain};
use accel_core::{Aabb3, Ray, Triangle, Vec3};

/// The benchmark mesh: a 224 × 224 terrain, 100,352 triangles over `[0, 100]²`.
pub fn bench_mesh() -> Vec<Triangle> {
    terrain(224, 100.0, 42).triangles()
}

/// The three workload sizes of the core suite: a name, terrain cells per side (the mesh
/// has `2 · cells²` triangles) and entity boxes.
pub const SIZES: [(&str, u32, usize); 3] =
    [("10k", 72, 1_000), ("100k", 224, 10_000), ("300k", 388, 100_000)];

/// A terrain of `cells × cells` squares (`2 · cells²` triangles) over `[0, 100]²`.
pub fn bench_mesh_of(cells: u32) -> Vec<Triangle> {
    terrain(cells, 100.0, 42).triangles()
}

/// `count` entity boxes of side up to 2 in `[0, 100]³`.
pub fn bench_boxes_of(count: usize) -> Vec<Aabb3> {
    random_boxes(count, 100.0, 2.0, 43)
}

/// Rays from above the terrain in random downward-ish directions (most hit), unit length.
pub fn bench_rays(count: usize) -> Vec<Ray> {
    let mut rng = SplitMix64::new(44);
    (0..count)
        .map(|_| {
            let origin = Vec3::new(rng.range(0.0, 100.0), 20.0, rng.range(0.0, 100.0));
            let mut d = rng.unit_vector();
            d.y = -d.y.abs() - 0.1;
            Ray::new(origin, d.normalize())
        })
        .collect()
}

/// Query points and boxes spread over the entity volume.
pub fn bench_probes(count: usize) -> Vec<Aabb3> {
    let mut rng = SplitMix64::new(45);
    (0..count)
        .map(|_| {
            let p = Vec3::new(rng.range(0.0, 100.0), rng.range(0.0, 100.0), rng.range(0.0, 100.0));
            Aabb3::new(p, p + Vec3::splat(3.0))
        })
        .collect()
}
