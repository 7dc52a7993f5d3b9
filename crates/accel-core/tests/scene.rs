//! Scenes: world-space ray queries over instanced meshes equal the brute-force twin, BLASes
//! are built once per mesh, and transforms carry rays without renormalising.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::{icosphere, terrain};
use accel_core::{
    Aabb3, Affine3A, BuildParams, Capsule, InstanceId, Intersector, MeshId, QueryStats, Ray, SceneBuilder,
    SceneStats, SceneTriangle, Triangle, Vec3, reference,
};
use common::grazing;
use glam::Quat;
use proptest::prelude::*;

fn mesh_library() -> Vec<Vec<Triangle>> {
    vec![
        icosphere(1).triangles(),
        terrain(6, 4.0, 3).triangles(),
        vec![Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y), Triangle::new(Vec3::ZERO, Vec3::Y, Vec3::Z)],
    ]
}

fn transform() -> impl Strategy<Value = Affine3A> {
    let scale = prop_oneof![
        4 => (0.3f32..3.0, 0.3f32..3.0, 0.3f32..3.0).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
        1 => Just(Vec3::new(-1.0, 1.0, 1.0)), // a mirror
        1 => Just(Vec3::splat(1.0)),
        1 => Just(Vec3::new(1.0, 0.0, 1.0)), // singular: never hit
    ];
    let axis =
        (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z + 1.5).normalize());
    (scale, axis, 0.0f32..6.3, (-6.0f32..6.0, -6.0f32..6.0, -6.0f32..6.0)).prop_map(
        |(s, axis, angle, (x, y, z))| {
            Affine3A::from_scale_rotation_translation(
                s,
                Quat::from_axis_angle(axis, angle),
                Vec3::new(x, y, z),
            )
        },
    )
}

