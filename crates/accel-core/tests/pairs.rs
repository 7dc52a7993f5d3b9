//! Overlapping pairs — one TLAS against itself, two TLASes under a relative placement,
//! the intersecting triangles of two meshes, the instance and triangle pairs of scenes —
//! equal their brute-force twins on random and degenerate input; the exact box and
//! triangle tests agree with independent checks.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::{SplitMix64, icosphere, terrain};
use accel_core::{
    Aabb3, Affine3A, BuildParams, EntityTlas, MeshId, QueryStats, SceneBuilder, Triangle, TriangleBlas, Vec3,
    reference,
};
use common::{all_params, boxes, triangles};
use glam::{DVec3, Quat};
use proptest::prelude::*;

/// The identity a third of the time (the fast path), otherwise a rotation, translation
/// and scale, uneven or mirrored at times.
fn placement() -> impl Strategy<Value = Affine3A> {
    let scale = prop_oneof![
        2 => Just(Vec3::ONE),
        1 => (0.3f32..3.0, 0.3f32..3.0, 0.3f32..3.0).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
        1 => Just(Vec3::new(-1.0, 1.0, 1.0)),
    ];
    let moved = (
        scale,
        (-1.0f32..1.0, -1.0f32..1.0, 0.2f32..1.0),
        0.0f32..6.3,
        (-2.0f32..2.0, -2.0f32..2.0, -2.0f32..2.0),
    )
        .prop_map(|(s, (x, y, z), angle, (tx, ty, tz))| {
            Affine3A::from_scale_rotation_translation(
                s,
                Quat::from_axis_angle(Vec3::new(x, y, z).normalize(), angle),
                Vec3::new(tx, ty, tz),
            )
        });
    prop_oneof![1 => Just(Affine3A::IDENTITY), 2 => moved]
}

fn sorted<T: Ord + Clone>(mut v: Vec<T>) -> Vec<T> {
    v.sort();
    v
}

