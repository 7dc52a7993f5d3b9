//! The GPU layout (`GpuScene`) holds the scene the rays walk: walked on the CPU as a
//! shader walks it, it gives the brute-force twin's closest hits, instance and triangle
//! ids included, on random scenes of shared, merged and turned meshes; and every node's
//! child boxes hold what lies below them, so a walk that prunes by them finds the same.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::{
    Aabb3, Affine3A, BuildParams, GpuNode, GpuScene, GpuTriangle, Intersector, Quat, Ray, Scene,
    SceneBuilder, Triangle, Vec3, reference,
};
use common::{cases, ray};
use proptest::prelude::*;

/// The children of `node` as (box, index, count).
fn children(n: &GpuNode) -> [(Aabb3, u32, u32); 2] {
    [
        (Aabb3::new(n.left_min.into(), n.left_max.into()), n.left_index, n.left_count),
        (Aabb3::new(n.right_min.into(), n.right_max.into()), n.right_index, n.right_count),
    ]
}

/// The leaves' primitive ranges of the tree at `root` in `nodes`, each with the boxes on
/// its path; `keep(box)` prunes a child (and what lies below it) when false.
fn leaves(
    nodes: &[GpuNode],
    root: u32,
    keep: &dyn Fn(&Aabb3) -> bool,
) -> Vec<(std::ops::Range<u32>, Vec<Aabb3>)> {
    let mut out = Vec::new();
    let mut stack = vec![(root, Vec::new())];
    while let Some((i, path)) = stack.pop() {
        for (b, index, count) in children(&nodes[i as usize]) {
            if !b.is_valid() || !keep(&b) {
                continue;
            }
            let mut p = path.clone();
            p.push(b);
            if count == 0 {
                assert!(index > i && (index as usize) < nodes.len(), "child {index} of {i}");
                stack.push((index, p));
            } else {
                out.push((index..index + count, p));
            }
        }
    }
    out
}

fn triangle(t: &GpuTriangle) -> Triangle {
    Triangle::new(t.v0.into(), t.v1.into(), t.v2.into())
}

fn object_from_world(rows: &[[f32; 4]; 3]) -> Affine3A {
    Affine3A::from_cols_array(&[
        rows[0][0], rows[1][0], rows[2][0], rows[0][1], rows[1][1], rows[2][1], rows[0][2], rows[1][2],
        rows[2][2], rows[0][3], rows[1][3], rows[2][3],
    ])
}

/// The closest hit over the GPU arrays as (instance, triangle, t): every triangle of every
/// leaf `keep` lets through, in each instance's object space.
fn walk(gpu: &GpuScene, ray: &Ray, prune: bool) -> Option<(u32, u32, f32)> {
    let slack = |b: &Aabb3, r: &Ray| {
        let grown =
            Aabb3::new(b.min - (b.extent() + Vec3::ONE) * 1e-4, b.max + (b.extent() + Vec3::ONE) * 1e-4);
        r.intersect_aabb(&grown, r.t_max).is_some()
    };
    let mut best: Option<(u32, u32, f32)> = None;
    for (range, _) in leaves(&gpu.tlas_nodes, 0, &|b| !prune || slack(b, ray)) {
        for inst in &gpu.instances[range.start as usize..range.end as usize] {
            let m = object_from_world(&inst.object_from_world);
            let local = if inst.instance == GpuScene::OWN_INSTANCE {
                *ray
            } else {
                Ray::with_range(
                    m.transform_point3(ray.origin),
                    m.transform_vector3(ray.direction()),
                    ray.t_min,
                    ray.t_max,
                )
            };
            for (tris, _) in leaves(&gpu.blas_nodes, inst.root, &|b| !prune || slack(b, &local)) {
                for t in &gpu.triangles[tris.start as usize..tris.end as usize] {
                    let t_max = best.map_or(ray.t_max, |b| b.2);
                    if let Some(h) = triangle(t).intersect(&local, t_max) {
                        let instance =
                            if inst.instance == GpuScene::OWN_INSTANCE { t.instance } else { inst.instance };
                        best = Some((instance, t.triangle, h.t));
                    }
                }
            }
        }
    }
    best
}

