//! The `parallel` builder gives the same tree, bit for bit, on 1, 2 and 8 threads — and so
//! the same query answers. (One thread runs every `rayon::join` in order: the sequential
//! build.)

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::generate::{SplitMix64, random_boxes, terrain};
use accel_core::{BuildParams, Bvh, Ray, TriangleBlas, Vec3};

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

#[test]
fn trees_are_identical_at_any_thread_count() {
    let boxes = random_boxes(60_000, 100.0, 2.0, 1);
    let tris = terrain(160, 100.0, 2).triangles();
    for params in [
        BuildParams::sah(),
        BuildParams::median(),
        BuildParams::sah().with_bins(32).with_max_leaf_size(2),
        BuildParams::high_quality(),
    ] {
        let one = in_pool(1, || Bvh::build(&boxes, &params).unwrap());
        one.validate(&boxes).unwrap();
        let blas_one = in_pool(1, || TriangleBlas::from_triangles(&tris, &params).unwrap());
        for threads in [2, 8] {
            let many = in_pool(threads, || Bvh::build(&boxes, &params).unwrap());
            assert!(many == one, "{params:?}: the tree differs on {threads} threads");
            let blas = in_pool(threads, || TriangleBlas::from_triangles(&tris, &params).unwrap());
            assert!(blas == blas_one, "{params:?}: the BLAS differs on {threads} threads");
        }
        // Equal trees answer equally; check it on rays anyway, across pools.
        let blas_eight = in_pool(8, || TriangleBlas::from_triangles(&tris, &params).unwrap());
        let mut rng = SplitMix64::new(3);
        for _ in 0..2000 {
            let ray =
                Ray::new(Vec3::new(rng.range(0.0, 100.0), 20.0, rng.range(0.0, 100.0)), rng.unit_vector());
            assert_eq!(blas_one.closest_hit(&ray), blas_eight.closest_hit(&ray));
        }
    }
}
