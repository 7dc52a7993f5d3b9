//! Nearest-point queries against their brute-force twins: random and degenerate
//! triangles at many scales, query points on, near and far from the surface, distance
//! limits, scenes under rotated, mirrored, unevenly scaled and singular placements.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::{icosphere, terrain};
use accel_core::{
    Affine3A, BuildParams, EntityTlas, InstanceId, Intersector, MeshId, Nearest, QueryStats, SceneBuilder,
    Triangle, TriangleBlas, Vec3, reference,
};
use common::{all_params, boxes, point, triangles};
use glam::Quat;
use proptest::prelude::*;

/// Two f32 distances computed from f64 squares by two walks that may prune a node whose
/// box distance rounded just above an exact tie: equal up to a few ulps.
fn same_distance(a: f32, b: f32) -> bool {
    (a - b).abs() <= 4.0 * f32::EPSILON * a.abs().max(b.abs()) + f32::MIN_POSITIVE
}

fn limit() -> impl Strategy<Value = f32> {
    prop_oneof![3 => Just(f32::INFINITY), 2 => 0.0f32..3.0, 1 => Just(0.0f32)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(96), ..ProptestConfig::default() })]

    #[test]
    fn blas_closest_points_equal_brute_force(
        tris in triangles(),
        probes in proptest::collection::vec((point(), limit(), 0usize..4), 1..24),
    ) {
        let s = tris.first().map_or(1.0, |t| t.bounds().max.abs().max_element().max(t.bounds().min.abs().max_element()).max(1e-30));
        let twin = reference::TriangleBlas::new(&tris, Intersector::default());
        for params in all_params() {
            let blas = TriangleBlas::from_triangles(&tris, &params).unwrap();
            for &(p, max, on) in &probes {
                // A quarter of the points lie on a triangle's corner or edge midpoint.
                let p = match (on, tris.get(p.x.abs() as usize % tris.len().max(1))) {
                    (0, Some(t)) => t.v0,
                    (1, Some(t)) => t.v1.lerp(t.v2, 0.5),
                    _ => p * s,
                };
                let max = max * s;
                let mut stats = QueryStats::default();
                let got = blas.closest_point_with_stats(p, max, &mut stats);
                let want = twin.closest_point(p, max);
                match (got, want) {
                    (None, None) => {}
                    (Some(g), Some(w)) => {
                        prop_assert!(same_distance(g.distance, w.distance), "{g:?} vs {w:?}");
                        prop_assert!(g.distance <= max);
                        // The answer is its own triangle's nearest point.
                        let own = tris[g.triangle as usize].closest_point(p);
                        prop_assert_eq!((own.point, own.u, own.v), (g.point, g.u, g.v));
                        prop_assert!(stats.candidates >= 1 && stats.primitive_tests >= stats.candidates);
                    }
                    (g, w) => prop_assert!(false, "{g:?} vs brute {w:?} at {p:?} within {max}"),
                }
            }
        }
    }

    #[test]
    fn tlas_k_nearest_equals_brute_force(
        bounds in boxes(),
        probes in proptest::collection::vec((point(), limit(), 1usize..9), 1..24),
    ) {
        let s = bounds.first().map_or(1.0, |b| b.max.abs().max_element().max(b.min.abs().max_element()).max(1e-30));
        let twin = reference::EntityTlas::new(&bounds);
        for params in all_params() {
            let tlas = EntityTlas::build(&bounds, &params.for_boxes()).unwrap();
            for &(p, max, k) in &probes {
                let (p, max) = (p * s, max * s);
                let mut out = vec![Nearest::default(); k];
                let n = tlas.nearest(p, max, &mut out);
                prop_assert_eq!(&out[..n], &twin.nearest(p, max, k)[..]);
            }
        }
    }

    /// World-space exactness: placements rotate, mirror and scale unevenly (where
    /// object-space distances are not the world's), and singular ones are never found.
    #[test]
    fn scene_closest_points_equal_brute_force(
        placements in proptest::collection::vec((0u32..3, (0.2f32..4.0, 0.2f32..4.0, 0.2f32..4.0), any::<bool>(), (-1.0f32..1.0, -1.0f32..1.0), 0.0f32..6.3, (-6.0f32..6.0, -6.0f32..6.0, -6.0f32..6.0)), 0..10),
        probes in proptest::collection::vec(((-9.0f32..9.0, -9.0f32..9.0, -9.0f32..9.0), limit()), 1..24),
    ) {
        let library = vec![icosphere(1).triangles(), terrain(5, 4.0, 2).triangles(), vec![Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)]];
        let mut builder = SceneBuilder::new(BuildParams::sah());
        for tris in &library {
            builder.add_triangles(tris).unwrap();
        }
        for &(mesh, (sx, sy, sz), mirror, (ax, ay), angle, (x, y, z)) in &placements {
            let scale = Vec3::new(if mirror { -sx } else { sx }, sy, if mesh == 2 && mirror { 0.0 } else { sz });
            let axis = Vec3::new(ax, ay, 1.0).normalize();
            let m = Affine3A::from_scale_rotation_translation(scale, Quat::from_axis_angle(axis, angle), Vec3::new(x, y, z));
            builder.add_instance(MeshId(mesh), m).unwrap();
        }
        let scene = builder.build().unwrap();
        let twin = reference::Scene::new(&library, scene.instances(), Intersector::default());
        for &((x, y, z), max) in &probes {
            let p = Vec3::new(x, y, z);
            let got = scene.closest_point(p, max);
            let want = twin.closest_point(p, max);
            match (got, want) {
                (None, None) => {}
                (Some(g), Some(w)) => {
                    prop_assert!(same_distance(g.closest.distance, w.closest.distance), "{g:?} vs {w:?}");
                    let instance = &scene.instances()[g.instance.index()];
                    let own = library[instance.mesh.index()][g.closest.triangle as usize]
                        .transformed(&instance.world_from_object)
                        .closest_point(p);
                    prop_assert_eq!(own.point, g.closest.point);
                }
                (g, w) => prop_assert!(false, "{g:?} vs brute {w:?} at {p:?} within {max}"),
            }
        }
    }
}

