//! Baked scenes: meshes placed once (and those placed several times whose copies are
//! cheap) are merged into one BLAS for the ray queries, and every ray query answers as the
//! instance walk does — the same instance, mesh and input triangle, each hit a real hit of
//! its triangle (in the world or in object space), of hits within a rounding of each other
//! either — built, moved, replaced and refitted, one ray at a time and in batches;
//! instances an update moved are kept instanced.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::{
    Affine3A, BuildParams, Intersector, MeshId, NodeRecorder, Ray, Scene, SceneBuilder, SceneHit, SceneStats,
    Triangle, UpdatePolicy, Vec3, reference,
};
use glam::Quat;
use proptest::prelude::*;

/// A placement: the identity (what is baked), a turn and a shift, or quarter turns with
/// a uniform scale (a lone instance placed so keeps its mesh's tree, refitted).
fn placement() -> impl Strategy<Value = Affine3A> {
    prop_oneof![
        3 => Just(Affine3A::IDENTITY),
        1 => (0.0f32..6.3, -2.0f32..2.0).prop_map(|(a, x)| {
            Affine3A::from_rotation_translation(Quat::from_rotation_y(a), Vec3::new(x, 0.5, -x))
        }),
        1 => (0u8..4, prop_oneof![Just(1.0f32), Just(0.5), Just(3.0)], -2.0f32..2.0).prop_map(|(k, s, x)| {
            let turn = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2 * f32::from(k));
            // A quarter turn's matrix as exact zeros and ones, as files write them.
            let exact = glam::Mat3::from_quat(turn).to_cols_array().map(|v| v.round());
            Affine3A::from_mat3_translation(glam::Mat3::from_cols_array(&exact) * s, Vec3::new(x, -x, 0.25))
        }),
    ]
}

/// Meshes (random and degenerate triangles, some empty) and, for each, 0 to 2 placements:
/// a mesh placed twice is copied into the merged BLAS or kept instanced, as its copies'
/// cost decides.
fn world() -> impl Strategy<Value = Vec<(Vec<Triangle>, Vec<Affine3A>)>> {
    let mesh = (common::triangles(), proptest::collection::vec(placement(), 0..3))
        .prop_map(|(tris, placed)| (tris.into_iter().take(40).collect(), placed));
    proptest::collection::vec(mesh, 1..8)
}

fn build(world: &[(Vec<Triangle>, Vec<Affine3A>)], bake: bool, intersector: Intersector) -> Scene {
    let mut builder = SceneBuilder::new(BuildParams::sah()).with_intersector(intersector).with_baking(bake);
    for (tris, _) in world {
        builder.add_triangles(tris).unwrap();
    }
    for (k, (_, placed)) in world.iter().enumerate() {
        for m in placed {
            builder.add_instance(MeshId(k as u32), *m).unwrap();
        }
    }
    builder.build().unwrap()
}

