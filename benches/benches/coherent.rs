//! Camera rays through a `Scene` as a user's renderer casts them, on the packet kernel and
//! ray by ray: the default view's primary rays (960 × 540) of the shared multi-object
//! kitchen and of three single meshes (the bunny and the horse, scans; BrainStem, a glTF
//! assembly), loaded from their files, one thread.
//! `closest_hit_batch` takes the rays in 4 × 4 tiles and walks coherent tiles as packets;
//! the single rows time `closest_hit` over the same rays. The `random` group times the
//! batch on random rays (none coherent: each group of 16 goes ray by ray) against
//! `closest_hit` ray by ray, both storing every hit, so that the two rows differ only by
//! what the batch spends finding out that its rays are not coherent. Skipped (with a line
//! saying so) without the shared scenes (`ACCEL_SCENES`).

// A benchmark with bad fixed inputs should stop loudly.
#![allow(clippy::expect_used)]

use accel_core::{BuildParams, Ray, Scene};
use accel_picture::PinholeCamera;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::time::Duration;

fn load(file: &str) -> Option<Scene> {
    let dir = accel_testdata::scenes()?;
    let data = accel_import::load(&dir.join(file)).expect("a shared scene loads");
    Some(data.build_scene(&BuildParams::sah()).expect("a shared scene builds"))
}

fn camera_rays(c: &mut Criterion) {
    let mut group = c.benchmark_group("coherent");
    group.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for (name, file) in [
        ("kitchen", "obj/kitchen/kitchen.obj.gz"),
        ("bunny", "obj/stanford-bunny.obj"),
        ("horse", "obj/horse.obj"),
        ("brainstem", "gltf/BrainStem/BrainStem.gltf"),
    ] {
        let Some(scene) = load(file) else { return };
        let rays = PinholeCamera::framing(&scene.bounds()).rays_in_tiles(960, 540);
        let mut hits = vec![None; rays.len()];
        let one_thread = accel_core_pool();
        group.throughput(Throughput::Elements(rays.len() as u64));
        group.bench_function(BenchmarkId::new("scene_closest_hit_packets", name), |b| {
            b.iter(|| one_thread.install(|| scene.closest_hit_batch(&rays, &mut hits)))
        });
        group.bench_function(BenchmarkId::new("scene_closest_hit_single", name), |b| {
            b.iter(|| rays.iter().filter_map(|r| scene.closest_hit(r)).count())
        });
        group.bench_function(BenchmarkId::new("scene_any_hit_packets", name), |b| {
            b.iter(|| one_thread.install(|| scene.any_hit_batch(&rays, &mut hits)))
        });
        group.bench_function(BenchmarkId::new("scene_any_hit_single", name), |b| {
            b.iter(|| rays.iter().filter_map(|r| scene.any_hit(r)).count())
        });
    }
    group.finish();
}

/// A one-thread pool, so the batch rows compare with the single rows thread for thread
/// (the batch queries spread over the pool they run in).
fn accel_core_pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool starts")
}

/// Random rays (from points in the scene's box, in uniform directions): the batch query
/// against the single one, both storing their hits.
fn random_rays(c: &mut Criterion) {
    let mut group = c.benchmark_group("random");
    group.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for (name, file) in
        [("kitchen", "obj/kitchen/kitchen.obj.gz"), ("brainstem", "gltf/BrainStem/BrainStem.gltf")]
    {
        let Some(scene) = load(file) else { return };
        let mut rng = accel_core::generate::SplitMix64::new(1);
        let b = scene.bounds();
        let rays: Vec<Ray> = (0..100_000).map(|_| Ray::new(rng.point_in(&b), rng.unit_vector())).collect();
        let mut hits = vec![None; rays.len()];
        let one_thread = accel_core_pool();
        group.throughput(Throughput::Elements(rays.len() as u64));
        group.bench_function(BenchmarkId::new("scene_closest_hit_batch", name), |b| {
            b.iter(|| one_thread.install(|| scene.closest_hit_batch(&rays, &mut hits)))
        });
        group.bench_function(BenchmarkId::new("scene_closest_hit_single", name), |b| {
            b.iter(|| {
                for (r, h) in rays.iter().zip(hits.iter_mut()) {
                    *h = scene.closest_hit(r);
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, camera_rays, random_rays);
criterion_main!(benches);
