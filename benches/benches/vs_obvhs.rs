//! accel and obvhs 0.4 side by side in criterion, on the same generated terrain (100,352
//! triangles) and the same rays: builds, and closest-hit / any-hit traversal of random
//! downward rays. obvhs runs its documented `medium_build` with `Triangle::intersect` on
//! triangles reordered by `primitive_indices`. `accel bench` gives the same comparison on
//! any scene, with ratios. With the `embree` feature, Embree 3 (one thread, its default medium quality)
//! joins both groups.

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_benches::{bench_mesh, bench_rays};
use accel_core::{BuildParams, TriangleBlas};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

fn obvhs_tris(tris: &[accel_core::Triangle]) -> Vec<obvhs::triangle::Triangle> {
    tris.iter()
        .map(|t| obvhs::triangle::Triangle { v0: t.v0.into(), v1: t.v1.into(), v2: t.v2.into() })
        .collect()
}

fn builds(c: &mut Criterion) {
    let tris = bench_mesh();
    let o = obvhs_tris(&tris);
    let mut group = c.benchmark_group("vs_obvhs_build");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .throughput(Throughput::Elements(tris.len() as u64));
    group.bench_function("accel_sah", |b| {
        b.iter(|| TriangleBlas::from_triangles(black_box(&tris), &BuildParams::sah()))
    });
    group.bench_function("accel_quality", |b| {
        b.iter(|| TriangleBlas::from_triangles(black_box(&tris), &BuildParams::high_quality()))
    });
    group.bench_function("obvhs_bvh2_medium", |b| {
        b.iter(|| {
            obvhs::bvh2::builder::build_bvh2_from_tris(
                black_box(&o),
                obvhs::BvhBuildParams::medium_build(),
                &mut Default::default(),
            )
        })
    });
    group.bench_function("obvhs_cwbvh_medium", |b| {
        b.iter(|| {
            obvhs::cwbvh::builder::build_cwbvh_from_tris(
                black_box(&o),
                obvhs::BvhBuildParams::medium_build(),
                &mut Default::default(),
            )
        })
    });
    #[cfg(feature = "embree")]
    group.bench_function("embree", |b| {
        b.iter(|| {
            accel_embree::EmbreeScene::new(black_box(&tris), accel_embree::Quality::Medium)
                .expect("Embree builds")
        })
    });
    group.finish();
}

fn traversal(c: &mut Criterion) {
    let tris = bench_mesh();
    let o = obvhs_tris(&tris);
    let rays = bench_rays(20_000);
    let o_rays: Vec<obvhs::ray::Ray> = rays
        .iter()
        .map(|r| obvhs::ray::Ray::new(r.origin.into(), r.direction().into(), r.t_min, r.t_max))
        .collect();
    let accel = TriangleBlas::from_triangles(&tris, &BuildParams::sah()).expect("valid parameters");
    let bvh2 = obvhs::bvh2::builder::build_bvh2_from_tris(
        &o,
        obvhs::BvhBuildParams::medium_build(),
        &mut Default::default(),
    );
    let cwbvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
        &o,
        obvhs::BvhBuildParams::medium_build(),
        &mut Default::default(),
    );
    let bvh2_tris: Vec<_> = bvh2.primitive_indices.iter().map(|&i| o[i as usize]).collect();
    let cw_tris: Vec<_> = cwbvh.primitive_indices.iter().map(|&i| o[i as usize]).collect();
    let mut group = c.benchmark_group("vs_obvhs_trace");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .throughput(Throughput::Elements(rays.len() as u64));
    group.bench_function("closest/accel", |b| {
        b.iter(|| rays.iter().filter_map(|r| accel.closest_hit(r)).count())
    });
    group.bench_function("closest/obvhs_bvh2", |b| {
        b.iter(|| {
            o_rays
                .iter()
                .filter(|r| {
                    bvh2.ray_traverse(**r, &mut obvhs::ray::RayHit::none(), |ray, id| {
                        bvh2_tris[id].intersect(ray)
                    })
                })
                .count()
        })
    });
    group.bench_function("closest/obvhs_cwbvh", |b| {
        b.iter(|| {
            o_rays
                .iter()
                .filter(|r| {
                    cwbvh.ray_traverse(**r, &mut obvhs::ray::RayHit::none(), |ray, id| {
                        cw_tris[id].intersect(ray)
                    })
                })
                .count()
        })
    });
    group.bench_function("any/accel", |b| {
        b.iter(|| rays.iter().filter(|r| accel.any_hit(r).is_some()).count())
    });
    group.bench_function("any/obvhs_bvh2", |b| {
        b.iter(|| {
            o_rays
                .iter()
                .filter(|r| !bvh2.ray_traverse_miss(**r, |ray, id| bvh2_tris[id].intersect(ray)))
                .count()
        })
    });
    group.bench_function("any/obvhs_cwbvh", |b| {
        b.iter(|| {
            o_rays
                .iter()
                .filter(|r| !cwbvh.ray_traverse_miss(**r, |ray, id| cw_tris[id].intersect(ray)))
                .count()
        })
    });
    #[cfg(feature = "embree")]
    {
        let embree =
            accel_embree::EmbreeScene::new(&tris, accel_embree::Quality::Medium).expect("Embree builds");
        group.bench_function("closest/embree", |b| {
            b.iter(|| rays.iter().filter_map(|r| embree.closest_hit(r)).count())
        });
        group.bench_function("any/embree", |b| b.iter(|| rays.iter().filter(|r| embree.occluded(r)).count()));
    }
    group.finish();
}

criterion_group!(benches, builds, traversal);
criterion_main!(benches);
