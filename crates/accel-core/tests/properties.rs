//! Property tests: every query, on both builders, equals its brute-force twin on random
//! and degenerate inputs; every build passes `validate()`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::{Aabb3, BuildParams, EntityTlas, Intersector, Ray, Triangle, TriangleBlas, Vec3, reference};
use proptest::prelude::*;

mod common;
use common::{grazing, t_tolerance};

/// Both builders, with small leaves and bins too so that deep trees appear in small inputs.
fn all_params() -> [BuildParams; 4] {
    [
        BuildParams::median(),
        BuildParams::sah(),
        BuildParams::sah().with_bins(8).with_max_leaf_size(1),
        BuildParams::median().with_max_leaf_size(2),
    ]
}

/// A coordinate scale from 1e-6 to 1e6, so every test runs at many magnitudes.
fn scale() -> impl Strategy<Value = f32> {
    prop_oneof![Just(1e-6f32), Just(1e-3), Just(1.0), Just(1e3), Just(1e6)]
}

/// Coordinates on a coarse grid half the time, so that shared planes, touching boxes and
/// axis-aligned edges are common instead of measure-zero.
fn coord() -> impl Strategy<Value = f32> {
    prop_oneof![(-8i32..=8).prop_map(|i| i as f32 * 0.25), -2.0f32..2.0]
}

fn point() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn boxes() -> impl Strategy<Value = Vec<Aabb3>> {
    let one = prop_oneof![
        // Ordinary boxes, possibly flat or a single point.
        (point(), point()).prop_map(|(a, b)| Aabb3::from_segment(a, b)),
        // All equal boxes (and so coincident centroids).
        Just(Aabb3::new(Vec3::splat(-0.5), Vec3::splat(0.5))),
        // Nested boxes sharing a centroid.
        (0.0f32..1.0).prop_map(|r| Aabb3::new(Vec3::splat(-r), Vec3::splat(r))),
    ];
    (proptest::collection::vec(one, 0..120), scale())
        .prop_map(|(v, s)| v.into_iter().map(|b| Aabb3::new(b.min * s, b.max * s)).collect())
}

fn triangles() -> impl Strategy<Value = Vec<Triangle>> {
    let one = prop_oneof![
        4 => (point(), point(), point()).prop_map(|(a, b, c)| Triangle::new(a, b, c)),
        // Zero area: a repeated corner.
        1 => (point(), point()).prop_map(|(a, b)| Triangle::new(a, b, a)),
        // Needle: collinear corners.
        1 => (point(), point(), 0.0f32..1.0).prop_map(|(a, b, f)| Triangle::new(a, a.lerp(b, f), b)),
        // Small triangles around a shared centroid.
        1 => (0.01f32..0.5).prop_map(|r| Triangle::new(Vec3::new(-r, -r, 0.0), Vec3::new(r, -r, 0.0), Vec3::new(0.0, 2.0 * r, 0.0))),
    ];
    (proptest::collection::vec(one, 0..120), scale())
        .prop_map(|(v, s)| v.into_iter().map(|t| Triangle::new(t.v0 * s, t.v1 * s, t.v2 * s)).collect())
}

/// Directions with zero components of either sign in a good share of cases.
fn direction() -> impl Strategy<Value = Vec3> {
    let component = prop_oneof![3 => -1.0f32..1.0, 1 => Just(0.0f32), 1 => Just(-0.0f32), 1 => Just(1.0f32)];
    (component.clone(), component.clone(), component)
        .prop_map(|(x, y, z)| Vec3::new(x, y, z))
        .prop_map(|d| if d == Vec3::ZERO { Vec3::X } else { d })
}

fn ray(s: f32) -> impl Strategy<Value = Ray> {
    (
        point(),
        direction(),
        prop_oneof![Just(f32::INFINITY), 0.0f32..4.0],
        prop_oneof![3 => Just(0.0f32), 1 => 0.0f32..1.0],
    )
        .prop_map(move |(o, d, t_max, t_min)| Ray::with_range(o * s, d, t_min * s, t_max * s))
}

fn sorted(mut v: Vec<u32>) -> Vec<u32> {
    v.sort_unstable();
    v
}

