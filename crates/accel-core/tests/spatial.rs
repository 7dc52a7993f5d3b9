//! The spatial-split builder on the input it exists for: long triangles crossing many
//! small ones, so that copies are made. Every query still equals its brute-force twin and
//! names each triangle (and each pair) once; the tree keeps every triangle reachable
//! through a refit and a save.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::{
    Aabb3, Affine3A, BuildError, BuildParams, Bvh, Capsule, Intersector, Ray, SceneBuilder, Triangle,
    TriangleBlas, Vec3, reference,
};
use common::{assert_same_closest, ray, sorted};
use glam::Quat;
use proptest::prelude::*;

/// A room: a few large triangles spanning it (floor, walls, diagonals) over many small
/// ones scattered through it, some of them lying exactly on the large ones' planes.
fn room() -> impl Strategy<Value = Vec<Triangle>> {
    let corner = || (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z));
    let large = (corner(), corner(), corner()).prop_map(|(a, b, c)| Triangle::new(a * 1.5, b * 1.5, c * 1.5));
    let small =
        (corner(), corner(), corner(), 0.01f32..0.2, prop::bool::ANY).prop_map(|(at, d1, d2, size, flat)| {
            let (mut e1, mut e2) = (d1 * size, d2 * size);
            if flat {
                // In the plane z = at.z: edges on a cut plane, and boxes of zero depth.
                e1.z = 0.0;
                e2.z = 0.0;
            }
            Triangle::new(at, at + e1, at + e2)
        });
    (
        prop::collection::vec(large, 1..8),
        prop::collection::vec(small, 0..160),
        prop_oneof![Just(1.0f32), Just(1e-3), Just(1e4)],
    )
        .prop_map(|(large, small, s)| {
            large.into_iter().chain(small).map(|t| Triangle::new(t.v0 * s, t.v1 * s, t.v2 * s)).collect()
        })
}

fn spatial_params() -> [BuildParams; 3] {
    [
        BuildParams::spatial(),
        BuildParams::spatial().with_bins(8).with_max_leaf_size(1),
        BuildParams::spatial().with_reinsertion(2),
    ]
}

fn placement() -> impl Strategy<Value = Affine3A> {
    let moved =
        ((-1.0f32..1.0, -1.0f32..1.0, 0.2f32..1.0), 0.0f32..6.3, (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0))
            .prop_map(|((x, y, z), angle, (tx, ty, tz))| {
                Affine3A::from_rotation_translation(
                    Quat::from_axis_angle(Vec3::new(x, y, z).normalize(), angle),
                    Vec3::new(tx, ty, tz),
                )
            });
    prop_oneof![1 => Just(Affine3A::IDENTITY), 2 => moved]
}