/// Instances the baking rule takes: placements of meshes placed once, and every placement
/// of a mesh placed several times while the copies stay within budget (cheapest first,
/// the copies beyond each mesh's first adding up to at most the scene's own triangles),
/// each not `moved` since placed and with a box — unless the meshes placed once come to
/// one instance placed with the identity and the copies hold fewer than a quarter of its
/// triangles (or there are none): then nothing.
fn expected_baked(
    world: &[(Vec<Triangle>, Vec<Affine3A>)],
    placements: &[(MeshId, Affine3A)],
    moved: &[bool],
) -> usize {
    let mut uses = vec![0u64; world.len()];
    for (mesh, _) in placements {
        uses[mesh.index()] += 1;
    }
    let eligible = |(mesh, m): &(MeshId, Affine3A), moved: bool| {
        !moved
            && common::usable_bounds(&world[mesh.index()].0)
                .iter()
                .any(|b| b.is_valid() && b.transformed(m).is_valid())
    };
    // A mesh placed several times is copied only if all its placements can be, and then
    // by what its copies add, fewest first, within the scene's own triangle count.
    let mut all_eligible = vec![true; world.len()];
    for (p, &moved) in placements.iter().zip(moved) {
        all_eligible[p.0.index()] &= eligible(p, moved);
    }
    let own: u64 = world.iter().map(|(tris, _)| tris.len() as u64).sum();
    let mut several: Vec<(u64, usize)> = (0..world.len())
        .filter(|&k| uses[k] > 1 && all_eligible[k])
        .map(|k| ((uses[k] - 1) * world[k].0.len() as u64, k))
        .collect();
    several.sort();
    let (mut copied, mut added) = (vec![false; world.len()], 0);
    for (extra, k) in several {
        if added + extra > own {
            break;
        }
        added += extra;
        copied[k] = true;
    }
    let taken: Vec<&(MeshId, Affine3A)> = placements
        .iter()
        .zip(moved)
        .filter(|(p, moved)| (uses[p.0.index()] == 1 || copied[p.0.index()]) && eligible(p, **moved))
        .map(|(p, _)| p)
        .collect();
    let once: Vec<&&(MeshId, Affine3A)> = taken.iter().filter(|p| uses[p.0.index()] == 1).collect();
    let copies: u64 =
        taken.iter().filter(|p| uses[p.0.index()] > 1).map(|p| world[p.0.index()].0.len() as u64).sum();
    // A lone instance placed with the identity is baked only with copies of at least a
    // quarter of its triangles; otherwise nothing is.
    match once.as_slice() {
        [only] if only.1 == Affine3A::IDENTITY => {
            let own = world[only.0.index()].0.len() as u64;
            if copies > 0 && 4 * copies >= own { taken.len() } else { 0 }
        }
        _ => taken.len(),
    }
}

fn placements_of(world: &[(Vec<Triangle>, Vec<Affine3A>)]) -> Vec<(MeshId, Affine3A)> {
    world
        .iter()
        .enumerate()
        .flat_map(|(k, (_, placed))| placed.iter().map(move |m| (MeshId(k as u32), *m)))
        .collect()
}

/// `got` and `want` are the same hit, or — where two walks met triangles in another
/// order — hits that both really are (each triangle's own test gives its `t`, `u`, `v`)
/// and tie within the rounding of the triangle test (coplanar triangles round one point
/// to `t`s apart, and an exact box entry may prune the one that rounded low; the rule of
/// `common::assert_same_closest`). One walk may miss what the other finds only where
/// rounding decides: a grazing hit, or one at either end of the ray's range.
fn same(
    scene: &Scene,
    ray: &Ray,
    got: Option<SceneHit>,
    want: Option<SceneHit>,
) -> Result<(), TestCaseError> {
    if got == want {
        return Ok(());
    }
    let intersector = scene.meshes().first().map_or(Intersector::default(), |m| m.intersector());
    let world = |h: &SceneHit| scene.triangle(h.scene_triangle()).unwrap();
    // A hit is the triangle's own test: in the world (a baked triangle) or in its
    // instance's object space (one walked through the TLAS).
    let real = |h: &SceneHit| {
        let same = |t: Option<accel_core::TriangleHit>| {
            t.is_some_and(|t| (t.t, t.u, t.v) == (h.hit.t, h.hit.u, h.hit.v))
        };
        let instance = scene.instance(h.instance).unwrap();
        let object = scene.mesh(instance.mesh).unwrap().triangle(h.hit.triangle).unwrap();
        same(world(h).intersect_with(intersector, ray, f32::INFINITY))
            || same(object.intersect_with(intersector, &instance.object_ray(ray), f32::INFINITY))
    };
    // Transforms add their rounding to the triangle test's (as in tests/scene.rs), which a
    // ray meeting the triangle at a grazing angle stretches along itself by 1 / cos.
    let tolerance = |h: &SceneHit| {
        let placed = (h.hit.t.abs() + 20.0 / ray.direction().length()) * (1.0 / 32_768.0);
        let n = world(h).normal();
        let cos = ray.direction().normalize().dot(n.normalize()).abs();
        let stretch = if cos > 1e-6 { 1.0 / cos } else { f32::INFINITY };
        common::t_tolerance(&[world(h)], ray, h.hit.t).max(placed) * stretch
    };
    let excusable = |h: &SceneHit| {
        let tol = tolerance(h);
        common::grazing(h.hit.u, h.hit.v) || ray.t_max - h.hit.t <= tol || h.hit.t - ray.t_min <= tol
    };
    match (got, want) {
        (Some(g), Some(w)) => {
            prop_assert!(real(&g) && real(&w), "{:?} or {:?} is no hit of {:?}", g, w, ray);
            let tol = tolerance(&g).max(tolerance(&w));
            prop_assert!(
                (g.hit.t - w.hit.t).abs() <= tol || excusable(&g) || excusable(&w),
                "{:?} against {:?}",
                g,
                w
            );
        }
        (Some(h), None) | (None, Some(h)) => {
            prop_assert!(excusable(&h), "{:?} found by one walk only, {:?}", h, ray)
        }
        (None, None) => {}
    }
    Ok(())
}

