//! Moving scenes: refit of every level keeps the trees valid and the queries exact; the
//! update policies do what they say; SAH growth measures decay.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::{SplitMix64, icosphere, random_boxes};
use accel_core::{
    Aabb3, Affine3A, BuildParams, EntityTlas, InstanceId, Intersector, MeshId, Ray, SceneBuilder, Triangle,
    TriangleBlas, UpdateAction, UpdatePolicy, Vec3, reference,
};
use common::{all_params, assert_same_closest, boxes, point, ray, sorted, triangles, usable_bounds};
use proptest::prelude::*;

/// Moves every box by its own offset; some boxes become NaN (and must then be ignored).
fn moved_boxes(bounds: &[Aabb3], offsets: &[Vec3], poison: usize) -> Vec<Aabb3> {
    bounds
        .iter()
        .enumerate()
        .map(|(i, b)| {
            if poison > 0 && i % 11 == poison % 11 {
                return Aabb3::new(Vec3::splat(f32::NAN), Vec3::ONE);
            }
            let o = offsets.get(i % offsets.len().max(1)).copied().unwrap_or(Vec3::ZERO);
            Aabb3::new(b.min + o, b.max + o * 1.5)
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(128), ..ProptestConfig::default() })]

    #[test]
    fn refitted_tlas_stays_valid_and_exact(
        bounds in boxes(),
        offsets in proptest::collection::vec(point(), 1..8),
        poison in 0usize..3,
        probes in proptest::collection::vec((point(), point()), 1..16),
    ) {
        for params in all_params() {
            let mut tlas = EntityTlas::build(&bounds, &params.for_boxes()).unwrap();
            prop_assert_eq!(tlas.bvh().sah_growth(), 1.0);
            let moved = moved_boxes(&bounds, &offsets, poison);
            let before = tlas.bvh().nodes().len();
            tlas.refit(&moved).unwrap();
            prop_assert_eq!(tlas.bvh().nodes().len(), before, "refit must keep the topology");
            tlas.bvh().validate(&moved).unwrap();
            prop_assert!(tlas.bounds_ok(&moved));
            for (a, b) in &probes {
                let q = Aabb3::from_segment(*a, *b);
                prop_assert_eq!(sorted(tlas.iter(q).collect()), reference::EntityTlas::new(&moved).query(q));
                prop_assert_eq!(sorted(tlas.iter(*a).collect()), reference::EntityTlas::new(&moved).query(*a));
            }
        }
    }

    #[test]
    fn refitted_blas_stays_valid_and_exact(
        tris in triangles(),
        shift in point(),
        rays in proptest::collection::vec(ray(1.0), 1..24),
    ) {
        for params in all_params() {
            for intersector in [Intersector::MollerTrumbore, Intersector::Watertight] {
                let mut blas = TriangleBlas::from_triangles(&tris, &params).unwrap().with_intersector(intersector);
                // Every triangle moves differently: a shear that depends on its index.
                let moved: Vec<Triangle> = tris
                    .iter()
                    .enumerate()
                    .map(|(i, t)| {
                        let o = shift * (i % 5) as f32 * 0.3;
                        Triangle::new(t.v0 + o, t.v1 + o * 0.5, t.v2 - o)
                    })
                    .collect();
                blas.refit(&moved).unwrap();
                // Triangles excluded at build stay out; the tree must still bound the rest.
                let built = usable_bounds(&tris);
                let now: Vec<Aabb3> = moved.iter().zip(&built).map(|(t, b)| if b.is_valid() && t.is_usable() { t.bounds() } else { Aabb3::EMPTY }).collect();
                blas.bvh().validate(&now).unwrap();
                // The reference sees what the BLAS holds: moved triangles that were usable at build.
                let visible: Vec<Triangle> = moved.iter().zip(&built).map(|(t, b)| if b.is_valid() { *t } else { Triangle::new(Vec3::NAN, Vec3::NAN, Vec3::NAN) }).collect();
                for r in &rays {
                    assert_same_closest(&visible, &blas, r)?;
                }
            }
        }
    }

    #[test]
    fn moving_instances_keep_scene_queries_exact(
        seeds in proptest::collection::vec(0u64..1000, 1..16),
        frame_seed in 0u64..1000,
        policy in prop_oneof![Just(UpdatePolicy::Rebuild), Just(UpdatePolicy::Refit), (1.0f64..2.0).prop_map(|g| UpdatePolicy::Auto { max_sah_growth: g })],
    ) {
        let sphere = icosphere(1).triangles();
        let mut builder = SceneBuilder::new(BuildParams::sah());
        let mesh = builder.add_triangles(&sphere).unwrap();
        let place = |seed: u64| {
            let mut r = SplitMix64::new(seed);
            Affine3A::from_translation(Vec3::new(r.range(-10.0, 10.0), r.range(-10.0, 10.0), r.range(-10.0, 10.0)))
                * Affine3A::from_scale(Vec3::splat(r.range(0.5, 2.0)))
        };
        for &s in &seeds {
            builder.add_instance(mesh, place(s)).unwrap();
        }
        let mut scene = builder.build().unwrap();
        let moved: Vec<Affine3A> = seeds.iter().map(|&s| place(s.wrapping_mul(31).wrapping_add(frame_seed))).collect();
        let report = scene.update_instances(&moved, policy).unwrap();
        match policy {
            UpdatePolicy::Rebuild => prop_assert_eq!(report.action, UpdateAction::Rebuilt),
            UpdatePolicy::Refit => prop_assert_eq!(report.action, UpdateAction::Refitted),
            UpdatePolicy::Auto { max_sah_growth } => prop_assert!(report.sah_growth <= max_sah_growth || report.action == UpdateAction::Rebuilt),
        }
        let bounds: Vec<Aabb3> = scene.instances().iter().map(|i| i.world_bounds).collect();
        scene.tlas().bvh().validate(&bounds).unwrap();
        let mut rng = SplitMix64::new(frame_seed);
        let library = vec![sphere.clone()];
        for _ in 0..64 {
            let ray = Ray::new(Vec3::new(rng.range(-15.0, 15.0), rng.range(-15.0, 15.0), rng.range(-15.0, 15.0)), rng.unit_vector());
            let got = scene.closest_hit(&ray);
            let want = reference::Scene::new(&library, scene.instances(), scene.meshes()[0].intersector()).closest_hit(&ray);
            // Random rays on a closed mesh almost never graze. Two instances placed
            // identically (equal seeds) tie exactly: the same t and triangle, either instance.
            prop_assert_eq!(got.map(|h| (h.hit.t, h.hit.triangle)), want.map(|h| (h.hit.t, h.hit.triangle)));
            if let (Some(g), Some(w)) = (got, want) {
                prop_assert!(g.instance == w.instance || moved[g.instance.index()] == moved[w.instance.index()]);
            }
        }
    }
}