/// A list sorted, and whether it named anything twice.
fn sorted_once<T: Ord + Clone>(v: Vec<T>) -> (Vec<T>, bool) {
    let mut s = v;
    s.sort();
    let twice = s.windows(2).any(|w| w[0] == w[1]);
    (s, twice)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(64), ..ProptestConfig::default() })]

    /// Rays, boxes, points and capsules against the twin: hits by the agreement rule,
    /// shape results as exact sets with no triangle twice. The build makes copies on this
    /// input (a test that could pass without any would check nothing).
    #[test]
    fn spatial_trees_answer_like_brute_force_and_name_each_triangle_once(
        tris in room(),
        rays in prop::collection::vec(ray(1.0), 1..24),
        probes in prop::collection::vec((common::point(), common::point(), 0.0f32..0.3), 1..12),
    ) {
        let s = tris.iter().fold(0.0f32, |m, t| m.max(t.bounds().max.abs().max_element()));
        for params in spatial_params() {
            for intersector in [Intersector::MollerTrumbore, Intersector::Watertight] {
                let blas = TriangleBlas::from_triangles(&tris, &params).unwrap().with_intersector(intersector);
                blas.validate(&tris).unwrap();
                prop_assert!(blas.bvh().has_spatial_splits());
                for r in &rays {
                    let r = Ray::with_range(r.origin * s, r.direction(), r.t_min * s, r.t_max * s);
                    assert_same_closest(&tris, &blas, &r)?;
                }
                // Rays at every triangle's centroid from the room's centre: a triangle
                // split into parts must be found in whichever part the ray meets.
                for t in &tris {
                    let r = Ray::new(blas.bounds().centroid(), t.centroid() - blas.bounds().centroid());
                    if r.is_valid() {
                        assert_same_closest(&tris, &blas, &r)?;
                    }
                }
            }
            let blas = TriangleBlas::from_triangles(&tris, &params).unwrap();
            let twin = reference::TriangleBlas::new(&tris, Intersector::default());
            let mut out = vec![0u32; blas.bvh().references()];
            for &(a, b, radius) in &probes {
                let (a, b) = (a * s, b * s);
                let boxed = Aabb3::from_segment(a, b);
                let capsule = Capsule::new(a, b, radius * s);
                for (got, want) in [
                    (blas.iter(boxed).collect::<Vec<u32>>(), twin.query(boxed)),
                    (blas.iter(capsule).collect(), twin.query(capsule)),
                    (blas.iter(a).collect(), twin.query(a)),
                    ({ let r = blas.query(boxed, &mut out); out[..r.count].to_vec() }, twin.query(boxed)),
                ] {
                    let (got, twice) = sorted_once(got);
                    prop_assert!(!twice, "a triangle named twice: {:?}", got);
                    prop_assert_eq!(got, want);
                }
            }
        }
    }

    /// Pairs between two spatial trees (and one with itself), placed apart or not, equal
    /// the twin's, each pair once.
    #[test]
    fn spatial_pairs_equal_brute_force_each_once(a in room(), b in room(), m in placement()) {
        let (ta, tb) = (
            TriangleBlas::from_triangles(&a, &BuildParams::spatial()).unwrap(),
            TriangleBlas::from_triangles(&b, &BuildParams::spatial().with_bins(8).with_max_leaf_size(1)).unwrap(),
        );
        let plain = TriangleBlas::from_triangles(&b, &BuildParams::sah()).unwrap();
        let (twin_a, twin_b) = (reference::TriangleBlas::new(&a, Intersector::default()), reference::TriangleBlas::new(&b, Intersector::default()));
        for (other, twin_other, tris_other) in [(&tb, &twin_b, &b), (&plain, &twin_b, &b), (&ta, &twin_a, &a)] {
            let mut got = Vec::new();
            ta.for_each_intersecting_pair(other, &m, |i, j| got.push((i, j)));
            let (got, twice) = sorted_once(got);
            prop_assert!(!twice, "a pair named twice");
            prop_assert_eq!(got, twin_a.intersecting_pairs(twin_other, &m), "{} triangles against {}", a.len(), tris_other.len());
        }
    }

    /// A refit keeps a spatial tree exact (its leaves then bound whole triangles), and a
    /// saved tree loads as itself and answers alike.
    #[test]
    fn spatial_trees_refit_and_load_exactly(tris in room(), shift in common::point(), rays in prop::collection::vec(ray(1.0), 1..16), probe in (common::point(), common::point())) {
        let mut blas = TriangleBlas::from_triangles(&tris, &BuildParams::spatial()).unwrap();
        let loaded = TriangleBlas::from_bytes(&blas.to_bytes()).unwrap();
        prop_assert!(loaded == blas);
        let q = Aabb3::from_segment(probe.0, probe.1);
        prop_assert_eq!(sorted(loaded.iter(q).collect()), sorted(blas.iter(q).collect()));
        for r in &rays {
            prop_assert_eq!(loaded.closest_hit(r), blas.closest_hit(r));
        }
        let moved: Vec<Triangle> = tris
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let o = shift * (i % 3) as f32 * 0.2;
                Triangle::new(t.v0 + o, t.v1, t.v2 - o)
            })
            .collect();
        blas.refit(&moved).unwrap();
        // What the BLAS holds: a triangle left out of the build stays out, even when the
        // move made it usable.
        let held: Vec<Triangle> = moved
            .iter()
            .zip(&tris)
            .map(|(m, t)| if t.is_usable() { *m } else { Triangle::new(Vec3::NAN, Vec3::NAN, Vec3::NAN) })
            .collect();
        blas.validate(&held).unwrap();
        for r in &rays {
            assert_same_closest(&held, &blas, r)?;
        }
        let (got, twice) = sorted_once(blas.iter(q).collect::<Vec<u32>>());
        prop_assert!(!twice);
        prop_assert_eq!(got, reference::TriangleBlas::new(&held, Intersector::default()).query(q));
    }

    /// A scene of spatial meshes, baked and instanced: shape queries name each (instance,
    /// triangle) once, as the twin does.
    #[test]
    fn spatial_scenes_name_each_triangle_once(tris in room(), m in placement(), probes in prop::collection::vec((common::point(), common::point()), 1..8)) {
        for bake in [true, false] {
            let mut builder = SceneBuilder::new(BuildParams::spatial()).with_baking(bake);
            let mesh = builder.add_triangles(&tris).unwrap();
            builder.add_instance(mesh, Affine3A::IDENTITY).unwrap();
            builder.add_instance(mesh, m).unwrap();
            let scene = builder.build().unwrap();
            let meshes = [tris.clone()];
            let twin = reference::Scene::new(&meshes, scene.instances(), Intersector::default());
            for &(a, b) in &probes {
                let q = Aabb3::from_segment(a, b);
                let (got, twice) = sorted_once(scene.iter(q).collect::<Vec<_>>());
                prop_assert!(!twice, "a triangle named twice");
                prop_assert_eq!(got, sorted_once(twin.query(q)).0);
            }
        }
    }
}

