//! Property tests: every query, on both builders, equals its brute-force twin on random
//! and degenerate inputs; every build passes `validate()`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::{Aabb3, EntityTlas, Intersector, Ray, TriangleBlas, reference};
use proptest::prelude::*;

mod common;
use common::{all_params, assert_same_closest, boxes, point, ray, sorted, triangles};

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(256), ..ProptestConfig::default() })]

    #[test]
    fn tlas_point_and_aabb_queries_equal_brute_force(
        bounds in boxes(),
        probes in proptest::collection::vec((point(), point()), 1..24),
    ) {
        let s = bounds.first().map_or(1.0, |b| b.max.abs().max_element().max(b.min.abs().max_element()).max(1e-6));
        for params in all_params() {
            let tlas = EntityTlas::build(&bounds, &params.for_boxes()).unwrap();
            tlas.bvh().validate(&bounds).unwrap();
            let mut out = vec![0u32; bounds.len()];
            for &(a, b) in &probes {
                // Probes at the boxes' scale, and exactly at box corners and centroids.
                let mut points = vec![a * s, b * s];
                if let Some(bx) = bounds.get((a.x.abs() * 100.0) as usize % bounds.len().max(1)) {
                    points.extend([bx.min, bx.max, bx.centroid()]);
                }
                for p in points {
                    let r = tlas.query(p, &mut out);
                    prop_assert!(!r.truncated);
                    let want = reference::EntityTlas::new(&bounds).query(p);
                    prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
                    prop_assert_eq!(sorted(tlas.iter(p).collect()), want.clone());
                    let mut via_callback = Vec::new();
                    tlas.for_each(p, |id| via_callback.push(id));
                    prop_assert_eq!(sorted(via_callback), want);
                }
                let q = Aabb3::from_segment(a * s, b * s);
                let r = tlas.query(q, &mut out);
                prop_assert!(!r.truncated);
                let want = reference::EntityTlas::new(&bounds).query(q);
                prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
                prop_assert_eq!(sorted(tlas.iter(q).collect()), want.clone());
                let mut via_callback = Vec::new();
                tlas.for_each(q, |id| via_callback.push(id));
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
                blas.validate(&tris).unwrap();
                for r in &rays {
                    let r = Ray::with_range(r.origin * s, r.direction(), r.t_min * s, r.t_max * s);
                    assert_same_closest(&tris, &blas, &r)?;
                    // Rays from inside the mesh's bounds towards each triangle's centroid.
                    if let Some(t) = tris.get((r.direction().x.abs() * 1000.0) as usize % tris.len().max(1)) {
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
                let r = blas.query(q, &mut out);
                let want = reference::TriangleBlas::new(&tris, Intersector::default()).query(q);
                prop_assert!(!r.truncated);
                prop_assert_eq!(sorted(out[..r.count].to_vec()), want.clone());
                prop_assert_eq!(sorted(blas.iter(q).collect()), want);
            }
        }
    }

    #[test]
    fn too_small_buffers_report_truncation_and_stay_in_bounds(bounds in boxes(), q in (point(), point()), cap in 0usize..8) {
        let s = bounds.first().map_or(1.0, |b| b.max.abs().max_element().max(1e-6));
        let q = Aabb3::from_segment(q.0 * s * 4.0, q.1 * s * 4.0);
        let want = reference::EntityTlas::new(&bounds).query(q);
        for params in all_params() {
            let tlas = EntityTlas::build(&bounds, &params.for_boxes()).unwrap();
            // A sentinel-filled array; the query sees only its first `cap` entries.
            let mut backing = vec![u32::MAX; cap + 4];
            let r = tlas.query(q, &mut backing[..cap]);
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
            let a = EntityTlas::build(&bounds, &params.for_boxes()).unwrap();
            let b = EntityTlas::build(&bounds.clone(), &params.for_boxes()).unwrap();
            prop_assert_eq!(a.bvh().nodes(), b.bvh().nodes());
            prop_assert_eq!(a.bvh().indices(), b.bvh().indices());
            let c = TriangleBlas::from_triangles(&tris, &params).unwrap();
            let d = TriangleBlas::from_triangles(&tris.clone(), &params).unwrap();
            prop_assert!(c == d);
        }
    }
}