/// A small helper trait so the proptest can check the refitted root against the boxes.
trait BoundsOk {
    fn bounds_ok(&self, boxes: &[Aabb3]) -> bool;
}

impl BoundsOk for EntityTlas {
    fn bounds_ok(&self, boxes: &[Aabb3]) -> bool {
        let root = self.bvh().bounds();
        let built_valid: Vec<usize> = self.bvh().indices().iter().map(|&i| i as usize).collect();
        built_valid.iter().all(|&i| !boxes[i].is_valid() || root.contains_aabb(&boxes[i]))
    }
}

#[test]
fn auto_policy_refits_until_the_tree_decays_then_rebuilds() {
    let n = 5000;
    let mut boxes = random_boxes(n, 100.0, 1.0, 3);
    let mut rng = SplitMix64::new(4);
    let velocity: Vec<Vec3> = (0..n).map(|_| rng.unit_vector() * rng.range(0.0, 2.0)).collect();
    let mut tlas = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap();
    let mut actions = Vec::new();
    for _ in 0..40 {
        for (b, v) in boxes.iter_mut().zip(&velocity) {
            *b = Aabb3::new(b.min + *v, b.max + *v);
        }
        let r = tlas.update(&boxes, UpdatePolicy::Auto { max_sah_growth: 1.25 }).unwrap();
        assert!(r.sah_growth <= 1.25 + 1e-9, "auto left the tree at growth {}", r.sah_growth);
        actions.push(r.action);
        tlas.bvh().validate(&boxes).unwrap();
    }
    let rebuilds = actions.iter().filter(|a| **a == UpdateAction::Rebuilt).count();
    assert!(rebuilds >= 1, "drifting boxes must trigger a rebuild");
    assert!(rebuilds < actions.len() / 2, "most frames should be refits ({rebuilds} rebuilds)");
    // A plain refit over the same motion decays well past the threshold.
    let mut boxes = random_boxes(n, 100.0, 1.0, 3);
    let mut refit_only = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap();
    for _ in 0..40 {
        for (b, v) in boxes.iter_mut().zip(&velocity) {
            *b = Aabb3::new(b.min + *v, b.max + *v);
        }
        assert_eq!(refit_only.update(&boxes, UpdatePolicy::Refit).unwrap().action, UpdateAction::Refitted);
    }
    assert!(refit_only.bvh().sah_growth() > 1.5, "growth {}", refit_only.bvh().sah_growth());
    assert!(EntityTlas::build(&boxes[..10], &BuildParams::sah()).unwrap().refit(&boxes).is_err());
}

