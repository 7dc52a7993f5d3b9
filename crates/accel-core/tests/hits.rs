//! A hit names its triangle in the user's (input) order, and `TriangleBlas::triangle`
//! gives that triangle back: the leaf order stays inside the BLAS.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::{BuildParams, TriangleBlas};
use common::{ray, triangles};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(96), ..ProptestConfig::default() })]

    #[test]
    fn a_hit_s_triangle_is_the_input_triangle(tris in triangles(), rays in proptest::collection::vec(ray(1.0), 1..32)) {
        let blas = TriangleBlas::from_triangles(&tris, &BuildParams::sah()).unwrap();
        for (id, t) in tris.iter().enumerate() {
            // Every usable triangle is there in the user's order; excluded ones are not.
            prop_assert_eq!(blas.triangle(id as u32), t.is_usable().then_some(*t));
        }
        prop_assert_eq!(blas.triangle(tris.len() as u32), None);
        for r in &rays {
            for hit in [blas.closest_hit(r), blas.any_hit(r)].into_iter().flatten() {
                let t = blas.triangle(hit.triangle).unwrap();
                prop_assert_eq!(t, tris[hit.triangle as usize]);
                // The hit lies on it: its own test gives the same t.
                prop_assert_eq!(t.intersect_with(blas.intersector(), r, r.t_max).map(|h| h.t), Some(hit.t));
            }
        }
    }
}