/// Checks a BVH closest hit against the brute-force one. The rule (also `accel validate`'s):
///
/// - the same triangle gives the same `t`, `u`, `v`, bit for bit;
/// - a different triangle is a tie: its own test gives the BVH's `t`, and that `t` is
///   within [`t_tolerance`] of the brute-force minimum (coplanar triangles round the same
///   point to `t`s a few ulps apart, and the box test may prune the one whose rounded `t`
///   fell below the box's exact entry);
/// - the BVH may miss (or hit farther) only when the brute-force hit is grazing — within
///   `common::GRAZING` of an edge in barycentric terms — or within the tolerance of `t_max`.
fn assert_same_closest(tris: &[Triangle], blas: &TriangleBlas, ray: &Ray) -> Result<(), TestCaseError> {
    let got = blas.intersect(ray);
    let want = reference::closest_hit(tris, ray, blas.intersector());
    let excusable = |w: &accel_core::Hit| grazing(w.u, w.v) || ray.t_max - w.t <= t_tolerance(tris, ray, w.t);
    if let Some(g) = got {
        let own = tris[g.triangle as usize].intersect_with(blas.intersector(), ray, ray.t_max);
        prop_assert_eq!(
            own.map(|h| (h.t, h.u, h.v)),
            Some((g.t, g.u, g.v)),
            "bvh hit is not its triangle's own"
        );
    }
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) if g.triangle == w.triangle => {
            prop_assert_eq!((g.t, g.u, g.v), (w.t, w.u, w.v));
        }
        (Some(g), Some(w)) => {
            prop_assert!(g.t >= w.t, "bvh {:?} nearer than brute {:?}", g, w);
            prop_assert!(
                g.t - w.t <= t_tolerance(tris, ray, w.t) || excusable(&w),
                "bvh {:?} vs brute {:?}",
                g,
                w
            );
        }
        (None, Some(w)) => prop_assert!(excusable(&w), "bvh missed brute {:?} for {:?}", w, ray),
        (Some(g), None) => prop_assert!(false, "bvh hit {:?} that brute force misses for {:?}", g, ray),
    }
    let any = blas.occluded(ray);
    if any != reference::any_hit(tris, ray, blas.intersector()) {
        prop_assert!(!any, "any-hit found what brute force does not for {:?}", ray);
        // Every brute-force hit must then be excusable.
        for tri in tris.iter().filter(|t| t.is_usable()) {
            if let Some(h) = tri.intersect_with(blas.intersector(), ray, ray.t_max) {
                let w = accel_core::Hit { t: h.t, u: h.u, v: h.v, triangle: 0 };
                prop_assert!(excusable(&w), "any-hit missed {:?} for {:?}", h, ray);
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(256), ..ProptestConfig::default() })]

    #[test]
    fn tlas_point_and_aabb_queries_equal_brute_force(
        bounds in boxes(),
        probes in proptest::collection::vec((point(), point()), 1..24),
    ) {
        let s = bounds.first().map_or(1.0, |b| b.max.abs().max_element().max(b.min.abs().max_element()).max(1e-6));
        for params in all_params() {
            let tlas = EntityTlas::build(&bounds, &params).unwrap();
            tlas.bvh().validate(&bounds).unwrap();
            let mut out = vec![0u32; bounds.len()];
            for &(a, b) in &probes {
                // Probes at the boxes' scale, and exactly at box corners and centroids.
                let mut points = vec![a * s, b * s];
                if let Some(bx) = bounds.get((a.x.abs() * 100.0) as usize % bounds.len().max(1)) {
                    points.extend([bx.min, bx.max, bx.centroid()]);
                }
                for p in points {
                    let r = tlas.query_point(p, &mut out);
                    prop_assert!(!r.truncated);
                    let want = reference::point_query(&bounds, p);
                    prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
                    prop_assert_eq!(sorted(tlas.iter_point(p).collect()), want.clone());
                    let mut via_callback = Vec::new();
                    tlas.for_each_point(p, |id| via_callback.push(id));
                    prop_assert_eq!(sorted(via_callback), want);
                }
                let q = Aabb3::from_segment(a * s, b * s);
                let r = tlas.query_aabb(q, &mut out);
                prop_assert!(!r.truncated);
                let want = reference::aabb_query(&bounds, &q);
                prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
                prop_assert_eq!(sorted(tlas.iter_aabb(q).collect()), want.clone());
                let mut via_callback = Vec::new();
                tlas.for_each_aabb(q, |id| via_callback.push(id));
                prop_assert_eq!(sorted(via_callback), want);
            }
        }
    }

    #[test]
    fn blas_ray_and_aabb_queries_equal_brute_force(
        tris in triangles(),
        rays in proptest::collection::vec(ray(1.0), 1..32),
        probes in proptest::collection::vec((point(), point()), 1..8),
    ) {
        let s = tris.first().map_or(1.0, |t| t.bounds().max.abs().max_element().max(t.bounds().min.abs().max_element()).max(1e-6));
        for params in all_params() {
            for intersector in [Intersector::MollerTrumbore, Intersector::Watertight] {
                let blas = TriangleBlas::from_triangles(&tris, &params).unwrap().with_intersector(intersector);
                blas.bvh().validate(&accel_core::usable_bounds(&tris)).unwrap();
                for r in &rays {
                    let r = Ray::with_range(r.origin * s, r.direction, r.t_min * s, r.t_max * s);
                    assert_same_closest(&tris, &blas, &r)?;
                    // Rays from inside the mesh's bounds towards each triangle's centroid.
                    if let Some(t) = tris.get((r.direction.x.abs() * 1000.0) as usize % tris.len().max(1)) {
                        let inside = Ray::new(blas.bounds().centroid(), t.centroid() - blas.bounds().centroid());
                        if inside.is_valid() {
                            assert_same_closest(&tris, &blas, &inside)?;
                        }
                    }
                }
            }
            let blas = TriangleBlas::from_triangles(&tris, &params).unwrap();
            let mut out = vec![0u32; tris.len()];
            for &(a, b) in &probes {
                let q = Aabb3::from_segment(a * s, b * s);
                let r = blas.query_aabb(q, &mut out);
                let want = reference::triangles_overlapping(&tris, &q);
                prop_assert!(!r.truncated);
                prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
                prop_assert_eq!(sorted(blas.iter_aabb(q).collect()), want);
            }
        }
    }

    #[test]
    fn too_small_buffers_report_truncation_and_stay_in_bounds(bounds in boxes(), q in (point(), point()), cap in 0usize..8) {
        let s = bounds.first().map_or(1.0, |b| b.max.abs().max_element().max(1e-6));
        let q = Aabb3::from_segment(q.0 * s * 4.0, q.1 * s * 4.0);
        let want = reference::aabb_query(&bounds, &q);
        for params in all_params() {
            let tlas = EntityTlas::build(&bounds, &params).unwrap();
            // A sentinel-filled array; the query sees only its first `cap` entries.
            let mut backing = vec![u32::MAX; cap + 4];
            let r = tlas.query_aabb(q, &mut backing[..cap]);
            prop_assert!(backing[cap..].iter().all(|&x| x == u32::MAX), "wrote past the slice");
            prop_assert_eq!(r.truncated, want.len() > cap);
            prop_assert_eq!(r.count, want.len().min(cap));
            prop_assert!(backing[..r.count].iter().all(|id| want.contains(id)));
            let mut unique = backing[..r.count].to_vec();
            unique.sort_unstable();
            unique.dedup();
            prop_assert_eq!(unique.len(), r.count);
        }
    }

    #[test]
    fn builds_are_deterministic(bounds in boxes(), tris in triangles()) {
        for params in all_params() {
            let a = EntityTlas::build(&bounds, &params).unwrap();
            let b = EntityTlas::build(&bounds.clone(), &params).unwrap();
            prop_assert_eq!(a.bvh().nodes(), b.bvh().nodes());
            prop_assert_eq!(a.bvh().indices(), b.bvh().indices());
            let c = TriangleBlas::from_triangles(&tris, &params).unwrap();
            let d = TriangleBlas::from_triangles(&tris.clone(), &params).unwrap();
            prop_assert!(c == d);
        }
    }
}
