//! Shared workloads for accel's criterion benchmarks: generated meshes, boxes and rays,
//! seeded so every run measures the same work.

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

/// A sphere, the custom primitive of the benchmarks: its box and its ray test.
#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    /// Centre.
    pub centre: Vec3,
    /// Radius.
    pub radius: f32,
}

impl Sphere {
    /// Its bounding box.
    pub fn bounds(&self) -> Aabb3 {
        Aabb3::new(self.centre - self.radius, self.centre + self.radius)
    }

    /// The first crossing of its surface within the ray's range.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<f32> {
        let d = ray.direction();
        let oc = ray.origin - self.centre;
        let (a, b, c) = (d.dot(d), oc.dot(d), oc.dot(oc) - self.radius * self.radius);
        let disc = b * b - a * c;
        if disc.is_nan() || disc < 0.0 {
            return None;
        }
        let root = disc.sqrt();
        [(-b - root) / a, (-b + root) / a].into_iter().find(|&t| t >= ray.t_min && t < ray.t_max)
    }
}

/// `count` spheres of radius 0.2–0.6 spread over `[0, 100]³`.
pub fn bench_spheres(count: usize) -> Vec<Sphere> {
    let mut rng = SplitMix64::new(46);
    (0..count)
        .map(|_| Sphere {
            centre: Vec3::new(rng.range(0.0, 100.0), rng.range(0.0, 100.0), rng.range(0.0, 100.0)),
            radius: rng.range(0.2, 0.6),
        })
        .collect()
}

/// Rays from random points of `[0, 100]³` in random directions, unit length.
pub fn bench_rays_inside(count: usize) -> Vec<Ray> {
    let mut rng = SplitMix64::new(47);
    let cube = Aabb3::new(Vec3::ZERO, Vec3::splat(100.0));
    (0..count).map(|_| Ray::new(rng.point_in(&cube), rng.unit_vector())).collect()
}
