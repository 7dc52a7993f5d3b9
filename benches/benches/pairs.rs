//! Overlapping pairs: 10k and 100k entity boxes against themselves — the TLAS walked
//! against itself, a sweep-and-prune along x (the usual broadphase baseline, sorting
//! included), and the all-pairs brute-force twin (10k only) — and the intersecting
//! triangles of two meshes placed by a transform, against testing every triangle pair.

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_benches::bench_boxes_of;
use accel_core::generate::icosphere;
use accel_core::{Aabb3, Affine3A, BuildParams, EntityTlas, TriangleBlas, Vec3, reference};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

/// Sweep and prune along x: boxes sorted by their lower x, each paired with the later
/// boxes that start before it ends and overlap it on the other axes.
fn sweep_and_prune(boxes: &[Aabb3]) -> usize {
    let mut order: Vec<u32> = (0..boxes.len() as u32).collect();
    order.sort_unstable_by(|&a, &b| boxes[a as usize].min.x.total_cmp(&boxes[b as usize].min.x));
    let mut pairs = 0;
    for (k, &a) in order.iter().enumerate() {
        let ba = &boxes[a as usize];
        for &b in &order[k + 1..] {
            let bb = &boxes[b as usize];
            if bb.min.x > ba.max.x {
                break;
            }
            pairs += ba.overlaps(bb) as usize;
        }
    }
    pairs
}

fn pairs(c: &mut Criterion) {
    let mut group = c.benchmark_group("pairs");
    group.sample_size(10).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(300));
    for (size, count) in [("10k", 10_000), ("100k", 100_000)] {
        let boxes = bench_boxes_of(count);
        let tlas = EntityTlas::build(&boxes, &BuildParams::sah()).expect("valid parameters");
        group.bench_function(BenchmarkId::new("tlas_self_pairs", size), |b| {
            b.iter(|| {
                let mut n = 0usize;
                tlas.for_each_pair(|_, _| n += 1);
                n
            })
        });
        group.bench_function(BenchmarkId::new("sweep_and_prune", size), |b| {
            b.iter(|| sweep_and_prune(black_box(&boxes)))
        });
        if count <= 10_000 {
            let twin = reference::EntityTlas::new(&boxes);
            group.bench_function(BenchmarkId::new("brute_force", size), |b| b.iter(|| twin.pairs().len()));
        }
    }
    // Two spheres of 5120 triangles each, the second moved half a radius and turned: the
    // pairs along the circle where they cut.
    let sphere = icosphere(4).triangles();
    let blas = TriangleBlas::from_triangles(&sphere, &BuildParams::sah()).expect("valid mesh");
    let placed = Affine3A::from_translation(Vec3::new(0.5, 0.1, 0.0)) * Affine3A::from_rotation_y(0.7);
    group.bench_function(BenchmarkId::new("blas_intersecting_triangles", "5k_x_5k"), |b| {
        b.iter(|| {
            let mut n = 0usize;
            blas.for_each_intersecting_pair(&blas, &placed, |_, _| n += 1);
            n
        })
    });
    let twin = reference::TriangleBlas::new(&sphere, blas.intersector());
    group.bench_function(BenchmarkId::new("blas_intersecting_triangles_brute_force", "5k_x_5k"), |b| {
        b.iter(|| twin.intersecting_pairs(&twin, &placed).len())
    });
    group.finish();
}

criterion_group!(benches, pairs);
criterion_main!(benches);
