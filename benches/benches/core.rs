//! Baseline criterion benchmarks of accel-core: both builders, and the four queries
//! (TLAS point, TLAS box, BLAS closest hit, BLAS any hit), plus statistics on vs off.

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_benches::{bench_boxes, bench_mesh, bench_probes, bench_rays};
use accel_core::{BuildParams, EntityTlas, QueryStats, TriangleBlas};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

fn builders() -> [(&'static str, BuildParams); 2] {
    [("median", BuildParams::median()), ("sah", BuildParams::sah())]
}

fn build(c: &mut Criterion) {
    let tris = bench_mesh();
    let boxes = bench_boxes();
    let mut group = c.benchmark_group("build");
    group.sample_size(10).measurement_time(Duration::from_secs(4));
    for (name, params) in builders() {
        group.throughput(Throughput::Elements(tris.len() as u64));
        group.bench_with_input(BenchmarkId::new("blas_100k_tris", name), &params, |b, p| {
            b.iter(|| TriangleBlas::from_triangles(black_box(&tris), p))
        });
        group.throughput(Throughput::Elements(boxes.len() as u64));
        group.bench_with_input(BenchmarkId::new("tlas_10k_boxes", name), &params, |b, p| {
            b.iter(|| EntityTlas::build(black_box(&boxes), p))
        });
    }
    group.finish();
}

fn queries(c: &mut Criterion) {
    let tris = bench_mesh();
    let boxes = bench_boxes();
    let rays = bench_rays(10_000);
    let probes = bench_probes(10_000);
    let mut group = c.benchmark_group("query");
    group.sample_size(20).measurement_time(Duration::from_secs(3));
    for (name, params) in builders() {
        let tlas = EntityTlas::build(&boxes, &params).expect("valid parameters");
        let blas = TriangleBlas::from_triangles(&tris, &params).expect("valid parameters");
        let mut out = vec![0u32; 256];
        group.throughput(Throughput::Elements(probes.len() as u64));
        group.bench_function(BenchmarkId::new("tlas_point_10k", name), |b| {
            b.iter(|| probes.iter().map(|q| tlas.query_point(q.min, &mut out).count).sum::<usize>())
        });
        group.bench_function(BenchmarkId::new("tlas_aabb_10k", name), |b| {
            b.iter(|| probes.iter().map(|q| tlas.query_aabb(*q, &mut out).count).sum::<usize>())
        });
        group.throughput(Throughput::Elements(rays.len() as u64));
        group.bench_function(BenchmarkId::new("blas_closest_hit_10k", name), |b| {
            b.iter(|| rays.iter().filter_map(|r| blas.intersect(r)).count())
        });
        group.bench_function(BenchmarkId::new("blas_any_hit_10k", name), |b| {
            b.iter(|| rays.iter().filter(|r| blas.occluded(r)).count())
        });
        group.bench_function(BenchmarkId::new("blas_closest_hit_10k_with_stats", name), |b| {
            b.iter(|| {
                let mut stats = QueryStats::default();
                let hits = rays.iter().filter_map(|r| blas.intersect_with_stats(r, &mut stats)).count();
                (hits, stats.nodes_visited)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, build, queries);
criterion_main!(benches);
