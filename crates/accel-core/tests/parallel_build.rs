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

/// The spatial-split build too, on a terrain under long planks that it cuts into copies
/// (its large subtrees are built side by side, then laid out in the sequential order).
#[test]
fn spatial_trees_are_identical_at_any_thread_count() {
    let mut tris = terrain(160, 100.0, 2).triangles();
    for k in 0..40 {
        let (y, z) = (5.0 + 0.2 * k as f32, 2.5 * k as f32);
        tris.push(accel_core::Triangle::new(
            Vec3::new(0.0, y, z),
            Vec3::new(100.0, y + 3.0, z),
            Vec3::new(100.0, y + 3.0, z + 0.5),
        ));
    }
    let params = BuildParams::spatial();
    let one = in_pool(1, || TriangleBlas::from_triangles(&tris, &params).unwrap());
    one.validate(&tris).unwrap();
    assert!(one.bvh().references() > tris.len(), "no copies made");
    for threads in [2, 8] {
        let many = in_pool(threads, || TriangleBlas::from_triangles(&tris, &params).unwrap());
        assert!(many == one, "the spatial BLAS differs on {threads} threads");
    }
}

/// Ray batches on 1, 2 and 8 threads give every ray its single query's answer.
#[test]
fn ray_batches_equal_single_queries_at_any_thread_count() {
    let mesh = terrain(120, 100.0, 4);
    let blas = TriangleBlas::from_indexed(&mesh.vertices, &mesh.indices, &BuildParams::sah()).unwrap();
    let mut builder = accel_core::SceneBuilder::new(BuildParams::sah());
    let placed = builder.add_mesh(&mesh.vertices, &mesh.indices).unwrap();
    for k in 0..5 {
        builder
            .add_instance(
                placed,
                accel_core::Affine3A::from_rotation_y(0.4 * k as f32)
                    * accel_core::Affine3A::from_translation(Vec3::splat(3.0 * k as f32)),
            )
            .unwrap();
    }
    let scene = builder.build().unwrap();
    let mut rng = SplitMix64::new(8);
    let rays: Vec<Ray> = (0..20_000)
        .map(|_| {
            let mut d = rng.unit_vector();
            d.y = -d.y.abs() - 0.1;
            Ray::new(Vec3::new(rng.range(-20.0, 120.0), 25.0, rng.range(-20.0, 120.0)), d)
        })
        .collect();
    let single: Vec<_> = rays.iter().map(|r| (blas.closest_hit(r), blas.any_hit(r).is_some())).collect();
    let single_scene: Vec<_> =
        rays.iter().map(|r| (scene.closest_hit(r), scene.any_hit(r).is_some())).collect();
    assert!(single.iter().filter(|(h, _)| h.is_some()).count() > 5000, "too few hits to mean anything");
    for threads in [1, 2, 8] {
        let (mut closest, mut any) = (vec![None; rays.len()], vec![None; rays.len()]);
        let (mut scene_closest, mut scene_any) = (vec![None; rays.len()], vec![None; rays.len()]);
        in_pool(threads, || {
            assert_eq!(blas.closest_hit_batch(&rays, &mut closest), rays.len());
            blas.any_hit_batch(&rays, &mut any);
            scene.closest_hit_batch(&rays, &mut scene_closest);
            scene.any_hit_batch(&rays, &mut scene_any);
        });
        for i in 0..rays.len() {
            assert_eq!((closest[i], any[i].is_some()), single[i], "ray {i} on {threads} threads");
            assert_eq!(
                (scene_closest[i], scene_any[i].is_some()),
                single_scene[i],
                "ray {i} on {threads} threads"
            );
        }
    }
    // Unequal lengths: the shorter decides, nothing is written past it.
    let mut short = vec![None; 10];
    assert_eq!(blas.closest_hit_batch(&rays, &mut short), 10);
    let mut long = vec![Some(accel_core::Hit { t: -1.0, u: 0.0, v: 0.0, triangle: 7 }); 12];
    assert_eq!(blas.any_hit_batch(&rays[..3], &mut long), 3);
    assert_eq!(long[11].map(|h| h.t), Some(-1.0));
}
