//! Coherent batches: rays given tile by tile, as a camera's 4 × 4 pixels, are walked as
//! packets (see `closest_hit_batch`); every ray's answer must still be its single query's,
//! bit for bit, on random and degenerate triangles, instanced scenes under any affine
//! transform, and packets with odd rays in them (invalid, axis-aligned, out of range).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::{icosphere, terrain};
use accel_core::{Affine3A, BuildParams, Intersector, Quat, Ray, SceneBuilder, TriangleBlas, Vec3};
use proptest::prelude::*;

/// Primary rays of a `w` × `h` picture from `eye` towards `target` with field of view
/// `fov`, in 4 × 4 tiles (the order a renderer hands a coherent batch in).
fn camera_tiles(eye: Vec3, target: Vec3, fov: f32, w: u32, h: u32) -> Vec<Ray> {
    let forward = (target - eye).normalize_or(Vec3::NEG_Z);
    let right = forward.cross(Vec3::Y).normalize_or(Vec3::X);
    let up = right.cross(forward);
    let tan = (0.5 * fov).tan();
    let mut rays = Vec::new();
    for ty in (0..h).step_by(4) {
        for tx in (0..w).step_by(4) {
            for y in ty..(ty + 4).min(h) {
                for x in tx..(tx + 4).min(w) {
                    let sx = ((x as f32 + 0.5) / w as f32 * 2.0 - 1.0) * tan * w as f32 / h as f32;
                    let sy = (1.0 - (y as f32 + 0.5) / h as f32 * 2.0) * tan;
                    rays.push(Ray::new(eye, forward + right * sx + up * sy));
                }
            }
        }
    }
    rays
}

fn single_and_batch_agree(blas: &TriangleBlas, rays: &[Ray]) -> Result<(), TestCaseError> {
    let (mut closest, mut any) = (vec![None; rays.len()], vec![None; rays.len()]);
    blas.closest_hit_batch(rays, &mut closest);
    blas.any_hit_batch(rays, &mut any);
    for (i, r) in rays.iter().enumerate() {
        prop_assert_eq!(closest[i], blas.closest_hit(r), "ray {} {:?}", i, r);
        prop_assert_eq!(any[i].is_some(), blas.any_hit(r).is_some(), "ray {} {:?}", i, r);
    }
    Ok(())
}

