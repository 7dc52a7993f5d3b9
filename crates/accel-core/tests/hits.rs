//! What a hit tells its user: the input-order triangle (and `TriangleBlas::triangle` gives
//! it back), its unit geometric normal, and in a scene the mesh, with the normal of the
//! triangle as it lies in the world (mirrors included).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::icosphere;
use accel_core::{Affine3A, BuildParams, MeshId, Ray, SceneBuilder, TriangleBlas, Vec3};
use common::{ray, triangles};
use glam::Quat;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: common::cases(96), ..ProptestConfig::default() })]

    #[test]
    fn blas_hits_name_input_triangles_and_their_normals(tris in triangles(), rays in proptest::collection::vec(ray(1.0), 1..32)) {
        let blas = TriangleBlas::from_triangles(&tris, &BuildParams::sah()).unwrap();
        for (id, t) in tris.iter().enumerate() {
            // Every usable triangle is there in the user's order; excluded ones are not.
            prop_assert_eq!(blas.triangle(id as u32), t.is_usable().then_some(t));
        }
        prop_assert_eq!(blas.triangle(tris.len() as u32), None);
        for r in &rays {
            for hit in [blas.closest_hit(r), blas.any_hit(r)].into_iter().flatten() {
                let t = &tris[hit.triangle as usize];
                prop_assert_eq!(hit.normal, t.normal().normalize_or_zero());
                prop_assert!((hit.normal.length() - 1.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn scene_hits_name_the_mesh_and_the_world_normal(
        placements in proptest::collection::vec(((0.3f32..3.0, 0.3f32..3.0, 0.3f32..3.0), any::<bool>(), 0.0f32..6.3, (-4.0f32..4.0, -4.0f32..4.0, -4.0f32..4.0)), 1..8),
        seeds in proptest::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0), 1..32),
    ) {
        let library = [icosphere(1).triangles(), icosphere(0).triangles()];
        let mut builder = SceneBuilder::new(BuildParams::sah());
        for tris in &library {
            builder.add_triangles(tris).unwrap();
        }
        for (k, &((sx, sy, sz), mirror, angle, (x, y, z))) in placements.iter().enumerate() {
            let scale = Vec3::new(if mirror { -sx } else { sx }, sy, sz);
            let m = Affine3A::from_scale_rotation_translation(scale, Quat::from_rotation_y(angle), Vec3::new(x, y, z));
            builder.add_instance(MeshId((k % 2) as u32), m).unwrap();
        }
        let scene = builder.build().unwrap();
        for &(x, y, z) in &seeds {
            let ray = Ray::new(Vec3::new(x, y, z) * 10.0, -Vec3::new(x, y, z));
            for hit in [scene.closest_hit(&ray), scene.any_hit(&ray)].into_iter().flatten() {
                let instance = &scene.instances()[hit.instance.index()];
                prop_assert_eq!(hit.mesh, instance.mesh);
                let world = library[hit.mesh.index()][hit.hit.triangle as usize].transformed(&instance.world_from_object);
                let want = world.normal().normalize();
                prop_assert!((hit.hit.normal - want).length() < 1e-4, "{:?} vs {want:?}", hit.hit.normal);
            }
        }
    }
}
