//! Refit vs rebuild of an entity TLAS at 1k, 10k, 100k and 1M entities, and what refitting
//! costs queries: nodes visited per query after N frames of drift, refitted vs rebuilt.
//!
//! The moving workload: boxes of side up to 2 in a 100³ world, each drifting with its own
//! random velocity of up to 0.5 per frame (bouncing off the walls).

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_core::generate::{SplitMix64, random_boxes};
use accel_core::{Aabb3, BuildParams, EntityTlas, QueryStats, Vec3};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

struct Drift {
    boxes: Vec<Aabb3>,
    velocity: Vec<Vec3>,
}

impl Drift {
    fn new(n: usize, seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        Self {
            boxes: random_boxes(n, 98.0, 2.0, seed),
            velocity: (0..n).map(|_| rng.unit_vector() * rng.range(0.0, 0.5)).collect(),
        }
    }

    fn step(&mut self) {
        for (b, v) in self.boxes.iter_mut().zip(self.velocity.iter_mut()) {
            for k in 0..3 {
                if b.min[k] + v[k] < 0.0 || b.max[k] + v[k] > 100.0 {
                    v[k] = -v[k];
                }
            }
            *b = Aabb3::new(b.min + *v, b.max + *v);
        }
    }
}

fn refit_vs_rebuild(c: &mut Criterion) {
    let mut group = c.benchmark_group("tlas_update");
    group.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for n in [1_000usize, 10_000, 100_000, 1_000_000] {
        let mut drift = Drift::new(n, 7);
        let mut tlas = EntityTlas::build(&drift.boxes, &BuildParams::sah()).expect("valid parameters");
        drift.step();
        group.bench_with_input(BenchmarkId::new("refit", n), &n, |b, _| {
            b.iter(|| tlas.refit(black_box(&drift.boxes)))
        });
        for (name, params) in [
            ("rebuild_sah", BuildParams::sah()),
            // Without the reinsertion probe: the per-frame rebuild's cheapest SAH tree.
            ("rebuild_sah_unprobed", BuildParams::sah().with_reinsertion_probe(false)),
            ("rebuild_median", BuildParams::median()),
        ] {
            group.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| EntityTlas::build(black_box(&drift.boxes), &params))
            });
        }
    }
    group.finish();
}

/// Not a timing: prints nodes visited per query after N frames of refit vs a fresh build.
fn query_cost_after_refits(_: &mut Criterion) {
    let n = 100_000;
    let mut drift = Drift::new(n, 9);
    let mut tlas = EntityTlas::build(&drift.boxes, &BuildParams::sah()).expect("valid parameters");
    let mut rng = SplitMix64::new(10);
    let queries: Vec<Aabb3> = (0..2000)
        .map(|_| {
            let p = Vec3::new(rng.range(0.0, 100.0), rng.range(0.0, 100.0), rng.range(0.0, 100.0));
            Aabb3::new(p, p + Vec3::splat(2.5))
        })
        .collect();
    let cost = |t: &EntityTlas| {
        let mut out = vec![0u32; 4096];
        let mut stats = QueryStats::default();
        for q in &queries {
            t.query_with_stats(*q, &mut out, &mut stats);
        }
        stats.nodes_visited as f64 / queries.len() as f64
    };
    eprintln!("\nquery cost, {n} drifting entities (nodes visited per box query):");
    eprintln!("{:>6} {:>10} {:>10} {:>10}", "frames", "refitted", "rebuilt", "growth");
    for frame in 1..=64u32 {
        drift.step();
        tlas.refit(&drift.boxes).expect("same count");
        if frame.is_power_of_two() {
            let fresh = EntityTlas::build(&drift.boxes, &BuildParams::sah()).expect("valid parameters");
            eprintln!(
                "{frame:>6} {:>10.1} {:>10.1} {:>10.3}",
                cost(&tlas),
                cost(&fresh),
                tlas.bvh().sah_growth()
            );
        }
    }
}

criterion_group!(benches, refit_vs_rebuild, query_cost_after_refits);
criterion_main!(benches);