/// `Ok` when the walk found what the twin found; otherwise a short account of the
/// difference (the lists can be long).
fn same_pairs<T: Ord + Clone + std::fmt::Debug>(got: Vec<T>, want: &[T]) -> Result<(), TestCaseError> {
    let got = sorted(got);
    if got == want {
        return Ok(());
    }
    let missed: Vec<&T> = want.iter().filter(|p| got.binary_search(p).is_err()).take(3).collect();
    let extra: Vec<&T> = got.iter().filter(|p| want.binary_search(p).is_err()).take(3).collect();
    Err(TestCaseError::fail(format!(
        "walk found {}, twin {}; missed {missed:?}, extra {extra:?}",
        got.len(),
        want.len()
    )))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(128), ..ProptestConfig::default() })]

    /// Self pairs: each overlapping pair once, `a < b`, no entity with itself, exactly
    /// the twin's; the slice form agrees and says when it was cut short.
    #[test]
    fn self_pairs_equal_the_brute_force_twin(boxes in boxes()) {
        let want = reference::EntityTlas::new(&boxes).pairs();
        for params in all_params() {
            let tlas = EntityTlas::build(&boxes, &params.for_boxes()).unwrap();
            let mut got = Vec::new();
            tlas.for_each_pair(|a, b| got.push((a, b)));
            prop_assert!(got.iter().all(|&(a, b)| a < b), "{:?}", got);
            prop_assert_eq!(&sorted(got.clone()), &want, "{:?}", params);
            let mut out = vec![(0, 0); want.len()];
            let r = tlas.pairs(&mut out);
            prop_assert_eq!((r.count, r.truncated), (want.len(), false));
            prop_assert_eq!(&out, &got, "the slice form walks in the callback's order");
            if !want.is_empty() {
                let mut short = vec![(0, 0); want.len() - 1];
                let r = tlas.pairs(&mut short);
                prop_assert_eq!((r.count, r.truncated), (want.len() - 1, true));
            }
        }
    }

    /// Pairs between two TLASes, the second placed by a transform: exactly the twin's.
    #[test]
    fn pairs_between_equal_the_brute_force_twin(a in boxes(), b in boxes(), m in placement(), median in any::<bool>()) {
        let params = if median { BuildParams::median() } else { BuildParams::sah() };
        let (ta, tb) = (EntityTlas::build(&a, &params.for_boxes()).unwrap(), EntityTlas::build(&b, &params.for_boxes()).unwrap());
        let mut got = Vec::new();
        ta.for_each_pair_between(&tb, &m, |i, j| got.push((i, j)));
        let want = reference::EntityTlas::new(&a).pairs_between(&reference::EntityTlas::new(&b), &m);
        same_pairs(got, &want)?;
    }

    /// Triangle pairs of two meshes, the second placed by a transform: exactly the twin's.
    #[test]
    fn intersecting_triangles_equal_the_brute_force_twin(a in triangles(), b in triangles(), m in placement()) {
        for params in [BuildParams::sah(), BuildParams::median().with_max_leaf_size(1)] {
            let (ba, bb) = (TriangleBlas::from_triangles(&a, &params).unwrap(), TriangleBlas::from_triangles(&b, &params).unwrap());
            let mut got = Vec::new();
            ba.for_each_intersecting_pair(&bb, &m, |i, j| got.push((i, j)));
            let want = reference::TriangleBlas::new(&a, ba.intersector())
                .intersecting_pairs(&reference::TriangleBlas::new(&b, bb.intersector()), &m);
            same_pairs(got, &want)?;
        }
    }

    /// A point of the placed box inside the first box proves an overlap, and the test
    /// gives the same answer seen from either box (the axes differ; the answer may not).
    #[test]
    fn overlaps_placed_agrees_with_points_and_with_itself_reversed(
        a in (-2.0f32..2.0, -2.0f32..2.0, -2.0f32..2.0, 0.0f32..2.0, 0.0f32..2.0, 0.0f32..2.0),
        b in (-2.0f32..2.0, -2.0f32..2.0, -2.0f32..2.0, 0.01f32..2.0, 0.01f32..2.0, 0.01f32..2.0),
        m in placement(),
        seed in any::<u64>(),
    ) {
        let boxed = |(x, y, z, w, h, d): (f32, f32, f32, f32, f32, f32)| Aabb3::new(Vec3::new(x, y, z), Vec3::new(x + w, y + h, z + d));
        let (a, b) = (boxed(a), boxed(b));
        let overlap = a.overlaps_placed(&b, &m);
        prop_assert_eq!(overlap, b.overlaps_placed(&a, &m.inverse()), "{:?} {:?} {:?}", a, b, m);
        let mut rng = SplitMix64::new(seed);
        for _ in 0..64 {
            let p = m.transform_point3(rng.point_in(&b));
            let inside = a.min.cmplt(p).all() && p.cmplt(a.max).all();
            prop_assert!(!inside || overlap, "{:?} lies in both", p);
        }
        prop_assert!(!overlap || a.overlaps(&b.transformed(&m)), "overlap beyond the placed box's bounds");
    }
}

/// `(p, q, r, s)`: six times the signed volume of the tetrahedron, in f64.
fn orient(p: DVec3, q: DVec3, r: DVec3, s: DVec3) -> f64 {
    (q - p).cross(r - p).dot(s - p)
}

/// Whether segment `p q` crosses triangle `t` (not coplanar with it): the segment's ends
/// on either side of the plane, and the crossing inside all three edges.
fn segment_crosses(p: DVec3, q: DVec3, t: [DVec3; 3]) -> bool {
    let (dp, dq) = (orient(t[0], t[1], t[2], p), orient(t[0], t[1], t[2], q));
    if dp * dq > 0.0 {
        return false;
    }
    let s = [orient(p, q, t[0], t[1]), orient(p, q, t[1], t[2]), orient(p, q, t[2], t[0])];
    s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
}

