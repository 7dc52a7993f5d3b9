//! Envelope and capsule queries, segment hits and curved-path tracing against brute force,
//! with degenerate segments (a = b), zero radius and paths that graze triangles.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::{SplitMix64, icosphere, terrain};
use accel_core::{
    Aabb3, Affine3A, BuildParams, Capsule, EntityTlas, Intersector, MeshId, PathStats, Ray, SceneBuilder,
    Triangle, TriangleBlas, Vec3, reference, segment_triangle_distance_squared,
};
use common::{all_params, assert_same_closest, boxes, point, sorted, triangles};
use proptest::prelude::*;

fn radius() -> impl Strategy<Value = f32> {
    prop_oneof![Just(0.0f32), 0.0f32..0.5, 0.5f32..3.0]
}

/// Segments: ordinary, degenerate (a = b), and axis-parallel.
fn segment() -> impl Strategy<Value = (Vec3, Vec3)> {
    prop_oneof![
        3 => (point(), point()),
        1 => point().prop_map(|p| (p, p)),
        1 => (point(), -2.0f32..2.0).prop_map(|(p, d)| (p, p + Vec3::new(d, 0.0, 0.0))),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(192), ..ProptestConfig::default() })]

    #[test]
    fn tlas_capsule_is_exact_and_inside_the_envelope(bounds in boxes(), segs in proptest::collection::vec((segment(), radius()), 1..16)) {
        let s = bounds.first().map_or(1.0, |b| b.max.abs().max_element().max(b.min.abs().max_element()).max(1e-6));
        for params in all_params() {
            let tlas = EntityTlas::build(&bounds, &params.for_boxes()).unwrap();
            let mut out = vec![0u32; bounds.len()];
            for &((a, b), r) in &segs {
                let capsule = Capsule::new(a * s, b * s, r * s);
                let got = tlas.query(capsule, &mut out);
                prop_assert!(!got.truncated);
                let got = sorted(out[..got.count].to_vec());
                prop_assert_eq!(&got, &reference::EntityTlas::new(&bounds).query(capsule));
                let env = tlas.query(capsule.envelope(), &mut out);
                let envelope = sorted(out[..env.count].to_vec());
                prop_assert_eq!(&envelope, &reference::EntityTlas::new(&bounds).query(capsule.envelope()));
                prop_assert!(got.iter().all(|id| envelope.contains(id)), "capsule {:?} not inside envelope {:?}", got, envelope);
                let mut via_callback = Vec::new();
                tlas.for_each(capsule, |id| via_callback.push(id));
                prop_assert_eq!(sorted(via_callback), got);
            }
        }
    }

    #[test]
    fn blas_capsule_and_segment_queries_equal_brute_force(tris in triangles(), segs in proptest::collection::vec((segment(), radius()), 1..16)) {
        let s = tris.first().map_or(1.0, |t| t.bounds().max.abs().max_element().max(t.bounds().min.abs().max_element()).max(1e-6));
        for params in all_params() {
            let blas = TriangleBlas::from_triangles(&tris, &params).unwrap();
            let mut out = vec![0u32; tris.len()];
            for &((a, b), r) in &segs {
                let (a, b) = (a * s, b * s);
                let capsule = Capsule::new(a, b, r * s);
                let got = blas.query(capsule, &mut out);
                let got = sorted(out[..got.count].to_vec());
                prop_assert_eq!(&got, &reference::TriangleBlas::new(&tris, Intersector::default()).query(capsule));
                // Everything the capsule keeps has its box in the envelope.
                prop_assert!(got.iter().all(|&i| tris[i as usize].bounds().overlaps(&capsule.envelope())));
                match Ray::from_segment(a, b) {
                    Some(ray) => {
                        assert_same_closest(&tris, &blas, &ray)?;
                        // A hit on the segment is a triangle the zero-radius capsule touches.
                        if let Some(h) = blas.closest_hit(&ray) {
                            let zero = Capsule::new(a, b, 0.0);
                            let d = segment_triangle_distance_squared(zero.a, zero.b, &tris[h.triangle as usize]);
                            prop_assert!(d <= 1e-6 * (1.0 + (s as f64) * (s as f64)), "hit triangle is {d} away");
                        }
                    }
                    None => prop_assert!(a == b || !(b - a).length().is_finite(), "only a zero-length or non-finite segment has no ray"),
                }
            }
        }
    }

    #[test]
    fn scene_paths_equal_brute_force_and_the_audit_narrows(
        placements in proptest::collection::vec((0u32..2, (-6.0f32..6.0, -6.0f32..6.0, -6.0f32..6.0), 0.5f32..2.0), 1..12),
        paths in proptest::collection::vec((proptest::collection::vec(point(), 2..8), radius()), 1..12),
        watertight in any::<bool>(),
    ) {
        let library = vec![icosphere(1).triangles(), terrain(4, 3.0, 5).triangles()];
        let intersector = if watertight { Intersector::Watertight } else { Intersector::MollerTrumbore };
        let mut builder = SceneBuilder::new(BuildParams::sah()).with_intersector(intersector);
        for tris in &library {
            builder.add_triangles(tris).unwrap();
        }
        for &(mesh, (x, y, z), s) in &placements {
            builder.add_instance(MeshId(mesh), Affine3A::from_translation(Vec3::new(x, y, z)) * Affine3A::from_scale(Vec3::splat(s))).unwrap();
        }
        let scene = builder.build().unwrap();
        let mut total = PathStats::default();
        for (points, r) in &paths {
            let points: Vec<Vec3> = points.iter().map(|p| *p * 4.0).collect();
            let mut stats = PathStats::default();
            let got = scene.trace_path_with_stats(&points, *r, &mut stats);
            let want = reference::Scene::new(&library, scene.instances(), intersector).trace_path(&points, *r);
            match (got, want) {
                (None, None) => {}
                (Some(g), Some(w)) => {
                    prop_assert_eq!(g.segment, w.segment, "{:?} vs {:?}", g, w);
                    let (gt, wt) = (g.hit.hit.t, w.hit.hit.t);
                    prop_assert!((gt - wt).abs() <= 1e-4 * (1.0 + wt.abs()), "{:?} vs {:?}", g, w);
                    if (g.hit.instance, g.hit.hit.triangle) == (w.hit.instance, w.hit.hit.triangle) {
                        prop_assert_eq!(g.distance, w.distance);
                    }
                }
                (None, Some(w)) => prop_assert!(common::grazing(w.hit.hit.u, w.hit.hit.v), "path missed {:?}", w),
                (Some(g), None) => prop_assert!(false, "path hit {:?} that brute force misses", g),
            }
            prop_assert!(stats.envelope_candidates >= stats.capsule_candidates);
            prop_assert!(stats.capsule_candidates >= stats.exact_hits);
            total.accumulate(&stats);
        }
        prop_assert!(total.segments > 0);
    }
}

