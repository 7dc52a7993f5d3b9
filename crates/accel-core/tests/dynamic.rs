//! The incremental tree: random sequences of inserts, removes and moves (degenerate,
//! duplicate, NaN and huge boxes, dead handles) checked against the brute-force twin after
//! every step, with the structural invariants; depth on sorted input; SAH quality after
//! 10⁵ operations against a fresh SAH build.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::{SplitMix64, random_boxes};
use accel_core::{
    Aabb3, BuildParams, Capsule, DynamicError, DynamicTlas, EntityHandle, EntityTlas, MAX_DEPTH, QueryStats,
    Rotations, Shape, Vec3, reference,
};
use common::{point, scale};
use proptest::prelude::*;

#[derive(Clone, Debug)]
enum Op {
    Insert(Aabb3),
    /// Removes the live handle at this index (modulo), or a dead one when none lives.
    Remove(usize),
    /// Removes a handle that was removed before (if any).
    RemoveDead(usize),
    Move(usize, Aabb3),
    /// Moves by a small offset, inside a fat margin.
    Nudge(usize, Vec3),
}

fn one_box() -> impl Strategy<Value = Aabb3> {
    prop_oneof![
        4 => (point(), point()).prop_map(|(a, b)| Aabb3::from_segment(a, b)),
        // A point: zero size.
        1 => point().prop_map(|p| Aabb3::new(p, p)),
        // Duplicates of one box.
        1 => Just(Aabb3::new(Vec3::splat(-0.5), Vec3::splat(0.5))),
        // Invalid: NaN, inverted, infinite.
        1 => Just(Aabb3::new(Vec3::splat(f32::NAN), Vec3::ONE)),
        1 => Just(Aabb3::new(Vec3::ONE, Vec3::ZERO)),
        1 => Just(Aabb3::new(Vec3::NEG_INFINITY, Vec3::ONE)),
        // Huge but finite: areas overflow f32.
        1 => Just(Aabb3::new(Vec3::splat(-3e38), Vec3::splat(3e38))),
        1 => point().prop_map(|p| Aabb3::new(p * 1e37, p * 1e37 + Vec3::splat(1e37))),
    ]
}

fn ops() -> impl Strategy<Value = Vec<Op>> {
    let op = prop_oneof![
        4 => one_box().prop_map(Op::Insert),
        2 => any::<usize>().prop_map(Op::Remove),
        1 => any::<usize>().prop_map(Op::RemoveDead),
        2 => (any::<usize>(), one_box()).prop_map(|(i, b)| Op::Move(i, b)),
        2 => (any::<usize>(), point()).prop_map(|(i, p)| Op::Nudge(i, p * 0.1)),
    ];
    proptest::collection::vec(op, 0..150)
}

/// A box's bits, so that NaN boxes compare equal to themselves.
fn bits(b: Option<Aabb3>) -> Option<[u32; 6]> {
    b.map(|b| {
        let (l, h) = (b.min.to_array(), b.max.to_array());
        [l[0], l[1], l[2], h[0], h[1], h[2]].map(f32::to_bits)
    })
}

fn sorted(mut v: Vec<EntityHandle>) -> Vec<EntityHandle> {
    v.sort();
    v
}

/// Every query form of the tree against the twin, for one shape.
fn same_answers<Q: Shape + Copy + std::fmt::Debug>(
    tlas: &DynamicTlas,
    twin: &reference::DynamicTlas,
    shape: Q,
) -> Result<(), TestCaseError> {
    let want = twin.query(shape);
    prop_assert_eq!(sorted(tlas.iter(shape).collect()), want.clone(), "iter {:?}", shape);
    let mut called = Vec::new();
    tlas.for_each(shape, |h| called.push(h));
    prop_assert_eq!(sorted(called), want.clone(), "for_each {:?}", shape);
    let mut out = vec![filler(); want.len() + 1];
    let mut stats = QueryStats::default();
    let r = tlas.query_with_stats(shape, &mut out, &mut stats);
    prop_assert!(!r.truncated);
    prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
    prop_assert_eq!(stats.candidates as usize, want.len());
    if !want.is_empty() {
        // One short: truncated, and what was written is part of the answer.
        let mut short = vec![filler(); want.len() - 1];
        let r = tlas.query(shape, &mut short);
        prop_assert!(r.truncated);
        prop_assert_eq!(r.count, want.len() - 1);
        prop_assert!(short.iter().all(|h| want.contains(h)));
    }
    Ok(())
}