fn direction() -> impl Strategy<Value = Vec3> {
    let c = prop_oneof![3 => -1.0f32..1.0, 1 => Just(0.0f32), 1 => Just(-0.0f32)];
    (c.clone(), c.clone(), c)
        .prop_map(|(x, y, z)| Vec3::new(x, y, z))
        .prop_map(|d| if d == Vec3::ZERO { Vec3::X } else { d })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(128), ..ProptestConfig::default() })]

    #[test]
    fn scene_rays_equal_brute_force(
        placements in proptest::collection::vec((0u32..3, transform()), 0..24),
        rays in proptest::collection::vec(((-8.0f32..8.0, -8.0f32..8.0, -8.0f32..8.0), direction(), prop_oneof![Just(f32::INFINITY), 0.5f32..20.0]), 1..40),
        median in any::<bool>(),
        watertight in any::<bool>(),
        tlas_leaf in prop_oneof![2 => Just(1u32), 1 => 2u32..=8],
    ) {
        let library = mesh_library();
        let params = if median { BuildParams::median() } else { BuildParams::sah() };
        let intersector = if watertight { Intersector::Watertight } else { Intersector::MollerTrumbore };
        // The instance walk against its twin, bit for bit: a merged BLAS of baked
        // instances answers in world space, and tests/baked.rs holds it to this walk.
        // TLAS leaves of one instance (the default: a lane's test is its instance's) and
        // of several (each instance's box tested in its lane).
        let mut builder = SceneBuilder::new(params)
            .with_tlas_params(params.with_max_leaf_size(tlas_leaf))
            .with_intersector(intersector)
            .with_baking(false);
        for tris in &library {
            builder.add_triangles(tris).unwrap();
        }
        for (mesh, m) in &placements {
            builder.add_instance(MeshId(*mesh), *m).unwrap();
        }
        let scene = builder.build().unwrap();
        prop_assert_eq!(scene.blas_builds(), library.len());
        let bounds: Vec<_> = scene.instances().iter().map(|i| i.world_bounds).collect();
        scene.tlas().bvh().validate(&bounds).unwrap();
        for ((x, y, z), d, t_max) in rays {
            let ray = Ray::with_range(Vec3::new(x, y, z), d, 0.0, t_max);
            let got = scene.closest_hit(&ray);
            let want = reference::Scene::new(&library, scene.instances(), intersector).closest_hit(&ray);
            // World-space tolerance: transforms add their rounding to the triangle test's.
            let tol = |t: f32| (t.abs() + 20.0 / d.length()) * (1.0 / 32_768.0);
            let excusable = |w: &accel_core::SceneHit| { let w = w.hit; grazing(w.u, w.v) || ray.t_max - w.t <= tol(w.t) || w.t - ray.t_min <= tol(w.t) };
            match (got, want) {
                (None, None) => {}
                (Some(g), Some(w)) if (g.instance, g.hit.triangle) == (w.instance, w.hit.triangle) => {
                    prop_assert_eq!(g.hit, w.hit);
                }
                (Some(g), Some(w)) => {
                    prop_assert!(g.hit.t >= w.hit.t, "scene {:?} nearer than brute {:?}", g, w);
                    prop_assert!(g.hit.t - w.hit.t <= tol(w.hit.t) || excusable(&w), "scene {:?} vs brute {:?}", g, w);
                }
                (None, Some(w)) => prop_assert!(excusable(&w), "scene missed {:?} for {:?}", w, ray),
                (Some(g), None) => prop_assert!(false, "scene hit {:?} that brute force misses", g),
            }
            if let Some(g) = got {
                // The hit names its mesh, and its world triangle is the mesh's input
                // triangle carried by the instance, with the hit point on it.
                let instance = scene.instance(g.instance).unwrap();
                prop_assert_eq!(g.mesh, instance.mesh);
                let world = scene.triangle(g.scene_triangle()).unwrap();
                let input = library[g.mesh.index()][g.hit.triangle as usize];
                prop_assert_eq!(world, input.transformed(&instance.world_from_object));
                let off = world.distance_squared_to_point(ray.at(g.hit.t)).sqrt() as f32;
                prop_assert!(off <= tol(g.hit.t) * d.length(), "hit point {} off its triangle", off);
            }
            let any = scene.any_hit(&ray).is_some();
            let brute_any = reference::Scene::new(&library, scene.instances(), intersector).any_hit(&ray).is_some();
            if any != brute_any {
                prop_assert!(!any, "scene any-hit found what brute force does not");
                prop_assert!(want.is_some_and(|w| excusable(&w)), "scene any-hit missed for {:?}", ray);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(64), ..ProptestConfig::default() })]

    /// Shape queries on a scene find exactly the world triangles brute force finds (each
    /// instance's triangles carried into world space and tested there), in every form, with
    /// mirrored and singular placements among them.
    #[test]
    fn scene_shape_queries_equal_brute_force(
        placements in proptest::collection::vec((0u32..3, transform()), 0..10),
        probes in proptest::collection::vec(((-8.0f32..8.0, -8.0f32..8.0, -8.0f32..8.0), (0.0f32..4.0, 0.0f32..4.0, 0.0f32..4.0), (-8.0f32..8.0, -8.0f32..8.0, -8.0f32..8.0), 0.0f32..2.0), 1..12),
    ) {
        let library = mesh_library();
        let mut builder = SceneBuilder::new(BuildParams::sah());
        for tris in &library {
            builder.add_triangles(tris).unwrap();
        }
        for (mesh, m) in &placements {
            builder.add_instance(MeshId(*mesh), *m).unwrap();
        }
        let scene = builder.build().unwrap();
        let twin = reference::Scene::new(&library, scene.instances(), Intersector::default());
        let mut out = vec![SceneTriangle::default(); 4096];
        for ((x, y, z), (w, h, d), (ex, ey, ez), r) in probes {
            let corner = Vec3::new(x, y, z);
            let boxed = Aabb3::new(corner, corner + Vec3::new(w, h, d));
            let capsule = Capsule::new(corner, Vec3::new(ex, ey, ez), r);
            let sorted = |mut v: Vec<SceneTriangle>| { v.sort(); v };
            let want = twin.query(boxed);
            let r = scene.query(boxed, &mut out);
            prop_assert!(!r.truncated);
            prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
            let mut via_callback = Vec::new();
            scene.for_each(boxed, |t| via_callback.push(t));
            prop_assert_eq!(sorted(via_callback), want.clone());
            let mut stats = SceneStats::<QueryStats, QueryStats>::default();
            let via_iter: Vec<SceneTriangle> = scene.iter_with_stats(boxed, &mut stats).collect();
            prop_assert_eq!(stats.blas.candidates as usize, via_iter.len());
            prop_assert_eq!(sorted(via_iter), want);
            prop_assert_eq!(sorted(scene.iter(&capsule).collect()), twin.query(capsule));
            prop_assert_eq!(sorted(scene.iter(corner).collect()), twin.query(corner));
            // A slice too small is filled and says so.
            let all = twin.query(capsule.envelope());
            if !all.is_empty() {
                let r = scene.query(capsule.envelope(), &mut out[..all.len() - 1]);
                prop_assert_eq!((r.count, r.truncated), (all.len() - 1, true));
            }
        }
    }
}