/// A camera on a sphere around the scene looking towards a point near its centre, with
/// pixels of 0.03° to 0.23° (a 4 × 4 tile spans at most 1°, so its rays are coherent and
/// walked as a packet) or, a quarter of the time, pixels up to 6° (walked ray by ray).
fn camera() -> impl Strategy<Value = (Vec3, Vec3, f32, u32, u32)> {
    let pixel = prop_oneof![3 => 0.0005f32..0.004, 1 => 0.004f32..0.1];
    (common::direction(), 0.5f32..6.0, common::point(), pixel, 1u32..40, 1u32..32).prop_map(
        |(d, r, target, pixel, w, h)| {
            (target * 0.2 - d.normalize() * r, target * 0.2, pixel * h as f32, w, h)
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(96)))]

    /// Random and degenerate triangles, camera tiles: the batch is the single queries.
    #[test]
    fn camera_tiles_through_a_blas_hit_as_single_rays(
        tris in common::triangles(),
        (eye, target, fov, w, h) in camera(),
        watertight in any::<bool>(),
    ) {
        let s = tris.iter().fold(1e-30f32, |m, t| m.max(t.bounds().max.abs().max_element()));
        let blas = TriangleBlas::from_triangles(&tris, &BuildParams::sah()).unwrap();
        let blas = if watertight { blas.with_intersector(Intersector::Watertight) } else { blas };
        let rays: Vec<Ray> = camera_tiles(eye * s, target * s, fov, w, h);
        single_and_batch_agree(&blas, &rays)?;
    }

    /// Packets with odd members: repeated rays, rays along axes (a zero component), ranges
    /// that end before the scene or start past it, an invalid ray.
    #[test]
    fn odd_rays_in_a_packet_hit_as_single_rays(
        (eye, target, fov, w, h) in camera(),
        odd in proptest::collection::vec((0usize..16, 0u8..5), 0..6),
    ) {
        let mesh = terrain(24, 4.0, 7);
        let blas = TriangleBlas::from_indexed(&mesh.vertices, &mesh.indices, &BuildParams::sah()).unwrap();
        let mut rays = camera_tiles(eye + Vec3::new(2.0, 3.0, 2.0), target + Vec3::new(2.0, 0.0, 2.0), fov, w.max(4), h.max(4));
        for (at, kind) in odd {
            let at = at % rays.len();
            let r = rays[at];
            rays[at] = match kind {
                0 => rays[0],
                1 => Ray::new(r.origin, Vec3::new(r.direction().x, 0.0, r.direction().z)),
                2 => Ray::with_range(r.origin, r.direction(), 0.0, 0.5),
                3 => Ray::with_range(r.origin, r.direction(), 2.0, 3.0),
                _ => Ray::with_range(r.origin, r.direction(), 1.0, 1.0),
            };
        }
        single_and_batch_agree(&blas, &rays)?;
    }

    /// Instanced scenes under rotations, mirrors and non-uniform scales: the scene's batch
    /// is its single queries, closest and any hit.
    #[test]
    fn camera_tiles_through_a_scene_hit_as_single_rays(
        placements in proptest::collection::vec((0usize..3, common::point(), -3.0f32..3.0, 0.3f32..2.5, 0.3f32..2.5, any::<bool>()), 1..12),
        (eye, target, fov, w, h) in camera(),
    ) {
        let meshes = [icosphere(1), terrain(6, 2.0, 3), icosphere(0)];
        let mut builder = SceneBuilder::new(BuildParams::sah());
        let ids: Vec<_> = meshes.iter().map(|m| builder.add_mesh(&m.vertices, &m.indices).unwrap()).collect();
        for (mesh, at, angle, sx, sy, mirror) in placements {
            let scale = Vec3::new(if mirror { -sx } else { sx }, sy, 1.0);
            let m = Affine3A::from_scale_rotation_translation(scale, Quat::from_rotation_y(angle), at * 2.0);
            builder.add_instance(ids[mesh], m).unwrap();
        }
        let scene = builder.build().unwrap();
        let rays = camera_tiles(eye * 3.0, target, fov, w, h);
        let (mut closest, mut any) = (vec![None; rays.len()], vec![None; rays.len()]);
        scene.closest_hit_batch(&rays, &mut closest);
        scene.any_hit_batch(&rays, &mut any);
        for (i, r) in rays.iter().enumerate() {
            prop_assert_eq!(closest[i], scene.closest_hit(r), "ray {} {:?}", i, r);
            prop_assert_eq!(any[i].is_some(), scene.any_hit(r).is_some(), "ray {} {:?}", i, r);
        }
    }
}

/// A real picture's worth of tiles (most of them walked as packets) over a terrain and an
/// instanced scene: every ray its single query's answer, and enough hits to mean it.
#[test]
fn a_picture_in_tiles_hits_as_its_single_rays() {
    let mesh = terrain(96, 100.0, 4);
    let blas = TriangleBlas::from_indexed(&mesh.vertices, &mesh.indices, &BuildParams::sah()).unwrap();
    let rays = camera_tiles(Vec3::new(-20.0, 40.0, -20.0), Vec3::new(50.0, 0.0, 50.0), 0.9, 320, 180);
    let mut hits = vec![None; rays.len()];
    blas.closest_hit_batch(&rays, &mut hits);
    let mut found = 0;
    for (r, h) in rays.iter().zip(&hits) {
        assert_eq!(*h, blas.closest_hit(r), "{r:?}");
        found += h.is_some() as usize;
    }
    assert!(found > rays.len() / 4, "{found} hits of {}", rays.len());
}