/// A filler for output slices (any handle will do; handles have no default).
fn filler() -> EntityHandle {
    DynamicTlas::new().insert(Aabb3::EMPTY).unwrap()
}

fn run_ops(
    ops: &[Op],
    margin: f32,
    rotations: Rotations,
    s: f32,
    probes: &[(Vec3, Vec3)],
) -> Result<(), TestCaseError> {
    let mut tlas = DynamicTlas::with_margin(margin).unwrap().with_rotations(rotations);
    let mut twin = reference::DynamicTlas::new();
    let mut live: Vec<EntityHandle> = Vec::new();
    let mut dead: Vec<EntityHandle> = Vec::new();
    let scaled = |b: Aabb3| Aabb3::new(b.min * s, b.max * s);
    for op in ops {
        match *op {
            Op::Insert(b) => {
                let h = tlas.insert(scaled(b)).unwrap();
                prop_assert_eq!(h, twin.insert(scaled(b)), "handles follow the documented rule");
                prop_assert!(!live.contains(&h) && !dead.contains(&h), "a fresh handle");
                live.push(h);
            }
            Op::Remove(i) if !live.is_empty() => {
                let h = live.swap_remove(i % live.len());
                prop_assert_eq!(bits(tlas.remove(h).ok()), bits(twin.remove(h)));
                prop_assert!(!tlas.contains(h));
                dead.push(h);
            }
            Op::Remove(_) | Op::RemoveDead(_) => {
                if let Some(&h) = dead.get(match *op {
                    Op::RemoveDead(i) | Op::Remove(i) => i % dead.len().max(1),
                    _ => 0,
                }) {
                    prop_assert_eq!(tlas.remove(h), Err(DynamicError::UnknownHandle(h)));
                    prop_assert_eq!(tlas.set_bounds(h, Aabb3::EMPTY), Err(DynamicError::UnknownHandle(h)));
                    prop_assert_eq!(tlas.bounds(h), None);
                    prop_assert_eq!(twin.remove(h), None);
                }
            }
            Op::Move(i, b) if !live.is_empty() => {
                let h = live[i % live.len()];
                tlas.set_bounds(h, scaled(b)).unwrap();
                prop_assert!(twin.set_bounds(h, scaled(b)));
            }
            Op::Nudge(i, d) if !live.is_empty() => {
                let h = live[i % live.len()];
                let b = tlas.bounds(h).unwrap();
                let moved = Aabb3::new(b.min + d * s, b.max + d * s);
                tlas.set_bounds(h, moved).unwrap();
                prop_assert!(twin.set_bounds(h, moved));
            }
            Op::Move(..) | Op::Nudge(..) => {}
        }
        if let Err(e) = tlas.validate() {
            return Err(TestCaseError::fail(format!("after {op:?}: {e}")));
        }
        prop_assert!(tlas.depth() <= MAX_DEPTH);
        prop_assert_eq!(tlas.len(), twin.len());
        prop_assert_eq!(tlas.len(), live.len());
        for &h in &live {
            prop_assert_eq!(bits(tlas.bounds(h)), bits(twin.bounds(h)));
        }
        // Every live valid box is found by a query with its own box.
        for &h in &live {
            let b = tlas.bounds(h).unwrap();
            prop_assert_eq!(b.is_valid(), tlas.iter(b).any(|x| x == h), "{:?} {:?}", h, b);
        }
    }
    for &(a, b) in probes {
        let (a, b) = (a * s, b * s);
        same_answers(&tlas, &twin, a)?;
        same_answers(&tlas, &twin, Aabb3::from_segment(a, b))?;
        same_answers(&tlas, &twin, Capsule::new(a, b, 0.25 * s))?;
    }
    same_answers(&tlas, &twin, Vec3::splat(f32::NAN))?;
    same_answers(&tlas, &twin, Aabb3::new(Vec3::splat(-3e38), Vec3::splat(3e38)))?;
    let mut seen: Vec<EntityHandle> = tlas.entities().map(|(h, _)| h).collect();
    seen.sort();
    prop_assert_eq!(seen, sorted(live));
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(96), ..ProptestConfig::default() })]

    #[test]
    fn random_operations_agree_with_the_twin_at_every_step(
        ops in ops(),
        margin in prop_oneof![Just(0.0f32), Just(0.1), 0.0f32..2.0],
        rotations in prop_oneof![Just(Rotations::Sah), Just(Rotations::Balance), Just(Rotations::None)],
        s in scale(),
        probes in proptest::collection::vec((point(), point()), 1..8),
    ) {
        run_ops(&ops, margin * s, rotations, s, &probes)?;
    }
}