/// Every ray query of `baked` against `instanced` (the same world, not baked).
fn check(baked: &Scene, instanced: &Scene, rays: &[Ray]) -> Result<(), TestCaseError> {
    prop_assert_eq!(instanced.baked_instances(), 0);
    for ray in rays {
        same(baked, ray, baked.closest_hit(ray), instanced.closest_hit(ray))?;
        let (a, b) = (baked.any_hit(ray), instanced.any_hit(ray));
        if a.is_some() != b.is_some() {
            same(baked, ray, a, b)?;
        }
        if let Some(h) = a {
            // The any-hit names a mesh its instance places.
            prop_assert_eq!(baked.instance(h.instance).unwrap().mesh, h.mesh);
        }
    }
    let mut batch = vec![None; rays.len()];
    baked.closest_hit_batch(rays, &mut batch);
    for (ray, got) in rays.iter().zip(&batch) {
        same(baked, ray, *got, baked.closest_hit(ray))?;
    }
    baked.any_hit_batch(rays, &mut batch);
    for (ray, got) in rays.iter().zip(&batch) {
        prop_assert_eq!(got.is_some(), baked.any_hit(ray).is_some(), "any batch {:?}", ray);
    }
    Ok(())
}

/// `scene` against its brute-force twin testing baked instances in world space
/// ([`reference::Scene::with_baked`]): the same triangle gives the same `t`, `u` and `v`,
/// bit for bit; another is a tie within the triangle test's rounding; a miss on either
/// side only where rounding decides (a grazing hit, or one at an end of the ray's range).
fn against_twin(scene: &Scene, meshes: &[Vec<Triangle>], rays: &[Ray]) -> Result<(), TestCaseError> {
    let intersector = scene.meshes().first().map_or(Intersector::default(), |m| m.intersector());
    let twin = reference::Scene::new(meshes, scene.instances(), intersector).with_baked(scene);
    for ray in rays {
        let (got, want) = (scene.closest_hit(ray), twin.closest_hit(ray));
        match (got, want) {
            (Some(g), Some(w)) if (g.instance, g.hit.triangle) == (w.instance, w.hit.triangle) => {
                prop_assert_eq!(g, w, "{:?}", ray);
            }
            _ => same(scene, ray, got, want)?,
        }
        if scene.any_hit(ray).is_some() != twin.any_hit(ray).is_some() {
            same(scene, ray, scene.any_hit(ray), twin.any_hit(ray))?;
        }
    }
    Ok(())
}