/// A scene of `meshes` random meshes, some placed once (merged), one placed `copies` more
/// times (copied into the merged BLAS while cheap, instanced past the budget: many copies
/// of it keep the instance records in the layout), under turns, scales and moves.
fn scene(seed: u64, meshes: usize, copies: usize, bake: bool) -> Scene {
    let mut rng = accel_core::generate::SplitMix64::new(seed);
    // Möller–Trumbore: the test the GPU walk (and this file's `walk`) runs.
    let mut builder =
        SceneBuilder::new(BuildParams::sah()).with_baking(bake).with_intersector(Intersector::MollerTrumbore);
    let mut ids = Vec::new();
    for k in 0..meshes {
        let m =
            accel_core::generate::terrain(2 + (rng.next_u64() % 6) as u32, 2.0 + k as f32, rng.next_u64());
        ids.push(builder.add_mesh(&m.vertices, &m.indices).unwrap());
    }
    let place = |rng: &mut accel_core::generate::SplitMix64| {
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(rng.range(0.5, 2.0)),
            Quat::from_rotation_y(rng.range(0.0, 6.0)) * Quat::from_rotation_x(rng.range(-1.0, 1.0)),
            Vec3::new(rng.range(-8.0, 8.0), rng.range(-2.0, 2.0), rng.range(-8.0, 8.0)),
        )
    };
    for &id in &ids {
        let m = if rng.next_u64().is_multiple_of(3) { Affine3A::IDENTITY } else { place(&mut rng) };
        builder.add_instance(id, m).unwrap();
    }
    for _ in 0..copies {
        let m = place(&mut rng);
        builder.add_instance(ids[0], m).unwrap();
    }
    builder.build().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(40)))]

    #[test]
    fn the_gpu_layout_walks_to_the_brute_force_hits(
        seed in any::<u64>(),
        meshes in 1usize..6,
        copies in 0usize..12,
        bake in any::<bool>(),
        rays in proptest::collection::vec(ray(12.0), 1..40),
    ) {
        let scene = scene(seed, meshes, copies, bake);
        let gpu = GpuScene::new(&scene);
        let left_out = Triangle::new(Vec3::NAN, Vec3::NAN, Vec3::NAN);
        let meshes: Vec<Vec<Triangle>> = scene
            .meshes()
            .iter()
            .map(|m| (0..m.triangle_count() as u32).map(|t| m.triangle(t).unwrap_or(left_out)).collect())
            .collect();
        let twin = reference::Scene::new(&meshes, scene.instances(), scene.meshes()[0].intersector()).with_baked(&scene);
        // The same hit, or a tie: another triangle at the very same distance (a shared
        // edge), which the walks' orders decide.
        let same = |a: Option<(u32, u32, f32)>, b: Option<(u32, u32, f32)>| match (a, b) {
            (Some(x), Some(y)) => x == y || x.2 == y.2,
            (x, y) => x == y,
        };
        // Random rays, and rays aimed from outside the scene at a point on each instance
        // (the middle of one of its triangles), which they hit unless they graze it.
        let aimed: Vec<Ray> = scene
            .instances()
            .iter()
            .zip(&rays)
            .filter_map(|(i, r)| {
                let mesh = &scene.meshes()[i.mesh.0 as usize];
                let t = (0..mesh.triangle_count() as u32).find_map(|t| mesh.triangle(t))?;
                let target = i.world_from_object.transform_point3(t.centroid());
                Some(Ray::new(target - r.direction() * 40.0, r.direction()))
            })
            .collect();
        let mut hits = 0;
        for r in rays.iter().chain(&aimed) {
            let all = walk(&gpu, r, false);
            hits += usize::from(all.is_some());
            let want = twin.closest_hit(r).map(|h| (h.instance.0, h.hit.triangle, h.hit.t));
            prop_assert!(same(all, want), "every triangle, walked in the GPU arrays: {:?} vs {:?}", all, want);
            let pruned = walk(&gpu, r, true);
            prop_assert!(same(pruned, all), "pruned by the node boxes: {:?} vs {:?}", pruned, all);
        }
        prop_assert!(hits > 0, "no ray hit: the test would test nothing");
        // Every leaf's primitives lie in every box on its path.
        for (range, path) in leaves(&gpu.blas_nodes, 0, &|_| true).into_iter().chain(
            gpu.instances.iter().flat_map(|i| leaves(&gpu.blas_nodes, i.root, &|_| true)),
        ) {
            for t in &gpu.triangles[range.start as usize..range.end as usize] {
                let b = triangle(t).bounds();
                prop_assert!(path.iter().all(|p| p.contains_aabb(&b)));
            }
        }
    }
}

#[test]
fn an_empty_scene_and_a_lone_triangle_flatten() {
    let empty = GpuScene::new(&SceneBuilder::new(BuildParams::sah()).build().unwrap());
    assert_eq!((empty.tlas_nodes.len(), empty.instances.len(), empty.triangles.len()), (1, 0, 0));
    assert!(children(&empty.tlas_nodes[0]).iter().all(|(b, _, _)| !b.is_valid()));
    let mut b = SceneBuilder::new(BuildParams::sah());
    let tri = b.add_mesh(&[Vec3::ZERO, Vec3::X, Vec3::Y], &[[0, 1, 2]]).unwrap();
    b.add_instance(tri, Affine3A::from_translation(Vec3::Z)).unwrap();
    let gpu = GpuScene::new(&b.build().unwrap());
    let down = Ray::new(Vec3::new(0.2, 0.2, 3.0), -Vec3::Z);
    assert_eq!(walk(&gpu, &down, true), Some((0, 0, 2.0)));
    assert_eq!(std::mem::size_of::<GpuTriangle>(), 48);
    assert_eq!(std::mem::size_of::<accel_core::GpuInstance>(), 64);
}