/// Every policy follows entities that come and go, by building afresh, and says so.
#[test]
fn every_update_policy_follows_added_and_removed_entities() {
    use accel_core::{UpdateAction, UpdatePolicy};
    let boxes = random_boxes(500, 100.0, 2.0, 5);
    for policy in [UpdatePolicy::Rebuild, UpdatePolicy::Refit, UpdatePolicy::Auto { max_sah_growth: 1.3 }] {
        let mut tlas = EntityTlas::build(&boxes[..300], &BuildParams::sah()).unwrap();
        for n in [500, 120, 0, 1, 300] {
            let report = tlas.update(&boxes[..n], policy).unwrap();
            assert_eq!(report.action, UpdateAction::Resized, "{policy:?} to {n}");
            assert_eq!(report.sah_growth, 1.0);
            assert_eq!(tlas.len(), n);
            tlas.bvh().validate(&boxes[..n]).unwrap();
            let q = Aabb3::new(Vec3::splat(20.0), Vec3::splat(60.0));
            let mut got: Vec<u32> = tlas.iter(q).collect();
            got.sort();
            assert_eq!(got, reference::EntityTlas::new(&boxes[..n]).query(q));
        }
        // The same count again: the policy's own action.
        let report = tlas.update(&boxes[..300], policy).unwrap();
        assert_ne!(report.action, UpdateAction::Resized);
    }
}

#[test]
fn invalid_margins_are_refused() {
    for m in [-1.0, f32::NAN, f32::INFINITY] {
        assert_eq!(DynamicTlas::with_margin(m).err(), Some(DynamicError::InvalidMargin));
    }
    assert!(DynamicTlas::with_margin(0.0).is_ok());
}

#[test]
fn a_handle_from_another_tree_or_out_of_range_is_unknown() {
    let mut big = DynamicTlas::new();
    let far = (0..10)
        .map(|i| big.insert(Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 1.0))).unwrap())
        .last()
        .unwrap();
    let mut small = DynamicTlas::new();
    small.insert(Aabb3::new(Vec3::ZERO, Vec3::ONE)).unwrap();
    assert_eq!(small.remove(far), Err(DynamicError::UnknownHandle(far)));
    assert_eq!(small.bounds(far), None);
    assert_eq!(small.len(), 1);
    small.validate().unwrap();
}

#[test]
fn a_reused_slot_does_not_answer_to_its_old_handle() {
    let mut tlas = DynamicTlas::new();
    let unit = Aabb3::new(Vec3::ZERO, Vec3::ONE);
    let old = tlas.insert(unit).unwrap();
    tlas.remove(old).unwrap();
    let new = tlas.insert(unit).unwrap();
    assert_eq!(new.slot(), old.slot(), "the freed slot is reused");
    assert_ne!(new, old);
    assert_eq!(tlas.remove(old), Err(DynamicError::UnknownHandle(old)));
    assert_eq!(tlas.iter(Vec3::splat(0.5)).collect::<Vec<_>>(), [new]);
}