/// Random rays, and 4 × 4 tiles of nearly parallel rays (which the batch walks as packets).
fn rays() -> impl Strategy<Value = Vec<Ray>> {
    let tile = (common::point(), common::direction()).prop_map(|(eye, d)| {
        let eye = eye * 4.0 - d * 6.0;
        let (right, up) = d.normalize().any_orthonormal_pair();
        (0..16)
            .map(|i| Ray::new(eye, d.normalize() + (right * (i % 4) as f32 + up * (i / 4) as f32) * 0.002))
            .collect::<Vec<_>>()
    });
    (proptest::collection::vec(common::ray(1.0), 0..24), proptest::collection::vec(tile, 0..3)).prop_map(
        |(mut rays, tiles)| {
            rays.extend(tiles.into_iter().flatten());
            rays
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(96), ..ProptestConfig::default() })]

    #[test]
    fn baked_scenes_answer_as_their_instances_do(
        world in world(),
        rays in rays(),
        watertight in any::<bool>(),
        moves in proptest::collection::vec((any::<prop::sample::Index>(), placement()), 0..4),
        replaced in proptest::collection::vec((any::<prop::sample::Index>(), placement()), 0..10),
        shift in -1.0f32..1.0,
    ) {
        let intersector = if watertight { Intersector::Watertight } else { Intersector::MollerTrumbore };
        let mut baked = build(&world, true, intersector);
        let mut instanced = build(&world, false, intersector);
        let mut placements = placements_of(&world);
        let mut moved = vec![false; placements.len()];
        prop_assert_eq!(baked.baked_instances(), expected_baked(&world, &placements, &moved));
        check(&baked, &instanced, &rays)?;
        let meshes: Vec<Vec<Triangle>> = world.iter().map(|(tris, _)| tris.clone()).collect();
        against_twin(&baked, &meshes, &rays)?;

        // Some instances move: they leave the merged BLAS for good.
        if !placements.is_empty() {
            let before = placements.clone();
            for (which, m) in &moves {
                let k = which.index(placements.len());
                placements[k].1 = *m;
            }
            // What the update sees: the transforms before and after all the moves.
            for (m, (now, was)) in moved.iter_mut().zip(placements.iter().zip(&before)) {
                *m |= now.1.to_cols_array() != was.1.to_cols_array();
            }
            let transforms: Vec<Affine3A> = placements.iter().map(|p| p.1).collect();
            for _ in 0..2 {
                // The second update moves nothing more: the baked set stays.
                for scene in [&mut baked, &mut instanced] {
                    scene.update_instances(&transforms, UpdatePolicy::Refit).unwrap();
                }
                prop_assert_eq!(baked.baked_instances(), expected_baked(&world, &placements, &moved));
                check(&baked, &instanced, &rays)?;
                against_twin(&baked, &meshes, &rays)?;
            }
        }

        // Instances come and go: the new placements are merged afresh.
        let new: Vec<(MeshId, Affine3A)> =
            replaced.iter().map(|(which, m)| (MeshId(which.index(world.len()) as u32), *m)).collect();
        baked.set_instances(&new, UpdatePolicy::Rebuild).unwrap();
        instanced.set_instances(&new, UpdatePolicy::Rebuild).unwrap();
        let mut moved = vec![false; new.len()];
        prop_assert_eq!(baked.baked_instances(), expected_baked(&world, &new, &moved));
        check(&baked, &instanced, &rays)?;
        against_twin(&baked, &meshes, &rays)?;

        // A mesh's triangles move: its instance is kept instanced from then on.
        let shifted: Vec<Triangle> = world[0].0.iter().map(|t| {
            let d = Vec3::new(shift, 0.0, -shift);
            Triangle::new(t.v0 + d, t.v1 + d, t.v2 + d)
        }).collect();
        baked.refit_mesh(MeshId(0), &shifted, UpdatePolicy::Rebuild).unwrap();
        instanced.refit_mesh(MeshId(0), &shifted, UpdatePolicy::Rebuild).unwrap();
        for (m, (mesh, _)) in moved.iter_mut().zip(&new) {
            *m |= mesh.index() == 0;
        }
        let mut refitted = world.clone();
        refitted[0].0 = shifted;
        prop_assert_eq!(baked.baked_instances(), expected_baked(&refitted, &new, &moved));
        check(&baked, &instanced, &rays)?;
    }
}

