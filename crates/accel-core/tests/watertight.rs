//! Watertightness: rays from inside a closed mesh far from the origin, aimed exactly at its
//! vertices and edge points, must all hit with the watertight test.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::generate::{SplitMix64, icosphere};
use accel_core::{BuildParams, Intersector, Ray, TriangleBlas, Vec3};

#[test]
fn no_ray_slips_through_a_closed_mesh_far_from_the_origin() {
    let sphere = icosphere(4);
    let centre = Vec3::new(10_000.0, -20_000.0, 30_000.0);
    let radius = 50.0;
    let vertices: Vec<Vec3> = sphere.vertices.iter().map(|&v| centre + v * radius).collect();
    // Aim at every vertex, every edge's midpoint and quarter points, and random directions.
    let mut targets: Vec<Vec3> = vertices.clone();
    for t in &sphere.indices {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let (a, b) = (vertices[a as usize], vertices[b as usize]);
            targets.extend([a.lerp(b, 0.5), a.lerp(b, 0.25)]);
        }
    }
    let mut rng = SplitMix64::new(11);
    targets.extend((0..20_000).map(|_| centre + rng.unit_vector() * radius));
    // Ray origins: the centre and a few off-centre interior points.
    let origins = [centre, centre + Vec3::new(7.0, -3.0, 11.0), centre + Vec3::new(-20.0, 15.5, 0.25)];
    for params in [BuildParams::sah(), BuildParams::median()] {
        let watertight = TriangleBlas::from_indexed(&vertices, &sphere.indices, &params)
            .unwrap()
            .with_intersector(Intersector::Watertight);
        let moller = watertight.clone().with_intersector(Intersector::MollerTrumbore);
        let mut moller_misses = 0;
        let mut rays = 0;
        for &o in &origins {
            for &target in &targets {
                let ray = Ray::new(o, target - o);
                rays += 1;
                assert!(watertight.closest_hit(&ray).is_some(), "watertight ray slipped through: {ray:?}");
                assert!(watertight.any_hit(&ray).is_some(), "watertight shadow ray slipped through: {ray:?}");
                moller_misses += usize::from(moller.closest_hit(&ray).is_none());
            }
        }
        eprintln!("{params:?}: {rays} rays, Möller–Trumbore missed {moller_misses}, watertight 0");
    }
}