/// A lattice of long planks over a floor of small tiles: each plank's box spans the room
/// one way, so no split of the triangles themselves keeps the planks out of the tiles'
/// nodes, while cutting space does. The spatial build makes copies, within its budget,
/// and a tree that costs rays less; rays through it find what brute force finds.
#[test]
fn planks_are_cut_and_their_tree_is_cheaper() {
    let mut rng = accel_core::generate::SplitMix64::new(3);
    let mut tris = Vec::new();
    for _ in 0..4000 {
        let at = Vec3::new(rng.range(-10.0, 10.0), rng.range(0.0, 1.0), rng.range(-10.0, 10.0));
        tris.push(Triangle::new(at, at + Vec3::new(0.1, 0.02, 0.0), at + Vec3::new(0.0, 0.05, 0.1)));
    }
    for i in 0..20 {
        let c = -9.5 + i as f32;
        // One plank along x at z = c and one along z at x = c, each a thin slanted strip.
        tris.push(Triangle::new(
            Vec3::new(-10.0, 0.0, c),
            Vec3::new(10.0, 1.0, c),
            Vec3::new(10.0, 1.0, c + 0.1),
        ));
        tris.push(Triangle::new(
            Vec3::new(c, 0.0, -10.0),
            Vec3::new(c, 1.0, 10.0),
            Vec3::new(c + 0.1, 1.0, 10.0),
        ));
    }
    let spatial = TriangleBlas::from_triangles(&tris, &BuildParams::spatial()).unwrap();
    let sah = TriangleBlas::from_triangles(&tris, &BuildParams::sah()).unwrap();
    spatial.validate(&tris).unwrap();
    let refs = spatial.bvh().references();
    assert!(refs > tris.len(), "no copies made: {refs}");
    let budget = tris.len() as f32 * (1.0 + accel_core::SPATIAL_EXTRA_REFERENCES);
    assert!(refs as f32 <= budget, "{refs} references, past the budget");
    let (cs, cb) = (spatial.bvh().sah_cost(), sah.bvh().sah_cost());
    assert!(cs < cb * 0.8, "spatial SAH cost {cs} vs binned {cb}");
    for _ in 0..2000 {
        let o = Vec3::new(rng.range(-10.0, 10.0), rng.range(-1.0, 2.0), rng.range(-10.0, 10.0));
        let r = Ray::new(o, Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)));
        assert_same_closest(&tris, &spatial, &r).unwrap();
    }
}

/// Spatial splits need triangles: a tree over boxes refuses them, and `for_boxes` turns
/// them into binned SAH with the same bins.
#[test]
fn boxes_refuse_spatial_splits() {
    let boxes = [Aabb3::new(Vec3::ZERO, Vec3::ONE)];
    assert_eq!(Bvh::build(&boxes, &BuildParams::spatial()), Err(BuildError::SpatialNeedsTriangles));
    let p = BuildParams::spatial().with_bins(24).for_boxes();
    assert_eq!(p, BuildParams::sah().with_bins(24));
    assert!(Bvh::build(&boxes, &p).is_ok());
}