#[test]
fn a_mesh_is_built_once_however_many_instances_use_it() {
    let sphere = icosphere(2);
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let a = builder.add_mesh(&sphere.vertices, &sphere.indices).unwrap();
    let b = builder.add_triangles(&terrain(4, 1.0, 1).triangles()).unwrap();
    for i in 0..500 {
        let mesh = if i % 3 == 0 { b } else { a };
        builder.add_instance(mesh, Affine3A::from_translation(Vec3::new(i as f32 * 3.0, 0.0, 0.0))).unwrap();
    }
    let scene = builder.build().unwrap();
    assert_eq!(scene.blas_builds(), 2);
    assert_eq!(scene.instances().len(), 500);
    assert_eq!(scene.instanced_triangle_count(), 167 * 32 + 333 * 320);
    // Instances share the BLAS rather than copying it.
    assert!(std::sync::Arc::ptr_eq(&scene.meshes()[0], &scene.meshes()[a.index()]));
    assert!(SceneBuilder::new(BuildParams::sah()).add_instance(MeshId(0), Affine3A::IDENTITY).is_err());
}

#[test]
fn transformed_rays_keep_t_comparable_across_instances() {
    // The same unit quad, scaled by 4 and by 0.5, at different depths along -z.
    let quad = [
        Triangle::new(Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0)),
        Triangle::new(Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0)),
    ];
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let m = builder.add_triangles(&quad).unwrap();
    builder
        .add_instance(
            m,
            Affine3A::from_scale_rotation_translation(
                Vec3::splat(4.0),
                Quat::IDENTITY,
                Vec3::new(0.0, 0.0, -10.0),
            ),
        )
        .unwrap();
    builder
        .add_instance(
            m,
            Affine3A::from_scale_rotation_translation(
                Vec3::splat(0.5),
                Quat::IDENTITY,
                Vec3::new(0.0, 0.0, -6.0),
            ),
        )
        .unwrap();
    let scene = builder.build().unwrap();
    let ray = Ray::new(Vec3::new(0.1, 0.1, 0.0), Vec3::new(0.0, 0.0, -2.0));
    let hit = scene.closest_hit(&ray).unwrap();
    // t is in units of the world direction (length 2): the small quad at z = -6 is hit at t = 3.
    assert_eq!((hit.instance, hit.hit.t), (InstanceId(1), 3.0));
    let past = Ray::new(Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 0.0, -1.0));
    assert_eq!(scene.closest_hit(&past).map(|h| (h.instance, h.hit.t)), Some((InstanceId(0), 10.0)));
    assert!(scene.any_hit(&ray).is_some());
    assert!(scene.any_hit(&Ray::with_range(ray.origin, ray.direction(), 0.0, 2.9)).is_none());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(48), ..ProptestConfig::default() })]

    /// Instances that come and go: after each `set_instances` (any count, any policy) the
    /// scene answers rays as its twin over the new instances does, the TLAS holds exactly
    /// them, and a placement of a mesh the scene lacks changes nothing.
    #[test]
    fn instances_that_come_and_go_answer_as_the_twin(
        steps in proptest::collection::vec((proptest::collection::vec((0u32..3, transform()), 0..10), 0u8..3), 1..5),
        rays in proptest::collection::vec(((-8.0f32..8.0, -8.0f32..8.0, -8.0f32..8.0), direction()), 1..24),
    ) {
        let library = mesh_library();
        // Bit for bit against the twin: the instance walk (see scene_rays_equal_brute_force).
        let mut builder = SceneBuilder::new(BuildParams::sah()).with_baking(false);
        for tris in &library {
            builder.add_triangles(tris).unwrap();
        }
        let mut scene = builder.build().unwrap();
        for (placements, p) in steps {
            let placements: Vec<(MeshId, Affine3A)> = placements.into_iter().map(|(m, t)| (MeshId(m), t)).collect();
            let policy = [accel_core::UpdatePolicy::Refit, accel_core::UpdatePolicy::Rebuild, accel_core::UpdatePolicy::Auto { max_sah_growth: 1.3 }][p as usize];
            let before = scene.instances().len();
            let report = scene.set_instances(&placements, policy).unwrap();
            prop_assert_eq!(scene.instances().len(), placements.len());
            if before != placements.len() {
                prop_assert_eq!(report.action, accel_core::UpdateAction::Resized);
            }
            let bounds: Vec<_> = scene.instances().iter().map(|i| i.world_bounds).collect();
            scene.tlas().bvh().validate(&bounds).unwrap();
            let twin = reference::Scene::new(&library, scene.instances(), Intersector::default());
            for ((x, y, z), d) in &rays {
                let ray = Ray::new(Vec3::new(*x, *y, *z), *d);
                let (got, want) = (scene.closest_hit(&ray), twin.closest_hit(&ray));
                prop_assert_eq!(got.map(|h| h.hit.t), want.map(|h| h.hit.t), "{:?}", ray);
            }
        }
        let unknown = scene.set_instances(&[(MeshId(7), Affine3A::IDENTITY)], accel_core::UpdatePolicy::Refit);
        prop_assert_eq!(unknown, Err(accel_core::UpdateError::UnknownMesh(MeshId(7))));
    }
}