#[test]
fn scene_capsule_keeps_every_instance_whose_triangles_come_close() {
    // The capsule test on instance boxes is a superset of the exact answer: instances with a
    // world-space triangle within the radius of the segment.
    let mesh = icosphere(2).triangles();
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let m = builder.add_triangles(&mesh).unwrap();
    let mut rng = SplitMix64::new(8);
    let transforms: Vec<Affine3A> = (0..60)
        .map(|_| {
            Affine3A::from_translation(Vec3::new(
                rng.range(-20.0, 20.0),
                rng.range(-20.0, 20.0),
                rng.range(-20.0, 20.0),
            ))
        })
        .collect();
    for t in &transforms {
        builder.add_instance(m, *t).unwrap();
    }
    let scene = builder.build().unwrap();
    let mut out = vec![0u32; 60];
    let (mut kept_total, mut exact_total, mut envelope_total) = (0, 0, 0);
    for _ in 0..300 {
        let a = Vec3::new(rng.range(-25.0, 25.0), rng.range(-25.0, 25.0), rng.range(-25.0, 25.0));
        let b = a + rng.unit_vector() * rng.range(0.0, 15.0);
        let r = rng.range(0.0, 2.0);
        let capsule = Capsule::new(a, b, r);
        let kept = scene.tlas().query(capsule, &mut out);
        let kept = out[..kept.count].to_vec();
        let envelope = scene.tlas().query(capsule.envelope(), &mut out).count;
        let exact: Vec<u32> = (0..60u32)
            .filter(|&i| {
                mesh.iter().any(|t| {
                    let w = Triangle::new(
                        transforms[i as usize].transform_point3(t.v0),
                        transforms[i as usize].transform_point3(t.v1),
                        transforms[i as usize].transform_point3(t.v2),
                    );
                    // A hair inside the radius, so transform rounding cannot decide.
                    segment_triangle_distance_squared(a, b, &w) <= (r as f64 * 0.9999).powi(2)
                })
            })
            .collect();
        for id in &exact {
            assert!(
                kept.contains(id),
                "instance {id} is within {r} of the segment but the capsule dropped it"
            );
        }
        assert!(kept.len() <= envelope);
        kept_total += kept.len();
        exact_total += exact.len();
        envelope_total += envelope;
    }
    eprintln!("300 capsules: envelope kept {envelope_total}, capsule {kept_total}, exact {exact_total}");
    assert!(kept_total < envelope_total, "the capsule should prune more than the envelope");
}

#[test]
fn a_grazing_path_along_a_surface_and_degenerate_paths() {
    let quad = [
        Triangle::new(Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)),
        Triangle::new(Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0), Vec3::Y),
    ];
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let m = builder.add_triangles(&quad).unwrap();
    builder.add_instance(m, Affine3A::IDENTITY).unwrap();
    let scene = builder.build().unwrap();
    // In the plane of the quad: parallel, so no hit, whatever the radius.
    assert!(scene.trace_path(&[Vec3::new(-1.0, 0.5, 0.0), Vec3::new(2.0, 0.5, 0.0)], 0.5).is_none());
    // Down through it on the second segment: distance = first segment's length + t.
    let path = [Vec3::new(0.5, 0.5, 3.0), Vec3::new(0.5, 0.5, 1.0), Vec3::new(0.5, 0.5, -1.0)];
    let hit = scene.trace_path(&path, 0.0).unwrap();
    assert_eq!((hit.segment, hit.hit.hit.t, hit.distance), (1, 1.0, 3.0));
    // A repeated point is a zero-length segment: skipped, its length 0.
    let with_repeat = [path[0], path[0], path[1], path[2]];
    let hit = scene.trace_path(&with_repeat, 0.0).unwrap();
    assert_eq!((hit.segment, hit.distance), (2, 3.0));
    assert!(scene.trace_path(&[path[0]], 1.0).is_none(), "one point is no path");
    assert!(scene.trace_path(&path, f32::NAN).is_none(), "a NaN radius hits nothing");
    assert!(scene.trace_path(&path, -1.0).is_none(), "a negative radius hits nothing");
    // The segment ends exactly on the surface: both ends are included.
    assert_eq!(
        scene.trace_path(&[Vec3::new(0.5, 0.5, 1.0), Vec3::new(0.5, 0.5, 0.0)], 0.0).map(|h| h.hit.hit.t),
        Some(1.0)
    );
    let _ = Aabb3::EMPTY;
}