/// No leaf past `MAX_DEPTH`, on the inputs that drive SAH deepest (spacing that makes
/// every split peel one triangle off) under long triangles that make the top of the tree
/// spatial: the binned subtrees the spatial build hands off count their depth from the
/// tree's root.
#[test]
fn spatial_depth_stays_bounded_on_adversarial_inputs() {
    let n = 20_000;
    // Within `Triangle::MAX_COORDINATE`, so that every triangle is built over.
    let chain = |i: usize| 2f32.powi((i % 33) as i32) + i as f32;
    let exponential =
        |i: usize| 1.0009f32.powi(i as i32 * 10 % 25_000) * if i.is_multiple_of(2) { 1.0 } else { -1.0 };
    for place in [&chain as &dyn Fn(usize) -> f32, &exponential] {
        let mut tris: Vec<Triangle> = (0..n)
            .map(|i| {
                let x = place(i);
                let s = x.abs() * 1e-3 + 1e-3;
                Triangle::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + s, s, 0.0), Vec3::new(x, 0.5 * s, s))
            })
            .collect();
        assert!(tris.iter().all(Triangle::is_usable));
        let span = tris.iter().fold(Aabb3::EMPTY, |b, t| b.union(t.bounds()));
        // Planks across the whole span, thick enough to be usable at its magnitude.
        let w = span.extent().x * 0.01;
        for k in 0..64 {
            let z = span.min.z + k as f32 * w;
            tris.push(Triangle::new(
                Vec3::new(span.min.x, 0.0, z),
                Vec3::new(span.max.x, w, z),
                Vec3::new(span.max.x, w, z + w),
            ));
        }
        assert!(tris.iter().all(Triangle::is_usable));
        for params in [BuildParams::spatial(), BuildParams::spatial().with_max_leaf_size(1).with_bins(64)] {
            let bvh = Bvh::build_triangles(&tris, &params, 1).unwrap();
            assert!(bvh.depth() <= accel_core::MAX_DEPTH, "{params:?}: depth {}", bvh.depth());
            let blas = TriangleBlas::from_triangles(&tris, &params).unwrap();
            blas.validate(&tris).unwrap();
        }
    }
}

/// A floor under a grid of small objects would be cut into hundreds of parts: no triangle
/// gets more than `SPATIAL_MAX_COPIES` references, and the floor gets many.
#[test]
fn no_triangle_has_more_copies_than_the_cap() {
    let mut tris = vec![
        Triangle::new(Vec3::new(-50.0, 0.0, -50.0), Vec3::new(50.0, 0.0, -50.0), Vec3::new(50.0, 0.0, 50.0)),
        Triangle::new(Vec3::new(-50.0, 0.0, -50.0), Vec3::new(50.0, 0.0, 50.0), Vec3::new(-50.0, 0.0, 50.0)),
    ];
    for i in 0..100 {
        for j in 0..100 {
            let at = Vec3::new(-49.5 + i as f32, 0.2, -49.5 + j as f32);
            tris.push(Triangle::new(at, at + Vec3::new(0.3, 0.5, 0.0), at + Vec3::new(0.0, 0.5, 0.3)));
        }
    }
    let bvh = Bvh::build_triangles(&tris, &BuildParams::spatial(), 4).unwrap();
    let mut per_id = vec![0u32; tris.len()];
    for &id in bvh.indices() {
        per_id[id as usize] += 1;
    }
    let most = per_id.iter().copied().max().unwrap();
    assert!(most <= accel_core::SPATIAL_MAX_COPIES, "{most} copies of one triangle");
    assert!(per_id[0] > accel_core::SPATIAL_MAX_COPIES / 2, "the floor has only {} copies", per_id[0]);
    let blas = TriangleBlas::from_triangles(&tris, &BuildParams::spatial()).unwrap();
    blas.validate(&tris).unwrap();
    assert!(TriangleBlas::from_bytes(&blas.to_bytes()).unwrap() == blas);
}