/// The merged BLAS carries each hit back to its instance across many small meshes (the
/// hit's instance is looked up by buckets of merged ids): one triangle per mesh, meshes of
/// 63, 64 and 65 triangles, and empty meshes between them.
#[test]
fn hits_name_their_instance_across_mesh_sizes() {
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let mut strips = Vec::new();
    for (k, n) in [1usize, 0, 63, 1, 64, 0, 0, 65, 1, 1, 130, 2].into_iter().enumerate() {
        // Mesh k: n thin triangles in a row along x at height y = k.
        let y = k as f32;
        let tris: Vec<Triangle> = (0..n)
            .map(|i| {
                let x = i as f32;
                Triangle::new(Vec3::new(x, y, 0.0), Vec3::new(x + 1.0, y, 0.0), Vec3::new(x, y + 0.5, 0.0))
            })
            .collect();
        let mesh = builder.add_triangles(&tris).unwrap();
        builder.add_instance(mesh, Affine3A::IDENTITY).unwrap();
        strips.push(n);
    }
    let scene = builder.build().unwrap();
    // Empty meshes have no box to bake.
    assert_eq!(scene.baked_instances(), strips.iter().filter(|&&n| n > 0).count());
    for (k, &n) in strips.iter().enumerate() {
        for i in 0..n {
            let ray = Ray::new(Vec3::new(i as f32 + 0.2, k as f32 + 0.1, 1.0), -Vec3::Z);
            let hit = scene.closest_hit(&ray).unwrap();
            assert_eq!(
                (hit.instance.index(), hit.mesh.index(), hit.hit.triangle),
                (k, k, i as u32),
                "{ray:?}"
            );
        }
    }
}

/// Walks that record the nodes they enter walk the instances, so that the nodes they
/// name are those of the user's BVHs; a counting walk reads what the plain query reads,
/// the merged BLAS.
#[test]
fn recorded_walks_name_the_users_instances() {
    let mut builder = SceneBuilder::new(BuildParams::sah());
    for x in 0..4 {
        let c = Vec3::new(2.0 * x as f32, 0.0, 0.0);
        let mesh = builder.add_triangles(&[Triangle::new(c, c + Vec3::X, c + Vec3::Y)]).unwrap();
        builder.add_instance(mesh, Affine3A::IDENTITY).unwrap();
    }
    let scene = builder.build().unwrap();
    assert_eq!(scene.baked_instances(), 4);
    let ray = Ray::new(Vec3::new(6.2, 0.2, 1.0), -Vec3::Z);
    let mut recorded = SceneStats::<NodeRecorder, NodeRecorder>::default();
    let hit = scene.closest_hit_with_stats(&ray, &mut recorded).unwrap();
    assert_eq!(hit.instance.index(), 3);
    assert!(!recorded.tlas.visits.is_empty());
    assert!(recorded.blas.visits.iter().all(|v| v.instance.is_some()), "{:?}", recorded.blas.visits);
    assert_eq!(scene.closest_hit(&ray), Some(hit));
    let mut counts: SceneStats = SceneStats::default();
    assert_eq!(scene.closest_hit_with_stats(&ray, &mut counts), Some(hit));
    // The counting walk reads the ray view: a TLAS of one entry (one lane), the merged
    // BLAS; the instance TLAS's root holds a lane per instance, four.
    assert_eq!((counts.tlas.primitive_tests, counts.tlas.candidates), (1, 1), "{counts:?}");
    assert_eq!(counts.tlas.nodes_visited, 1, "{counts:?}");
    assert_eq!(recorded.tlas.stats.nodes_visited, 4, "{:?}", recorded.tlas.stats);
    assert!(counts.blas.primitive_tests >= 1);
}
