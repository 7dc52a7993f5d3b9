//! Proves that no query allocates: a counting global allocator watches every query form
//! (slice, callback, iterator, rays, statistics on and off) after the structures are built.
//!
//! Runs without the test harness (`harness = false`) so that no other thread allocates
//! while the count is read.

#![allow(clippy::unwrap_used, clippy::expect_used)]
// tests may panic on failure

// A global allocator is `unsafe` to implement; this one only forwards to `System`.
#![allow(unsafe_code)]

use accel_core::generate::{SplitMix64, random_boxes, terrain};
use accel_core::{
    Aabb3, Affine3A, BuildParams, Capsule, DynamicTlas, EntityHandle, EntityTlas, Intersector, Nearest,
    PathStats, QueryStats, Ray, SceneBuilder, SceneStats, SceneTriangle, Triangle, TriangleBlas,
    UpdatePolicy, Vec3,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so the
// `GlobalAlloc` contract is `System`'s; the counter has no effect on the memory returned.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded as is (see the impl).
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded as is (see the impl).
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded as is (see the impl).
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded as is (see the impl).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` and returns how many allocations it made.
fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

fn main() {
    // The counter must see an allocation, or a zero below would mean nothing.
    let seen = allocations_in(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert!(seen >= 1, "the counting allocator is not in use");
    let boxes = random_boxes(20_000, 100.0, 3.0, 1);
    let mesh = terrain(100, 100.0, 2);
    let mut rng = SplitMix64::new(3);
    let rays: Vec<Ray> = (0..2_000)
        .map(|_| Ray::new(Vec3::new(rng.range(0.0, 100.0), 30.0, rng.range(0.0, 100.0)), rng.unit_vector()))
        .collect();
    let probes: Vec<Aabb3> = (0..500)
        .map(|_| {
            let p = Vec3::new(rng.range(0.0, 100.0), rng.range(0.0, 100.0), rng.range(0.0, 100.0));
            Aabb3::new(p, p + Vec3::splat(5.0))
        })
        .collect();
    let mut out = vec![0u32; 64];
    let mut failures = 0;
    let mut passed = 0;
    for params in [BuildParams::median(), BuildParams::sah()] {
        let tlas = EntityTlas::build(&boxes, &params).expect("valid parameters");
        let blas = TriangleBlas::from_indexed(&mesh.vertices, &mesh.indices, &params).expect("valid mesh");
        let watertight = blas.clone().with_intersector(Intersector::Watertight);
        let mut builder = SceneBuilder::new(params);
        let placed = builder.add_mesh(&mesh.vertices, &mesh.indices).expect("valid mesh");
        for k in 0..4 {
            let m =
                Affine3A::from_rotation_y(0.3 * k as f32) * Affine3A::from_translation(Vec3::splat(k as f32));
            builder.add_instance(placed, m).expect("the mesh exists");
        }
        let mut scene = builder.build().expect("valid parameters");
        // A scene with a ray view (the terrain placed once, baked) and two instances kept
        // as placed (a small mesh's copies, moved once so that they are not baked again).
        let mut builder = SceneBuilder::new(params);
        let ground = builder.add_mesh(&mesh.vertices, &mesh.indices).expect("valid mesh");
        let rock = builder.add_triangles(&[Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)]).expect("valid mesh");
        builder.add_instance(ground, Affine3A::from_translation(Vec3::Y)).expect("the mesh exists");
        for k in 0..2 {
            builder
                .add_instance(rock, Affine3A::from_translation(Vec3::splat(10.0 * k as f32)))
                .expect("the mesh exists");
        }
        let mut viewed = builder.build().expect("valid parameters");
        let mut moves: Vec<Affine3A> = viewed.instances().iter().map(|i| i.world_from_object).collect();
        moves[1] = Affine3A::from_translation(Vec3::new(5.0, 20.0, 5.0));
        viewed.update_instances(&moves, UpdatePolicy::Refit).expect("a valid update");
        assert!(viewed.baked_instances() == 1, "the moved copies stay instanced");
        let placements: Vec<Affine3A> = scene.instances().iter().map(|i| i.world_from_object).collect();
        let mut refitted = blas.clone();
        let shifted: Vec<Triangle> = mesh
            .indices
            .iter()
            .map(|t| {
                Triangle::new(
                    mesh.vertices[t[0] as usize],
                    mesh.vertices[t[1] as usize],
                    mesh.vertices[t[2] as usize] + Vec3::Y,
                )
            })
            .collect();
        let mut refitted_tlas = tlas.clone();
        let grown: Vec<Aabb3> = boxes.iter().map(|b| Aabb3::new(b.min, b.max + Vec3::ONE)).collect();
        let mut path_stats = PathStats::default();
        let mut found = vec![SceneTriangle::default(); 64];
        let mut scene_stats: SceneStats = SceneStats::default();
        let mut sink = 0u64;
        let mut stats = QueryStats::default();
        let mut nearest = [Nearest::default(); 8];
        let sphere_boxes: Vec<Aabb3> =
            probes.iter().map(|q| Aabb3::new(q.min, q.min + Vec3::splat(0.5))).collect();
        let spheres = accel_core::Bvh::build(&sphere_boxes, &params).expect("valid parameters");
        let mut pairs = vec![(0u32, 0u32); 16];
        let moved = Affine3A::from_rotation_z(0.4) * Affine3A::from_translation(Vec3::splat(0.5));
        let checks: [(&str, usize); 14] = [
            (
                "tlas slice queries",
                allocations_in(|| {
                    for q in &probes {
                        sink += tlas.query(q.min, &mut out).count as u64;
                        sink += tlas.query(*q, &mut out).count as u64;
                        sink += tlas.query_with_stats(*q, &mut out[..2], &mut stats).count as u64;
                    }
                }),
            ),
            (
                "tlas callbacks and iterators",
                allocations_in(|| {
                    for q in &probes {
                        tlas.for_each(q.max, |id| sink += id as u64);
                        tlas.for_each(*q, |id| sink += id as u64);
                        sink += tlas.iter(*q).map(u64::from).sum::<u64>();
                        sink += tlas.iter(q.min).count() as u64;
                    }
                }),
            ),
            (
                "blas closest hit",
                allocations_in(|| {
                    for r in &rays {
                        sink += blas.closest_hit(r).map_or(0, |h| h.triangle as u64);
                        sink += blas.closest_hit_with_stats(r, &mut stats).map_or(0, |h| h.triangle as u64);
                    }
                }),
            ),
            (
                "blas any hit",
                allocations_in(|| {
                    for r in &rays {
                        sink += blas.any_hit(r).is_some() as u64
                            + blas.any_hit_with_stats(r, &mut stats).is_some() as u64;
                    }
                }),
            ),
            (
                "blas watertight",
                allocations_in(|| {
                    for r in &rays {
                        sink += watertight.closest_hit(r).is_some() as u64
                            + watertight.any_hit(r).is_some() as u64;
                    }
                }),
            ),
            (
                "blas box queries",
                allocations_in(|| {
                    for q in &probes {
                        sink += blas.query(*q, &mut out).count as u64;
                        blas.for_each(*q, |id| sink += id as u64);
                        sink += blas.iter(*q).count() as u64;
                    }
                }),
            ),
            (
                "tlas and blas capsule queries",
                allocations_in(|| {
                    for q in &probes {
                        let capsule = Capsule::new(q.min, q.max, 1.0);
                        sink += tlas.query(capsule, &mut out).count as u64;
                        tlas.for_each(capsule, |id| sink += id as u64);
                        sink += tlas.iter_with_stats(capsule, &mut stats).count() as u64;
                        sink += blas.query(capsule, &mut out).count as u64;
                        blas.for_each_with_stats(capsule, |id| sink += id as u64, &mut stats);
                        sink += blas.iter(capsule).count() as u64;
                    }
                }),
            ),
            (
                "scene paths",
                allocations_in(|| {
                    for r in rays.iter().take(300) {
                        let (o, d) = (r.origin, r.direction());
                        let points = [o, o + d * 20.0, o + d * 40.0 + Vec3::Y * 5.0, o + d * 60.0];
                        sink += scene.trace_path(&points, 0.5).is_some() as u64;
                        sink += scene.trace_path_with_stats(&points, 0.5, &mut path_stats).is_some() as u64;
                    }
                }),
            ),
            (
                "refits and instance updates",
                allocations_in(|| {
                    refitted.refit(&shifted).expect("as many triangles");
                    refitted_tlas.refit(&grown).expect("as many boxes");
                    scene.update_instances(&placements, UpdatePolicy::Refit).expect("a valid update");
                    moves[2] = Affine3A::from_translation(Vec3::new(7.0, 21.0, 3.0));
                    viewed.update_instances(&moves, UpdatePolicy::Refit).expect("a valid update");
                }),
            ),
            (
                "scene rays",
                allocations_in(|| {
                    for r in &rays {
                        sink += scene.closest_hit(r).map_or(0, |h| h.hit.triangle as u64);
                        sink += scene.any_hit_with_stats(r, &mut scene_stats).is_some() as u64;
                    }
                }),
            ),
            (
                "scene shape queries",
                allocations_in(|| {
                    for q in &probes {
                        let capsule = Capsule::new(q.min, q.max, 1.0);
                        sink += scene.query(*q, &mut found).count as u64;
                        scene.for_each(capsule, |t| sink += t.triangle as u64);
                        sink += scene.iter_with_stats(q.min, &mut scene_stats).count() as u64;
                    }
                }),
            ),
            (
                "nearest points and entities",
                allocations_in(|| {
                    for q in &probes {
                        sink += blas.closest_point(q.min, f32::INFINITY).map_or(0, |c| c.triangle as u64);
                        sink += blas.closest_point_with_stats(q.max, 3.0, &mut stats).is_some() as u64;
                        sink += scene
                            .closest_point(q.min, f32::INFINITY)
                            .map_or(0, |c| c.closest.triangle as u64);
                        sink += tlas.nearest(q.min, f32::INFINITY, &mut nearest) as u64;
                    }
                }),
            ),
            (
                "pairs",
                allocations_in(|| {
                    tlas.for_each_pair(|a, b| sink += (a ^ b) as u64);
                    sink += tlas.pairs(&mut pairs).count as u64;
                    tlas.for_each_pair_between(&tlas, &moved, |a, _| sink += a as u64);
                    blas.for_each_intersecting_pair(&blas, &moved, |a, _| sink += a as u64);
                    scene.for_each_instance_pair(|a, _| sink += a.0 as u64);
                    scene.for_each_intersecting_pair(|a, _| sink += a.triangle as u64);
                }),
            ),
            (
                "custom primitive rays",
                allocations_in(|| {
                    for r in &rays {
                        let test = |id: u32, ray: &Ray| {
                            ray.intersect_aabb(&sphere_boxes[id as usize], ray.t_max).map(|t| (t, id))
                        };
                        sink += spheres.closest_hit(r, test).map_or(0, |h| h.data as u64);
                        sink += spheres.any_hit_with_stats(r, test, &mut stats).is_some() as u64;
                    }
                }),
            ),
        ];
        assert!(sink > 0, "the queries found nothing: the test would prove nothing");
        for (name, count) in checks {
            if count == 0 {
                passed += 1;
                println!("test no_alloc::{name} ({:?}) ... ok", params.strategy);
            } else {
                failures += 1;
                println!("test no_alloc::{name} ({:?}) ... FAILED: {count} allocations", params.strategy);
            }
        }
    }
    // The incremental tree, after churn (removes, moves, re-inserts), in every form.
    let mut dynamic = DynamicTlas::with_margin(0.5).expect("a valid margin");
    let mut handles: Vec<EntityHandle> = boxes.iter().map(|&b| dynamic.insert(b).expect("room")).collect();
    for (i, b) in boxes.iter().enumerate().take(5_000) {
        if i % 2 == 0 {
            dynamic.remove(handles[i]).expect("live");
            handles[i] =
                dynamic.insert(Aabb3::new(b.min + Vec3::splat(7.0), b.max + Vec3::splat(7.0))).expect("room");
        } else {
            dynamic.set_bounds(handles[i], Aabb3::new(b.min + Vec3::X, b.max + Vec3::X)).expect("live");
        }
    }
    let mut hout = vec![handles[0]; 64];
    let mut sink = 0usize;
    let mut stats = QueryStats::default();
    let count = allocations_in(|| {
        for q in &probes {
            let capsule = Capsule::new(q.min, q.max, 1.0);
            sink += dynamic.query(*q, &mut hout).count;
            sink += dynamic.query_with_stats(q.min, &mut hout, &mut stats).count;
            dynamic.for_each(capsule, |h| sink += h.slot() as usize & 1);
            dynamic.for_each_with_stats(*q, |_| sink += 1, &mut stats);
            sink += dynamic.iter(*q).count();
            sink += dynamic.iter_with_stats(capsule, &mut stats).count();
        }
    });
    assert!(sink > 0, "the dynamic queries found nothing: the test would prove nothing");
    if count == 0 {
        passed += 1;
        println!("test no_alloc::dynamic tlas shape queries ... ok");
    } else {
        failures += 1;
        println!("test no_alloc::dynamic tlas shape queries ... FAILED: {count} allocations");
    }
    // Steady churn reuses freed nodes and slots: once the pools have grown, a remove and
    // an insert of another entity allocate nothing either.
    let count = allocations_in(|| {
        for (i, b) in boxes.iter().enumerate().take(2_000) {
            dynamic.remove(handles[i]).expect("live");
            handles[i] = dynamic.insert(*b).expect("room");
            dynamic
                .set_bounds(handles[i], Aabb3::new(b.min + Vec3::Y * 3.0, b.max + Vec3::Y * 3.0))
                .expect("live");
        }
    });
    if count == 0 {
        passed += 1;
        println!("test no_alloc::dynamic tlas steady churn ... ok");
    } else {
        failures += 1;
        println!("test no_alloc::dynamic tlas steady churn ... FAILED: {count} allocations");
    }
    println!("\n{passed} passed, {failures} failed");
    if failures > 0 {
        std::process::exit(1);
    }
}