/// The triangle test against an independent one: two triangles in general position meet
/// exactly when an edge of one crosses the other.
#[test]
fn triangle_pairs_match_the_edge_crossing_test() {
    let mut rng = SplitMix64::new(5);
    let (mut meeting, mut apart) = (0, 0);
    for _ in 0..50_000 {
        let cube = Aabb3::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let t = |rng: &mut SplitMix64| {
            Triangle::new(rng.point_in(&cube), rng.point_in(&cube), rng.point_in(&cube))
        };
        let (a, b) = (t(&mut rng), t(&mut rng));
        let corners = |t: &Triangle| [t.v0, t.v1, t.v2].map(|v| v.as_dvec3());
        let (ca, cb) = (corners(&a), corners(&b));
        let crosses = |edges: [DVec3; 3], other: [DVec3; 3]| {
            (0..3).any(|k| segment_crosses(edges[k], edges[(k + 1) % 3], other))
        };
        let want = crosses(ca, cb) || crosses(cb, ca);
        assert_eq!(a.intersects_triangle(&b), want, "{a:?} {b:?}");
        assert_eq!(b.intersects_triangle(&a), want, "{b:?} {a:?}");
        if want { meeting += 1 } else { apart += 1 }
    }
    assert!(
        meeting > 5000 && apart > 5000,
        "{meeting} meeting, {apart} apart: too one-sided to mean anything"
    );
}

/// Coplanar and touching pairs, which general position never produces.
#[test]
fn coplanar_and_touching_triangles() {
    let t = |a: [f32; 2], b: [f32; 2], c: [f32; 2]| {
        Triangle::new(Vec3::new(a[0], a[1], 0.0), Vec3::new(b[0], b[1], 0.0), Vec3::new(c[0], c[1], 0.0))
    };
    let base = t([0.0, 0.0], [2.0, 0.0], [0.0, 2.0]);
    // Overlapping, one inside the other, sharing a corner, sharing an edge: they meet.
    assert!(base.intersects_triangle(&t([1.0, 0.5], [3.0, 0.5], [1.0, 3.0])));
    assert!(base.intersects_triangle(&t([0.2, 0.2], [0.5, 0.2], [0.2, 0.5])));
    assert!(base.intersects_triangle(&t([2.0, 0.0], [3.0, 0.0], [3.0, 1.0])));
    assert!(base.intersects_triangle(&t([2.0, 0.0], [0.0, 2.0], [2.0, 2.0])));
    // Beyond the hypotenuse, in the same plane: apart.
    assert!(!base.intersects_triangle(&t([1.1, 1.1], [3.0, 1.1], [1.1, 3.0])));
    // In a parallel plane: apart; standing on the base's edge: touching.
    let lifted = Triangle::new(base.v0 + Vec3::Z * 0.01, base.v1 + Vec3::Z * 0.01, base.v2 + Vec3::Z * 0.01);
    assert!(!base.intersects_triangle(&lifted));
    let standing =
        Triangle::new(Vec3::new(0.5, 0.0, 0.0), Vec3::new(1.5, 0.0, 0.0), Vec3::new(1.0, 0.0, 1.0));
    assert!(base.intersects_triangle(&standing));
    // Unusable triangles meet nothing.
    let needle = t([0.0, 0.0], [1.0, 1.0], [2.0, 2.0]);
    assert!(!base.intersects_triangle(&needle));
    assert!(!base.intersects_triangle(&Triangle::new(Vec3::NAN, Vec3::ONE, Vec3::X)));
}