/// Boxes inserted in sorted order along a line: the insertion search alone would hang
/// each new box next to the root, a chain as deep as the count.
#[test]
fn sorted_input_stays_shallow_without_the_safety_net() {
    for rotations in [Rotations::Sah, Rotations::Balance] {
        let mut tlas = DynamicTlas::new().with_rotations(rotations);
        let n = 20_000;
        for i in 0..n {
            let x = i as f32;
            tlas.insert(Aabb3::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 0.5, 1.0, 1.0))).unwrap();
        }
        tlas.validate().unwrap();
        // AVL-like balance: at most 1.44 log2(n) + 2 ≈ 22.
        assert!(tlas.depth() <= 24, "{rotations:?}: depth {}", tlas.depth());
        assert_eq!(tlas.rebalances(), 0, "{rotations:?}");
    }
    // Without rotations the chain grows, and the safety net catches it.
    let mut tlas = DynamicTlas::new().with_rotations(Rotations::None);
    for i in 0..500 {
        let x = i as f32;
        tlas.insert(Aabb3::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 0.5, 1.0, 1.0))).unwrap();
        assert!(tlas.depth() <= MAX_DEPTH);
    }
    assert!(tlas.rebalances() > 0);
    tlas.validate().unwrap();
}

/// The churn of the quality figures: ~10⁴ live entities, then `ops` random operations
/// (a third inserts, a third removes, a third moves: mostly short moves, one in ten a jump
/// anywhere). Returns the tree and the live boxes.
fn churn(rotations: Rotations, margin: f32, ops: usize, seed: u64) -> (DynamicTlas, Vec<Aabb3>) {
    let mut rng = SplitMix64::new(seed);
    let mut tlas = DynamicTlas::with_margin(margin).unwrap().with_rotations(rotations);
    let mut live: Vec<EntityHandle> =
        random_boxes(10_000, 100.0, 2.0, seed).into_iter().map(|b| tlas.insert(b).unwrap()).collect();
    let fresh_box = |rng: &mut SplitMix64| {
        let p = Vec3::new(rng.range(0.0, 98.0), rng.range(0.0, 98.0), rng.range(0.0, 98.0));
        Aabb3::new(p, p + Vec3::new(rng.range(0.1, 2.0), rng.range(0.1, 2.0), rng.range(0.1, 2.0)))
    };
    for _ in 0..ops {
        let pick = (rng.next_u64() % live.len().max(1) as u64) as usize;
        match rng.next_u64() % 3 {
            0 => live.push(tlas.insert(fresh_box(&mut rng)).unwrap()),
            1 if !live.is_empty() => {
                tlas.remove(live.swap_remove(pick)).unwrap();
            }
            _ if !live.is_empty() => {
                let h = live[pick];
                let b = tlas.bounds(h).unwrap();
                let moved = if rng.next_u64().is_multiple_of(10) {
                    fresh_box(&mut rng)
                } else {
                    let d = rng.unit_vector() * rng.range(0.0, 1.0);
                    Aabb3::new(b.min + d, b.max + d)
                };
                tlas.set_bounds(h, moved).unwrap();
            }
            _ => {}
        }
    }
    let boxes = live.iter().map(|&h| tlas.bounds(h).unwrap()).collect();
    (tlas, boxes)
}