#[test]
fn refit_mesh_moves_instances_with_their_mesh() {
    let sphere = icosphere(2).triangles();
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let mesh = builder.add_triangles(&sphere).unwrap();
    builder.add_instance(mesh, Affine3A::from_translation(Vec3::new(10.0, 0.0, 0.0))).unwrap();
    builder.add_instance(mesh, Affine3A::from_translation(Vec3::new(-10.0, 0.0, 0.0))).unwrap();
    let mut scene = builder.build().unwrap();
    // The mesh doubles in size: rays that missed now hit, at the new surface.
    let grown: Vec<Triangle> =
        sphere.iter().map(|t| Triangle::new(t.v0 * 2.0, t.v1 * 2.0, t.v2 * 2.0)).collect();
    let ray = Ray::new(Vec3::new(10.0, 1.5, 20.0), -Vec3::Z);
    assert!(scene.closest_hit(&ray).is_none());
    scene.refit_mesh(mesh, &grown, UpdatePolicy::Refit).unwrap();
    let hit = scene.closest_hit(&ray).unwrap();
    assert_eq!(hit.instance, InstanceId(0));
    let want = reference::Scene::new(&[grown], scene.instances(), scene.meshes()[0].intersector())
        .closest_hit(&ray)
        .unwrap();
    assert_eq!(hit.hit, want.hit);
    assert!(scene.refit_mesh(MeshId(7), &sphere, UpdatePolicy::Refit).is_err());
}

/// An entity left out of the build for an invalid box is found once its box is valid,
/// under every policy: the update builds afresh instead of refitting a tree without it.
#[test]
fn an_entity_that_becomes_valid_is_found_under_every_policy() {
    use accel_core::{Aabb3, BuildParams, EntityTlas, UpdateAction, UpdatePolicy, Vec3};
    let mut boxes: Vec<Aabb3> =
        (0..20).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5))).collect();
    boxes[7] = Aabb3::new(Vec3::NAN, Vec3::ONE);
    for policy in [UpdatePolicy::Refit, UpdatePolicy::Auto { max_sah_growth: 1.3 }, UpdatePolicy::Rebuild] {
        let mut tlas = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap();
        assert!(tlas.iter(Vec3::splat(7.25)).next().is_none());
        let mut moved = boxes.clone();
        moved[7] = Aabb3::new(Vec3::splat(7.0), Vec3::splat(7.5));
        let report = tlas.update(&moved, policy).unwrap();
        assert_eq!(tlas.iter(Vec3::splat(7.25)).collect::<Vec<_>>(), [7], "{policy:?}");
        tlas.bvh().validate(&moved).unwrap();
        if policy != UpdatePolicy::Rebuild {
            assert_eq!(report.action, UpdateAction::Resized, "{policy:?}");
        }
        // Nothing left out any more: the next refit is a refit.
        assert_eq!(tlas.update(&moved, UpdatePolicy::Refit).unwrap().action, UpdateAction::Refitted);
    }
}