/// Triangles whose boxes are apart are apart, however far their coordinates' scales lie
/// from each other: a tiny triangle just beyond a small one's corner (2.5e-31 against
/// 2.5e-7, where a difference taken in f64 rounds the gap away) does not touch it.
#[test]
fn triangles_with_boxes_apart_do_not_meet_at_any_scale() {
    let small = Triangle::new(Vec3::new(0.0, 0.0, -2.5e-7), Vec3::new(0.0, 2.5e-7, 0.0), Vec3::ZERO);
    let tiny = Triangle::new(
        Vec3::new(0.0, 0.0, 2.5e-31),
        Vec3::new(0.0, 0.0, 5e-31),
        Vec3::new(0.0, 2.5e-31, 2.5e-31),
    );
    assert!(!small.bounds().overlaps(&tiny.bounds()));
    assert!(!small.intersects_triangle(&tiny));
    assert!(!tiny.intersects_triangle(&small));
    assert!(!small.intersects_placed(&tiny, &Affine3A::IDENTITY));
    // Moved onto the small one's corner, the tiny one touches it.
    let touching = Triangle::new(Vec3::ZERO, tiny.v1 - tiny.v0, tiny.v2 - tiny.v0);
    assert!(small.intersects_triangle(&touching));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(48), ..ProptestConfig::default() })]

    /// Scenes: instance pairs and the intersecting world triangles of different instances
    /// (within one scene and between two), exactly the twins'.
    #[test]
    fn scene_pairs_equal_the_brute_force_twin(
        placements in proptest::collection::vec((0u32..3, placement()), 0..10),
        others in proptest::collection::vec((0u32..3, placement()), 0..4),
    ) {
        let library = vec![icosphere(1).triangles(), terrain(4, 3.0, 2).triangles(), vec![Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)]];
        let build = |placements: &[(u32, Affine3A)]| {
            let mut builder = SceneBuilder::new(BuildParams::sah());
            for tris in &library {
                builder.add_triangles(tris).unwrap();
            }
            for (mesh, m) in placements {
                builder.add_instance(MeshId(*mesh), *m).unwrap();
            }
            builder.build().unwrap()
        };
        let (scene, other) = (build(&placements), build(&others));
        let intersector = scene.meshes()[0].intersector();
        let twin = reference::Scene::new(&library, scene.instances(), intersector);
        let other_twin = reference::Scene::new(&library, other.instances(), intersector);
        let mut instances = Vec::new();
        scene.for_each_instance_pair(|a, b| instances.push((a, b)));
        same_pairs(instances, &twin.instance_pairs())?;
        let mut triangles = Vec::new();
        scene.for_each_intersecting_pair(|a, b| triangles.push((a, b)));
        prop_assert!(triangles.iter().all(|(a, b)| a.instance < b.instance));
        same_pairs(triangles, &twin.intersecting_pairs())?;
        let mut between = Vec::new();
        scene.for_each_intersecting_pair_between(&other, |a, b| between.push((a, b)));
        same_pairs(between, &twin.intersecting_pairs_between_scenes(&other_twin))?;
    }
}

/// The walk opens few node pairs: 10k boxes against themselves test a small share of the
/// fifty million box pairs that brute force tests, and the stats count what was found.
#[test]
fn self_pairs_prune_the_pair_space() {
    let boxes = accel_core::generate::random_boxes(10_000, 100.0, 2.0, 43);
    let tlas = EntityTlas::build(&boxes, &BuildParams::sah()).unwrap();
    let mut stats = QueryStats::default();
    let mut found = 0u64;
    tlas.for_each_pair_with_stats(|_, _| found += 1, &mut stats);
    assert_eq!(found as usize, reference::EntityTlas::new(&boxes).pairs().len());
    assert_eq!(stats.candidates, found);
    let all = 10_000u64 * 9_999 / 2;
    assert!(stats.primitive_tests * 100 < all, "{} box pairs tested of {all}", stats.primitive_tests);
    eprintln!(
        "{found} pairs; {} node pairs, {} box pairs tested",
        stats.nodes_visited, stats.primitive_tests
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(64), ..ProptestConfig::default() })]

    /// Boxes far from their own origin, brought next to the first tree's boxes by a
    /// rotation and a translation that cancels their offset: the placed node boxes' padding
    /// must cover the rounding of the cancelled sum, or the walk drops pairs the exact test
    /// keeps.
    #[test]
    fn pairs_between_survive_a_cancelling_translation(
        a in boxes(),
        offsets in proptest::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, 0.0f32..0.5), 1..60),
        angle in 0.0f32..6.3,
        far in prop_oneof![Just(1e3f32), Just(1e5), Just(3e6)],
    ) {
        let home = Vec3::splat(far);
        let b: Vec<Aabb3> = offsets
            .iter()
            .map(|&(x, y, z, s)| {
                let p = home + Vec3::new(x, y, z);
                Aabb3::new(p, p + Vec3::splat(s))
            })
            .collect();
        let turn = Quat::from_axis_angle(Vec3::new(0.3, 1.0, -0.2).normalize(), angle);
        let m = Affine3A::from_rotation_translation(turn, -(turn * home));
        let (ta, tb) = (EntityTlas::build(&a, &BuildParams::sah()).unwrap(), EntityTlas::build(&b, &BuildParams::sah()).unwrap());
        let mut got = Vec::new();
        ta.for_each_pair_between(&tb, &m, |i, j| got.push((i, j)));
        same_pairs(got, &reference::EntityTlas::new(&a).pairs_between(&reference::EntityTlas::new(&b), &m))?;
    }
}