/// The quality bar: after 10⁵ operations, depth within `MAX_DEPTH` and the SAH
/// cost within 1.3× a fresh SAH build over the same boxes (margin 0, so the tree's boxes
/// are the true ones).
#[test]
fn after_a_hundred_thousand_operations_the_tree_is_within_1_3_of_a_fresh_build() {
    let (tlas, boxes) = churn(Rotations::Sah, 0.0, 100_000, 7);
    tlas.validate().unwrap();
    let fresh = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap().bvh().sah_cost();
    let ratio = tlas.sah_cost() / fresh;
    eprintln!(
        "{} live, depth {}, SAH {:.2} vs fresh {:.2}: ratio {ratio:.3}",
        tlas.len(),
        tlas.depth(),
        tlas.sah_cost(),
        fresh
    );
    assert!(tlas.depth() <= MAX_DEPTH);
    assert_eq!(tlas.rebalances(), 0);
    assert!(ratio <= 1.3, "SAH ratio {ratio}");
    // And the queries still agree with brute force after all that.
    let twin_boxes: Vec<Aabb3> = tlas.entities().map(|(_, b)| b).collect();
    let mut rng = SplitMix64::new(3);
    for _ in 0..200 {
        let p = Vec3::new(rng.range(0.0, 100.0), rng.range(0.0, 100.0), rng.range(0.0, 100.0));
        let q = Aabb3::new(p, p + Vec3::splat(3.0));
        let want = twin_boxes.iter().filter(|b| b.overlaps(&q)).count();
        assert_eq!(tlas.iter(q).count(), want);
    }
}

/// Figures for docs/PERFORMANCE.md: `cargo test --release -p accel-core --test dynamic
/// -- --ignored --nocapture dynamic_figures`.
#[test]
#[ignore = "measurement, prints figures"]
fn dynamic_figures() {
    for rotations in [Rotations::Sah, Rotations::Balance, Rotations::None] {
        for margin in [0.0, 0.5] {
            let start = std::time::Instant::now();
            let (tlas, boxes) = churn(rotations, margin, 100_000, 7);
            let seconds = start.elapsed().as_secs_f64();
            let fresh = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap().bvh().sah_cost();
            println!(
                "{rotations:?} margin {margin}: {} live, depth {}, rebalances {}, SAH {:.2} / fresh {:.2} = {:.3}, {:.2} s (10^4 inserts + 10^5 ops)",
                tlas.len(),
                tlas.depth(),
                tlas.rebalances(),
                tlas.sah_cost(),
                fresh,
                tlas.sah_cost() / fresh,
                seconds
            );
        }
    }
    // Per-operation times on a churned tree of ~10^4 (Rotations::Sah).
    for margin in [0.0, 0.5] {
        let (mut tlas, _) = churn(Rotations::Sah, margin, 100_000, 7);
        let mut live: Vec<EntityHandle> = tlas.entities().map(|(h, _)| h).collect();
        let mut rng = SplitMix64::new(11);
        let n = 20_000;
        let fresh = |rng: &mut SplitMix64| {
            let p = Vec3::new(rng.range(0.0, 98.0), rng.range(0.0, 98.0), rng.range(0.0, 98.0));
            Aabb3::new(p, p + Vec3::splat(rng.range(0.1, 2.0)))
        };
        let picks: Vec<usize> = (0..n).map(|_| (rng.next_u64() % live.len() as u64) as usize).collect();
        let t = std::time::Instant::now();
        for &i in &picks {
            tlas.remove(live[i]).ok();
            live[i] = tlas.insert(fresh(&mut rng)).unwrap();
        }
        let remove_insert = t.elapsed().as_secs_f64() / n as f64 * 1e6;
        let t = std::time::Instant::now();
        for &i in &picks {
            let b = tlas.bounds(live[i]).unwrap();
            let d = rng.unit_vector() * 0.25;
            tlas.set_bounds(live[i], Aabb3::new(b.min + d, b.max + d)).unwrap();
        }
        let short = t.elapsed().as_secs_f64() / n as f64 * 1e6;
        let t = std::time::Instant::now();
        for &i in &picks {
            tlas.set_bounds(live[i], fresh(&mut rng)).unwrap();
        }
        let anywhere = t.elapsed().as_secs_f64() / n as f64 * 1e6;
        println!(
            "margin {margin}: remove+insert {remove_insert:.2} µs, move by 0.25 {short:.2} µs, move anywhere {anywhere:.2} µs (random numbers included)"
        );
    }
}