#[test]
fn an_uneven_scale_changes_which_triangle_is_nearest() {
    // In object space the triangle at x = 2 is nearer the origin than the one at y = 3;
    // stretched ten times along x, the world's nearest is the other one.
    let small = |o: Vec3| Triangle::new(o, o + Vec3::Z * 0.1, o + Vec3::new(0.0, 0.0, -0.1) + Vec3::Y * 0.01);
    let mesh = [small(Vec3::new(2.0, 0.0, 0.0)), small(Vec3::new(0.0, 3.0, 0.0))];
    let blas = TriangleBlas::from_triangles(&mesh, &BuildParams::sah()).unwrap();
    assert_eq!(blas.closest_point(Vec3::ZERO, f32::INFINITY).map(|c| c.triangle), Some(0));
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let id = builder.add_triangles(&mesh).unwrap();
    builder.add_instance(id, Affine3A::from_scale(Vec3::new(10.0, 1.0, 1.0))).unwrap();
    let scene = builder.build().unwrap();
    let near = scene.closest_point(Vec3::ZERO, f32::INFINITY).unwrap();
    assert_eq!((near.instance, near.closest.triangle), (InstanceId(0), 1));
    assert_eq!(near.closest.distance, 3.0);
}

#[test]
fn bad_points_and_limits_find_nothing() {
    let blas =
        TriangleBlas::from_triangles(&[Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)], &BuildParams::sah())
            .unwrap();
    for (p, max) in
        [(Vec3::NAN, 1.0), (Vec3::INFINITY, f32::INFINITY), (Vec3::ZERO, -1.0), (Vec3::ZERO, f32::NAN)]
    {
        assert!(blas.closest_point(p, max).is_none(), "{p:?} within {max}");
    }
    // A point on the surface is at distance 0, found even with a zero limit.
    assert_eq!(blas.closest_point(Vec3::new(0.25, 0.25, 0.0), 0.0).map(|c| c.distance), Some(0.0));
    let tlas = EntityTlas::build(&[], &BuildParams::sah()).unwrap();
    assert_eq!(tlas.nearest(Vec3::ZERO, f32::INFINITY, &mut [Nearest::default(); 3]), 0);
    assert_eq!(
        EntityTlas::build(&[accel_core::Aabb3::new(Vec3::ZERO, Vec3::ONE)], &BuildParams::sah())
            .unwrap()
            .nearest(Vec3::ZERO, 1.0, &mut []),
        0
    );
}
