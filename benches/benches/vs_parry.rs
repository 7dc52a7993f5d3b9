//! accel and parry3d side by side on the nearest-point query, on the same generated
//! terrains (10k, 100k and 1M triangles) and the same query points: accel's
//! `TriangleBlas::closest_point` against parry's `TriMesh` point projection (its own BVH,
//! `project_local_point`, not solid: the nearest point of the surface), and, at 1M, against
//! the brute-force twin that tests every triangle. Built only with the `parry` feature:
//! `cargo bench -p accel-benches --features parry --bench vs_parry`.

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_core::generate::{SplitMix64, terrain};
use accel_core::{BuildParams, TriangleBlas, Vec3, reference};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use parry3d::query::PointQuery;
use std::time::Duration;

/// Query points in and above the terrain's `[0, 100]²` square.
fn probes(count: usize) -> Vec<Vec3> {
    let mut rng = SplitMix64::new(48);
    (0..count)
        .map(|_| Vec3::new(rng.range(0.0, 100.0), rng.range(-5.0, 20.0), rng.range(0.0, 100.0)))
        .collect()
}

fn nearest(c: &mut Criterion) {
    let points = probes(1000);
    let mut group = c.benchmark_group("vs_parry_nearest");
    group.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(300));
    for (size, cells) in [("10k", 72), ("100k", 224), ("1M", 708)] {
        let mesh = terrain(cells, 100.0, 42);
        let blas = TriangleBlas::from_indexed(&mesh.vertices, &mesh.indices, &BuildParams::sah())
            .expect("valid mesh");
        let vertices: Vec<parry3d::math::Vector> =
            mesh.vertices.iter().map(|v| parry3d::math::Vector::new(v.x, v.y, v.z)).collect();
        let trimesh = parry3d::shape::TriMesh::new(vertices, mesh.indices.clone()).expect("valid mesh");
        // The two agree on every distance (to rounding), or the race means nothing.
        for &p in &points[..100] {
            let ours = blas.closest_point(p, f32::INFINITY).expect("a point").distance;
            let theirs = trimesh.project_local_point(parry3d::math::Vector::new(p.x, p.y, p.z), false).point;
            let d = Vec3::new(theirs.x, theirs.y, theirs.z).distance(p);
            assert!((ours - d).abs() <= 1e-3 * d.max(1.0), "{p}: accel {ours}, parry {d}");
        }
        group.throughput(Throughput::Elements(points.len() as u64));
        group.bench_function(BenchmarkId::new("accel_closest_point", size), |b| {
            b.iter(|| points.iter().filter_map(|&p| blas.closest_point(p, f32::INFINITY)).count())
        });
        group.bench_function(BenchmarkId::new("parry_project_point", size), |b| {
            b.iter(|| {
                points
                    .iter()
                    .map(|p| {
                        trimesh.project_local_point(parry3d::math::Vector::new(p.x, p.y, p.z), false).point.x
                    })
                    .sum::<f32>()
            })
        });
        if size == "1M" {
            let tris = mesh.triangles();
            let twin = reference::TriangleBlas::new(&tris, blas.intersector());
            let few = &points[..4];
            group.throughput(Throughput::Elements(few.len() as u64));
            group.bench_function(BenchmarkId::new("brute_force", size), |b| {
                b.iter(|| few.iter().filter_map(|&p| twin.closest_point(p, f32::INFINITY)).count())
            });
        }
    }
    group.finish();
}

criterion_group!(benches, nearest);
criterion_main!(benches);
