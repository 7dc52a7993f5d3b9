//! Rays against 100k spheres, a primitive accel knows only by its boxes: the front-to-back
//! walk of `Bvh::closest_hit` / `any_hit` against testing every sphere (its brute-force
//! twin, on a hundredth of the rays, throughput kept comparable).

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_benches::{bench_rays_inside, bench_spheres};
use accel_core::{Aabb3, BuildParams, Bvh, Ray, reference};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::time::Duration;

fn spheres(c: &mut Criterion) {
    let spheres = bench_spheres(100_000);
    let bounds: Vec<Aabb3> = spheres.iter().map(|s| s.bounds()).collect();
    let bvh = Bvh::build(&bounds, &BuildParams::sah()).expect("valid parameters");
    let rays = bench_rays_inside(10_000);
    let test = |id: u32, ray: &Ray| spheres[id as usize].intersect(ray).map(|t| (t, ()));
    let mut group = c.benchmark_group("custom");
    group.sample_size(10).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(300));
    group.throughput(Throughput::Elements(rays.len() as u64));
    group.bench_function(BenchmarkId::new("spheres_closest_hit", "100k"), |b| {
        b.iter(|| rays.iter().filter_map(|r| bvh.closest_hit(r, test)).count())
    });
    group.bench_function(BenchmarkId::new("spheres_any_hit", "100k"), |b| {
        b.iter(|| rays.iter().filter_map(|r| bvh.any_hit(r, test)).count())
    });
    let fewer = &rays[..rays.len() / 100];
    group.throughput(Throughput::Elements(fewer.len() as u64));
    let twin = reference::Bvh::new(&bounds);
    group.bench_function(BenchmarkId::new("spheres_closest_hit_brute_force", "100k"), |b| {
        b.iter(|| fewer.iter().filter_map(|r| twin.closest_hit(r, test)).count())
    });
    group.finish();
}

criterion_group!(benches, spheres);
criterion_main!(benches);
