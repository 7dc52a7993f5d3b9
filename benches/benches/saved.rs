//! A saved scene against a built one, on one thread: building an 871,200-triangle terrain
//! (the size of a large scanned mesh) against loading it from its file (memory map and
//! the full check), saving it, and tracing the same random rays on the built scene and
//! on the loaded one (which reads its arrays in place from the mapped file).
//!
//! `cargo bench -p accel-benches --bench saved`

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_core::generate::{SplitMix64, scan_terrain};
use accel_core::{Affine3A, BuildParams, Ray, Scene, SceneBuilder, Vec3};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

fn build(mesh: &accel_core::generate::IndexedMesh) -> Scene {
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let id = builder.add_mesh(&mesh.vertices, &mesh.indices).expect("an indexed terrain");
    builder.add_instance(id, Affine3A::IDENTITY).expect("its mesh exists");
    builder.build().expect("valid parameters")
}

fn random_rays(scene: &Scene, n: usize) -> Vec<Ray> {
    let b = scene.bounds();
    let mut rng = SplitMix64::new(11);
    (0..n)
        .map(|_| {
            let o = b.min + (b.max - b.min) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            Ray::new(o, rng.unit_vector())
        })
        .collect()
}

fn saved_scene(c: &mut Criterion) {
    let mesh = scan_terrain();
    let built = build(&mesh);
    let path = std::env::temp_dir().join(format!("accel-bench-saved-{}.accel", std::process::id()));
    built.save(&path).expect("a writable temporary folder");
    let loaded = Scene::load(&path).expect("the file just written");
    let mut group = c.benchmark_group("saved_scene");
    group.sample_size(10).measurement_time(Duration::from_secs(8)).warm_up_time(Duration::from_secs(1));
    group.bench_function("build", |b| b.iter(|| build(black_box(&mesh))));
    group.bench_function("load", |b| b.iter(|| Scene::load(black_box(&path)).expect("a valid file")));
    group.bench_function("save", |b| b.iter(|| built.save(black_box(&path)).expect("a writable file")));
    let rays = random_rays(&built, 100_000);
    for (name, scene) in [("trace_built", &built), ("trace_loaded", &loaded)] {
        group.bench_function(name, |b| {
            b.iter(|| rays.iter().filter(|r| scene.closest_hit(black_box(r)).is_some()).count())
        });
    }
    group.finish();
    drop(loaded);
    let _ = std::fs::remove_file(&path);
}

criterion_group!(benches, saved_scene);
criterion_main!(benches);
