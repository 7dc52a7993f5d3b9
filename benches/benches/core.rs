//! Criterion benchmarks of accel-core at three sizes (see `accel_benches::SIZES`): every
//! builder — median, SAH, the high-quality mode (SAH + reinsertion) and, for BLASes only,
//! spatial splits — for BLASes and TLASes, and every query kind — TLAS point, box and capsule; BLAS closest hit, any hit,
//! segment, box and capsule — plus the cost of statistics on vs off. `cargo xtask bench`
//! runs them and writes `docs/BENCHMARKS.md`.

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_benches::{SIZES, bench_boxes_of, bench_mesh_of, bench_probes, bench_rays};
use accel_core::{BuildParams, Capsule, EntityTlas, Nearest, QueryStats, Ray, TriangleBlas, Vec3, reference};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

fn builders() -> [(&'static str, BuildParams); 4] {
    [
        ("median", BuildParams::median()),
        ("sah", BuildParams::sah()),
        ("quality", BuildParams::high_quality()),
        ("spatial", BuildParams::spatial()),
    ]
}

fn build(c: &mut Criterion) {
    let mut group = c.benchmark_group("build");
    group.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for (size, cells, entities) in SIZES {
        let tris = bench_mesh_of(cells);
        let boxes = bench_boxes_of(entities);
        for (name, params) in builders() {
            group.throughput(Throughput::Elements(tris.len() as u64));
            group.bench_with_input(BenchmarkId::new(format!("blas_{name}"), size), &params, |b, p| {
                b.iter(|| TriangleBlas::from_triangles(black_box(&tris), p))
            });
            // Spatial splits cut triangles; a tree over boxes refuses them.
            if params.for_boxes() != params {
                continue;
            }
            group.throughput(Throughput::Elements(boxes.len() as u64));
            group.bench_with_input(BenchmarkId::new(format!("tlas_{name}"), size), &params, |b, p| {
                b.iter(|| EntityTlas::build(black_box(&boxes), p))
            });
        }
    }
    group.finish();
}

fn queries(c: &mut Criterion) {
    let rays = bench_rays(10_000);
    let probes = bench_probes(10_000);
    let capsules: Vec<Capsule> =
        probes.iter().map(|q| Capsule::new(q.min, q.min + Vec3::new(2.0, -1.0, 1.5), 0.5)).collect();
    let mut group = c.benchmark_group("query");
    group.sample_size(10).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(300));
    for (size, cells, entities) in SIZES {
        let tris = bench_mesh_of(cells);
        let boxes = bench_boxes_of(entities);
        let params = BuildParams::sah();
        let tlas = EntityTlas::build(&boxes, &params).expect("valid parameters");
        let blas = TriangleBlas::from_triangles(&tris, &params).expect("valid parameters");
        let mut out = vec![0u32; 4096];
        group.throughput(Throughput::Elements(probes.len() as u64));
        group.bench_function(BenchmarkId::new("tlas_point", size), |b| {
            b.iter(|| probes.iter().map(|q| tlas.query(q.min, &mut out).count).sum::<usize>())
        });
        group.bench_function(BenchmarkId::new("tlas_aabb", size), |b| {
            b.iter(|| probes.iter().map(|q| tlas.query(*q, &mut out).count).sum::<usize>())
        });
        // The brute-force twins over a tenth of the probes (throughput keeps the rows
        // comparable): what the TLAS must beat by 10× at 100k boxes.
        let few = &probes[..probes.len() / 10];
        group.throughput(Throughput::Elements(few.len() as u64));
        group.bench_function(BenchmarkId::new("tlas_point_brute_force", size), |b| {
            b.iter(|| {
                few.iter()
                    .map(|q| reference::EntityTlas::new(black_box(&boxes)).query(q.min).len())
                    .sum::<usize>()
            })
        });
        group.bench_function(BenchmarkId::new("tlas_aabb_brute_force", size), |b| {
            b.iter(|| {
                few.iter()
                    .map(|q| reference::EntityTlas::new(black_box(&boxes)).query(q).len())
                    .sum::<usize>()
            })
        });
        group.throughput(Throughput::Elements(probes.len() as u64));
        group.bench_function(BenchmarkId::new("tlas_capsule", size), |b| {
            b.iter(|| capsules.iter().map(|q| tlas.query(q, &mut out).count).sum::<usize>())
        });
        group.bench_function(BenchmarkId::new("blas_aabb", size), |b| {
            b.iter(|| probes.iter().map(|q| blas.query(*q, &mut out).count).sum::<usize>())
        });
        group.bench_function(BenchmarkId::new("blas_capsule", size), |b| {
            b.iter(|| capsules.iter().map(|q| blas.query(q, &mut out).count).sum::<usize>())
        });
        group.throughput(Throughput::Elements(rays.len() as u64));
        group.bench_function(BenchmarkId::new("blas_closest_hit", size), |b| {
            b.iter(|| rays.iter().filter_map(|r| blas.closest_hit(r)).count())
        });
        group.bench_function(BenchmarkId::new("blas_closest_hit_batch", size), |b| {
            let mut hits = vec![None; rays.len()];
            b.iter(|| blas.closest_hit_batch(&rays, &mut hits))
        });
        group.bench_function(BenchmarkId::new("blas_any_hit", size), |b| {
            b.iter(|| rays.iter().filter(|r| blas.any_hit(r).is_some()).count())
        });
        group.bench_function(BenchmarkId::new("blas_segment", size), |b| {
            b.iter(|| {
                rays.iter()
                    .filter_map(|r| {
                        Ray::from_segment(r.origin, r.origin + r.direction() * 15.0)
                            .and_then(|s| blas.closest_hit(&s))
                    })
                    .count()
            })
        });
        // Nearest points: the BLAS against its brute-force twin (a hundredth of the probes,
        // throughput kept comparable), and the k = 8 nearest entities.
        group.throughput(Throughput::Elements(probes.len() as u64));
        group.bench_function(BenchmarkId::new("blas_closest_point", size), |b| {
            b.iter(|| probes.iter().filter_map(|q| blas.closest_point(q.min, f32::INFINITY)).count())
        });
        let fewer = &probes[..probes.len() / 100];
        group.throughput(Throughput::Elements(fewer.len() as u64));
        group.bench_function(BenchmarkId::new("blas_closest_point_brute_force", size), |b| {
            let twin = reference::TriangleBlas::new(&tris, blas.intersector());
            b.iter(|| fewer.iter().filter_map(|q| twin.closest_point(q.min, f32::INFINITY)).count())
        });
        group.throughput(Throughput::Elements(probes.len() as u64));
        group.bench_function(BenchmarkId::new("tlas_nearest_8", size), |b| {
            let mut nearest = [Nearest::default(); 8];
            b.iter(|| probes.iter().map(|q| tlas.nearest(q.min, f32::INFINITY, &mut nearest)).sum::<usize>())
        });
        group.throughput(Throughput::Elements(rays.len() as u64));
        group.bench_function(BenchmarkId::new("blas_closest_hit_with_stats", size), |b| {
            b.iter(|| {
                let mut stats = QueryStats::default();
                let hits = rays.iter().filter_map(|r| blas.closest_hit_with_stats(r, &mut stats)).count();
                (hits, stats.nodes_visited)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, build, queries);
criterion_main!(benches);
