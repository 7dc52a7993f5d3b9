//! The incremental tree: insert, remove and move throughput over 10⁴ live entities, and a
//! box query on it after churn against an entity TLAS built fresh over the same boxes.
//!
//! Churn: a third of the operations insert a new box, a third remove a random entity, a
//! third move one (mostly by up to 1, one in ten anywhere); boxes of side up to 2 in a
//! 100³ world, as in `refit.rs`.

// A benchmark with bad fixed parameters should stop loudly.
#![allow(clippy::expect_used)]

use accel_core::generate::{SplitMix64, random_boxes};
use accel_core::{Aabb3, BuildParams, DynamicTlas, EntityHandle, EntityTlas, Vec3};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

const LIVE: usize = 10_000;

fn random_box(rng: &mut SplitMix64) -> Aabb3 {
    let p = Vec3::new(rng.range(0.0, 98.0), rng.range(0.0, 98.0), rng.range(0.0, 98.0));
    Aabb3::new(p, p + Vec3::new(rng.range(0.1, 2.0), rng.range(0.1, 2.0), rng.range(0.1, 2.0)))
}

/// A tree of `LIVE` entities after 10⁵ churn operations, and the live handles.
fn churned(margin: f32, seed: u64) -> (DynamicTlas, Vec<EntityHandle>) {
    let mut rng = SplitMix64::new(seed);
    let mut tlas = DynamicTlas::with_margin(margin).expect("a valid margin");
    let mut live: Vec<EntityHandle> =
        random_boxes(LIVE, 100.0, 2.0, seed).into_iter().map(|b| tlas.insert(b).expect("room")).collect();
    for _ in 0..100_000 {
        let pick = (rng.next_u64() % live.len() as u64) as usize;
        match rng.next_u64() % 3 {
            0 => live.push(tlas.insert(random_box(&mut rng)).expect("room")),
            1 => {
                tlas.remove(live.swap_remove(pick)).expect("live");
            }
            _ => {
                let b = random_box(&mut rng);
                tlas.set_bounds(live[pick], b).expect("live");
            }
        }
    }
    (tlas, live)
}

fn operations(c: &mut Criterion) {
    let mut group = c.benchmark_group("dynamic_ops");
    group.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    for margin in [0.0f32, 0.5] {
        let (mut tlas, mut live) = churned(margin, 7);
        let mut rng = SplitMix64::new(8);
        // One remove and one insert per iteration keeps the live count steady.
        group.bench_with_input(BenchmarkId::new("remove_insert", margin), &margin, |b, _| {
            b.iter(|| {
                let pick = (rng.next_u64() % live.len() as u64) as usize;
                tlas.remove(live[pick]).expect("live");
                live[pick] = tlas.insert(black_box(random_box(&mut rng))).expect("room");
            })
        });
        // Short moves (up to 0.25): inside a 0.5 margin most leave the tree alone.
        group.bench_with_input(BenchmarkId::new("move_short", margin), &margin, |b, _| {
            b.iter(|| {
                let h = live[(rng.next_u64() % live.len() as u64) as usize];
                let old = tlas.bounds(h).expect("live");
                let d = rng.unit_vector() * 0.25;
                tlas.set_bounds(h, black_box(Aabb3::new(old.min + d, old.max + d))).expect("live");
            })
        });
        group.bench_with_input(BenchmarkId::new("move_anywhere", margin), &margin, |b, _| {
            b.iter(|| {
                let h = live[(rng.next_u64() % live.len() as u64) as usize];
                tlas.set_bounds(h, black_box(random_box(&mut rng))).expect("live");
            })
        });
    }
    group.finish();
}

/// A 2.5-side box query after churn: the dynamic tree against a fresh SAH entity TLAS
/// over the same boxes.
fn query_after_churn(c: &mut Criterion) {
    let mut group = c.benchmark_group("dynamic_query");
    group.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(500));
    let (tlas, live) = churned(0.0, 9);
    let boxes: Vec<Aabb3> = live.iter().map(|&h| tlas.bounds(h).expect("live")).collect();
    let fresh = EntityTlas::build(&boxes, &BuildParams::sah()).expect("valid parameters");
    let mut rng = SplitMix64::new(10);
    let queries: Vec<Aabb3> = (0..1000).map(|_| random_box(&mut rng).expand(0.5)).collect();
    let mut ids = vec![0u32; 4096];
    let mut handles = vec![live[0]; 4096];
    group.bench_function("dynamic_tlas", |b| {
        b.iter(|| queries.iter().map(|q| tlas.query(black_box(*q), &mut handles).count).sum::<usize>())
    });
    group.bench_function("entity_tlas_fresh_sah", |b| {
        b.iter(|| queries.iter().map(|q| fresh.query(black_box(*q), &mut ids).count).sum::<usize>())
    });
    group.finish();
}

criterion_group!(benches, operations, query_after_churn);
criterion_main!(benches);
